"""What calling hsv_synth.mu from Python costs beyond the library call itself.

The reference is the same library call (hsv_synth::command::mu::solve, what `hsv_synth.mu`
runs) timed in a loop inside the extension (`hsv_synth._native._library_mu_times`), so both
sides run the same compiled code on the same machine, in the same process. Medians of
alternated pairs of calls, in microseconds.

    python python/bench/overhead.py            # after `pip install .`
"""

import platform
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np

import hsv_synth
from hsv_synth import _native


def compare(name, M, blocks, pairs):
    """`pairs` alternated pairs of calls (one from Python, one timed inside the extension),
    so that the machine's drift hits both sides alike; wall times, and the calling thread's
    CPU times (the work of one matrix runs on it), which a loaded machine disturbs less."""
    py, rs, py_cpu, rs_cpu = [], [], [], []
    for _ in range(pairs):
        t, c = time.perf_counter(), time.thread_time()
        hsv_synth.mu(M, blocks)
        py.append(time.perf_counter() - t)
        py_cpu.append(time.thread_time() - c)
        c = time.thread_time()
        rs += _native._library_mu_times(M, blocks, 1)
        rs_cpu.append(time.thread_time() - c)
    med = lambda x: statistics.median(x) * 1e6  # noqa: E731
    p, r = med(py), med(rs)
    d = statistics.median(a - b for a, b in zip(py, rs)) * 1e6
    print(f"{name:<26} wall: python {p:9.1f} µs, library {r:9.1f} µs, paired difference "
          f"{d:6.1f} µs, ratio {p / r:.4f}; CPU: ratio {med(py_cpu) / med(rs_cpu):.4f} ({pairs} pairs)")
    return p, r, d


def machine():
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = len(__import__("os").sched_getaffinity(0))
    return f"{cpu}, {cores} cores, Python {platform.python_version()}, numpy {np.__version__}"


def main():
    repo = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(["git", "-C", str(repo), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = "?"
    print(f"{machine()}; commit {commit}; hsv_synth {hsv_synth.__version__}")
    rng = np.random.default_rng(20261225)
    M3 = rng.standard_normal((3, 3)) + 1j * rng.standard_normal((3, 3))
    compare("3×3, 3 complex scalars", M3, [("complex", 1)] * 3, 10000)
    compare("3×3, 1 real + 2 complex", M3, [("real", 1), ("complex", 1), ("complex", 1)], 5000)
    M23 = rng.standard_normal((23, 23)) + 1j * rng.standard_normal((23, 23))
    compare("23×23, 23 complex scalars", M23, [("complex", 1)] * 23, 300)
    compare("23×23, 23 real scalars", M23, [("real", 1)] * 23, 150)


if __name__ == "__main__":
    main()
