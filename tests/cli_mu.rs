//! `hsv-synth mu INPUT.json`: the contract of architecture.md, identities through the real
//! binary, and bad input with exit code 2 and a located message.

use assert_cmd::Command;
use faer::linalg::solvers::Solve;
use hsv_synth::linalg::{c64, CMat};
use hsv_synth::mu::sweep::sweep;
use hsv_synth::mu::{Block, BlockStructure, MuSettings};
use std::path::{Path, PathBuf};

fn write(name: &str, text: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli_mu");
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn run(path: &Path) -> (Option<i32>, String, String) {
    let o = Command::cargo_bin("hsv-synth")
        .unwrap()
        .arg("mu")
        .arg(path)
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn full_block_gives_sigma_max_and_the_contract_keys() {
    // Q = [[3, 0], [0, 1j]] with one full 2×2 block: μ = σ̄ = 3
    let p = write(
        "full.json",
        r#"{"blocks": [{"kind": "full", "rows": 2, "cols": 2}],
            "matrices": [{"re": [[3, 0], [0, 0]], "im": [[0, 0], [0, 1]]},
                         {"re": [[0, 2], [0, 0]]}]}"#,
    );
    let (code, out, err) = run(&p);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let r = v["results"].as_array().unwrap();
    assert_eq!(r.len(), 2);
    for key in [
        "lower",
        "upper",
        "upper_complex",
        "upper_osborne",
        "upper_perron",
        "sigma_max",
        "perturbation",
        "d",
        "g",
        "solve_time_s",
    ] {
        assert!(r[0].get(key).is_some(), "missing {key}");
    }
    for (res, want) in r.iter().zip([3.0, 2.0]) {
        for key in ["lower", "upper", "upper_complex", "sigma_max"] {
            let x = res[key].as_f64().unwrap();
            assert!((x - want).abs() < 1e-9 * want, "{key} = {x}, want {want}");
        }
        // σ̄(Δ) = 1/lower: Δ = v u^H / σ for the full block
        let re = res["perturbation"]["re"].as_array().unwrap();
        assert_eq!(re.len(), 2);
    }
}

#[test]
fn repeated_complex_scalar_gives_the_spectral_radius() {
    // upper triangular Q: eigenvalues 2 and −1, ρ = 2
    let p = write(
        "scalar.json",
        r#"{"blocks": [{"kind": "complex", "size": 2}], "matrices": [{"re": [[2, 5], [0, -1]]}]}"#,
    );
    let (code, out, err) = run(&p);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let lower = v["results"][0]["lower"].as_f64().unwrap();
    let upper = v["results"][0]["upper"].as_f64().unwrap();
    assert!((lower - 2.0).abs() < 1e-9, "lower {lower}");
    assert!(
        upper >= lower - 1e-9 && upper < 2.0 * (1.0 + 1e-4),
        "upper {upper}"
    );
}

fn bad(name: &str, text: &str, line: usize, phrase: &str) {
    let p = write(name, text);
    let (code, out, err) = run(&p);
    assert_eq!(code, Some(2), "{name}: {err}");
    assert!(out.is_empty(), "{name}: wrote output on bad input");
    let loc = format!("{}:{line}:", p.display());
    assert!(err.contains(&loc), "{name}: expected {loc} in {err}");
    assert!(err.contains(phrase), "{name}: expected {phrase:?} in {err}");
    assert!(!err.contains("panicked"));
}

#[test]
fn bad_inputs_are_located_errors() {
    bad(
        "empty.json",
        "{\"blocks\": [],\n \"matrices\": [{\"re\": [[1]]}]}",
        1,
        "structure is empty",
    );
    bad(
        "kind.json",
        "{\"blocks\": [\n  {\"kind\": \"diagonal\", \"size\": 2}],\n \"matrices\": [{\"re\": [[1]]}]}",
        2,
        "unknown block kind \"diagonal\"",
    );
    bad(
        "rows.json",
        "{\"blocks\": [{\"kind\": \"complex\", \"size\": 2}],\n \"matrices\": [{\"re\": [[1, 2],\n   [3]]}]}",
        3,
        "row 1 has 1 entries; this structure needs 2 columns",
    );
    bad(
        "shape.json",
        "{\"blocks\": [{\"kind\": \"full\", \"rows\": 2, \"cols\": 1}],\n \"matrices\": [\n {\"re\": [[1, 2], [3, 4]]}]}",
        3,
        "this structure needs a 1×2 matrix",
    );
    bad(
        "nan.json",
        "{\"blocks\": [{\"kind\": \"real\", \"size\": 1}],\n \"matrices\": [{\"re\": [[NaN]]}]}",
        2,
        "expected",
    );
    bad(
        "syntax.json",
        "{\"blocks\": [{\"kind\": \"real\", \"size\": 1}]\n \"matrices\": []}",
        2,
        "expected",
    );
    bad(
        "zero.json",
        "{\"blocks\": [{\"kind\": \"real\",\n \"size\": 0}], \"matrices\": [{\"re\": [[1]]}]}",
        1,
        "`size` must be at least 1",
    );
    bad(
        "omega_count.json",
        "{\"blocks\": [{\"kind\": \"real\", \"size\": 1}],\n \"matrices\": [{\"re\": [[1]]}],\n \"omega_rad_s\": [1, 2]}",
        3,
        "2 frequencies for 1 matrices",
    );
    bad(
        "omega_order.json",
        "{\"blocks\": [{\"kind\": \"real\", \"size\": 1}],\n \"matrices\": [{\"re\": [[1]]}, {\"re\": [[2]]}],\n \"omega_rad_s\": [2,\n 2]}",
        4,
        "omega_rad_s[1]",
    );
    bad(
        "nomat.json",
        "{\"blocks\": [{\"kind\": \"real\", \"size\": 1}],\n \"matrices\": []}",
        2,
        "at least one matrix",
    );
}

#[test]
fn exact_lmi_bounds_are_valid_and_no_worse_than_the_fast_ones() {
    let text = r#"{ "blocks": [ {"kind": "real", "size": 2}, {"kind": "complex", "size": 1},
              {"kind": "full", "rows": 2, "cols": 1} ],
  "matrices": [ {"re": [[1,2,0,1,0],[0,1,1,0,2],[1,0,1,1,0],[0,1,0,1,1]],
                 "im": [[0,0,1,0,0],[1,0,0,0,0],[0,0,0,1,0],[0,1,0,0,0]]} ] }"#;
    let p = write("exact.json", text);
    let fast = Command::cargo_bin("hsv-synth")
        .unwrap()
        .arg("mu")
        .arg(&p)
        .output()
        .unwrap();
    let exact = Command::cargo_bin("hsv-synth")
        .unwrap()
        .args(["mu", "--exact"])
        .arg(&p)
        .output()
        .unwrap();
    assert_eq!(exact.status.code(), Some(0));
    let f: serde_json::Value = serde_json::from_slice(&fast.stdout).unwrap();
    let e: serde_json::Value = serde_json::from_slice(&exact.stdout).unwrap();
    let g = |v: &serde_json::Value, k: &str| v["results"][0][k].as_f64().unwrap();
    assert!(g(&e, "upper") <= g(&f, "upper") * (1.0 + 1e-12));
    assert!(g(&e, "upper_complex") <= g(&f, "upper_complex") * (1.0 + 1e-12));
    assert!(g(&e, "lower") <= g(&e, "upper") * (1.0 + 1e-9));
    assert!(g(&e, "upper") <= g(&e, "upper_complex") * (1.0 + 1e-9));
}

