#!/usr/bin/env python3
"""Dev-only timing of SLICOT AB13MD (slycot) on the structures of benches/mu_bounds.rs,
so the README's ratios are measured side by side with our bounds in one run
(benches/compare_ab13md.sh). Prints one JSON object with, per case, the matrix, the
AB13MD bound and its median time, for examples/compare_ab13md.rs to time ours on the
same matrices.

    pip install slycot==0.7.1 numpy
    python3 benches/ab13md_timing.py [SIZES...] > target/ab13md_timing.json

AB13MD is called through its Fortran entry point in slycot's compiled library (ctypes),
with workspace four times the documented minimum: slycot's wrapper passes the documented
minimum, and AB13MD overruns it at 80 and 100 real scalar blocks (the process died with
`munmap_chunk(): invalid pointer` or `free(): invalid size`, or AB13MD returned INFO = 5),
and writes into X even when there are no real blocks. Where slycot's wrapper does run
(3, 14 and 23 blocks), the bound from the direct call is checked against it.
"""
import ctypes
import glob
import json
import os
import statistics
import sys
import time

import numpy as np
import slycot
import slycot.exceptions

WORKSPACE_FACTOR = 4
_LIB = ctypes.CDLL(glob.glob(os.path.join(os.path.dirname(slycot.__file__), "_wrapper*.so"))[0])


def ab13md_direct(z, nblock, itype):
    """AB13MD(FACT='N') on z with generous workspace: (bound, INFO)."""
    n, m = z.shape[0], len(nblock)
    zf = np.asfortranarray(z, dtype=np.complex128)
    nb = np.asarray(nblock, dtype=np.int32)
    it = np.asarray(itype, dtype=np.int32)
    k = WORKSPACE_FACTOR
    ldwork = k * (2 * n * n * m - n * n + 9 * m * m + n * m + 11 * n + 33 * m - 11)
    lzwork = k * (6 * n * n * m + 12 * n * n + 6 * m + 6 * n - 3)
    x = np.zeros(2 * m + 10)
    d, g = np.zeros(n), np.zeros(n)
    iwork = np.zeros(k * max(4 * m - 2, n), dtype=np.int32)
    dwork = np.zeros(ldwork)
    zwork = np.zeros(lzwork, dtype=np.complex128)
    bound, info = ctypes.c_double(0.0), ctypes.c_int(0)
    ptr = lambda a: a.ctypes.data_as(ctypes.c_void_p)
    num = lambda v: ctypes.byref(ctypes.c_int(v))
    _LIB.ab13md_(ctypes.c_char_p(b"N"), num(n), ptr(zf), num(n), num(m), ptr(nb), ptr(it),
                 ptr(x), ctypes.byref(bound), ptr(d), ptr(g), ptr(iwork), ptr(dwork),
                 num(ldwork), ptr(zwork), num(lzwork), ctypes.byref(info), ctypes.c_size_t(1))
    return bound.value, info.value


def median_time(z, nblock, itype, budget_s=3.0, min_runs=3, max_runs=200, long_s=10.0):
    """Median time of AB13MD on z, with its bound; one run only if the first takes longer
    than long_s (100 real blocks take minutes)."""
    times = []
    start = time.perf_counter()
    while len(times) < max_runs and (len(times) < min_runs or time.perf_counter() - start < budget_s):
        t0 = time.perf_counter()
        bound, info = ab13md_direct(z, nblock, itype)
        times.append(time.perf_counter() - t0)
        if info != 0:
            raise RuntimeError(f"AB13MD returned INFO = {info}")
        if times[0] > long_s:
            break
    return statistics.median(times), len(times), bound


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
                t, runs, bound = median_time(z, nblock, itype)
                case.update(median_s=t, runs=runs, ab13md_bound=bound)
                print(f"{kind}_scalars_{k}: {t*1e3:.3f} ms ({runs} runs)", file=sys.stderr)
                if k <= 23:
                    # the direct call against slycot's own wrapper, where that one runs
                    theirs = float(slycot.ab13md(z, nblock, itype)[0])
                    if abs(theirs - bound) > 1e-9 * abs(theirs):
                        sys.exit(f"{kind}_scalars_{k}: direct AB13MD {bound!r} != slycot {theirs!r}")
            except (RuntimeError, slycot.exceptions.SlycotError) as e:
                # should AB13MD refuse a matrix: record that instead of a time, so ours is
                # still timed on the same matrix
                case.update(median_s=None, runs=0, ab13md_bound=None, ab13md_error=" ".join(str(e).split()))
                print(f"{kind}_scalars_{k}: AB13MD failed: {case['ab13md_error']}", file=sys.stderr)
            out["cases"][f"{kind}_scalars_{k}"] = case
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
