//! The tunable structures of problems/mach8_flex.toml on the Mach 8 vehicle: ∂Q22/∂x of
//! the structured (Eq. (8)) and unstructured closed loops against finite differences for
//! every structure, the physical realization against the scaled closed loop, and
//! stabilization from zero gains, including a structure that cannot stabilize.
#![allow(non_snake_case)]

use hsv_synth::linalg::{c64, eigenvalues_real, CMat};
use hsv_synth::model::log_grid;
use hsv_synth::problem::design::{
    ElementKindSpec, ElementSpec, LoopKind, ParamSpec, StructureSpec, DEFAULT_START_DAMPING_RAD_S,
};
use hsv_synth::problem::Problem;
use hsv_synth::synthesis::controller::elements::CoordinateMap;
use hsv_synth::synthesis::plant::poles::closed_loop_matrix;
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

/// x with every gain-like (linear) coordinate at 0 and the rates at their initial values.
fn zero_gains(s: &TunableStructure) -> Vec<f64> {
    s.coordinates()
        .iter()
        .map(|c| match c.map {
            CoordinateMap::Linear { .. } if !c.label.contains("zeta") => 0.0,
            _ => c.initial,
        })
        .collect()
}

/// A derivative's error is measured against max(|∂N|, FLOOR·|N|): where the exact
/// derivative is 0 (a filter parameter behind a zero gain) the difference quotient is
/// pure roundoff, ε|N|/h, and the test then still demands |error| < 1e-9 |N|.
const FLOOR: f64 = 1e-3;

const STENCIL: [f64; 4] = [-1.0, 8.0, -8.0, 1.0];

#[test]
fn q22_gradient_matches_central_differences_for_every_mach8_structure() {
    let p = mach8();
    let scaling = SignalScaling::scaled(&p);
    let lft = LftModel::build(&p.plant, &scaling, Factorization::Joint).unwrap();
    let omega = [0.05, 0.49, 2.7, 17.6, 60.0];
    let response = lft.response(&omega).unwrap();
    let g = response.P11.clone();
    for name in ["classical", "full", "notched"] {
        let s = structure(&p, name);
        let x = s.initial();
        for gp in [
            GeneralizedPlant::structured(&response, &s, None).unwrap(),
            GeneralizedPlant::unstructured(&omega, &g, &s, None).unwrap(),
        ] {
            let (n, dn) = gp.closed_loop_gradient(&s, &x).unwrap();
            for (k, w) in omega.iter().enumerate() {
                for i in 0..x.len() {
                    // five-point differences at two steps; the better one must agree (a
                    // wrong derivative cannot agree at either, a curved Q22 near a
                    // closed-loop pole needs the smaller step)
                    let mut rel = f64::INFINITY;
                    for step in [1e-3, 1e-4, 1e-5] {
                        let h = step * x[i].abs().max(1.0);
                        let at = |t: f64| {
                            let mut y = x.clone();
                            y[i] += t;
                            gp.closed_loop(&s, &y).unwrap()[k].clone()
                        };
                        let v = [at(2.0 * h), at(h), at(-h), at(-2.0 * h)];
                        let fd = CMat::from_fn(n[k].nrows(), n[k].ncols(), |a, b| {
                            v.iter()
                                .zip(STENCIL)
                                .map(|(m, c)| m[(a, b)] * c)
                                .sum::<c64>()
                                / (12.0 * h)
                        });
                        let mut err: f64 = 0.0;
                        let mut scale: f64 = FLOOR * n[k].norm_max().max(1.0);
                        for b in 0..fd.ncols() {
                            for a in 0..fd.nrows() {
                                err = err.max((fd[(a, b)] - dn[k][i][(a, b)]).norm());
                                scale = scale.max(dn[k][i][(a, b)].norm());
                            }
                        }
                        rel = rel.min(err / scale);
                    }
                    assert!(
                        rel < 1e-6,
                        "{name} ∂Q22/∂{} at {w} rad/s: relative error {rel:.3e}",
                        s.coordinates()[i].label,
                    );
                }
            }
        }
    }
}

#[test]
fn physical_realization_closes_the_same_loop_as_the_scaled_one() {
    let p = mach8();
    let plant = p.nominal_scaled().unwrap();
    for name in ["classical", "full", "notched"] {
        let s = structure(&p, name);
        let x = s.initial();
        let scaled = closed_loop_matrix(&plant, &s.feedback_realization(&x).unwrap()).unwrap();
        let k = s.feedback_state_space(&x).unwrap();
        let kr = hsv_synth::synthesis::controller::structure::ControllerRealization {
            A: k.a().clone(),
            B: k.b().clone(),
            C: k.c().clone(),
            D: k.d().clone(),
        };
        let physical = closed_loop_matrix(p.plant.nominal(), &kr).unwrap();
        let key = |a: &c64, b: &c64| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im));
        let mut a = eigenvalues_real(scaled.A.as_ref()).unwrap();
        let mut b = eigenvalues_real(physical.A.as_ref()).unwrap();
        a.sort_by(key);
        b.sort_by(key);
        for (x, y) in a.iter().zip(&b) {
            assert!(
                (x - y).norm() < 1e-7 * y.norm().max(1.0),
                "{name}: {x} vs {y}"
            );
        }
    }
}

