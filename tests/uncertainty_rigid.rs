//! Rigid-body error and control-effectiveness bounds on a closed-form two-mode system:
//! G = 1/(s+1) + 100/(s+100); residualizing the fast state gives G_rigid = 1/(s+1) + 1,
//! so Δ_rigid = −s/(s+100), |Δ_rigid(jω)| = ω/√(ω² + 10⁴), and Δ_cs = c·G_rigid for
//! every sign pattern.

use hsv_synth::linalg::c64;
use hsv_synth::model::log_grid;
use hsv_synth::problem::Problem;
use hsv_synth::report::{additive_table, to_db as db};
use hsv_synth::uncertainty::*;
use std::path::Path;

const TWO_MODE: &str = r#"
[problem]
name = "two_mode"
[[states]]
name = "slow"
[[states]]
name = "fast"
[[inputs]]
name = "u"
[[outputs]]
name = "y"
[plant]
A = [[-1.0, 0.0], [0.0, -100.0]]
B = [[1.0], [100.0]]
C = [[1.0, 1.0]]
D = [[0.0]]
[[parameters]]
name = "k"
multiplier = "c"
range = 0.2
[[dependence]]
matrix = "B"
rows = ["slow"]
cols = ["u"]
expr = "X0*c"
[rigid]
residualize = ["fast"]
"#;

#[test]
fn two_mode_system_matches_closed_form() {
    let pr = Problem::parse(Path::new("two_mode.toml"), TWO_MODE).unwrap();
    let om = log_grid(0.01, 1e4, 80);
    let deltas: Vec<Vec<f64>> = (0..41).map(|i| vec![-0.2 + 0.01 * i as f64]).collect();
    let r = rigid_bounds(
        &pr.plant,
        &pr.rigid_states,
        &SignalScaling::raw(1, 1),
        &om,
        &deltas,
        0.2,
    )
    .unwrap();
    assert_eq!(r.sign_patterns, 2);
    assert_eq!(r.rigid.n_states(), 1);
    for (k, &w) in om.iter().enumerate() {
        let s = c64::new(0.0, w);
        let g_rigid = c64::new(1.0, 0.0) / (s + 1.0) + 1.0;
        let d_rigid = w / (w * w + 1e4).sqrt();
        assert!((r.sigma_rigid_error[k] - d_rigid).abs() < 1e-12 * d_rigid.max(1e-3));
        assert!((r.sigma_control_power[k] - 0.2 * g_rigid.norm()).abs() < 1e-13);
        assert!((r.sigma_rigid_plant[k] - g_rigid.norm()).abs() < 1e-13);
        // G^i − G_rigid = δ/(s+1) − s/(s+100); its modulus is convex in δ, so the sup over
        // the samples (which include ±0.2) is at an end of the range
        let f = |d: f64| (c64::new(d, 0.0) / (s + 1.0) - s / (s + 100.0)).norm();
        let exact = f(0.2).max(f(-0.2));
        assert!((r.sigma_param_plus_rigid[k] - exact).abs() < 1e-12 * exact);
    }
}

#[test]
fn table_has_the_contract_columns() {
    let pr = Problem::parse(Path::new("two_mode.toml"), TWO_MODE).unwrap();
    let om = log_grid(0.1, 10.0, 5);
    let sc = SignalScaling::raw(1, 1);
    let a = additive_bounds(
        &pr.plant,
        &sc,
        &om,
        &AdditiveSettings {
            samples: 10,
            ..Default::default()
        },
    )
    .unwrap();
    let deltas: Vec<Vec<f64>> = a.total.samples.iter().map(|s| s.delta.clone()).collect();
    let r = rigid_bounds(&pr.plant, &pr.rigid_states, &sc, &om, &deltas, 0.2).unwrap();
    let t = additive_table(&a, &r).unwrap();
    assert_eq!(
        t.header(),
        [
            "omega_rad_s",
            "sigma_G_db",
            "total_db",
            "k_db",
            "rigid_db",
            "param_plus_rigid_db",
            "control_power_db",
            "default_db"
        ]
        .map(String::from)
        .to_vec(),
        "{:?}",
        t.header()
    );
    assert_eq!(t.rows().len(), 5);
    let csv = t.to_csv_string();
    assert_eq!(csv.lines().count(), 6);
    assert!((t.rows()[2][4] - db(r.sigma_rigid_error[2])).abs() < 1e-12);
}
