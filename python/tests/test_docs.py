"""The Python examples of README.md and docs/python.md run as written (from the
repository's root, as a user of a clone runs them)."""

import re

import pytest

from conftest import REPO


def python_blocks(path):
    return re.findall(r"```python\n(.*?)```", (REPO / path).read_text(), re.S)


def run(code, monkeypatch, capsys):
    monkeypatch.chdir(REPO)
    exec(compile(code, "example", "exec"), {"__name__": "__example__"})
    return capsys.readouterr().out


def test_the_readme_example(monkeypatch, capsys):
    (code,) = python_blocks("README.md")
    lower, upper, peak = map(float, run(code, monkeypatch, capsys).split())
    assert 0 < lower <= upper and 1.0 < peak < 1.3


def test_the_worked_example_of_docs_python(monkeypatch, capsys):
    pytest.importorskip("control")
    code = python_blocks("docs/python.md")[0]
    out = run(code, monkeypatch, capsys)
    assert "peak μ upper 0.5330 at 2.146 rad/s, lower 0.5330" in out
    try:
        import slycot  # noqa: F401
    except ImportError:
        assert "no AB13MD comparison" in out
    else:
        assert "hsv-synth / AB13MD upper bound: 0.98" in out
