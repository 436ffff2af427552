//! The limits a plant sets a structure before tuning (src/synthesis/limits.rs) against
//! closed forms:
//!
//! - the loop at a plant input through a static blend: G(s) = (s − 2)/((s − 1)(s + 3))
//!   fed back by any gain has its RHP zero at 2 and pole at 1, so every stabilizing
//!   controller has ‖S‖∞ ≥ |z + p|/|z − p| = 3 (Skogestad & Postlethwaite ch. 5, SISO) and, with
//!   |S − T| = |2S − 1| ≥ 2|S| − 1, a disk α ≤ 2/(2·3 − 1) = 0.4, a gain margin of at most
//!   20 log10(2.4/1.6) = 3.52 dB;
//! - the interpolation test of a step and a coupling requirement on Mach 8: the pair is
//!   unreachable exactly when the coupling peak m is below
//!   |y_{z,α}| ((1 − 0.05) e^{−z t_s} − u (1 − e^{−z t_s})) / |y_{z,M}|, with z and y_z the
//!   0.0745 rad/s zero (checked apart in tests/model_zeros.rs).

use hsv_synth::problem::Problem;
use hsv_synth::synthesis::limits::structure_limits;
use std::path::Path;

const UNSTABLE_NMP: &str = r#"
[problem]
name = "unstable_nmp"

[[states]]
name = "x1"
[[states]]
name = "x2"

[[inputs]]
name = "u"

[[outputs]]
name = "y"

# (s − 2)/((s − 1)(s + 3)) = (s − 2)/(s² + 2s − 3): A = [0 1; 3 −2], B = [0; 1], C = [−2 1]
[plant]
A = [[0.0, 1.0], [3.0, -2.0]]
B = [[0.0], [1.0]]
C = [[-2.0, 1.0]]
D = [[0.0]]

[[parameters]]
name = "power"
multiplier = "c"
range = 0.1

[[dependence]]
matrix = "B"
rows = ["x2"]
cols = ["u"]
expr = "X0*c"

[rigid]
residualize = []

[[design.structures]]
name = "p"
[[design.structures.elements]]
name = "fb"
loop = "K1"
inputs = ["y"]
output = "u"
kind = "gain"
gain = { initial = [-1.0], lower = -5.0, upper = 5.0 }
"#;

#[test]
fn input_loop_limits_have_the_siso_closed_form() {
    let p = Problem::parse(Path::new("unstable_nmp.toml"), UNSTABLE_NMP).unwrap();
    let plant = p.nominal_scaled().unwrap();
    let spec = &p.design.as_ref().unwrap().structures[0];
    let l = structure_limits(&p, &plant, spec).unwrap();
    assert!(l.tracked.is_none());
    assert_eq!(l.loops.len(), 1);
    let lp = &l.loops[0];
    assert!(lp.unavailable.is_none(), "{:?}", lp.unavailable);
    assert_eq!(lp.zeros.len(), 1);
    assert!((lp.zeros[0].zero.re - 2.0).abs() < 1e-10);
    assert_eq!(lp.rhp_poles.len(), 1);
    assert!((lp.rhp_poles[0].re - 1.0).abs() < 1e-10);
    assert!(
        (lp.peak_sensitivity_bound - 3.0).abs() < 1e-9,
        "{}",
        lp.peak_sensitivity_bound
    );
    let ceiling = 20.0 * (2.4f64 / 1.6).log10();
    assert!(
        (lp.disk_margin_ceiling_db - ceiling).abs() < 1e-8,
        "{}",
        lp.disk_margin_ceiling_db
    );
}

/// Mach 8 with its α-step requirement (settling 5 s, undershoot 10 %) and the coupling
/// peak of M during it set to `peak`.
fn mach8_with_peak(peak: f64) -> Problem {
    let text = std::fs::read_to_string("problems/mach8_flex.toml").unwrap();
    let text = text.replacen("peak = 8.0\n", &format!("peak = {peak}\n"), 1);
    Problem::parse(Path::new("m8.toml"), &text).unwrap()
}

#[test]
fn a_fast_alpha_step_with_a_small_mach_excursion_is_named_unreachable_at_the_bound() {
    let p = mach8_with_peak(8.0);
    let plant = p.nominal_scaled().unwrap();
    let d = p.design.as_ref().unwrap();
    let spec = d.default_structure();
    let l = structure_limits(&p, &plant, spec).unwrap();
    assert!(l.unreachable.is_empty(), "{:?}", l.unreachable);
    let c = l.tracked.as_ref().unwrap().as_ref().unwrap();
    let zero = c
        .zeros
        .iter()
        .find(|z| (z.zero.re - 0.0745).abs() < 1e-3)
        .unwrap();
    let (z, y) = (zero.zero.re, &zero.zero.output_direction);
    let (alpha, mach) = (
        c.outputs
            .iter()
            .position(|&o| p.outputs[o].name == "alpha_m")
            .unwrap(),
        c.outputs
            .iter()
            .position(|&o| p.outputs[o].name == "M")
            .unwrap(),
    );
    let decay = (-z * 5.0).exp();
    let threshold = y[alpha].norm() * (0.95 * decay - 0.10 * (1.0 - decay)) / y[mach].norm();
    // about 2.73 scale units: the file's 8 leaves room
    assert!(threshold > 2.5 && threshold < 3.0, "{threshold}");
    for (peak, unreachable) in [(threshold * 0.98, true), (threshold * 1.02, false)] {
        let p = mach8_with_peak(peak);
        let l =
            structure_limits(&p, &plant, p.design.as_ref().unwrap().default_structure()).unwrap();
        assert_eq!(
            !l.unreachable.is_empty(),
            unreachable,
            "peak {peak}: {:?}",
            l.unreachable
        );
        if unreachable {
            let names = &l.unreachable[0].requirements;
            assert!(
                names.contains(&"alpha_step".to_string())
                    && names.contains(&"mach_during_alpha_step".to_string()),
                "{names:?}"
            );
        }
    }
}
