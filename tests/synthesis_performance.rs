//! Robust performance: the fictitious full block Δ_p on the performance channels.
//!
//! - Closed form: with negligible parameter ranges, μ of the structure with Δ_p is σ̄ of
//!   the nominal weighted map r → [W_e e; W_u u] = [W_e; W_u k]/(1 + k G), G = b/(s − a)
//!   (square and padded cases);
//! - main loop theorem, on the exact plant: every sampled exact plant inside the box
//!   scaled by min(1, 1/μ_RP) has ‖T_p‖ ≤ μ_RP upper, and the lower bound's δ leaves
//!   ‖T_p(jω_peak)‖ ≥ μ_RP lower;
//! - the D–K iteration with Δ_p in the structure lowers μ_RP, and the design is judged on
//!   the flexible plant with the same weights.
#![allow(non_snake_case)]

use hsv_synth::model::log_grid;
use hsv_synth::mu::MuSettings;
use hsv_synth::problem::Problem;
use hsv_synth::synthesis::certify::exact_plant::ExactSettings;
use hsv_synth::synthesis::certify::CertifySettings;
use hsv_synth::synthesis::pipeline::{design, evaluate_on_flexible, DesignSettings};
use hsv_synth::synthesis::plant::design_model::{DesignModel, ModelKind};
use hsv_synth::synthesis::plant::q::mu_sweep;
use hsv_synth::synthesis::requirement::robust_performance::performance_weights;
use hsv_synth::synthesis::requirement::Objective;
use hsv_synth::synthesis::TunableStructure;
use num_complex::Complex64;
use std::path::Path;

/// ẋ = a f x + b c u, y = x, u = k (r − y) (a K2 gain: the loop tracks y), with the
/// performance weights appended by each test.
fn problem(range: f64, weights: &str) -> Problem {
    let text = format!(
        r#"
[problem]
name = "scalar_rp"
[[states]]
name = "x"
[[inputs]]
name = "u"
[[outputs]]
name = "y"
[plant]
A = [[-1.0]]
B = [[2.0]]
C = [[1.0]]
D = [[0.0]]
[[parameters]]
name = "pole"
multiplier = "f"
range = {range}
[[parameters]]
name = "power"
multiplier = "c"
range = {range}
[[dependence]]
matrix = "A"
rows = ["x"]
cols = ["x"]
expr = "X0*f"
[[dependence]]
matrix = "B"
rows = ["x"]
cols = ["u"]
expr = "X0*c"
[rigid]
residualize = []
[design]
[[design.structures]]
name = "track"
[[design.structures.elements]]
name = "k"
loop = "K2"
inputs = ["y"]
output = "u"
kind = "gain"
gain = {{ initial = [1.0], lower = 0.1, upper = 10.0 }}
[design.performance]
{weights}
"#
    );
    Problem::parse(Path::new("scalar_rp.toml"), &text).unwrap()
}

fn structure(p: &Problem) -> TunableStructure {
    let spec = p.design.as_ref().unwrap().structure("track").unwrap();
    TunableStructure::from_spec(spec, &p.inputs, &p.outputs).unwrap()
}

/// W(jω) = (jω/M + ω_B)/(jω + ω_B A)
fn weight(m: f64, a: f64, wb: f64, w: f64) -> Complex64 {
    let s = Complex64::new(0.0, w);
    (s / m + wb) / (s + wb * a)
}

#[test]
fn with_negligible_ranges_mu_of_robust_performance_is_the_nominal_weighted_norm() {
    let cases = [
        // tracking error only: Δ_p is 1×1
        (
            "tracking_error = [ { output = \"y\", m = 2.0, a = 0.01, omega_b_rad_s = 1.0 } ]",
            false,
        ),
        // and a control weight: two outputs, one reference, Δ_p padded to 2×2
        (
            "tracking_error = [ { output = \"y\", m = 2.0, a = 0.01, omega_b_rad_s = 1.0 } ]\n\
             control = [ { input = \"u\", m = 0.5, a = 4.0, omega_b_rad_s = 10.0 } ]",
            true,
        ),
    ];
    for (weights, with_control) in cases {
        let p = problem(1e-7, weights);
        // the file has no [scaling]: the scaled plant is the file's
        let g = p.nominal_scaled().unwrap();
        assert_eq!(
            (g.a()[(0, 0)], g.b()[(0, 0)], g.c()[(0, 0)]),
            (-1.0, 2.0, 1.0)
        );
        let s = structure(&p);
        let w = performance_weights(&p, &s).unwrap().unwrap();
        let model = DesignModel::flexible(&p)
            .unwrap()
            .with_performance(w, &s)
            .unwrap();
        assert_eq!(model.performance_size(), if with_control { 2 } else { 1 });
        let x = s.initial();
        let k = s.physical_parameters(&x)[0].1;
        let grid = log_grid(0.01, 100.0, 25);
        let sweep = mu_sweep(&model, &s, &x, &grid, &MuSettings::default(), None).unwrap();
        for (i, &om) in grid.iter().enumerate() {
            let jw = Complex64::new(0.0, om);
            let sens = 1.0 / (1.0 + k * 2.0 / (jw + 1.0));
            let mut norm2 = (weight(2.0, 0.01, 1.0, om) * sens).norm_sqr();
            if with_control {
                norm2 += (weight(0.5, 4.0, 10.0, om) * k * sens).norm_sqr();
            }
            let exact = norm2.sqrt();
            let b = &sweep.bounds[i];
            for (what, v) in [("upper", b.upper), ("lower", b.lower)] {
                assert!(
                    (v - exact).abs() <= 1e-5 * exact,
                    "{weights}: μ {what} {v} against ‖T_p‖ {exact} at {om} rad/s"
                );
            }
        }
    }
}

