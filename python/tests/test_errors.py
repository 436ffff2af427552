"""Bad input raises hsv_synth.InputError (a ValueError) naming where, with the program's
message for files; nothing panics across the boundary."""

import numpy as np
import pytest

import hsv_synth
from conftest import run_program


def raises(field, phrase, f, *args, **kw):
    with pytest.raises(ValueError) as e:
        f(*args, **kw)
    assert isinstance(e.value, hsv_synth.InputError)
    assert e.value.field == field, str(e.value)
    assert phrase in str(e.value), str(e.value)
    assert str(e.value).startswith(field + ": ")
    return e.value


def test_a_non_square_matrix_for_scalar_blocks():
    raises("M", "3×4, not square, but this structure needs a 3×3 matrix", hsv_synth.mu, np.ones((3, 4)), [("complex", 3)])


def test_a_ragged_matrix_names_its_row():
    raises("M[1]", "2 entries, but M[0] has 3", hsv_synth.mu, [[1, 2, 3], [4, 5], [6, 7, 8]], [("complex", 3)])
    raises("M[0][2]", "2 entries, but M[0][0] has 3", hsv_synth.mu, [[[1, 2, 3], [4, 5, 6], [7, 8]]], [("complex", 3)])


def test_a_structure_that_does_not_fit():
    raises("M", "2×2, but this structure needs a 3×3 matrix", hsv_synth.mu, np.eye(2), [("real", 1), ("full", 2, 2)])
    raises("M", "needs a 3×2 matrix", hsv_synth.mu, np.eye(3), [("full", 2, 3)])
    raises("blocks[1].kind", 'unknown block kind "reel"', hsv_synth.mu, np.eye(2), [("real", 1), ("reel", 1)])
    raises("blocks[0].size", "0: must be at least 1", hsv_synth.mu, np.eye(2), [("real", 0)])
    raises("blocks[0]", '"full" block is ("full", rows, cols)', hsv_synth.mu, np.eye(2), [("full", 2)])
    raises("blocks", "empty", hsv_synth.mu, np.eye(2), [])
    raises("sys", "2 outputs × 1 inputs, but this structure needs a 2×2", hsv_synth.mu_frequency_response,
           (-np.eye(2), np.ones((2, 1)), np.eye(2), np.zeros((2, 1))), [1.0], [("complex", 2)])
    raises("sys.D", "1×1, but a model with 2 states, 1 inputs and 2 outputs needs 2×1", hsv_synth.mu_frequency_response,
           (-np.eye(2), np.ones((2, 1)), np.eye(2), np.zeros((1, 1))), [1.0], [("complex", 2)])


def test_nan_entries_are_named():
    M = np.eye(3, dtype=complex)
    M[1, 2] = np.nan
    raises("M[1, 2]", "is not finite", hsv_synth.mu, M, [("complex", 3)])
    raises("M[1][1, 2]", "is not finite", hsv_synth.mu, np.stack([np.eye(3), M]), [("complex", 3)])
    raises("omega[1]", "not a finite frequency", hsv_synth.mu_sweep, np.stack([np.eye(3)] * 2), [1.0, np.nan], [("complex", 3)])
    raises("omega[1]", "must increase strictly", hsv_synth.mu_sweep, np.stack([np.eye(3)] * 2), [1.0, 1.0], [("complex", 3)])
    raises("omega", "1 frequencies for 2 matrices", hsv_synth.mu_sweep, np.stack([np.eye(3)] * 2), [1.0], [("complex", 3)])
    raises("sys.A[0, 1]", "is not finite", hsv_synth.mu_frequency_response,
           (np.array([[-1.0, np.inf], [0, -1]]), np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1))), [1.0], [("complex", 1)])


def same_as_program(program, e, *args):
    r = run_program(program, *args, check=False)
    assert r.returncode == 2, r.stderr
    assert f"error: {e}" in r.stderr.splitlines(), (str(e), r.stderr)


def test_a_missing_file(program, tmp_path):
    missing = tmp_path / "missing.toml"
    for f in (hsv_synth.check, hsv_synth.analyze, hsv_synth.design):
        with pytest.raises(ValueError) as e:
            f(missing)
        assert str(missing) in str(e.value)
        assert e.value.file == str(missing) and e.value.line == 1
    same_as_program(program, e.value, "design", missing, "--quiet")


def test_a_bad_toml_field_has_the_programs_located_message(program, small, tmp_path):
    bad = tmp_path / "bad.toml"
    text = small.read_text().replace("range = 0.2\n", "range = -0.2\n", 1)
    bad.write_text(text)
    line = text.splitlines().index("range = -0.2") + 1
    for f in (hsv_synth.check, hsv_synth.analyze, hsv_synth.design):
        with pytest.raises(ValueError) as e:
            f(bad)
        assert (e.value.file, e.value.line, e.value.field) == (str(bad), line, "parameters[1].range")  # 1-based, as the program counts tables, str(e.value)
        assert str(e.value).startswith(f"{bad}:{line}:")
    same_as_program(program, e.value, "check", bad)


def test_an_unknown_structure(program, small):
    with pytest.raises(ValueError, match="unknown structure `nope`; the file defines: k"):
        hsv_synth.design(small, structures=["nope"])


def test_bad_threads():
    raises("threads", "give at least 1", hsv_synth.mu, np.eye(2), [("complex", 2)], threads=0)


def test_a_failed_design_raises_analysis_error_with_its_report(small, tmp_path):
    # a gain that cannot reach the unstable pole: stabilization fails
    weak = tmp_path / "weak.toml"
    weak.write_text(small.read_text().replace("lower = 0.5, upper = 8.0", "lower = 0.1, upper = 0.5").replace("initial = [2.0]", "initial = [0.3]"))
    with pytest.raises(RuntimeError) as e:
        hsv_synth.design(weak)
    assert isinstance(e.value, hsv_synth.AnalysisError)
    assert "cannot stabilize" in str(e.value)
    assert e.value.report["design"]["failures"]
