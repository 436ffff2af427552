//! The stated requirements' figures against closed forms, through the same closed loops
//! the design check uses (`requirement::response::Loops` on the exact plant):
//!
//! - step metrics: ẋ = u, y = x with u = k (r − y) is 1/(τs + 1), τ = 1/k: rise (10 → 90 %)
//!   τ ln 9, settling (±5 %) τ ln 20, no overshoot; ẍ = u with u = k (r − x) − c ẋ is
//!   ω_n²/(s² + 2ζω_n s + ω_n²), ω_n = √k, ζ = c/(2√k): overshoot exp(−πζ/√(1 − ζ²));
//! - disk margins: a static loop L = k has α = 2(1 + k)/|1 − k|, an integrator loop
//!   L = k/s an infinite gain margin and 90° of phase (MATLAB diskmargin's definitions);
//! - pole damping and decay of a known pair;
//! - the validation of bad requirement tables: file, line, column and field.

#[path = "common/design_run.rs"]
mod design_run;

use hsv_synth::problem::requirements::{LoopPoint, RequirementKind};
use hsv_synth::problem::Problem;
use hsv_synth::synthesis::certify::exact_plant::ExactClosedLoop;
use hsv_synth::synthesis::requirement::check::Figure;
use hsv_synth::synthesis::requirement::coupling::coupling_metrics;
use hsv_synth::synthesis::requirement::disk_margin::{
    alpha_of_gain_margin_db, disk_sizes, gain_margin_db, grid, phase_margin_deg,
};
use hsv_synth::synthesis::requirement::poles::pole_figures;
use hsv_synth::synthesis::requirement::response::{Loops, StepOutcome, TimeGrid};
use hsv_synth::synthesis::requirement::step::step_metrics;
use hsv_synth::synthesis::TunableStructure;
use hsv_synth::uncertainty::SignalScaling;
use std::path::Path;

/// A problem with the given signals, plant and design section.
fn problem(signals: &str, plant: &str, design: &str) -> Problem {
    let text = format!(
        "[problem]\nname = \"t\"\n{signals}\n[plant]\n{plant}\n[rigid]\nresiduralize = []\n[design]\n{design}\n"
    )
    .replace("residuralize", "residualize");
    Problem::parse(Path::new("t.toml"), &text).unwrap()
}

fn structure(p: &Problem) -> TunableStructure {
    let d = p.design.as_ref().unwrap();
    TunableStructure::from_spec(&d.structures[0], &p.inputs, &p.outputs).unwrap()
}

/// The response of output `o` to the step of tracked reference 0.
fn step_of(p: &Problem, horizon_s: f64, o: usize) -> (Vec<f64>, Vec<f64>, f64) {
    let s = structure(p);
    let x = s.initial();
    let scaling = SignalScaling::scaled(p);
    let exact = ExactClosedLoop::new(&p.plant, &scaling, &s, &x).unwrap();
    let loops = Loops::new(&s, &x).unwrap();
    let grid = TimeGrid::new(horizon_s);
    let g = exact.plant_at(&[]).unwrap();
    match loops.step(&g, 0, &[o], &grid).unwrap() {
        StepOutcome::Stable(run) => (grid.t_s.clone(), run.y[0].clone(), run.final_value[0]),
        other => panic!("{other:?}"),
    }
}

const INTEGRATOR: &str =
    "[[states]]\nname = \"x\"\n[[inputs]]\nname = \"u\"\n[[outputs]]\nname = \"y\"";
const INTEGRATOR_PLANT: &str = "A = [[0.0]]\nB = [[1.0]]\nC = [[1.0]]\nD = [[0.0]]";

#[test]
fn first_order_step_has_the_closed_form_rise_and_settling_times() {
    let k = 2.0;
    let p = problem(
        INTEGRATOR,
        INTEGRATOR_PLANT,
        &format!("[[design.structures]]\nname = \"s\"\n[[design.structures.elements]]\nname = \"e\"\nloop = \"K2\"\ninputs = [\"y\"]\noutput = \"u\"\nkind = \"gain\"\ngain = [{k}]"),
    );
    let (t, y, fin) = step_of(&p, 20.0, 0);
    let tau = 1.0 / k;
    let m = step_metrics(&t, &y, fin);
    // linear interpolation of an exponential on a 0.01 s grid: error below dt²/τ²
    assert!((m.rise_time_s - tau * 9f64.ln()).abs() < 1e-3, "{m:?}");
    assert!((m.settling_time_s - tau * 20f64.ln()).abs() < 1e-3, "{m:?}");
    assert!(
        m.overshoot_percent < 1e-9 && m.undershoot_percent < 1e-9,
        "{m:?}"
    );
    assert!((fin - 1.0).abs() < 1e-12);
}