const WEIGHTS: &str =
    "tracking_error = [ { output = \"y\", m = 2.0, a = 0.5, omega_b_rad_s = 0.5 } ]\n\
     control = [ { input = \"u\", m = 2.0, a = 10.0, omega_b_rad_s = 50.0 } ]";

fn settings() -> CertifySettings {
    CertifySettings {
        points: 120,
        exact: ExactSettings {
            samples: 200,
            random_directions: 20,
            ..ExactSettings::default()
        },
        performance_samples: 300,
        ..CertifySettings::default()
    }
}

#[test]
fn exact_plants_obey_the_main_loop_theorem_of_the_robust_performance_bound() {
    for range in [0.2, 0.6] {
        let p = problem(range, WEIGHTS);
        let s = structure(&p);
        for k in [0.5, 3.0] {
            let x = vec![s.coordinates()[0].map.from_physical(k)];
            let (nominal, cert) = evaluate_on_flexible(&p, &s, &x, &settings()).unwrap();
            assert!(nominal.stable);
            let cert = cert.unwrap();
            let rp = cert
                .performance
                .as_ref()
                .expect("a performance certificate");
            let tag = format!("range {range} k {k}");
            assert!(rp.mu_peak_lower <= rp.mu_peak_upper * (1.0 + 1e-9), "{tag}");
            // Δ_p only adds: robust performance is at least robust stability
            assert!(
                rp.mu_peak_upper >= cert.mu_peak_upper * (1.0 - 1e-9),
                "{tag}"
            );
            let sm = &rp.sampled;
            assert_eq!(sm.unstable, 0, "{tag}");
            assert!(
                sm.within_bound && sm.worst_norm <= rp.mu_peak_upper * (1.0 + 1e-9),
                "{tag}: sampled ‖T_p‖ {} above μ_RP upper {}",
                sm.worst_norm,
                rp.mu_peak_upper
            );
            assert!(sm.worst_norm > 0.0, "{tag}");
            let at_lower = rp.worst_norm.expect("the lower bound's δ is stable");
            assert!(
                at_lower >= rp.mu_peak_lower * (1.0 - 1e-6),
                "{tag}: ‖T_p‖ {at_lower} at the lower bound's δ, μ_RP lower {}",
                rp.mu_peak_lower
            );
        }
    }
}

#[test]
fn dk_with_the_performance_block_lowers_the_robust_performance_peak() {
    let p = problem(0.4, WEIGHTS);
    let spec = p
        .design
        .as_ref()
        .unwrap()
        .structure("track")
        .unwrap()
        .clone();
    let mut ds = DesignSettings::default();
    ds.dk.grid_points = 20;
    ds.dk.grid_growth_rounds = 1;
    ds.certify = settings();
    let d = design(&p, &spec, ModelKind::Flexible, &ds, &|_| {}).unwrap();
    assert_eq!(d.objective, Objective::RobustPerformance);
    let first = d.iterations[0].mu_peak;
    let last = d.design_peak.unwrap();
    assert!(last < 0.95 * first, "μ_RP from {first} to {last}");
    let rp = d
        .certificate
        .as_ref()
        .unwrap()
        .performance
        .as_ref()
        .unwrap();
    // the dense certification sees at least the design grid's peak
    assert!(
        rp.mu_peak_upper >= last * (1.0 - 1e-3),
        "{} {last}",
        rp.mu_peak_upper
    );
    assert!(rp.sampled.within_bound);
    // the rigid design optimizes the same weights on its own model
    let r = design(&p, &spec, ModelKind::Rigid, &ds, &|_| {}).unwrap();
    assert_eq!(r.objective, Objective::RobustPerformance);
    assert!(r.certificate.unwrap().performance.is_some());
}
