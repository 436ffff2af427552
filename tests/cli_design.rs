//! `hsv-synth design problems/mach8_flex.toml` end to end, as a user runs it (the one
//! full Mach 8 design of the suite): report.json follows the contract, the flexible
//! design's certificate holds (lower ≤ upper everywhere, the sampled exact plants inside
//! the margin box are stable), the rigid design is evaluated on the flexible plant, and
//! the reported realization rebuilds the reported closed-loop poles on the exact plant.
#![allow(non_snake_case)]

mod common;

use assert_cmd::Command;
use faer::prelude::Solve;
use hsv_synth::linalg::{c64, eigenvalues_real, CMat, RMat};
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
    // today's μ-only design misses hard requirements of problems/mach8_flex.toml (its
    // slow integrator pole, its light short-period pair, its 6 dB nominal margin): the
    // run writes everything and exits 1, naming each miss
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    let failures: Vec<&str> = design["failures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    for name in ["decay", "short_period_nominal", "disk_margin_nominal"] {
        assert!(
            failures
                .iter()
                .any(|f| f.contains(&format!("`{name}`")) && f.contains("normalized value")),
            "{name} not named among {failures:?}"
        );
    }
    requirements_hold_when_rebuilt(&design["flexible"], &p);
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
    assert!(md.contains("## Requirements"));
    for svg in [
        "mu_designs.svg",
        "dk_history.svg",
        "poles_classical_flexible.svg",
        "steps_classical_flexible.svg",
        "steps_classical_flexible_alpha_step.svg",
        "steps_classical_flexible_mach_during_alpha_step.svg",
        "disk_margin_classical_flexible_disk_margin_box.svg",
        "poles_zoomed_classical_flexible_phugoid.svg",
        "poles_zoomed_classical_flexible_short_period_nominal.svg",
        "poles_zoomed_classical_flexible_elastic_mode.svg",
    ] {
        roxmltree::Document::parse(&std::fs::read_to_string(out.join(svg)).unwrap()).unwrap();
    }
}

/// A physical state-space block of report.json (`controller`: the law y → u).
fn law(c: &Value, p: &Problem) -> (RMat, RMat, RMat, RMat) {
    let (m, n) = (p.inputs.len(), p.outputs.len());
    let nk = c["A"].as_array().unwrap().len();
    (
        matrix(&c["A"], nk, nk),
        matrix(&c["B"], nk, n),
        matrix(&c["C"], m, nk),
        matrix(&c["D"], m, n),
    )
}

fn cmat(a: &RMat) -> CMat {
    CMat::from_fn(a.nrows(), a.ncols(), |i, j| c64::new(a[(i, j)], 0.0))
}

