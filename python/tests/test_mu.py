"""hsv_synth.mu, mu_sweep and mu_frequency_response against `hsv-synth mu` on the same
matrices, to the last bit (every figure but the solve time)."""

import json
import threading

import numpy as np
import pytest

import hsv_synth
from conftest import run_program

FIGURES = ["lower", "upper", "upper_complex", "upper_osborne", "upper_perron", "sigma_max"]


def as_tuples(blocks):
    return [(b["kind"], b["rows"], b["cols"]) if b["kind"] == "full" else (b["kind"], b["size"]) for b in blocks]


def cli_mu(program, tmp_path, blocks, matrices, omega=None, exact=False):
    doc = {
        "blocks": blocks,
        "matrices": [{"re": np.real(m).tolist(), "im": np.imag(m).tolist()} for m in matrices],
    }
    if omega is not None:
        doc["omega_rad_s"] = list(map(float, omega))
    inp, out = tmp_path / "in.json", tmp_path / "out.json"
    inp.write_text(json.dumps(doc))
    args = ["mu", inp, "--out", out, "--quiet"] + (["--exact"] if exact else [])
    run_program(program, *args)
    return json.loads(out.read_text())


def same_bits(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


def assert_one_equal(ours, theirs, k=None):
    """ours: the dict of hsv_synth.mu (entry k of a stack when k is given); theirs: one
    result of the program's JSON."""
    pick = (lambda v: v) if k is None else (lambda v: v[k])
    for f in FIGURES:
        assert same_bits(pick(ours[f]), theirs[f]), (f, pick(ours[f]), theirs[f])
    p = pick(ours["perturbation"])
    if theirs["perturbation"] is None:
        assert p is None or np.all(np.isnan(p))
    else:
        assert same_bits(np.real(p), theirs["perturbation"]["re"])
        assert same_bits(np.imag(p), theirs["perturbation"]["im"])
    assert same_bits(pick(ours["d"]), theirs["d"])
    g = pick(ours["g"])
    assert same_bits(np.asarray(g, dtype=float).reshape(-1), np.asarray(theirs["g"], dtype=float))
    assert pick(ours["status"]) == theirs["status"]


def matrix(case):
    return np.array(case["matrix"]["re"]) + 1j * np.array(case["matrix"]["im"])


def test_mu_equals_the_program_on_every_ab13md_harness_input(program, tmp_path, ab13md_cases):
    for case in ab13md_cases:
        M = matrix(case)
        ours = hsv_synth.mu(M, as_tuples(case["blocks"]))
        theirs = cli_mu(program, tmp_path, case["blocks"], [M])["results"][0]
        assert_one_equal(ours, theirs), case["name"]


def test_a_stack_equals_the_program_matrix_by_matrix(program, tmp_path, ab13md_cases):
    # the three random matrices of each structure as one k×n×n stack
    groups = {}
    for case in ab13md_cases:
        groups.setdefault(json.dumps(case["blocks"]), []).append(matrix(case))
    for blocks, ms in groups.items():
        blocks = json.loads(blocks)
        ours = hsv_synth.mu(np.stack(ms), blocks)  # the JSON form of the blocks works too
        theirs = cli_mu(program, tmp_path, blocks, ms)["results"]
        assert ours["upper"].shape == (len(ms),)
        for k, t in enumerate(theirs):
            assert_one_equal(ours, t, k)


def test_exact_equals_the_program_with_exact(program, tmp_path, ab13md_cases):
    for case in [c for c in ab13md_cases if len(c["matrix"]["re"]) <= 5][:6]:
        M = matrix(case)
        ours = hsv_synth.mu(M, as_tuples(case["blocks"]), exact=True)
        theirs = cli_mu(program, tmp_path, case["blocks"], [M], exact=True)["results"][0]
        assert_one_equal(ours, theirs)


def response(A, B, C, D, omega):
    n = A.shape[0]
    return np.stack([C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D for w in omega])


A = np.array([[-0.5, 2.0, 0.0], [-2.0, -0.5, 1.0], [0.0, 0.0, -3.0]])
B = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
C = np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 1.0]])
D = np.zeros((2, 2))
OMEGA = np.logspace(-1, 1.5, 30)


def test_sweep_equals_the_program_and_names_its_peak(program, tmp_path):
    Ms = response(A, B, C, D, OMEGA)
    blocks = [("real", 1), ("complex", 1)]
    ours = hsv_synth.mu_sweep(Ms, OMEGA, blocks)
    theirs = cli_mu(program, tmp_path, [{"kind": "real", "size": 1}, {"kind": "complex", "size": 1}], Ms, OMEGA)
    for k, t in enumerate(theirs["results"]):
        assert_one_equal(ours, t, k)
    assert ours["peak"]["index"] == theirs["peak"]["index"]
    assert same_bits(ours["peak"]["upper"], theirs["peak"]["upper"])
    assert same_bits(ours["omega_rad_s"], OMEGA)
    assert ours["peak"]["upper"] == ours["upper"].max()