#[test]
fn classical_and_full_stabilize_mach8_from_zero_gains() {
    let p = mach8();
    let plant = p.nominal_scaled().unwrap();
    let settings = StabilizeSettings::default();
    for name in ["classical", "full"] {
        let s = structure(&p, name);
        let x0 = zero_gains(&s);
        let r = stabilize(&plant, &s, &x0, &settings).unwrap();
        assert!(
            r.starts[0].initial_abscissa > 1.0,
            "{name}: the open loop is unstable"
        );
        assert!(r.stable, "{name}: best abscissa {}", r.abscissa);
        assert!(r.abscissa < -settings.margin_rad_s);
        // the reported abscissa is that of the returned coordinates, inside the bounds
        let cl = closed_loop_matrix(&plant, &s.feedback_realization(&r.x).unwrap()).unwrap();
        let alpha = eigenvalues_real(cl.A.as_ref())
            .unwrap()
            .iter()
            .map(|l| l.re)
            .fold(f64::NEG_INFINITY, f64::max);
        assert!((alpha - r.abscissa).abs() < 1e-9 * alpha.abs().max(1.0));
        for (c, v) in s.coordinates().iter().zip(&r.x) {
            assert!(
                c.lower <= *v && *v <= c.upper,
                "{}: {v} outside bounds",
                c.label
            );
        }
    }
}

#[test]
fn fuel_from_mach_alone_cannot_stabilize_and_says_so() {
    let p = mach8();
    let plant = p.nominal_scaled().unwrap();
    let m = p.outputs.iter().position(|s| s.name == "M").unwrap();
    let fuel = p.inputs.iter().position(|s| s.name == "mdot_f").unwrap();
    let spec = StructureSpec {
        name: "fuel_only".into(),
        description: String::new(),
        start_damping_rad_s: vec![DEFAULT_START_DAMPING_RAD_S],
        elements: vec![ElementSpec {
            name: "fuel".into(),
            loop_kind: LoopKind::Feedback,
            inputs: vec![m],
            outputs: vec![fuel],
            kind: ElementKindSpec::Gain {
                gain: vec![ParamSpec {
                    initial: 0.0,
                    lower: -100.0,
                    upper: 100.0,
                    fixed: false,
                }],
            },
            line: 1,
        }],
        line: 1,
    };
    let s = TunableStructure::from_spec(&spec, &p.inputs, &p.outputs).unwrap();
    let settings = StabilizeSettings {
        random_starts: 5,
        ..StabilizeSettings::default()
    };
    let r = stabilize(&plant, &s, &[0.0], &settings).unwrap();
    assert!(!r.stable);
    // the short-period pole near 1.46 rad/s is not reachable from fuel flow and Mach
    assert!(r.abscissa > 1.0, "best abscissa {}", r.abscissa);
    assert_eq!(r.starts.len(), 6);
    assert!(r.active.iter().any(|a| a.re > 1.0));
}

#[test]
fn q22_on_100_frequencies_has_the_analysis_grid_shape() {
    let p = mach8();
    let scaling = SignalScaling::scaled(&p);
    let lft = LftModel::build(&p.plant, &scaling, Factorization::Joint).unwrap();
    let omega = log_grid(0.01, 1000.0, 100);
    let s = structure(&p, "classical");
    let gp = GeneralizedPlant::structured(&lft.response(&omega).unwrap(), &s, None).unwrap();
    let (n, dn) = gp.closed_loop_gradient(&s, &s.initial()).unwrap();
    assert_eq!(n.len(), 100);
    assert_eq!(n[0].nrows(), lft.total_size());
    assert_eq!(dn[0].len(), s.n_coordinates());
    assert!(n
        .iter()
        .all(|q| (0..q.ncols()).all(|j| (0..q.nrows()).all(|i| q[(i, j)].re.is_finite()))));
}

/// `check` lists the structures; `full` starts at the file's `[controller]` gains, whose
/// nominal abscissa the uncertainty module computes independently.
#[test]
fn check_prints_the_design_structures_and_their_initial_abscissa() {
    let p = mach8();
    let out = assert_cmd::Command::cargo_bin("hsv-synth")
        .unwrap()
        .arg("check")
        .arg(&p.path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains(
            "structure `classical`: 4 elements, 9 parameters (9 tuned), 2 controller states"
        ),
        "{text}"
    );
    assert!(text
        .contains("structure `full`: 3 elements, 24 parameters (24 tuned), 0 controller states"));
    assert!(text.contains(
        "structure `notched`: 4 elements, 13 parameters (13 tuned), 5 controller states"
    ));
    assert!(text.contains("pitch.omega_n_rad_s"));
    let cl = hsv_synth::uncertainty::closed_loop_poles(
        p.plant.nominal(),
        &p.controller.as_ref().unwrap().feedback(),
    )
    .unwrap();
    let alpha = cl
        .poles
        .iter()
        .map(|q| q.re)
        .fold(f64::NEG_INFINITY, f64::max);
    let full = text.split("structure `full`").nth(1).unwrap();
    let line = full
        .lines()
        .find(|l| l.contains("spectral abscissa"))
        .unwrap();
    assert!(line.contains(&format!("{alpha:.5}")), "{line} vs {alpha}");
}