/// max Re λ of the nominal physical loop with the complex multiplier f at plant input i
/// (u_i → f u_i), from the eigenvalues of the real embedding [Re −Im; Im Re] of the
/// complex closed-loop matrix (its spectrum is λ and λ̄).
fn abscissa_with(p: &Problem, k: &(RMat, RMat, RMat, RMat), i: usize, f: c64) -> f64 {
    let g = p.plant.nominal();
    let m = g.n_inputs();
    let scale = |M: &RMat| {
        let mut c = cmat(M);
        for r in 0..c.nrows() {
            c[(r, i)] *= f;
        }
        c
    };
    let (A, B, C, D) = (cmat(g.a()), scale(g.b()), cmat(g.c()), scale(g.d()));
    let (Ak, Bk, Ck, Dk) = (cmat(&k.0), cmat(&k.1), cmat(&k.2), cmat(&k.3));
    // u = M (D_k C x + C_k x_k), M = (I − D_k D')⁻¹
    let I = CMat::from_fn(m, m, |a, b| c64::new(f64::from(a == b), 0.0));
    let Minv: CMat = &I - &Dk * &D;
    let M = Minv.partial_piv_lu().solve(&I);
    let (ux, uk): (CMat, CMat) = (&M * &Dk * &C, &M * &Ck);
    let top_l: CMat = &A + &B * &ux;
    let top_r: CMat = &B * &uk;
    let bot_l: CMat = &Bk * (&C + &D * &ux);
    let bot_r: CMat = &Ak + &Bk * &D * &uk;
    let (n, nk) = (A.nrows(), Ak.nrows());
    let N = n + nk;
    let acl = |a: usize, b: usize| match (a < n, b < n) {
        (true, true) => top_l[(a, b)],
        (true, false) => top_r[(a, b - n)],
        (false, true) => bot_l[(a - n, b)],
        (false, false) => bot_r[(a - n, b - n)],
    };
    let real = RMat::from_fn(2 * N, 2 * N, |a, b| {
        let z = acl(a % N, b % N);
        match (a < N, b < N) {
            (true, true) | (false, false) => z.re,
            (true, false) => -z.im,
            (false, true) => z.im,
        }
    });
    eigenvalues_real(real.as_ref())
        .unwrap()
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The first value of `x(t)`, t scanned from 0 by `step` to `end`, at which the loop is
/// unstable, bisected against the last stable one; None if stable all along.
fn first_unstable(step: f64, end: f64, unstable: &dyn Fn(f64) -> bool) -> Option<f64> {
    let mut lo = 0.0;
    let mut t = step;
    while t <= end {
        if unstable(t) {
            let mut hi = t;
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if unstable(mid) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            return Some(hi);
        }
        lo = t;
        t += step;
    }
    None
}

/// The disk margins of report.json against the exact closed loop rebuilt from it, and every
/// `poles` and robust-stability verdict recomputed: nominal figures from the reported
/// poles, worst figures from the exact plant at the reported worst δ.
fn requirements_hold_when_rebuilt(d: &Value, p: &Problem) {
    let k = law(&d["controller"], p);
    let reqs = d["requirements"].as_array().unwrap();
    assert!(!reqs.is_empty());
    let ranges: Vec<f64> = p.plant.parameters().iter().map(|q| q.range).collect();
    let names: Vec<&str> = p
        .plant
        .parameters()
        .iter()
        .map(|q| q.name.as_str())
        .collect();
    let delta_of = |v: &Value| -> Vec<f64> {
        names
            .iter()
            .map(|n| v["delta"][*n].as_f64().unwrap())
            .collect()
    };
    for r in reqs {
        let name = r["name"].as_str().unwrap();
        let figs = |w: &Value| w["figures"].as_array().unwrap().clone();
        // met is the normalized value ≤ 1, and every figure of a met requirement is met
        let normalized = r["normalized"].as_f64().unwrap_or(f64::INFINITY);
        assert_eq!(r["met"].as_bool().unwrap(), normalized <= 1.0, "{name}");
        // (robust stability's worst δ is the exact plant's destabilizing point, outside the
        // box when the margin exceeds 1)
        if !r["worst"].is_null() && r["kind"] != "robust_stability" {
            for (i, dl) in delta_of(&r["worst"]).iter().enumerate() {
                assert!(
                    dl.abs() <= ranges[i] * (1.0 + 1e-12),
                    "{name}: δ outside the box"
                );
            }
        }
        match r["kind"].as_str().unwrap() {
            "poles" => {
                let band = [
                    r["target"]["band_rad_s"][0].as_f64().unwrap(),
                    r["target"]["band_rad_s"][1]
                        .as_f64()
                        .unwrap_or(f64::INFINITY),
                ];
                let least = |poles: &[c64], f: &str| -> f64 {
                    poles
                        .iter()
                        .filter(|z| z.norm() >= band[0] && z.norm() <= band[1])
                        .map(|z| {
                            if f == "min_damping" {
                                -z.re / z.norm()
                            } else {
                                -z.re
                            }
                        })
                        .fold(f64::INFINITY, f64::min)
                };
                let nominal: Vec<c64> = d["closed_loop_poles"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|q| c64::new(q["re"].as_f64().unwrap(), q["im"].as_f64().unwrap()))
                    .collect();
                let mut at = vec![(r["nominal"].clone(), nominal)];
                if !r["worst"].is_null() {
                    let g = p.plant.at(&delta_of(&r["worst"])).unwrap();
                    let kk = StateSpace::new(k.0.clone(), k.1.clone(), -&k.2, -&k.3).unwrap();
                    at.push((
                        r["worst"].clone(),
                        closed_loop_poles_dynamic(&g, &kk)
                            .unwrap()
                            .poles
                            .iter()
                            .map(|z| c64::new(z.re, z.im))
                            .collect(),
                    ));
                }
                for (w, poles) in at {
                    for f in figs(&w) {
                        let fname = f["name"].as_str().unwrap();
                        let v = least(&poles, fname);
                        let reported = f["value"].as_f64().unwrap_or(f64::INFINITY);
                        assert!(
                            (v - reported).abs() <= 1e-6 * v.abs().max(1.0) || v == reported,
                            "{name} {fname}: {v} rebuilt, {reported} reported"
                        );
                        let met = v >= f["target"].as_f64().unwrap();
                        assert_eq!(
                            met,
                            f["normalized"].as_f64().is_some_and(|x| x <= 1.0),
                            "{name}"
                        );
                    }
                }
            }
            "robust_stability" => {
                let margin = d["stability_margin"].as_f64().unwrap();
                let target = r["target"]["margin"].as_f64().unwrap();
                assert_eq!(r["met"].as_bool().unwrap(), margin >= target, "{name}");
            }
            "disk_margin" if r["over"] == "nominal" => {
                disk_margin_agrees(r, p, &k);
            }
            _ => {}
        }
    }
}

/// The nominal loop-at-a-time disk margins at the plant inputs against the loop rebuilt
/// from report.json: S_ii of (I − K(jω) G(jω))⁻¹ on a dense grid, and bisections on a real
/// gain and a pure phase inserted at each input (the eigenvalues crossing the axis), whose
/// classical margins are at least the disk's.
fn disk_margin_agrees(r: &Value, p: &Problem, k: &(RMat, RMat, RMat, RMat)) {
    let g = p.plant.nominal();
    let m = g.n_inputs();
    let resp = |a: &RMat, b: &RMat, c: &RMat, dd: &RMat, w: f64| -> CMat {
        let n = a.nrows();
        let jw = CMat::from_fn(n, n, |i, j| {
            c64::new(-a[(i, j)], if i == j { w } else { 0.0 })
        });
        let x = jw.partial_piv_lu().solve(&cmat(b));
        &cmat(c) * &x + &cmat(dd)
    };
    let grid: Vec<f64> = (0..4000)
        .map(|i| 10f64.powf(-2.0 + 5.0 * i as f64 / 3999.0))
        .collect();
    let mut peak = vec![0.0f64; m];
    for &w in &grid {
        let G = resp(g.a(), g.b(), g.c(), g.d(), w);
        let K = resp(&k.0, &k.1, &k.2, &k.3, w);
        let I = CMat::from_fn(m, m, |a, b| c64::new(f64::from(a == b), 0.0));
        let R: CMat = &I - &K * &G;
        let S = R.partial_piv_lu().solve(&I);
        for (i, pk) in peak.iter_mut().enumerate() {
            *pk = pk.max((S[(i, i)] * 2.0 - c64::new(1.0, 0.0)).norm());
        }
    }
    let figures = r["nominal"]["figures"].as_array().unwrap();
    for (i, input) in p.inputs.iter().enumerate() {
        let f = figures
            .iter()
            .find(|f| {
                f["note"]
                    .as_str()
                    .unwrap()
                    .starts_with(&format!("{}:", input.name))
            })
            .unwrap_or_else(|| panic!("no figure for {}", input.name));
        let note = f["note"].as_str().unwrap();
        let alpha_reported: f64 = note
            .split("α = ")
            .nth(1)
            .unwrap()
            .split(',')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        let alpha = 2.0 / peak[i];
        // the note rounds α to 4 decimals; the dense grid can only miss a peak (α higher)
        assert!(
            (alpha - alpha_reported).abs() <= 2e-3 * alpha + 1e-4,
            "{}: α {alpha} rebuilt, {alpha_reported} reported",
            input.name
        );
        let unstable = |f: c64| abscissa_with(p, k, i, f) >= 0.0;
        assert!(!unstable(c64::new(1.0, 0.0)));
        let a = alpha_reported - 1e-4;
        if a < 2.0 {
            let up =
                first_unstable(0.05, 50.0, &|x| unstable(c64::new(1.0 + x, 0.0))).map(|x| 1.0 + x);
            let down =
                first_unstable(0.01, 1.0, &|x| unstable(c64::new(1.0 - x, 0.0))).map(|x| 1.0 - x);
            if let Some(up) = up {
                assert!(
                    up >= (2.0 + a) / (2.0 - a),
                    "{}: gain up {up}, α {a}",
                    input.name
                );
            }
            if let Some(down) = down {
                assert!(
                    down <= (2.0 - a) / (2.0 + a),
                    "{}: gain down {down}, α {a}",
                    input.name
                );
            }
        }
        let pm = 2.0 * (a / 2.0).atan();
        for sign in [1.0, -1.0] {
            if let Some(phi) = first_unstable(0.01, std::f64::consts::PI, &|x| {
                unstable(c64::new((sign * x).cos(), (sign * x).sin()))
            }) {
                assert!(phi >= pm, "{}: phase {phi} rad, disk {pm}", input.name);
            }
        }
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
