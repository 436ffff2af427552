#!/usr/bin/env python3
"""Dev-only timing of SLICOT AB13MD (slycot) on the structures of benches/mu_bounds.rs,
so the README's ratios are measured side by side with our bounds in one run
(benches/compare_ab13md.sh). Prints one JSON object with, per case, the matrix, the
AB13MD bound and its median time, for examples/compare_ab13md.rs to time ours on the
same matrices.

    pip install slycot==0.7.1 numpy
    python3 benches/ab13md_timing.py [SIZES...] > target/ab13md_timing.json
"""
import json
import statistics
import sys
import time

import numpy as np
import slycot
import slycot.exceptions
from slycot import ab13md


def median_time(z, nblock, itype, budget_s=3.0, min_runs=3, max_runs=200):
    times = []
    start = time.perf_counter()
    while len(times) < max_runs and (len(times) < min_runs or time.perf_counter() - start < budget_s):
        t0 = time.perf_counter()
        ab13md(z, nblock, itype)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), len(times)


def main():
    sizes = [int(a) for a in sys.argv[1:]] or [3, 14, 23, 50, 100]
    rng = np.random.default_rng(1)
    out = {"slycot_version": slycot.__version__, "numpy_version": np.__version__, "cases": {}}
    for kind, itype_value in (("complex", 2), ("real", 1)):
        for k in sizes:
            z = rng.standard_normal((k, k)) + 1j * rng.standard_normal((k, k))
            nblock = np.ones(k, dtype=np.int64)
            itype = np.full(k, itype_value, dtype=np.int64)
            case = {"kind": kind, "blocks": k, "matrix": {"re": z.real.tolist(), "im": z.imag.tolist()}}
            try:
                t, runs = median_time(z, nblock, itype)
                case.update(median_s=t, runs=runs, ab13md_bound=float(ab13md(z, nblock, itype)[0]))
                print(f"{kind}_scalars_{k}: {t*1e3:.3f} ms ({runs} runs)", file=sys.stderr)
            except slycot.exceptions.SlycotError as e:
                # AB13MD refuses some matrices (e.g. INFO = 5 at 100 real blocks): record
                # that instead of a time, so ours is still timed on the same matrix
                case.update(median_s=None, runs=0, ab13md_bound=None, ab13md_error=" ".join(str(e).split()))
                print(f"{kind}_scalars_{k}: AB13MD failed: {case['ab13md_error']}", file=sys.stderr)
            out["cases"][f"{kind}_scalars_{k}"] = case
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
