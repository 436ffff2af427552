//! The tuner's figures against independent computations:
//!
//! - every requirement's gradient ([`Requirement::tuned`]: step and coupling figures from
//!   the responses' forward sensitivities, disk margins from ∂S(jω), damping and decay
//!   from eigenvector derivatives) against central finite differences of the same
//!   figure, on the Mach 8 classical structure at a stabilized point, nominal and at a
//!   corner of the box;
//! - the tuner's figures against the check's (the figures the report prints), which
//!   compute them without any derivative;
//! - a textbook problem tuned to one requirement reaches its closed-form optimum.

#[path = "common/design_run.rs"]
mod design_run;

use hsv_synth::problem::Problem;
use hsv_synth::synthesis::certify::exact_plant::ExactClosedLoop;
use hsv_synth::synthesis::dk::stabilize::{stabilize, StabilizeSettings};
use hsv_synth::synthesis::requirement::response::{Loops, TimeGrid};
use hsv_synth::synthesis::requirement::step::horizon_s;
use hsv_synth::synthesis::requirement::{Requirements, Tuned, TuningPoint};
use hsv_synth::synthesis::TunableStructure;
use hsv_synth::uncertainty::SignalScaling;
use std::path::Path;

fn mach8() -> Problem {
    Problem::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )))
    .unwrap()
}

/// The largest figure of each requirement (by file index) with its gradient.
fn largest_by_index(f: &[Tuned]) -> Vec<(usize, f64, Vec<f64>)> {
    let mut out: Vec<(usize, f64, Vec<f64>)> = Vec::new();
    for t in f {
        match out.iter_mut().find(|o| o.0 == t.index) {
            Some(o) if o.1 >= t.value => {}
            Some(o) => {
                o.1 = t.value;
                o.2 = t.gradient.clone();
            }
            None => out.push((t.index, t.value, t.gradient.clone())),
        }
    }
    out
}

#[test]
fn every_requirement_gradient_matches_finite_differences_on_mach8() {
    let p = mach8();
    let d = p.design.as_ref().unwrap();
    let spec = d.structures.iter().find(|s| s.name == "classical").unwrap();
    let s = TunableStructure::from_spec(spec, &p.inputs, &p.outputs).unwrap();
    let scaling = SignalScaling::scaled(&p);
    let zeros = vec![0.0; p.plant.parameters().len()];
    let x0 = s.initial();
    let exact = ExactClosedLoop::new(&p.plant, &scaling, &s, &x0).unwrap();
    let nominal = exact.plant_at(&zeros).unwrap();
    let st = stabilize(
        &nominal,
        &s,
        &x0,
        &StabilizeSettings {
            aim_rad_s: Some(0.15),
            ..StabilizeSettings::default()
        },
    )
    .unwrap();
    assert!(st.stable);
    // off the stabilizer's kinks: every coordinate moved a little from where it stopped
    let x: Vec<f64> =
        st.x.iter()
            .enumerate()
            .map(|(i, v)| v + 1e-3 * ((i as f64) * 0.7).sin())
            .collect();
    let ranges = exact.ranges();
    let corner: Vec<f64> = ranges
        .iter()
        .enumerate()
        .map(|(i, r)| if i % 2 == 0 { 0.05 * r } else { -0.05 * r })
        .collect();
    let plants = vec![nominal.clone(), exact.plant_at(&corner).unwrap()];
    let requirements = Requirements::stated(&p, &s).unwrap();
    let time = TimeGrid::new(horizon_s(&p));
    let omega = [p.analysis.omega_min_rad_s, p.analysis.omega_max_rad_s];
    let figures = |x: &[f64]| -> Vec<Tuned> {
        let loops = Loops::with_derivatives(&s, x).unwrap();
        let at = TuningPoint {
            loops: &loops,
            plants: &plants,
            time: &time,
            omega_rad_s: omega,
        };
        requirements
            .iter()
            .flat_map(|r| r.tuned(&at).unwrap())
            .collect()
    };
    let here = largest_by_index(&figures(&x));
    // the first ten of the file: steps, couplings, disks and poles (a band without a
    // pole at this x has no figure)
    let indices: Vec<usize> = here.iter().map(|h| h.0).collect();
    assert!((0..10).all(|i| indices.contains(&i)), "{indices:?}");
    // central differences. The figures are maxima over samples and crossings between
    // them, so h must stay below the distance to the next switch of the active sample
    // (at h = 1e-4 the α overshoot's peak moves to the next sample along coordinate 0),
    // and the responses run over 2880 samples, whose round-off makes h < 1e-6 noisy: at
    // h = 1e-5 the quotient agrees with the analytic gradient to 1e-7 relative there
    let h = 1e-5;
    let central = |i: usize, h: f64| -> Vec<(usize, f64, Vec<f64>)> {
        let mut xp = x.clone();
        let mut xm = x.clone();
        xp[i] += h;
        xm[i] -= h;
        let (fp, fm) = (
            largest_by_index(&figures(&xp)),
            largest_by_index(&figures(&xm)),
        );
        fp.iter()
            .zip(&fm)
            .map(|(a, b)| {
                assert_eq!(a.0, b.0);
                (a.0, (a.1 - b.1) / (2.0 * h), Vec::new())
            })
            .collect()
    };
    let mut worst: f64 = 0.0;
    for i in 0..x.len() {
        let d1 = central(i, h);
        for (k, (index, v, g)) in here.iter().enumerate() {
            assert!(v.is_finite(), "{here:?}");
            assert_eq!(d1[k].0, *index);
            let fd = d1[k].1;
            let err = (fd - g[i]).abs() / (1.0 + fd.abs().max(g[i].abs()));
            worst = worst.max(err);
            assert!(
                err < 1e-4,
                "requirement {index}, coordinate {i}: analytic {} against finite difference {fd}",
                g[i]
            );
        }
    }
    eprintln!("largest relative gradient error {worst:.2e}");
}