#[test]
fn second_order_step_has_the_closed_form_overshoot() {
    // ẍ = u, u = k (r − x) − c ẋ: ω_n = 2, ζ = c/(2·2)
    let (k, zeta) = (4.0, 0.3);
    let c = 2.0 * zeta * 2.0;
    let p = problem(
        "[[states]]\nname = \"x\"\n[[states]]\nname = \"v\"\n[[inputs]]\nname = \"u\"\n[[outputs]]\nname = \"pos\"\n[[outputs]]\nname = \"vel\"",
        "A = [[0.0, 1.0], [0.0, 0.0]]\nB = [[0.0], [1.0]]\nC = [[1.0, 0.0], [0.0, 1.0]]\nD = [[0.0], [0.0]]",
        &format!("[[design.structures]]\nname = \"s\"\n[[design.structures.elements]]\nname = \"damp\"\nloop = \"K1\"\ninputs = [\"vel\"]\noutput = \"u\"\nkind = \"gain\"\ngain = [{c}]\n[[design.structures.elements]]\nname = \"track\"\nloop = \"K2\"\ninputs = [\"pos\"]\noutput = \"u\"\nkind = \"gain\"\ngain = [{k}]"),
    );
    let (t, y, fin) = step_of(&p, 30.0, 0);
    let m = step_metrics(&t, &y, fin);
    let exact = 100.0 * (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
    // the peak at t = π/ω_d = 1.65 s is sampled every 0.01 s: |Δy| ≤ ω_n² dt²/8 · y''
    assert!(
        (m.overshoot_percent - exact).abs() < 0.01,
        "{} vs {exact}",
        m.overshoot_percent
    );
    // the velocity during the position step: its largest |v| is ω_n e^{−ζ θ/…}; here only
    // the coupling reading itself: the peak of |y| and its return
    let (_, v, vfin) = step_of(&p, 30.0, 1);
    let (peak, back) = coupling_metrics(&t, &v, vfin, 0.01);
    let max = v.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
    assert_eq!(peak, max);
    assert!(
        back > 0.0 && back < 30.0 && vfin.abs() < 1e-12,
        "{back} {vfin}"
    );
}

/// The disk sizes at the input of ẋ = −x, y = x + u (a static path D = 1) fed back by
/// u = −k y: L = k, or of ẋ = u, y = x with u = −k y: L = k/s.
fn input_disk(static_loop: bool, k: f64) -> f64 {
    loop_disk(static_loop, k, LoopPoint::Inputs)
}

/// The same loop broken at `at` (a single loop: the same L at the input and the output).
fn loop_disk(static_loop: bool, k: f64, at: LoopPoint) -> f64 {
    let plant = if static_loop {
        "A = [[-1.0]]\nB = [[0.0]]\nC = [[0.0]]\nD = [[1.0]]"
    } else {
        INTEGRATOR_PLANT
    };
    // K1 gain g means u = −g y
    let p = problem(
        INTEGRATOR,
        plant,
        &format!("[[design.structures]]\nname = \"s\"\n[[design.structures.elements]]\nname = \"e\"\nloop = \"K1\"\ninputs = [\"y\"]\noutput = \"u\"\nkind = \"gain\"\ngain = [{k}]"),
    );
    let s = structure(&p);
    let x = s.initial();
    let scaling = SignalScaling::scaled(&p);
    let exact = ExactClosedLoop::new(&p.plant, &scaling, &s, &x).unwrap();
    let loops = Loops::new(&s, &x).unwrap();
    let sens = loops
        .sensitivity(&exact.plant_at(&[]).unwrap(), at)
        .unwrap()
        .unwrap();
    assert!(sens.stable);
    let a = disk_sizes(&sens, &grid(0.01, 100.0), false).unwrap();
    // the multiloop bound of one loop is the loop's own margin
    let all = disk_sizes(&sens, &grid(0.01, 100.0), true).unwrap();
    assert!((a[0] - all[0]).abs() <= 1e-6 * a[0], "{a:?} {all:?}");
    a[0]
}

#[test]
fn static_loop_disk_margin_is_two_one_plus_k_over_one_minus_k() {
    for k in [-0.5, -0.3, 0.4, 3.0] {
        let alpha = input_disk(true, k);
        let exact = 2.0 * (1.0 + k) / (1.0 - k).abs();
        assert!(
            (alpha - exact).abs() < 1e-9 * exact,
            "k = {k}: {alpha} vs {exact}"
        );
    }
    // one loop: broken at the output it is the same L
    for k in [-0.5, 3.0] {
        let (a, b) = (input_disk(true, k), loop_disk(true, k, LoopPoint::Outputs));
        assert!(
            (a - b).abs() < 1e-9 * a,
            "k = {k}: {a} at the input, {b} at the output"
        );
    }
    // k = −0.5: α = 2/3, a gain margin of 20 log10(2) = 6.02 dB and 36.87° of phase
    let a = input_disk(true, -0.5);
    assert!((gain_margin_db(a) - 20.0 * 2f64.log10()).abs() < 1e-9);
    assert!((phase_margin_deg(a) - 2.0 * (1.0f64 / 3.0).atan().to_degrees()).abs() < 1e-9);
    assert!((alpha_of_gain_margin_db(gain_margin_db(a)) - a).abs() < 1e-12);
}

#[test]
fn integrator_loop_has_infinite_gain_margin_and_ninety_degrees() {
    let a = input_disk(false, 1.5);
    // |2S − 1| = |(s − k)/(s + k)| = 1 at every ω: α = 2
    assert!((a - 2.0).abs() < 1e-9, "{a}");
    assert!(gain_margin_db(a) > 150.0 || gain_margin_db(a).is_infinite());
    assert!((phase_margin_deg(a) - 90.0).abs() < 1e-6);
}

#[test]
fn pole_figures_read_damping_and_decay_in_the_band() {
    use hsv_synth::synthesis::certify::exact_plant::ExactLoop;
    // a pair at ζ = 0.1, |s| = 6 and a real pole at −0.001
    let (z, w): (f64, f64) = (0.1, 6.0);
    let pair = [-z * w, w * (1.0 - z * z).sqrt()];
    let l = ExactLoop {
        delta: vec![],
        abscissa: Some(-0.001),
        stable: true,
        poles: vec![[-0.001, 0.0], pair, [pair[0], -pair[1]], [-500.0, 0.0]],
    };
    let f = pole_figures(&l, [0.5, 10.0], Some(0.35), Some(0.5));
    assert!((f[0].value - z).abs() < 1e-12 && !f[0].met());
    assert!((f[1].value - z * w).abs() < 1e-12 && f[1].met());
    let every = pole_figures(&l, [0.0, f64::INFINITY], None, Some(0.01));
    assert!((every[0].value - 0.001).abs() < 1e-15 && !every[0].met());
    // normalized: 1 + (t − v)/t
    assert!((every[0].normalized - (1.0 + (0.01 - 0.001) / 0.01)).abs() < 1e-12);
    let empty = pole_figures(&l, [20.0, 40.0], Some(0.5), None);
    assert!(empty[0].met() && empty[0].note.is_some());
}

#[test]
fn normalization_is_at_most_one_exactly_when_met() {
    for (v, t) in [(0.9, 1.0), (1.0, 1.0), (1.1, 1.0), (0.0, 2.0)] {
        assert_eq!(Figure::at_most("x", v, t).met(), v <= t);
        assert_eq!(Figure::at_least("x", v, t).met(), v >= t);
    }
    assert!(!Figure::at_most("x", f64::INFINITY, 1.0).met());
}

/// The Mach 8 file with one requirement table appended.
fn mach8_with(table: &str) -> Result<Problem, hsv_synth::problem::InputError> {
    let text = std::fs::read_to_string("problems/mach8_flex.toml").unwrap();
    let start = text.find("\n[[design.requirements]]").unwrap_or(text.len());
    let text = format!("{}\n[[design.requirements]]\n{table}\n", &text[..start]);
    Problem::parse(Path::new("m8.toml"), &text)
}

#[test]
fn bad_requirements_are_located_errors() {
    let cases = [
        (
            "name = \"a\"\nkind = \"step\"\noutput = \"P2\"\nrise_time_s = 1.0",
            "output",
            "not tracked",
        ),
        (
            "name = \"a\"\nkind = \"step\"\noutput = \"nope\"\nrise_time_s = 1.0",
            "output",
            "unknown plant output",
        ),
        (
            "name = \"a\"\nkind = \"step\"\noutput = \"M\"\nrise_time_s = 0.0",
            "rise_time_s",
            "> 0",
        ),
        (
            "name = \"a\"\nkind = \"step\"\noutput = \"M\"\novershoot_percent = -1.0",
            "overshoot_percent",
            "≥ 0",
        ),
        (
            "name = \"a\"\nkind = \"coupling\"\nreference = \"M\"\noutput = \"x\"\npeak = 1.0",
            "output",
            "unknown plant output",
        ),
        (
            "name = \"a\"\nkind = \"disk_margin\"\ngain_margin_db = 0.0",
            "gain_margin_db",
            "> 0",
        ),
        (
            "name = \"a\"\nkind = \"disk_margin\"\nat = \"u\"\ngain_margin_db = 6.0",
            "at",
            "\"inputs\"",
        ),
        (
            "name = \"a\"\nkind = \"poles\"\nband_rad_s = [2.0, 1.0]\nmin_damping = 0.2",
            "band_rad_s[2]",
            "lo < hi",
        ),
        (
            "name = \"a\"\nkind = \"poles\"\nmin_damping = 1.2",
            "min_damping",
            "[0, 1]",
        ),
        (
            "name = \"a\"\nkind = \"poles\"\nmin_damping = -0.1",
            "min_damping",
            "[0, 1]",
        ),
        ("name = \"a\"\nkind = \"wobble\"", "kind", "valid kinds"),
        (
            "name = \"a\"\nkind = \"poles\"\nmin_damping = 0.2\npeak = 1.0",
            "peak",
            "does not belong",
        ),
        (
            "name = \"a\"\nkind = \"robust_stability\"\nhard = false",
            "design.requirements[1]",
            "hard requirement",
        ),
    ];
    for (table, field, text) in cases {
        let e = mach8_with(table).unwrap_err();
        assert!(e.field.ends_with(field), "{table}: {e}");
        assert!(e.message.contains(text), "{table}: {e}");
        assert!(e.line > 500 && e.column >= 1, "{e}");
        assert_eq!(e.file, Path::new("m8.toml"));
    }
}

#[test]
fn defaults_hard_and_over_and_the_default_robust_stability() {
    let p = mach8_with("name = \"a\"\nkind = \"step\"\noutput = \"M\"\nsettling_time_s = 60.0\n[[design.requirements]]\nname = \"b\"\nkind = \"poles\"\nmin_decay_rad_s = 0.01").unwrap();
    let r = &p.design.as_ref().unwrap().requirements;
    assert_eq!(r.len(), 3);
    assert!(!r[0].hard && r[1].hard);
    assert_eq!(r[0].over.as_str(), "box");
    assert!(matches!(r[2].kind, RequirementKind::RobustStability { margin } if margin == 1.0));
    // a file without requirements has none, not even the default
    let text = std::fs::read_to_string("problems/mach8_flex.toml").unwrap();
    let without = text.split("\n[[design.requirements]]").next().unwrap();
    let plain = Problem::parse(Path::new("m8.toml"), without).unwrap();
    assert!(plain.design.unwrap().requirements.is_empty());
}

/// A static loop with an uncertain gain: y = c u (c = 1 + δ, |δ| ≤ 0.2) fed back by
/// u = +0.5 y (a K1 gain of −0.5), so L = −0.5c and the disk is α(c) = 2(1 + L)/(1 − L),
/// smallest at c = 1.2: α = 0.5 (4.44 dB), 2/3 nominally (6.02 dB).
const UNCERTAIN_STATIC: &str = r#"
[problem]
name = "uncertain_static"

[[states]]
name = "x"
[[states]]
name = "spare"

[[inputs]]
name = "u"

[[outputs]]
name = "y"

[plant]
A = [[-100.0, 0.0], [0.0, -200.0]]
B = [[0.0], [0.0]]
C = [[0.0, 0.0]]
D = [[1.0]]

[[parameters]]
name = "power"
multiplier = "c"
range = 0.2

[[dependence]]
matrix = "D"
rows = ["y"]
cols = ["u"]
expr = "X0*c"

[rigid]
residualize = ["spare"]

[analysis]
omega_points = 40
samples = 20

[[design.structures]]
name = "positive"
[[design.structures.elements]]
name = "fb"
loop = "K1"
inputs = ["y"]
output = "u"
kind = "gain"
gain = { initial = [-0.5], lower = -0.5, upper = -0.4999999 }

[[design.requirements]]
name = "disk_in"
kind = "disk_margin"
at = "inputs"
gain_margin_db = 3.0

[[design.requirements]]
name = "disk_out"
kind = "disk_margin"
at = "outputs"
gain_margin_db = 3.0
"#;

/// The worst-case disk margin's μ certificate in closed form. μ of the loop with the
/// disk's complex scalar e (size α_req/2) beside δ̃ is m: the loop is stable for every
/// |δ| ≤ 0.2/m with every disk of size α_req/m, so the certificate reads α_req/m. On this
/// loop the boundary along that ray is t·α_req = α(1 + 0.2t), i.e. m = 1/t: the
/// certificate is that value (to the cover's level tolerance, 1e-3) and never above it,
/// below the worst sampled exact plant's α, and below the nominal's; at the input and at
/// the output alike.
#[test]
fn worst_case_disk_certificate_has_the_closed_form_and_never_exceeds_the_samples() {
    let run = design_run::design("uncertain_static", UNCERTAIN_STATIC);
    let (text, report) = (&run.text, &run.report);
    assert_eq!(run.code, Some(0), "{text}");
    let flexible = &report["design"]["flexible"];
    let g = flexible["parameters"][0]["value"].as_f64().unwrap();
    let disk = |c: f64| {
        let l = g * c;
        2.0 * (1.0 + l) / (1.0 - l)
    };
    let need = alpha_of_gain_margin_db(3.0);
    // t·α_req − α(1 + 0.2 t) rises through 0 on [1, 2]
    let (mut lo, mut hi) = (1.0, 2.0);
    for _ in 0..60 {
        let t = 0.5 * (lo + hi);
        if t * need < disk(1.0 + 0.2 * t) {
            lo = t;
        } else {
            hi = t;
        }
    }
    let closed_form = lo * need;
    let alpha_of = |db: f64| alpha_of_gain_margin_db(db);
    for name in ["disk_in", "disk_out"] {
        let r = flexible["requirements"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["name"] == name)
            .unwrap();
        let certified = alpha_of(r["certified"]["figure"]["value"].as_f64().unwrap());
        let sampled = alpha_of(r["worst"]["figures"][0]["value"].as_f64().unwrap());
        let nominal = alpha_of(r["nominal"]["figures"][0]["value"].as_f64().unwrap());
        assert!(
            (sampled - disk(1.2)).abs() < 1e-3 * sampled,
            "{name}: {sampled}"
        );
        assert!(
            (nominal - disk(1.0)).abs() < 1e-9 * nominal,
            "{name}: {nominal}"
        );
        assert!(
            certified <= closed_form * (1.0 + 1e-9) && certified >= closed_form * (1.0 - 2e-3),
            "{name}: certified α {certified} against the ray's {closed_form}"
        );
        assert!(certified <= sampled && sampled <= nominal, "{name}");
        assert_eq!(r["met"], true, "{r}");
        // the cover it rests on, in report.json: [0, ∞] in contiguous intervals, each at
        // most the level whose disk α_tried/level is the certified one
        let covers = r["certified"]["covers"].as_array().unwrap();
        assert_eq!(covers.len(), 1, "{name}");
        let cover = &covers[0]["axis_certificate"];
        let upper = cover["upper"].as_f64().unwrap();
        let tried = covers[0]["alpha"].as_f64().unwrap();
        assert!(
            (tried / upper - certified).abs() < 1e-9 * certified,
            "{name}"
        );
        let intervals = cover["intervals"].as_array().unwrap();
        assert_eq!(intervals[0]["omega_lo_rad_s"].as_f64(), Some(0.0), "{name}");
        assert!(
            intervals.last().unwrap()["omega_hi_rad_s"].is_null(),
            "{name}"
        );
        for w in intervals.windows(2) {
            assert_eq!(w[0]["omega_hi_rad_s"], w[1]["omega_lo_rad_s"], "{name}");
        }
        assert!(intervals
            .iter()
            .all(|i| i["beta"].as_f64().unwrap() <= upper));
    }
}
