//! `hsv-synth analyze` run as a user would, on problems/mach8_flex.toml and on small
//! broken problems: the files of the output contract, their keys, and clear errors.

mod common;

use assert_cmd::Command;
use hsv_synth::model::StateSpace;
use hsv_synth::mu::BlockStructure;
use std::path::{Path, PathBuf};

/// Q(s) = Q22(s)·R of Mach 8 under the file's [controller] u = −K1 y, on the exact LFT,
/// with its structure.
fn mach8_controller_q() -> (StateSpace, BlockStructure) {
    use hsv_synth::uncertainty::q22_realization::{q22_scaled_realization, static_law};
    use hsv_synth::uncertainty::{lft_for_problem, SignalScaling};
    let pr = hsv_synth::problem::Problem::load(Path::new(mach8())).unwrap();
    let sc = SignalScaling::scaled(&pr);
    let lft = lft_for_problem(&pr, &sc).unwrap();
    let k = pr
        .controller
        .as_ref()
        .unwrap()
        .scaled(&sc.input, &sc.output)
        .feedback();
    let law = static_law(&k).unwrap();
    q22_scaled_realization(&lft, pr.plant.parameters(), &law).unwrap()
}

fn mach8() -> &'static str {
    concat!(env!("CARGO_MANIFEST_DIR"), "/problems/mach8_flex.toml")
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("cli_analyze")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn analyze_mach8_writes_the_contract_files() {
    let out = scratch("mach8");
    let run = Command::cargo_bin("hsv-synth")
        .unwrap()
        .args(["analyze", mach8(), "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert_eq!(
        run.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    for f in [
        "report.json",
        "additive.csv",
        "fig5.svg",
        "fig6.svg",
        "fig7.svg",
        "report.md",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
        assert!(stdout.contains(f), "summary does not list {f}");
    }
    assert!(stdout.contains("unstable_pole_count_invariant") && stdout.contains("PASS"));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    for key in ["problem", "plant", "lft", "assumptions", "additive"] {
        assert!(report.get(key).is_some(), "report.json lacks `{key}`");
    }
    assert_eq!(report["plant"]["states"], 7);
    assert_eq!(report["plant"]["unstable_poles"], 2);
    assert_eq!(report["lft"]["factorization"], "separate");
    let sizes: Vec<u64> = report["lft"]["blocks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["size"].as_u64().unwrap())
        .collect();
    assert_eq!(sizes, [14, 1, 1, 6, 6, 2, 2, 2]);
    assert!(report["lft_joint"]["total_size"].as_u64().unwrap() < 34);
    assert_eq!(report["assumptions"]["unstable_pole_count_invariant"], true);
    assert_eq!(report["assumptions"]["delta_a_unstable"], true);
    assert_eq!(report["assumptions"]["samples"], 200);
    assert_eq!(report["additive"]["csv"], "additive.csv");
    let peak = report["additive"]["peak_omega_rad_s"].as_f64().unwrap();
    assert!(
        (peak - 17.645).abs() < 0.15 * 17.645,
        "peak at {peak} rad/s"
    );
    assert!(report["lft"]["linearization_error"]
        .as_f64()
        .unwrap()
        .is_finite());
    let csv = std::fs::read_to_string(out.join("additive.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.starts_with(
            "omega_rad_s,sigma_G_db,total_db,P_inf_db,omega_db,zeta_db,dtau1_db,dtau2_db,\
         elev_power_db,diff_power_db,fuel_power_db,rigid_db,param_plus_rigid_db,control_power_db"
        ),
        "{header}"
    );
    assert_eq!(csv.lines().count(), 501);
    for line in csv.lines().skip(1) {
        assert!(
            line.split(',')
                .all(|v| v.parse::<f64>().is_ok_and(f64::is_finite)),
            "{line}"
        );
    }
    // with the file's controller: nominal closed loop, non-square criteria, μ of Q22
    let cl = &report["closed_loop"];
    assert_eq!(cl["nominal_stable"], true);
    assert_eq!(report["assumptions"]["nominal_closed_loop_stable"], true);
    let mu = &cl["mu_q22"];
    let (lo, up) = (
        mu["peak_lower"].as_f64().unwrap(),
        mu["peak_upper"].as_f64().unwrap(),
    );
    assert!(
        lo <= up * (1.0 + 1e-9) && up <= mu["peak_upper_complex"].as_f64().unwrap() * (1.0 + 1e-9)
    );
    for p in mu["points"].as_array().unwrap() {
        let (l, u) = (p["lower"].as_f64().unwrap(), p["upper"].as_f64().unwrap());
        assert!(l <= u * (1.0 + 1e-9), "{p}");
    }
    // the summary names the frequencies where the D–G search did not converge, and only
    // then says so
    let points = mu["points"].as_array().unwrap();
    // the default μ grid of [analysis] mu_points
    assert_eq!(points.len(), 41);
    let unconverged = points.iter().filter(|p| p["status"] != "converged").count();
    let said = format!(
        "did not meet its stopping test at {unconverged} of {} frequencies",
        points.len()
    );
    assert_eq!(stdout.contains(&said), unconverged > 0, "{said}");
    assert_eq!(
        stdout.contains("did not meet its stopping test"),
        unconverged > 0
    );
    assert!(out.join("mu_q22.svg").is_file());
    // over the whole axis: the cover's bound within 1 % above the grid-refined peak (no
    // peak the grid missed on Mach 8's [controller] loop), the margin 1/upper, the samples
    // agreeing; and the certificate rebuilt from report.json holds at the test's own Φ on
    // Q22(s) of the file's controller
    assert_eq!(cl["certified_on"], "axis");
    let axis = &cl["axis_certificate"];
    let upper = axis["upper"].as_f64().unwrap();
    assert!(up <= upper && upper <= 1.01 * up, "axis {upper}, grid {up}");
    assert!((cl["stability_margin"].as_f64().unwrap() * upper - 1.0).abs() < 1e-12);
    assert!(cl["contradiction"].is_null());
    assert!(axis["lower"]["value"].as_f64().unwrap() <= upper);
    let (q, s) = mach8_controller_q();
    let cert = common::axis::certificate_from_json(&s, axis);
    common::axis::check_by_sampling(&q, &s, &cert, 10_000 / cert.intervals.len());
    let svg = std::fs::read_to_string(out.join("mu_q22.svg")).unwrap();
    assert!(svg.contains("axis certificate"), "the plot draws the cover");
    let ns = &cl["nonsquare"];
    assert!(ns["input"]["peak"].as_f64().unwrap() > 0.0 && ns["verdict"].is_string());
    let svg = std::fs::read_to_string(out.join("fig5.svg")).unwrap();
    assert!(svg.contains("mode 17.65 rad/s") && svg.contains("unstable pole 1.462 rad/s"));
}

fn small_problem(damping: f64, extra: &str, analysis: &str) -> String {
    format!(
        r#"
[problem]
name = "oscillator"
[[states]]
name = "x"
[[states]]
name = "v"
[[inputs]]
name = "u"
[[outputs]]
name = "y"
[plant]
A = [[0.0, 1.0], [-4.0, {damping}]]
B = [[0.0], [1.0]]
C = [[1.0, 0.0]]
D = [[0.0]]
[[parameters]]
name = "k"
multiplier = "kk"
range = 0.1
{extra}
[rigid]
residualize = ["v"]
[analysis]
{analysis}
"#
    )
}

fn run_on(name: &str, text: &str) -> (Option<i32>, String) {
    let d = scratch(name);
    let p = d.join("p.toml");
    std::fs::write(&p, text).unwrap();
    let o = Command::cargo_bin("hsv-synth")
        .unwrap()
        .args(["analyze", "--quiet", "--out"])
        .arg(d.join("out"))
        .arg(&p)
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_grid_through_a_pole_is_a_clear_error() {
    // poles ±2j; a 3-point grid 1, 2, 4 rad/s hits 2 exactly
    let text = small_problem(
        0.0,
        "[[dependence]]\nmatrix = \"B\"\nrows = [\"v\"]\ncols = [\"u\"]\nexpr = \"X0*kk\"",
        "omega_min_rad_s = 1.0\nomega_max_rad_s = 4.0\nomega_points = 3\nsamples = 5",
    );
    let (code, err) = run_on("on_pole", &text);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("ω = 2 rad/s lies on"), "{err}");
    assert!(!err.contains("panicked"));
}

#[test]
fn zero_samples_is_a_located_input_error() {
    let text = small_problem(-1.0, "", "samples = 0");
    let (code, err) = run_on("zero_samples", &text);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("analysis.samples") && err.contains("between 1 and"),
        "{err}"
    );
}

#[test]
fn a_parameter_nothing_depends_on_is_a_warning() {
    let text = small_problem(
        -1.0,
        "",
        "omega_min_rad_s = 0.1\nomega_max_rad_s = 1.0\nomega_points = 4\nsamples = 3",
    );
    let (code, err) = run_on("no_effect", &text);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("warning:") && err.contains("parameter `k`"),
        "{err}"
    );
}

/// ẍ + 0.04(5 − 4c)ẋ + 4x = 0, c = 1 + δ, |δ| ≤ 0.5, left alone by a zero controller: the
/// damping vanishes at δ = 0.25 (scale 0.5 of the range), where the poles cross the axis at
/// ±2j, so μ(Q22·R) = 2 at ω = 2 rad/s and 0 at every other frequency (Q22 is real only
/// there): every grid steps over the peak.
fn light_mode(certify: &str) -> String {
    format!(
        r#"
[problem]
name = "light_mode"
[[states]]
name = "x"
[[states]]
name = "v"
[[inputs]]
name = "u"
[[outputs]]
name = "y"
[plant]
A = [[0.0, 1.0], [-4.0, -0.04]]
B = [[0.0], [1.0]]
C = [[1.0, 0.0]]
D = [[0.0]]
[[parameters]]
name = "damping"
multiplier = "c"
range = 0.5
[[dependence]]
matrix = "A"
rows = ["v"]
cols = ["v"]
expr = "X0*(5 - 4*c)"
[rigid]
residualize = ["v"]
[controller]
description = "no feedback: the light mode is left as it is"
K1 = [[0.0]]
[analysis]
certify = "{certify}"
"#
    )
}

fn analyze_report(name: &str, text: &str) -> (serde_json::Value, String) {
    let d = scratch(name);
    let p = d.join("p.toml");
    std::fs::write(&p, text).unwrap();
    let o = Command::cargo_bin("hsv-synth")
        .unwrap()
        .args(["analyze", "--quiet", "--out"])
        .arg(d.join("out"))
        .arg(&p)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let report =
        serde_json::from_str(&std::fs::read_to_string(d.join("out/report.json")).unwrap()).unwrap();
    (report, String::from_utf8_lossy(&o.stdout).into_owned())
}

#[test]
fn a_grid_that_steps_over_a_real_mu_peak_is_contradicted_by_the_samples() {
    let (r, stdout) = analyze_report("light_grid", &light_mode("grid"));
    let cl = &r["closed_loop"];
    // the grid reads μ = 0: robust stability on every box, which the samples refute
    assert_eq!(cl["certified_on"], "grid");
    assert_eq!(cl["mu_q22"]["peak_upper"].as_f64().unwrap(), 0.0);
    assert!(cl["stability_margin"].is_null(), "no margin is printed");
    let x = &cl["contradiction"];
    let unstable = x["unstable"].as_u64().unwrap();
    assert!(unstable > 0 && unstable < x["of"].as_u64().unwrap());
    // closed form: the first unstable sample loses stability at scale 0.5, crossing the
    // axis at ω_n = 2 rad/s, where μ = 1/0.5 = 2
    assert!(
        (x["crossing_scale"].as_f64().unwrap() - 0.5).abs() < 1e-9,
        "{x}"
    );
    assert!(
        (x["crossing_omega_rad_s"].as_f64().unwrap() - 2.0).abs() < 1e-6,
        "{x}"
    );
    assert!(
        x["mu_upper_at_crossing"].as_f64().unwrap() >= 2.0 * (1.0 - 1e-6),
        "{x}"
    );
    assert!(x["delta"][0].as_f64().unwrap() > 0.25);
    assert!(stdout.contains("CONTRADICTION") && stdout.contains("No margin holds"));
}

#[test]
fn the_axis_certificate_finds_the_real_mu_peak_between_grid_points() {
    let (r, stdout) = analyze_report("light_axis", &light_mode("axis"));
    let cl = &r["closed_loop"];
    assert_eq!(cl["certified_on"], "axis");
    assert!(cl["contradiction"].is_null(), "{}", cl["contradiction"]);
    // the true peak is μ = 2 at 2 rad/s: the cover lies above it, within its tolerance
    let upper = cl["axis_certificate"]["upper"].as_f64().unwrap();
    assert!((2.0..=2.0 * 1.01).contains(&upper), "upper {upper}");
    let margin = cl["stability_margin"].as_f64().unwrap();
    assert!((margin * upper - 1.0).abs() < 1e-12);
    // the margin holds on the exact plant: the damping 0.04(5 − 4(1 + δ)) is positive for
    // every δ below 0.25 = margin·range, so margin ≤ 0.5 is all it may claim
    assert!(margin <= 0.5);
    // the cover's level rose where the grid missed, within 1 % of ω_n
    let raised: Vec<f64> = cl["axis_certificate"]["level_raises"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|x| x["omega_rad_s"].as_f64())
        .collect();
    assert!(raised.iter().any(|w| (w - 2.0).abs() < 0.02), "{raised:?}");
    assert!(stdout.contains("Over the whole frequency axis"));
}