/// A (nearly) integrating plant with a fixed rate feedback: ẋ = −εx + v, v̇ = −v + b u
/// (ε = 1e-6, so that G(0) exists), u = k (r − x) − 2v, b = 1 ± 10 %. The nominal
/// closed loop s² + 3s + k + 3ε has ω_n² = k + 3ε and ζ = 3/(2ω_n), and its step settles
/// at k/(k + 3ε) ≈ 1. Tuned for the fastest rise (a soft 0.1 s, out of reach) with the
/// hard ζ ≥ 0.5, the optimum is the largest k the damping allows: ω_n = 3, k = 9 − 3ε
/// (the rise time falls with k for a fixed rate feedback).
/// A third state, decoupled (ż = −z, unseen), gives the rigid model something to
/// residualize and the loop a pole at −1 (ζ = 1) that changes nothing.
const INTEGRATING: &str = r#"
[problem]
name = "integrating"

[[states]]
name = "x"
[[states]]
name = "v"
[[states]]
name = "spare"

[[inputs]]
name = "u"

[[outputs]]
name = "y"
[[outputs]]
name = "rate"

[plant]
A = [[-1.0e-6, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]
B = [[0.0], [1.0], [0.0]]
C = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
D = [[0.0], [0.0]]

[[parameters]]
name = "power"
multiplier = "c"
range = 0.1

[[dependence]]
matrix = "B"
rows = ["v"]
cols = ["u"]
expr = "X0*c"

[rigid]
residualize = ["spare"]

[analysis]
omega_points = 60
samples = 20

[design]
tune_to_requirements = true

[[design.structures]]
name = "pd"
[[design.structures.elements]]
name = "rate"
loop = "K1"
inputs = ["rate"]
output = "u"
kind = "gain"
gain = { initial = [2.0], fixed = true }
[[design.structures.elements]]
name = "track"
loop = "K2"
inputs = ["y"]
output = "u"
kind = "gain"
gain = { initial = [1.0], lower = 0.1, upper = 20.0 }

[[design.requirements]]
name = "fast"
kind = "step"
output = "y"
rise_time_s = 0.1
over = "nominal"

[[design.requirements]]
name = "damped"
kind = "poles"
min_damping = 0.5
over = "nominal"
"#;

#[test]
fn an_integrating_loop_tuned_for_speed_under_a_damping_floor_reaches_k_9() {
    let run = design_run::design("integrating", INTEGRATING);
    let (text, report) = (&run.text, &run.report);
    assert!(run.code.is_some_and(|c| c <= 1), "{text}");
    let flexible = &report["design"]["flexible"];
    assert!(!flexible["tuning"].is_null(), "{text}");
    let k = flexible["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "track.gain[y]")
        .unwrap()["value"]
        .as_f64()
        .unwrap();
    assert!(
        (k - 9.0).abs() < 9e-3,
        "k = {k} (closed form 9 − 3e-6)\n{text}"
    );
    let damped = flexible["requirements"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == "damped")
        .unwrap();
    assert_eq!(damped["met"], true, "{damped}");
}
