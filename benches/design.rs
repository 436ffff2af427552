//! The design of Mach 8 `classical` on the flexible model in its two parts: the
//! stabilization toward the damped start plus the D–K iteration (what `design` spends on
//! one model before certifying; its certification cut to one frequency and one sample),
//! and the certification of the result on the exact LFT
//! (400 frequencies, refined peak, 1000 sampled exact plants, destabilizing-scale search).
//! Each sample is one run (about 30 s and 20 s on 2 cores), so the two take about ten
//! minutes: `cargo bench --bench design`. The command-line figure in README.md is the
//! binary timed as a whole process (wall clock, start to exit); this bench splits it. The
//! settings are the file's ([`DesignSettings::from_problem`]), as `design` runs them, and
//! the run's LFT is built once, outside the timed loops, as `design` takes it from the
//! analysis.

use criterion::{criterion_group, criterion_main, Criterion};
use hsv_synth::problem::Problem;
use hsv_synth::synthesis::certify::exact_plant::ExactSettings;
use hsv_synth::synthesis::certify::CertifySettings;
use hsv_synth::synthesis::pipeline::{DesignSettings, Pipeline};
use hsv_synth::synthesis::plant::design_model::ModelKind;
use hsv_synth::synthesis::requirement::Requirements;
use hsv_synth::synthesis::TunableStructure;
use std::path::Path;
use std::time::Duration;

fn mach8() -> Problem {
    Problem::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )))
    .unwrap()
}

fn bench(c: &mut Criterion) {
    let p = mach8();
    let spec = p
        .design
        .as_ref()
        .unwrap()
        .structure("classical")
        .unwrap()
        .clone();
    let settings = DesignSettings::from_problem(&p, p.seed).unwrap();
    let mut g = c.benchmark_group("mach8_design");
    g.sample_size(10);
    // short enough that criterion's flat sampling gives each of the 10 samples one run
    g.measurement_time(Duration::from_secs(200));
    // D–K only: certification is measured apart below
    let dk_only = DesignSettings {
        certify: CertifySettings {
            points: 1,
            exact: ExactSettings {
                samples: 1,
                random_directions: 0,
                refine_rounds: 0,
                ..settings.certify.exact.clone()
            },
            ..settings.certify.clone()
        },
        ..settings.clone()
    };
    let dk_run = Pipeline::new(&p, dk_only, None).unwrap();
    let mut x = Vec::new();
    g.bench_function("classical_flexible_stabilize_and_dk", |b| {
        b.iter(|| {
            let d = dk_run.design(&spec, ModelKind::Flexible, &|_| {}).unwrap();
            x = d.parameters.iter().map(|(_, v)| *v).collect();
            d
        })
    });
    let s = TunableStructure::from_spec(&spec, &p.inputs, &p.outputs).unwrap();
    let xc: Vec<f64> = s
        .coordinates()
        .iter()
        .zip(&x)
        .map(|(c, &v)| c.map.from_physical(v))
        .collect();
    let run = Pipeline::new(&p, settings, None).unwrap();
    let requirements = Requirements::stated(&p, &s).unwrap();
    g.bench_function("classical_flexible_certify_exact_lft", |b| {
        b.iter(|| run.evaluate_on_flexible(&s, &xc, &requirements).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
