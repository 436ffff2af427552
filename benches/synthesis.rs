//! Synthesis building blocks on the Mach 8 problem: the structured Q22 (19×19, seed
//! Eq. (8) LFT, joint factorization) and its full gradient ∂Q22/∂x for structure
//! `classical` on 100 frequencies, on one thread (the code is sequential), and the
//! stabilization of `classical` and `full` from zero gains.
//! `cargo bench --bench synthesis`; figures go in docs/performance.md with the machine
//! and date.

use criterion::{criterion_group, criterion_main, Criterion};
use hsv_synth::model::log_grid;
use hsv_synth::problem::Problem;
use hsv_synth::synthesis::controller::elements::CoordinateMap;
use hsv_synth::synthesis::{stabilize, GeneralizedPlant, StabilizeSettings, TunableStructure};
use hsv_synth::uncertainty::{Factorization, LftModel, SignalScaling};
use std::path::Path;

fn mach8() -> Problem {
    Problem::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )))
    .unwrap()
}

fn structure(p: &Problem, name: &str) -> TunableStructure {
    let spec = p.design.as_ref().unwrap().structure(name).unwrap();
    TunableStructure::from_spec(spec, &p.inputs, &p.outputs).unwrap()
}

fn bench(c: &mut Criterion) {
    let p = mach8();
    let scaling = SignalScaling::scaled(&p);
    let lft = LftModel::build(&p.plant, &scaling, Factorization::Joint).unwrap();
    let omega = log_grid(0.01, 1000.0, 100);
    let response = lft.response(&omega).unwrap();
    let mut g = c.benchmark_group("mach8_synthesis");
    g.sample_size(20);
    let s = structure(&p, "classical");
    let gp = GeneralizedPlant::structured(&response, &s, None).unwrap();
    let x = s.initial();
    // the D–K loop's way: the derivative storage is reused from call to call
    let (mut n, mut dn) = (Vec::new(), Vec::new());
    g.bench_function("q22_and_gradient_classical_100_freq", |b| {
        b.iter(|| {
            gp.closed_loop_gradient_into(&s, &x, &mut n, &mut dn)
                .unwrap()
        })
    });
    // every call allocating its 5 MB of derivatives afresh
    g.bench_function("q22_and_gradient_classical_100_freq_allocating", |b| {
        b.iter(|| gp.closed_loop_gradient(&s, &x).unwrap())
    });
    g.bench_function("q22_classical_100_freq", |b| {
        b.iter(|| gp.closed_loop(&s, &x).unwrap())
    });
    let plant = p.nominal_scaled().unwrap();
    for name in ["classical", "full"] {
        let s = structure(&p, name);
        let x0: Vec<f64> = s
            .coordinates()
            .iter()
            .map(|c| match c.map {
                CoordinateMap::Linear { .. } if !c.label.contains("zeta") => 0.0,
                _ => c.initial,
            })
            .collect();
        g.bench_function(format!("stabilize_{name}_from_zero"), |b| {
            b.iter(|| {
                let r = stabilize(&plant, &s, &x0, &StabilizeSettings::default()).unwrap();
                assert!(r.stable);
                r
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