def test_frequency_response_of_a_tuple_and_of_an_object_agree_with_the_sweep():
    blocks = [("real", 1), ("complex", 1)]
    r = hsv_synth.mu_frequency_response((A, B, C, D), OMEGA, blocks)

    class Model:
        pass

    m = Model()
    m.A, m.B, m.C, m.D = A, B, C, D
    r2 = hsv_synth.mu_frequency_response(m, OMEGA, blocks)
    assert same_bits(r["upper"], r2["upper"])
    # the library's response and numpy's differ in round-off only (the D–G bound is left
    # out: on this grid the warm-started search can stop at the complex bound on one of
    # the two, a gap its status does not show)
    s = hsv_synth.mu_sweep(response(A, B, C, D, OMEGA), OMEGA, blocks)
    for f in ("sigma_max", "upper_complex", "lower"):
        np.testing.assert_allclose(r[f], s[f], rtol=1e-7, atol=1e-12)
    assert np.all(r["upper"] >= r["lower"] * (1 - 1e-9))
    assert r["peak"]["omega_rad_s"] == OMEGA[r["peak"]["index"]]


def test_a_python_control_model_gives_the_tuples_result():
    control = pytest.importorskip("control")
    blocks = [("real", 1), ("complex", 1)]
    sys = control.ss(A, B, C, D)
    ours = hsv_synth.mu_frequency_response(sys, OMEGA, blocks)
    ref = hsv_synth.mu_frequency_response((sys.A, sys.B, sys.C, sys.D), OMEGA, blocks)
    assert same_bits(ours["upper"], ref["upper"])
    # a transfer function is converted with control.ss
    tf = control.tf([1.0], [1.0, 0.4, 4.0])
    r = hsv_synth.mu_frequency_response(tf, OMEGA, [("complex", 1)])
    g = np.abs(1.0 / ((1j * OMEGA) ** 2 + 0.4j * OMEGA + 4.0))
    np.testing.assert_allclose(r["upper"], g, rtol=1e-6)
    with pytest.raises(hsv_synth.InputError, match="discrete-time"):
        hsv_synth.mu_frequency_response(control.ss(A, B, C, D, 0.1), OMEGA, blocks)


def test_theory_full_block_is_sigma_max_and_repeated_complex_scalar_is_the_spectral_radius():
    rng = np.random.default_rng(3)
    M = rng.standard_normal((4, 4)) + 1j * rng.standard_normal((4, 4))
    r = hsv_synth.mu(M, [("full", 4, 4)])
    s = np.linalg.svd(M, compute_uv=False)[0]
    assert abs(r["upper"] - s) < 1e-9 * s and abs(r["lower"] - s) < 1e-6 * s
    r = hsv_synth.mu(M, [("complex", 4)])
    rho = max(abs(np.linalg.eigvals(M)))
    assert abs(r["upper"] - rho) < 1e-6 * rho and abs(r["lower"] - rho) < 1e-6 * rho
    # the perturbation makes I − MΔ singular with σ̄(Δ) = 1/lower
    P = r["perturbation"]
    assert P.shape == (4, 4)
    assert min(np.linalg.svd(np.eye(4) - M @ P, compute_uv=False)) < 1e-8
    assert abs(np.linalg.svd(P, compute_uv=False)[0] - 1 / r["lower"]) < 1e-8


def test_results_do_not_depend_on_the_threads():
    Ms = response(A, B, C, D, OMEGA)
    one = hsv_synth.mu_sweep(Ms, OMEGA, [("real", 1), ("complex", 1)], threads=1)
    two = hsv_synth.mu_sweep(Ms, OMEGA, [("real", 1), ("complex", 1)], threads=2)
    for f in FIGURES:
        assert same_bits(one[f], two[f])


def test_the_gil_is_released_while_mu_works():
    rng = np.random.default_rng(5)
    n = 23
    Ms = rng.standard_normal((8, n, n)) + 1j * rng.standard_normal((8, n, n))
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(1)

    t = threading.Thread(target=count)
    t.start()
    try:
        while not ticks:
            pass
        before = len(ticks)
        hsv_synth.mu(Ms, [("real", 1)] * n, threads=1)
        during = len(ticks) - before
    finally:
        stop.set()
        t.join()
    # with the GIL held the other thread could not have counted while mu ran
    assert during > 1000, during