/// Rows of the real or the imaginary part of `m` as JSON.
fn json_rows(m: &CMat, part: impl Fn(c64) -> f64) -> String {
    let rows: Vec<String> = (0..m.nrows())
        .map(|i| {
            let row: Vec<String> = (0..m.ncols())
                .map(|j| format!("{:e}", part(m[(i, j)])))
                .collect();
            format!("[{}]", row.join(", "))
        })
        .collect();
    format!("[{}]", rows.join(", "))
}

#[test]
fn a_frequency_response_is_swept_as_the_library_sweeps_it_on_any_thread_count() {
    // Q(jω) = C (jωI − A)⁻¹ B of a stable system on 20 frequencies, with real, complex
    // and full blocks: the CLI's results are the library's sweep, bit for bit (JSON keeps
    // every f64), with one thread or two
    let s = BlockStructure::new(vec![
        Block::RealScalar { repeat: 2 },
        Block::ComplexScalar { repeat: 1 },
        Block::FullComplex { rows: 1, cols: 1 },
    ])
    .unwrap();
    let n = 4;
    let f = |i: usize, j: usize, k: usize| ((7 * i + 3 * j + 5 * k) % 11) as f64 / 5.0 - 1.0;
    let a = CMat::from_fn(n, n, |i, j| {
        c64::new(f(i, j, 0) - if i == j { 3.0 } else { 0.0 }, 0.0)
    });
    let b = CMat::from_fn(n, 4, |i, j| c64::new(f(i, j, 1), 0.0));
    let c = CMat::from_fn(4, n, |i, j| c64::new(f(i, j, 2), 0.0));
    let omegas: Vec<f64> = (0..20)
        .map(|k| 10f64.powf(-1.0 + 0.15 * k as f64))
        .collect();
    let qs: Vec<CMat> = omegas
        .iter()
        .map(|&w| {
            let jwa = CMat::from_fn(n, n, |i, j| {
                -a[(i, j)]
                    + if i == j {
                        c64::new(0.0, w)
                    } else {
                        c64::new(0.0, 0.0)
                    }
            });
            &c * jwa.partial_piv_lu().solve(&b)
        })
        .collect();
    let mats: Vec<String> = qs
        .iter()
        .map(|q| {
            format!(
                "{{\"re\": {}, \"im\": {}}}",
                json_rows(q, |z| z.re),
                json_rows(q, |z| z.im)
            )
        })
        .collect();
    let om: Vec<String> = omegas.iter().map(|w| format!("{w:e}")).collect();
    let text = format!(
        r#"{{"blocks": [{{"kind": "real", "size": 2}}, {{"kind": "complex", "size": 1}},
                       {{"kind": "full", "rows": 1, "cols": 1}}],
            "matrices": [{}], "omega_rad_s": [{}]}}"#,
        mats.join(", "),
        om.join(", ")
    );
    let p = write("sweep.json", &text);
    // `{:e}` writes the shortest digits that read back as the same f64: the file holds
    // exactly these numbers
    let lib = sweep(&omegas, &qs, &s, &MuSettings::default(), None).unwrap();
    for threads in ["1", "2"] {
        let o = Command::cargo_bin("hsv-synth")
            .unwrap()
            .args(["mu", "--quiet", "--threads", threads])
            .arg(&p)
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let r = v["results"].as_array().unwrap();
        assert_eq!(r.len(), lib.bounds.len());
        for (k, (res, want)) in r.iter().zip(&lib.bounds).enumerate() {
            for (key, x) in [
                ("lower", want.lower),
                ("upper", want.upper),
                ("upper_complex", want.upper_complex),
            ] {
                assert_eq!(
                    res[key].as_f64().unwrap(),
                    x,
                    "{threads} threads, point {k}: {key}"
                );
            }
        }
        assert_eq!(
            v["peak"]["index"].as_u64().unwrap() as usize,
            lib.peak.grid_index
        );
        assert_eq!(
            v["peak"]["omega_rad_s"].as_f64().unwrap(),
            lib.peak.omega_rad_s
        );
        assert_eq!(v["peak"]["upper"].as_f64().unwrap(), lib.peak.bounds.upper);
    }
}

