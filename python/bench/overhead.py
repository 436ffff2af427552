"""What calling hsv_synth.mu from Python costs beyond the library call itself.

The reference is the same library call (hsv_synth::command::mu::solve, what `hsv_synth.mu`
runs) timed in a loop inside the extension (`hsv_synth._native._library_mu_times`), so both
sides run the same compiled code on the same machine, in the same process. Medians of
alternated rounds, in microseconds.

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


def python_times(M, blocks, repeats):
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        hsv_synth.mu(M, blocks)
        out.append(time.perf_counter() - t)
    return out


def compare(name, M, blocks, repeats, rounds):
    py, rs = [], []
    for _ in range(rounds):  # alternated, so that a slow stretch of the machine hits both
        py += python_times(M, blocks, repeats)
        rs += _native._library_mu_times(M, blocks, repeats)
    p, r = statistics.median(py) * 1e6, statistics.median(rs) * 1e6
    print(f"{name:<34} python {p:10.1f} µs   library {r:10.1f} µs   "
          f"overhead {p - r:7.1f} µs   ratio {p / r:.4f}   ({len(py)} calls each)")
    return p, r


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
    compare("3×3, 3 complex scalars", M3, [("complex", 1)] * 3, 2000, 5)
    compare("3×3, 1 real + 2 complex", M3, [("real", 1), ("complex", 1), ("complex", 1)], 2000, 5)
    M23 = rng.standard_normal((23, 23)) + 1j * rng.standard_normal((23, 23))
    compare("23×23, 23 complex scalars", M23, [("complex", 1)] * 23, 20, 5)
    compare("23×23, 23 real scalars", M23, [("real", 1)] * 23, 10, 5)


if __name__ == "__main__":
    main()
