//! The `[controller]` of problems/mach8_flex.toml (found by examples/stabilize_mach8.rs, kept in the history at f075393):
//! it stabilizes the nominal plant with margin, damps the elastic pair, and keeps every
//! one of the 200 seeded samples of the additive set stable. Also the section's parsing:
//! a gain left out is zero, the description is required.

#![allow(non_snake_case)]

use hsv_synth::model::Stability;
use hsv_synth::problem::Problem;
use hsv_synth::uncertainty::{additive_bounds, closed_loop_poles, AdditiveSettings, SignalScaling};
use std::path::Path;

fn mach8() -> Problem {
    Problem::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )))
    .unwrap()
}

fn abscissa(poles: &[hsv_synth::model::Pole]) -> f64 {
    poles.iter().map(|p| p.re).fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn controller_stabilizes_the_nominal_plant_with_margin_and_damps_the_elastic_mode() {
    let p = mach8();
    let c = p
        .controller
        .as_ref()
        .expect("mach8_flex.toml has a [controller]");
    assert_eq!((c.K1.nrows(), c.K1.ncols()), (3, 8));
    assert!(c.K2.norm_max() == 0.0, "K2 is left out, so zero");
    assert!(c.description.contains("stabilize_mach8"));
    let cl = closed_loop_poles(p.plant.nominal(), &c.feedback()).unwrap();
    assert!(cl.stable && cl.unstable == 0, "{:?}", cl.poles);
    assert!(
        abscissa(&cl.poles) < -0.1,
        "abscissa {}",
        abscissa(&cl.poles)
    );
    // the elastic pair near 17 rad/s, better damped than the open loop's ζ ≈ 0.027
    let el: Vec<_> = cl.poles.iter().filter(|q| q.im.abs() > 5.0).collect();
    assert_eq!(el.len(), 2);
    assert!(
        el.iter()
            .all(|q| q.damping > 0.15 && (q.omega_rad_s - 17.0).abs() < 2.0),
        "{el:?}"
    );
    // the open loop has two unstable poles (1.46 and 0.168 rad/s)
    let open = p.plant.nominal().poles().unwrap();
    assert_eq!(
        open.iter()
            .filter(|q| q.stability == Stability::Unstable)
            .count(),
        2
    );
}

#[test]
fn controller_keeps_every_seeded_sample_stable() {
    let p = mach8();
    let K = p.controller.as_ref().unwrap().feedback();
    // the same δ's as the analysis' additive set Δa* (problem seed, total source)
    let settings = AdditiveSettings {
        samples: p.analysis.samples,
        seed: p.seed,
        per_parameter: false,
        per_group: false,
        refine: None,
    };
    let raw = SignalScaling::raw(3, 8);
    let b = additive_bounds(&p.plant, &raw, &[1.0], &settings).unwrap();
    assert_eq!(b.total.samples.len(), 200);
    let mut worst = f64::NEG_INFINITY;
    let mut min_damping = f64::INFINITY;
    for s in &b.total.samples {
        let cl = closed_loop_poles(&p.plant.at(&s.delta).unwrap(), &K).unwrap();
        assert!(cl.stable, "unstable at δ = {:?}", s.delta);
        worst = worst.max(abscissa(&cl.poles));
        for q in cl.poles.iter().filter(|q| q.im.abs() > 5.0) {
            min_damping = min_damping.min(q.damping);
        }
    }
    println!("200 samples: worst abscissa {worst:.4}, min elastic damping {min_damping:.4}");
    assert!(worst < -0.03, "worst abscissa {worst}");
    assert!(min_damping > 0.1, "min elastic damping {min_damping}");
}

#[test]
fn scaled_gains_are_s_in_inverse_k_s_out() {
    let p = mach8();
    let c = p.controller.as_ref().unwrap();
    let s = c.scaled(&p.input_scales(), &p.output_scales());
    // α_m (scale 0.01745 rad) to δ_pitch (0.1745 rad): ×0.1
    assert!((s.K1[(0, 0)] - c.K1[(0, 0)] * 0.1).abs() < 1e-12);
    // the scaled loop has the same closed-loop poles as the physical one
    let a = closed_loop_poles(&p.nominal_scaled().unwrap(), &s.feedback()).unwrap();
    let b = closed_loop_poles(p.plant.nominal(), &c.feedback()).unwrap();
    for (x, y) in a.poles.iter().zip(&b.poles) {
        assert!(
            (x.value() - y.value()).norm() < 1e-8 * (1.0 + y.omega_rad_s),
            "{x:?} {y:?}"
        );
    }
}

fn mach8_text() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    ))
    .unwrap()
}

#[test]
fn gains_left_out_are_zero_and_no_section_is_no_controller() {
    let text = mach8_text();
    let at = text.find("[controller]").unwrap();
    let none = Problem::parse(Path::new("none.toml"), &text[..at]).unwrap();
    assert!(none.controller.is_none());
    let only = format!("{}[controller]\ndescription = \"zero\"\n", &text[..at]);
    let c = Problem::parse(Path::new("zero.toml"), &only)
        .unwrap()
        .controller
        .unwrap();
    assert_eq!(
        (c.K1.nrows(), c.K1.ncols(), c.K2.nrows(), c.K2.ncols()),
        (3, 8, 3, 8)
    );
    assert_eq!(c.feedback().norm_max(), 0.0);
}

#[test]
fn empty_description_is_a_located_error() {
    let text = mach8_text().replace(
        "description = \"examples/stabilize_mach8.rs",
        "description = \"   \"\nold = \"",
    );
    // unknown field first: deny_unknown_fields names it
    let e = Problem::parse(Path::new("x.toml"), &text).unwrap_err();
    assert!(e.to_string().contains("old"), "{e}");
    let text = mach8_text();
    let start = text
        .find("description = \"examples/stabilize_mach8.rs")
        .unwrap();
    let end = start + text[start..].find('\n').unwrap();
    let changed = format!("{}description = \"  \"{}", &text[..start], &text[end..]);
    let e = Problem::parse(Path::new("x.toml"), &changed).unwrap_err();
    assert_eq!(e.field, "controller.description");
    assert_eq!(e.line, changed[..start].matches('\n').count() + 1);
    assert!(e.message.contains("where the gains come from"), "{e}");
}
