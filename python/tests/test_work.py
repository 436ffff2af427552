"""Work with the GIL released: progress goes to the progress= callback, a callback that
raises stops the run, and Ctrl-C stops it between steps, not only at the end."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import hsv_synth


def stack(n, k, seed=1):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((k, n, n)) + 1j * rng.standard_normal((k, n, n))


def test_progress_is_told_every_frequency():
    seen = []
    Ms = stack(4, 12)
    hsv_synth.mu_sweep(Ms, np.linspace(1, 12, 12), [("complex", 1)] * 4, progress=seen.append)
    assert all(isinstance(p, hsv_synth.Progress) for p in seen)
    assert seen[-1].done == 12 and seen[-1].total == 12 and seen[-1].phase == "μ bounds"


def test_progress_of_a_design_names_its_stages(small):
    seen = []
    hsv_synth.design(small, progress=seen.append)
    phases = {p.phase for p in seen}
    assert {"sampling", "designs"} <= phases
    assert any("D–K" in p.message for p in seen)
    last = [p for p in seen if p.phase == "designs"][-1]
    assert last.done == last.total == 3


class Enough(Exception):
    pass


def test_a_callback_that_raises_stops_the_run_early():
    calls = []

    def stop_at_three(p):
        calls.append(p)
        if len(calls) == 3:
            raise Enough

    n, k = 23, 200
    Ms = stack(n, k)
    t0 = time.perf_counter()
    with pytest.raises(Enough):
        hsv_synth.mu_sweep(Ms, np.arange(1.0, k + 1), [("real", 1)] * n, progress=stop_at_three)
    # 200 frequencies at 23 real blocks take seconds; stopped after a handful
    assert calls[-1].done < k / 2
    assert time.perf_counter() - t0 < 5


SCRIPT = textwrap.dedent(
    """
    import sys, time, numpy as np, hsv_synth
    rng = np.random.default_rng(1)
    n, k = 23, 2000
    Ms = rng.standard_normal((k, n, n)) + 1j * rng.standard_normal((k, n, n))
    print("ready", flush=True)
    t0 = time.perf_counter()
    try:
        hsv_synth.mu_sweep(Ms, np.arange(1.0, k + 1), [("real", 1)] * n)
    except KeyboardInterrupt:
        print(f"interrupted after {time.perf_counter() - t0:.2f} s", flush=True)
        sys.exit(3)
    print("finished", flush=True)
    """
)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT")
def test_ctrl_c_stops_a_sweep_between_frequencies():
    p = subprocess.Popen([sys.executable, "-c", SCRIPT], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(1.0)
    t0 = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=60)
    waited = time.perf_counter() - t0
    assert p.returncode == 3, out
    assert "interrupted" in out
    # 2000 frequencies at ~10 ms each would take 20 s or more; one frequency is ms
    assert waited < 2.0, waited


def test_analysis_error_and_input_error_are_the_builtin_kinds():
    assert issubclass(hsv_synth.AnalysisError, RuntimeError)
    assert issubclass(hsv_synth.InputError, ValueError)
