//! The μ certificate of Mach 8's `[controller]` loop (problems/mach8_flex.toml, exact LFT,
//! Q 20×20, eight repeated real blocks, 7 states) two ways, side by side in one run:
//!
//! - `grid_400`: the grid certificate a design had before the axis cover, μ bounds on 400
//!   log-spaced frequencies (0.01–1000 rad/s) with the peaks refined between them; it
//!   proves nothing between the points;
//! - `axis_from_41`: the 41-point sweep `analyze` runs, its peaks refined, then the cover
//!   of [0, ∞] started from its scalings ([`hsv_synth::mu::axis`]); it proves the bound at
//!   every frequency.
//!
//! `cargo bench --bench axis` (about two minutes).

use criterion::{criterion_group, criterion_main, Criterion};
use hsv_synth::linalg::CMat;
use hsv_synth::model::log_grid;
use hsv_synth::mu::axis::{axis_certificate, AxisSettings, AxisSystem};
use hsv_synth::mu::{
    refine_peaks, sweep, BlockStructure, MuSettings, SweepResult, LOCAL_PEAK_SHARE, MAX_LOCAL_PEAKS,
};
use hsv_synth::problem::Problem;
use hsv_synth::uncertainty::q22_realization::{q22_scaled_realization, static_law};
use hsv_synth::uncertainty::{lft_for_problem, SignalScaling};
use std::path::Path;

/// Q(s) = Q22(s)·R of the file's controller and its structure.
fn controller_loop() -> (AxisSystem, BlockStructure) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/mach8_flex.toml");
    let pr = Problem::load(&path).unwrap();
    let sc = SignalScaling::scaled(&pr);
    let lft = lft_for_problem(&pr, &sc).unwrap();
    let k = pr
        .controller
        .as_ref()
        .unwrap()
        .scaled(&sc.input, &sc.output)
        .feedback();
    let law = static_law(&k).unwrap();
    let (q, s) = q22_scaled_realization(&lft, pr.plant.parameters(), &law).unwrap();
    (AxisSystem::new(&q, &s).unwrap(), s)
}

/// μ bounds on `points` log-spaced frequencies, peaks refined (four warm-start chains).
fn refined(system: &AxisSystem, s: &BlockStructure, points: usize) -> SweepResult {
    let grid = log_grid(0.01, 1000.0, points);
    let settings = MuSettings {
        sweep_chunk: points.div_ceil(4),
        ..MuSettings::default()
    };
    let q: Vec<CMat> = grid.iter().map(|&w| system.response(w)).collect();
    let mut sw = sweep(&grid, &q, s, &settings, None).unwrap();
    refine_peaks(
        &mut sw,
        |w| system.response(w),
        s,
        &settings,
        LOCAL_PEAK_SHARE,
        MAX_LOCAL_PEAKS,
    )
    .unwrap();
    sw
}

fn bench(c: &mut Criterion) {
    let (system, s) = controller_loop();
    let mut g = c.benchmark_group("mach8_controller_certificate");
    g.sample_size(10);
    g.bench_function("grid_400", |b| b.iter(|| refined(&system, &s, 400)));
    g.bench_function("axis_from_41", |b| {
        b.iter(|| {
            let sw = refined(&system, &s, 41);
            axis_certificate(&system, &sw, &AxisSettings::default()).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
