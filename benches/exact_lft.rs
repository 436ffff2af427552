//! Exact-LFT timings on the Mach 8 problem: construction and reduction of the exact LFT
//! (target: under 50 ms), and the μ(Q22) sweep of analyze (41 frequencies, the
//! `[controller]` gain) on the first-order and on the exact LFT, for the time per
//! frequency. `cargo bench --bench exact_lft`; figures go in README.md with the machine.

use criterion::{criterion_group, criterion_main, Criterion};
use hsv_synth::linalg::CMat;
use hsv_synth::model::log_grid;
use hsv_synth::mu::{sweep, Block, BlockStructure, MuSettings};
use hsv_synth::problem::Problem;
use hsv_synth::uncertainty::{
    build_exact_lft, ControllerResponse, ExactLftSettings, Factorization, LftModel, Q22Structured,
    SignalScaling,
};
use std::path::Path;

fn mach8() -> Problem {
    Problem::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )))
    .unwrap()
}

/// Q22·R on `grid` and its structure, as analyze builds them.
fn q22(p: &Problem, lft: &LftModel, grid: &[f64]) -> (Vec<CMat>, BlockStructure) {
    let scaling = SignalScaling::scaled(p);
    let k = p.controller.as_ref().unwrap();
    let ks = k.scaled(&scaling.input, &scaling.output);
    let used: Vec<_> = lft.blocks.iter().filter(|b| b.size > 0).collect();
    let structure = BlockStructure::new(
        used.iter()
            .map(|b| Block::RealScalar { repeat: b.size })
            .collect(),
    )
    .unwrap();
    let range: Vec<f64> = used
        .iter()
        .flat_map(|b| std::iter::repeat_n(p.plant.parameters()[b.parameter].range, b.size))
        .collect();
    let mut q = Q22Structured::new(lft.response(grid).unwrap())
        .q22(&ControllerResponse::constant(&ks.K1, &ks.K2, grid))
        .unwrap();
    for m in q.iter_mut() {
        for (j, r) in range.iter().enumerate() {
            for i in 0..m.nrows() {
                m[(i, j)] *= *r;
            }
        }
    }
    (q, structure)
}

fn bench(c: &mut Criterion) {
    let p = mach8();
    let scaling = SignalScaling::scaled(&p);
    let mut g = c.benchmark_group("mach8_exact_lft");
    g.sample_size(10);
    g.bench_function("build_and_reduce", |b| {
        b.iter(|| build_exact_lft(&p.plant, &scaling, &ExactLftSettings::default()).unwrap())
    });
    let grid = log_grid(0.01, 1000.0, 41);
    let settings = MuSettings {
        sweep_chunk: 41usize.div_ceil(6),
        ..MuSettings::default()
    };
    for (name, how) in [
        ("mu_sweep_41_first_order", Factorization::Joint),
        ("mu_sweep_41_exact", Factorization::Exact),
    ] {
        let lft = LftModel::build(&p.plant, &scaling, how).unwrap();
        let (q, structure) = q22(&p, &lft, &grid);
        g.bench_function(name, |b| {
            b.iter(|| sweep(&grid, &q, &structure, &settings, None).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
