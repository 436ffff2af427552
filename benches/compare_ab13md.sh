#!/usr/bin/env bash
# Dev-only: SLICOT AB13MD (slycot) and our bounds on the same matrices, in one run.
#   pip install slycot==0.7.1 numpy
#   bash benches/compare_ab13md.sh [SIZES...]     (default 3 14 23 50 100)
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p target
python3 benches/ab13md_timing.py "$@" > target/ab13md_timing.json
cargo run --release --example compare_ab13md -- target/ab13md_timing.json
