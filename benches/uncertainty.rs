//! Uncertainty-model timings on the Mach 8 problem (target: 200 samples × 500 frequencies
//! of the additive bound in under 1 s on 2 cores; the whole analysis in under 5 s).
//! `cargo bench --bench uncertainty`; figures go in docs/performance.md with the machine
//! and date.

use criterion::{criterion_group, criterion_main, Criterion};
use hsv_synth::model::log_grid;
use hsv_synth::problem::Problem;
use hsv_synth::uncertainty::{
    additive_bounds, analyze, AdditiveSettings, AnalysisSettings, SignalScaling,
};
use std::path::Path;

fn mach8() -> Problem {
    Problem::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )))
    .unwrap()
}

fn bench(c: &mut Criterion) {
    let p = mach8();
    let grid = log_grid(0.01, 1000.0, 500);
    let scaling = SignalScaling::scaled(&p);
    let mut g = c.benchmark_group("mach8");
    g.sample_size(10);
    g.bench_function("additive_total_200x500", |b| {
        let s = AdditiveSettings {
            samples: 200,
            per_parameter: false,
            per_group: false,
            ..Default::default()
        };
        b.iter(|| additive_bounds(&p.plant, &scaling, &grid, &s).unwrap())
    });
    g.bench_function("additive_all_sources_200x500", |b| {
        let s = AdditiveSettings {
            samples: 200,
            ..Default::default()
        };
        b.iter(|| additive_bounds(&p.plant, &scaling, &grid, &s).unwrap())
    });
    g.bench_function("analyze_whole", |b| {
        let s = AnalysisSettings {
            seed: 0,
            unscaled: false,
            refine: false,
        };
        b.iter(|| analyze(&p, &s, &|_| {}).unwrap())
    });
    g.bench_function("freq_response_500", |b| {
        b.iter(|| p.plant.nominal().freq_response(&grid).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
