//! What `hsv-synth design problems/mach8_flex.toml` asks, as the file asks it: the
//! analysis, then the file's default structure designed on the flexible and on the rigid
//! model, the file's `[controller]` beside them, each certified on the flexible uncertain
//! plant with every stated requirement checked — the library call the command makes
//! ([`hsv_synth::command::design::run`]), with the file's settings and seed, without
//! writing the report's files. Each sample is one run (about 40 s on 2 cores), so the ten
//! take about seven minutes: `cargo bench --bench design`. The command-line figure in
//! README.md is the binary timed as a whole process; each stage's time of a run is in its
//! report.json (`design.analysis_time_s`, `design.<model>.stage_time_s`).

use criterion::{criterion_group, criterion_main, Criterion};
use hsv_synth::command::design::{run, structures};
use hsv_synth::command::{Quiet, RunOptions};
use hsv_synth::problem::Problem;
use std::path::Path;
use std::time::{Duration, Instant};

fn mach8() -> Problem {
    Problem::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )))
    .unwrap()
}

fn bench(c: &mut Criterion) {
    let p = mach8();
    let specs = structures(&p, &[]).unwrap();
    let options = RunOptions {
        seed: None,
        unscaled: false,
        refine: false,
    };
    let mut g = c.benchmark_group("mach8_design");
    g.sample_size(10);
    // short enough that criterion's flat sampling gives each of the 10 samples one run
    g.measurement_time(Duration::from_secs(300));
    g.bench_function("default_structure_both_models_and_baseline", |b| {
        b.iter(|| run(&p, &specs, &options, None, &Quiet, Instant::now()).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