/// The Mach 8 Q22 files of tests/data are `mu` inputs with a `"comment"` on where they
/// came from: the command reads them, and its D–G bound matches the clarabel LMI value
/// each comment records (clarabel 0.11.1, through `hsv-synth mu --exact` and
/// `mu::lmi::upper_mixed_lmi`) to the 1e-6 that tests/mu_lmi.rs asks of the fast bound,
/// with the lower bound below it. The warm pair has `omega_rad_s`: its second point is
/// warm-started from the first, as in analyze's sweep.
#[test]
fn the_commented_mach8_data_files_are_mu_inputs() {
    for (file, k, lmi) in [
        ("mach8_q22_peak.json", 0, 1.0791790004),
        ("mach8_q22_warm_pair.json", 1, 0.5339384570),
    ] {
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data")
            .join(file);
        let (code, out, err) = run(&p);
        assert_eq!(code, Some(0), "{file}: {err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let r = &v["results"][k];
        let (lower, upper) = (r["lower"].as_f64().unwrap(), r["upper"].as_f64().unwrap());
        assert!(
            (upper - lmi).abs() <= 1e-6 * lmi,
            "{file}: upper {upper} against the LMI's {lmi}"
        );
        assert!(lower <= upper, "{file}: lower {lower} above upper {upper}");
    }
}

/// Where the D–G search ran but did not give `upper` (its bound no lower than the optimal-D
/// one: `g` is empty), `status.upper` is the optimal-D search's, whose bound `upper` is.
/// Triangular Q with a repeated real block: det(I − δQ) = Π(1 − δ q_ii), so μ = max |q_ii|
/// (real diagonal), which the D–G bound cannot improve on; on these two the D–G search
/// stalled while the optimal-D one converged.
#[test]
fn the_upper_status_is_that_of_the_search_that_gave_upper() {
    let tri: [[f64; 3]; 2] = [
        [-0.9130254192869451, 705812679.2627953, 0.406764177207672],
        [0.5111735505043964, 9.6693581274597, -0.5008815486931544],
    ];
    let mats: Vec<String> = tri
        .iter()
        .map(|[a, c, b]| format!("{{\"re\": [[{a:e}, {c:e}], [0, {b:e}]]}}"))
        .collect();
    let p = write(
        "triangular.json",
        &format!(
            r#"{{"blocks": [{{"kind": "real", "size": 2}}], "matrices": [{}]}}"#,
            mats.join(", ")
        ),
    );
    let (code, out, err) = run(&p);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    for (r, [a, _, b]) in v["results"].as_array().unwrap().iter().zip(tri) {
        let mu = a.abs().max(b.abs());
        let (lower, upper) = (r["lower"].as_f64().unwrap(), r["upper"].as_f64().unwrap());
        assert!(lower <= upper && (lower - mu).abs() <= 1e-9 * mu, "{r}");
        assert!(upper <= mu * (1.0 + 1e-6), "{r}");
        assert!(r["status"]["mixed_bound"].as_bool().unwrap());
        assert!(r["g"].as_array().unwrap().is_empty(), "{r}");
        assert_eq!(r["upper"], r["upper_complex"]);
        assert_eq!(r["status"]["upper"], r["status"]["upper_complex"], "{r}");
    }
}

/// A μ error keeps its type up to the exit code: input the engine cannot take exits with
/// 2, a solve that failed on valid input with 1, and the message names the matrix.
#[test]
fn mu_errors_reach_the_exit_code_by_kind() {
    use hsv_synth::mu::MuError;
    use hsv_synth::Error;
    let bad_setting = MuError::Settings {
        field: "sweep_chunk",
        reason: "must be at least 1".into(),
    };
    let shape = MuError::Dimension {
        rows: 2,
        cols: 2,
        expected_rows: 3,
        expected_cols: 3,
    };
    let failed = MuError::NoConvergence {
        what: "SVD",
        size: 3,
    };
    assert_eq!(Error::from(bad_setting).exit_code(), 2);
    assert_eq!(Error::from(shape).exit_code(), 2);
    let e = Error::Mu {
        matrix: Some(4),
        source: failed,
    };
    assert_eq!(e.exit_code(), 1);
    let msg = e.to_string();
    assert!(
        msg.contains("matrices[4]") && msg.contains("SVD did not converge"),
        "{msg}"
    );
}
