#!/usr/bin/env python3
"""Reference μ upper bounds from SLICOT AB13MD (through slycot), for tests/mu_reference.rs.

Dev-only: the crate never depends on Python. Reproduce with

    pip install slycot==0.7.1 numpy
    python3 tests/data/ab13md_reference.py > tests/data/ab13md_reference.json

AB13MD (Fan–Tits–Doyle 1991) computes the D–G upper bound with *diagonal* D and G, one
entry per block: complex blocks of size p are full p×p blocks, real blocks must be 1×1.
So its complex 1×1 blocks are our {"kind": "complex", "size": 1}, its complex p×p blocks
our {"kind": "full", "rows": p, "cols": p}, and its real blocks our {"kind": "real",
"size": 1}. The matrices are seeded complex Gaussian (numpy default_rng).
"""
import json
import sys

import numpy as np
import slycot
from slycot import ab13md


def case(rng, name, blocks):
    """blocks: list of (ab13md_size, ab13md_type) with type 1 real, 2 complex."""
    n = sum(s for s, _ in blocks)
    z = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    nblock = np.array([s for s, _ in blocks], dtype=np.int64)
    itype = np.array([t for _, t in blocks], dtype=np.int64)
    bound, d, g, _ = ab13md(z, nblock, itype)
    ours = []
    for s, t in blocks:
        if t == 1:
            ours.append({"kind": "real", "size": 1})
        elif s == 1:
            ours.append({"kind": "complex", "size": 1})
        else:
            ours.append({"kind": "full", "rows": int(s), "cols": int(s)})
    return {
        "name": name,
        "blocks": ours,
        "matrix": {"re": z.real.tolist(), "im": z.imag.tolist()},
        "ab13md_bound": float(bound),
        "ab13md_d": [float(x) for x in d],
        "ab13md_g": [float(x) for x in g],
    }


def main():
    rng = np.random.default_rng(20261212)
    cases = []
    for k in (1, 2, 3, 5, 8, 14, 23):
        for rep in range(3):
            cases.append(case(rng, f"complex_scalars_{k}_{rep}", [(1, 2)] * k))
    for k in (2, 3, 5, 8, 14):
        for rep in range(3):
            cases.append(case(rng, f"real_scalars_{k}_{rep}", [(1, 1)] * k))
    for kr, kc in ((1, 1), (2, 3), (4, 4), (6, 2)):
        for rep in range(3):
            blocks = [(1, 1)] * kr + [(1, 2)] * kc
            cases.append(case(rng, f"mixed_{kr}r_{kc}c_{rep}", blocks))
    for rep in range(3):
        cases.append(case(rng, f"full_2x2_and_scalars_{rep}", [(2, 2), (1, 2), (3, 2), (1, 1)]))
    out = {
        "producer": "tests/data/ab13md_reference.py",
        "command": "python3 tests/data/ab13md_reference.py > tests/data/ab13md_reference.json",
        "slycot_version": slycot.__version__,
        "numpy_version": np.__version__,
        "python_version": sys.version.split()[0],
        "cases": cases,
    }
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
