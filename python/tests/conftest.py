"""Shared fixtures: the repository, the `hsv-synth` program the bindings are compared with,
and the small problem file of these tests."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parent / "data"


def _program() -> Path:
    given = os.environ.get("HSV_SYNTH_BIN")
    if given:
        return Path(given)
    built = REPO / "target" / "release" / "hsv-synth"
    if built.exists():
        return built
    found = shutil.which("hsv-synth")
    return Path(found) if found else built


@pytest.fixture(scope="session")
def program() -> Path:
    """The `hsv-synth` program (HSV_SYNTH_BIN, else target/release/hsv-synth, else PATH);
    in CI its absence is a failure, elsewhere a skip."""
    p = _program()
    if not p.exists():
        if os.environ.get("CI"):
            pytest.fail(f"{p} does not exist: build it with cargo build --release")
        pytest.skip(f"{p} does not exist (cargo build --release)")
    return p


def run_program(program: Path, *args, check=True) -> subprocess.CompletedProcess:
    r = subprocess.run([str(program), *map(str, args)], capture_output=True, text=True)
    if check and r.returncode != 0:
        raise AssertionError(f"hsv-synth {' '.join(map(str, args))}: exit {r.returncode}\n{r.stderr}")
    return r


def without_times(v):
    """A report without its wall times (every key ending in time_s)."""
    if isinstance(v, dict):
        return {k: without_times(x) for k, x in v.items() if not k.endswith("time_s")}
    if isinstance(v, list):
        return [without_times(x) for x in v]
    return v


@pytest.fixture(scope="session")
def small() -> Path:
    return DATA / "small.toml"


@pytest.fixture(scope="session")
def mach8() -> Path:
    return REPO / "problems" / "mach8_flex.toml"


@pytest.fixture(scope="session")
def ab13md_cases():
    with open(REPO / "tests" / "data" / "ab13md_reference.json") as f:
        return json.load(f)["cases"]
