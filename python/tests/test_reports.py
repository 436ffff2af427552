"""check, analyze and design return report.json as a dict, equal to the program's file
(wall times aside), and write files only when `out` is given."""

import json
import os

import hsv_synth
from conftest import run_program, without_times


def test_design_equals_the_programs_report(program, small, tmp_path):
    run_program(program, "design", small, "--out", tmp_path / "cli", "--quiet")
    theirs = json.loads((tmp_path / "cli" / "report.json").read_text())
    ours = hsv_synth.design(small, out=tmp_path / "py")
    assert without_times(ours["design"]) == without_times(theirs["design"])
    assert without_times(ours) == without_times(theirs)
    assert isinstance(ours["design"]["time_s"], float)
    # the files are the program's, report.json too (times aside)
    cli_files = sorted(p.name for p in (tmp_path / "cli").iterdir())
    assert sorted(p.name for p in (tmp_path / "py").iterdir()) == cli_files
    written = json.loads((tmp_path / "py" / "report.json").read_text())
    assert without_times(written) == without_times(theirs)
    assert (tmp_path / "py" / "additive.csv").read_text() == (tmp_path / "cli" / "additive.csv").read_text()


def test_design_asks_structures_by_name_and_takes_a_seed(small):
    a = hsv_synth.design(small, structures=["k"], seed=7)
    b = hsv_synth.design(small, structures="k", seed=7)
    assert without_times(a) == without_times(b)
    assert a["problem"]["seed"] == 7
    assert list(a["design"]["structures"]) == ["k"]


def test_analyze_of_mach8_equals_the_programs_report(program, mach8, tmp_path):
    run_program(program, "analyze", mach8, "--out", tmp_path / "cli", "--quiet")
    theirs = json.loads((tmp_path / "cli" / "report.json").read_text())
    ours = hsv_synth.analyze(mach8, threads=2)
    assert without_times(ours) == without_times(theirs)
    for key in ("problem", "plant", "lft", "assumptions", "additive"):
        assert key in ours


def test_nothing_is_written_without_out(small, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    hsv_synth.analyze(small)
    hsv_synth.design(small)
    assert os.listdir(tmp_path) == []
    hsv_synth.analyze(small, out="here")
    assert "report.json" in os.listdir(tmp_path / "here")


def test_check_gives_the_plant_and_the_programs_text(program, small, mach8):
    r = hsv_synth.check(mach8)
    assert r["plant"]["states"] == 7 and r["plant"]["inputs"] == 3 and r["plant"]["outputs"] == 8
    assert r["plant"]["unstable_poles"] == sum(1 for p in r["plant"]["poles"] if p["re"] > 0)
    assert [p["name"] for p in r["parameters"]]
    assert r["design"]["default_structure"] == "classical"
    assert r["summary"] == run_program(program, "check", mach8).stdout
    s = hsv_synth.check(small)
    assert s["controller"]["nominal_closed_loop"]["stable"] is True
    assert s["rigid"]["residualize"] == ["lag"] and s["rigid"]["states"] == 1
