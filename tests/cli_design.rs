//! `hsv-synth design problems/mach8_flex.toml` end to end, as a user runs it (the one
//! full Mach 8 design of the suite): report.json follows the contract, the flexible
//! design's certificate holds (lower ≤ upper everywhere, the sampled exact plants inside
//! the margin box are stable), the rigid design is evaluated on the flexible plant, and
//! the reported realization rebuilds the reported closed-loop poles on the exact plant.
#![allow(non_snake_case)]

mod common;

use assert_cmd::Command;
use hsv_synth::linalg::{c64, RMat};
use hsv_synth::model::StateSpace;
use hsv_synth::problem::Problem;
use hsv_synth::uncertainty::q22::closed_loop_poles_dynamic;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn mach8_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/mach8_flex.toml")
}

fn matrix(v: &Value, rows: usize, cols: usize) -> RMat {
    RMat::from_fn(rows, cols, |i, j| v[i][j].as_f64().unwrap())
}

fn check_design(d: &Value, model: &str, p: &Problem) {
    assert_eq!(d["model"], model);
    // Mach 8's dependence is rational: the certificate is on its exact LFT (the default)
    assert_eq!(d["lft"], "exact", "{model}");
    for key in [
        "gains",
        "controller",
        "iterations",
        "mu_peak_upper",
        "mu_peak_lower",
        "omega_peak",
        "stability_margin",
        "worst_delta",
        "certified_on_grid",
        "sampled_exact_plants",
    ] {
        assert!(d.get(key).is_some(), "{model}: key {key} missing");
    }
    let (m, n) = (p.inputs.len(), p.outputs.len());
    assert_eq!(d["gains"]["K1"].as_array().unwrap().len(), m);
    assert_eq!(d["gains"]["K1"][0].as_array().unwrap().len(), n);
    for it in d["iterations"].as_array().unwrap() {
        assert!(it["k"].is_u64() && it["mu_peak"].is_f64() && it["omega_peak"].is_f64());
    }
    // the realization y → u in physical units rebuilds the reported closed-loop poles on
    // the exact nominal plant (through the uncertainty module's closed loop, u = −K(s) y)
    let c = &d["controller"];
    let nk = c["A"].as_array().unwrap().len();
    let k = StateSpace::new(
        matrix(&c["A"], nk, nk),
        matrix(&c["B"], nk, n),
        -matrix(&c["C"], m, nk),
        -matrix(&c["D"], m, n),
    )
    .unwrap();
    let poles = closed_loop_poles_dynamic(p.plant.nominal(), &k).unwrap();
    let reported: Vec<c64> = d["closed_loop_poles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|q| c64::new(q["re"].as_f64().unwrap(), q["im"].as_f64().unwrap()))
        .collect();
    assert_eq!(reported.len(), poles.poles.len());
    for q in &poles.poles {
        let z = c64::new(q.re, q.im);
        let near = reported
            .iter()
            .map(|r| (r - z).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(
            near < 1e-6 * z.norm().max(1.0),
            "{model}: pole {z} not reported"
        );
    }
    assert_eq!(
        d["nominally_stable_on_flexible"].as_bool().unwrap(),
        poles.stable
    );
}

#[test]
fn design_of_mach8_certifies_the_flexible_design_and_evaluates_the_rigid_one() {
    let p = Problem::load(&mach8_path()).unwrap();
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli_design");
    let _ = std::fs::remove_dir_all(&out);
    let run = Command::cargo_bin("hsv-synth")
        .unwrap()
        .arg("design")
        .arg(mach8_path())
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    for key in [
        "problem",
        "plant",
        "lft",
        "assumptions",
        "additive",
        "design",
    ] {
        assert!(report.get(key).is_some(), "report.json lacks {key}");
    }
    let design = &report["design"];
    assert_eq!(
        run.status.code(),
        Some(if design["failures"].as_array().unwrap().is_empty() {
            0
        } else {
            1
        }),
        "{stderr}"
    );
    let flexible = &design["flexible"];
    check_design(flexible, "flexible", &p);
    check_design(&design["rigid"], "rigid", &p);
    assert!(design["structures"]["classical"]["flexible"].is_object());
    assert!(design["structures"]["classical"]["rigid"].is_object());

    // the flexible design's certificate: nominally stable, lower ≤ upper at every point of
    // the sweep, margin = 1/upper of the axis cover (above the sweep's peak), and every
    // sampled exact plant inside the margin box stable
    assert!(flexible["nominally_stable_on_flexible"].as_bool().unwrap());
    assert_eq!(flexible["certified_on"], "axis");
    let upper = flexible["axis_certificate"]["upper"].as_f64().unwrap();
    assert!(upper >= flexible["mu_peak_upper"].as_f64().unwrap());
    let margin = flexible["stability_margin"].as_f64().unwrap();
    assert!((margin * upper - 1.0).abs() < 1e-12);
    assert!(flexible["lower_below_upper"].as_bool().unwrap());
    let points = flexible["mu_points"].as_array().unwrap();
    // the cover starts from a sweep on the design grid's 40 points (and refined peaks)
    assert!(points.len() >= 40);
    assert_eq!(
        points.len(),
        flexible["certified_on_grid"].as_u64().unwrap() as usize
    );
    for q in points {
        assert!(
            q["lower"].as_f64().unwrap() <= q["upper"].as_f64().unwrap() * (1.0 + 1e-6) + 1e-12
        );
    }
    let sampled = &flexible["sampled_exact_plants"];
    assert_eq!(sampled["count"], 1000);
    assert!(
        sampled["all_stable"].as_bool().unwrap(),
        "unstable exact plants inside the certified box: {sampled}"
    );
    assert!((sampled["box_scale"].as_f64().unwrap() - margin.min(1.0)).abs() < 1e-5);
    // on the exact LFT the margin is a claim about the exact plant: the search for the
    // smallest destabilizing scale must not find an unstable exact plant inside it (the
    // frequency where that plant's pole crosses the axis is in the sweep)
    assert_eq!(flexible["lft"], "exact");
    for d in [flexible, &design["rigid"], &design["baseline"]] {
        let Some(margin) = d["stability_margin"].as_f64() else {
            continue;
        };
        let scale = &d["exact_destabilizing_scale"];
        let smallest = scale["smallest"].as_f64().unwrap();
        assert!(
            margin <= smallest * (1.0 + 1e-5),
            "margin {margin} above the exact plant's destabilizing scale {smallest}"
        );
        assert!(scale["crossing_omega_rad_s"].as_f64().unwrap() >= 0.0);
    }
    // every certificate over the axis rebuilt from report.json (the law from `controller`,
    // physical units, closed on the exact LFT by the test; the scalings from the JSON)
    // holds at the test's own Φ, 10⁴ samples each
    for d in [flexible, &design["rigid"], &design["baseline"]] {
        if d["certified_on"] != "axis" {
            continue;
        }
        let (q, s) = common::axis::mach8_design_loop(d);
        let cert = common::axis::certificate_from_json(&s, &d["axis_certificate"]);
        common::axis::check_by_sampling(&q, &s, &cert, 10_000 / cert.intervals.len());
        assert!(d["contradiction"].is_null(), "{}", d["contradiction"]);
    }
    // the D–K iteration improved on its start
    let it = flexible["iterations"].as_array().unwrap();
    assert!(it.last().unwrap()["mu_peak"].as_f64().unwrap() <= it[0]["mu_peak"].as_f64().unwrap());

    // the rigid design is judged on the flexible plant: either nominally unstable there,
    // said so, or certified there like the flexible one
    let rigid = &design["rigid"];
    if rigid["nominally_stable_on_flexible"].as_bool().unwrap() {
        assert!(rigid["mu_peak_upper"].as_f64().unwrap() > 0.0);
    } else {
        assert!(rigid["mu_peak_upper"].is_null());
    }
    // the files a user looks at
    for f in [
        "report.md",
        "mu_designs.svg",
        "dk_history.svg",
        "additive.csv",
    ] {
        assert!(out.join(f).exists(), "{f} not written");
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("## Designs"));
    for svg in [
        "mu_designs.svg",
        "dk_history.svg",
        "poles_classical_flexible.svg",
        "steps_classical_flexible.svg",
    ] {
        roxmltree::Document::parse(&std::fs::read_to_string(out.join(svg)).unwrap()).unwrap();
    }
}

#[test]
fn design_names_an_unknown_structure_and_exits_2() {
    let run = Command::cargo_bin("hsv-synth")
        .unwrap()
        .arg("design")
        .arg(mach8_path())
        .arg("--structure")
        .arg("nosuch")
        .arg("--quiet")
        .arg("--out")
        .arg(Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli_design_bad"))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("unknown structure `nosuch`") && stderr.contains("classical"),
        "{stderr}"
    );
}
