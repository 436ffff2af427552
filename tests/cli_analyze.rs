//! `hsv-synth analyze` run as a user would, on problems/mach8_flex.toml and on small
//! broken problems: the files of the output contract, their keys, and clear errors.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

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
