//! `hsv-synth check` run as a user would: the real binary on problems/mach8_flex.toml,
//! and on broken copies of it. Bad input exits with code 2 and a message naming the file,
//! line and column, the field, and what would be valid; nothing panics.

use assert_cmd::Command;
use hsv_synth::problem::Problem;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

fn mach8_text() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    ))
    .unwrap()
}

fn scratch(name: &str, text: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli_check");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn line_of(text: &str, needle: &str) -> usize {
    let at = text
        .find(needle)
        .unwrap_or_else(|| panic!("{needle:?} not in text"));
    text[..at].matches('\n').count() + 1
}

/// `hsv-synth check` on a file.
fn check(path: &Path) -> std::process::Output {
    Command::cargo_bin("hsv-synth")
        .unwrap()
        .arg("check")
        .arg(path)
        .output()
        .unwrap()
}

/// Replaces `from` (which must occur) by `to` in the Mach 8 file, runs `check`, and
/// expects exit code 2 with `file:line:` at the line holding `at` (in the changed text),
/// the field name and a phrase of the message.
fn bad(case: &str, from: &str, to: &str, at: &str, field: &str, phrase: &str) {
    let text = mach8_text();
    assert!(
        text.contains(from),
        "{case}: {from:?} not in mach8_flex.toml"
    );
    let changed = text.replacen(from, to, 1);
    let path = scratch(&format!("{case}.toml"), &changed);
    let out = check(&path);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{case}: exit code; stderr:\n{stderr}"
    );
    let line = line_of(&changed, at);
    let loc = format!("{}:{line}:", path.display());
    assert!(
        stderr.contains(&loc),
        "{case}: expected location {loc} in:\n{stderr}"
    );
    assert!(
        stderr.contains(field),
        "{case}: expected field {field:?} in:\n{stderr}"
    );
    assert!(
        stderr.contains(phrase),
        "{case}: expected {phrase:?} in:\n{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{case}: panicked:\n{stderr}");
}

#[test]
fn check_on_mach8_prints_size_poles_and_ranks() {
    let out = check(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )));
    assert_eq!(out.status.code(), Some(0));
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("7 states, 3 inputs, 8 outputs"), "{s}");
    assert!(s.contains("unstable poles: 2"), "{s}");
    assert!(s.contains("UNSTABLE"), "{s}");
    assert!(s.contains("1.46222"), "{s}");
    assert!(s.contains("17.64"), "{s}");
    // P_inf row with ranks 4 3 4 3 and block 14
    let p_inf = s
        .lines()
        .find(|l| l.trim_start().starts_with("P_inf"))
        .unwrap();
    let nums: Vec<&str> = p_inf.split_whitespace().collect();
    assert_eq!(&nums[4..9], &["4", "3", "4", "3", "14"], "{p_inf}");
    assert!(
        s.contains("rigid-body model: residualize eta, eta_dot → 5 states"),
        "{s}"
    );
}

#[test]
fn check_on_mach8_prints_the_exact_lft_repetitions_beside_the_first_order_sizes() {
    let out = check(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )));
    assert_eq!(out.status.code(), Some(0));
    let s = String::from_utf8_lossy(&out.stdout);
    let table = s
        .split("exact LFT F_u(M, Δ)")
        .nth(1)
        .unwrap_or_else(|| panic!("no exact LFT table: {s}"));
    let row = |name: &str| -> Vec<usize> {
        let line = table
            .lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("no row {name}: {table}"));
        line.split_whitespace()
            .skip(1)
            .map(|x| x.parse().unwrap())
            .collect()
    };
    // reduced (minimal: tests/uncertainty_exact_lft.rs), first order joint and separate
    // (seed Eq. (8), the ∂ ranks of the parameter table)
    for (name, reduced, joint, separate) in [
        ("P_inf", 8, 8, 14),
        ("omega", 2, 1, 1),
        ("zeta", 1, 1, 1),
        ("dtau1", 3, 3, 6),
        ("dtau2", 3, 3, 6),
        ("elev_power", 1, 1, 2),
        ("diff_power", 1, 1, 2),
        ("fuel_power", 1, 1, 2),
        ("total", 20, 19, 34),
    ] {
        let r = row(name);
        assert_eq!(r.len(), 5, "{name}: {r:?}");
        assert_eq!(&r[2..], &[reduced, joint, separate], "{name}: {r:?}");
        assert!(
            r[0] >= r[1] && r[1] >= r[2],
            "{name}: built ≥ Kalman ≥ reduced: {r:?}"
        );
    }
    assert!(table.contains("reconstruction error"), "{table}");
}

#[test]
fn malformed_toml() {
    bad(
        "malformed",
        "seed = 0",
        "seed = = 0",
        "seed = = 0",
        "problem.seed",
        "",
    );
}

#[test]
fn unknown_signal_in_dependence() {
    bad(
        "unknown_signal",
        "rows = [\"u\"]\ncols = [\"h\", \"u\", \"alpha\", \"q\"]",
        "rows = [\"u\"]\ncols = [\"h\", \"u\", \"alfa\", \"q\"]",
        "\"alfa\"",
        "dependence[1].cols",
        "unknown state `alfa`; valid states here are: h, u, alpha",
    );
}

#[test]
fn undefined_name_in_expression() {
    bad(
        "undefined_name",
        "expr = \"X0*f*c1*tm\"",
        "expr = \"X0*f*c1*tn\"",
        "X0*f*c1*tn",
        "dependence[11].expr",
        "undefined name 'tn'",
    );
}

#[test]
fn expression_syntax_error() {
    bad(
        "syntax",
        "expr = \"X0*f*tm\"",
        "expr = \"X0*f*(tm\"",
        "X0*f*(tm",
        "dependence[4].expr",
        "unbalanced parenthesis",
    );
}

#[test]
fn matrix_of_the_wrong_size() {
    bad(
        "wrong_size",
        "  [ 0.0,         0.0,         0.0,         0.0,         1.0,         0.0,         0.0        ],",
        "  [ 0.0,         0.0,         0.0,         0.0,         1.0,         0.0 ],",
        "1.0,         0.0 ],",
        "plant.A[4]",
        "row 4 has 6 entries; expected 7",
    );
}

#[test]
fn non_finite_number() {
    bad(
        "nan",
        "[-2.4548e+00,   8.1106e-01,   7.0711e-01 ],",
        "[-2.4548e+00,   nan,   7.0711e-01 ],",
        "nan,",
        "plant.B[5][2]",
        "must be finite",
    );
}

#[test]
fn range_not_above_zero() {
    bad(
        "range_zero",
        "range = 0.10\ngroup = \"p1\"",
        "range = 0.0\ngroup = \"p1\"",
        "range = 0.0",
        "parameters[1].range",
        "strictly between 0 and 1",
    );
}

#[test]
fn range_not_below_one() {
    bad(
        "range_one",
        "range = 0.20\ngroup = \"p2\"",
        "range = 1.5\ngroup = \"p2\"",
        "range = 1.5",
        "parameters[6].range",
        "strictly between 0 and 1",
    );
}

#[test]
fn duplicate_parameter_name() {
    bad(
        "dup_param",
        "name = \"zeta\"",
        "name = \"omega\"",
        "name = \"omega\"\ndescription = \"in-vacuo elastic-mode damping",
        "parameters[3].name",
        "declared twice",
    );
}

#[test]
fn duplicate_signal_name() {
    bad(
        "dup_signal",
        "name = \"q_a\"",
        "name = \"q_f\"",
        "name = \"q_f\"\nunit = \"rad/s\"\nscale = 0.01745\n[[outputs]]\nname = \"P2\"",
        "outputs[3].name",
        "used twice",
    );
}

#[test]
fn missing_required_section() {
    let text = mach8_text();
    let start = text.find("[plant]").unwrap();
    let end = text.find("# Uncertain parameters").unwrap();
    let mut changed = text.clone();
    changed.replace_range(start..end, "");
    let path = scratch("missing_plant.toml", &changed);
    let out = check(&path);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!("{}:1:1:", path.display())),
        "{stderr}"
    );
    assert!(
        stderr.contains("missing required field or section `plant`"),
        "{stderr}"
    );
}

#[test]
fn residualized_state_does_not_exist() {
    bad(
        "rigid_unknown",
        "residualize = [\"eta\", \"eta_dot\"]",
        "residualize = [\"eta\", \"etadot\"]",
        "residualize = [",
        "rigid.residualize[2]",
        "unknown state `etadot`",
    );
}

#[test]
fn unknown_field_is_named() {
    bad(
        "typo",
        "multiplier = \"z\"",
        "multiplyer = \"z\"",
        "multiplyer",
        "parameters.multiplyer",
        "unknown field `multiplyer`",
    );
}

#[test]
fn expression_that_does_not_reproduce_the_nominal_model() {
    bad(
        "nominal_mismatch",
        "expr = \"(X0 + omega_bar^2)*f*tq - omega_bar^2*w^2\"",
        "expr = \"X0*f*tq - omega_bar^2*w^2\"",
        "expr = \"X0*f*tq - omega_bar^2*w^2\"",
        "dependence[6].expr",
        "must reproduce the nominal model",
    );
}

#[test]
fn cyclic_definitions() {
    bad(
        "cycle",
        "tm = \"(t1 + t2)/2\"",
        "tm = \"(t1 + t2)/2 + 0*tq2\"\ntq2 = \"tm\"",
        "tm = \"(t1",
        "definitions.tm",
        "cycle",
    );
}

#[test]
fn entry_given_by_two_rules() {
    bad(
        "two_rules",
        "rows = [\"alpha\"]\ncols = [\"h\", \"u\", \"alpha\"]",
        "rows = [\"alpha\"]\ncols = [\"h\", \"u\", \"alpha\", \"eta\"]",
        "rows = [\"u\", \"alpha\", \"q\"]\ncols = [\"eta\", \"eta_dot\"]",
        "dependence[4].rows",
        "already given by dependence[2]",
    );
}

#[test]
fn missing_file_is_an_input_error() {
    let out = check(Path::new("no/such/file.toml"));
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such/file.toml:1:1"));
}

/// Random deletions, duplications and byte flips of the Mach 8 file: validation returns
/// Ok or an InputError, never panics.
#[test]
fn no_panic_on_mutated_problem_files() {
    let text = mach8_text();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let alphabet = b"[]{}=\",.-+*/^()0123456789eE abcxXnaif\n#";
    for k in 0..400 {
        let mut bytes = text.as_bytes().to_vec();
        for _ in 0..rng.gen_range(1..6) {
            let i = rng.gen_range(0..bytes.len());
            match rng.gen_range(0..3) {
                0 => {
                    let j = (i + rng.gen_range(1..40)).min(bytes.len());
                    bytes.drain(i..j);
                }
                1 => bytes[i] = alphabet[rng.gen_range(0..alphabet.len())],
                _ => {
                    let j = (i + rng.gen_range(1..40)).min(bytes.len());
                    let piece = bytes[i..j].to_vec();
                    let at = rng.gen_range(0..bytes.len());
                    bytes.splice(at..at, piece);
                }
            }
        }
        let s = String::from_utf8_lossy(&bytes).into_owned();
        let r = std::panic::catch_unwind(|| {
            Problem::parse(Path::new("mutated.toml"), &s).map(|p| p.plant.jacobians().map(|_| ()))
        });
        assert!(r.is_ok(), "mutation {k} panicked");
    }
}

#[test]
fn controller_gain_of_the_wrong_size() {
    bad(
        "controller_size",
        "  [ 0.0,         0.0,         0.0,        0.0, -3.29280e-1, 0.0, 0.0, 0.0 ],",
        "  [ 0.0,         0.0,         0.0,        0.0, -3.29280e-1, 0.0, 0.0 ],",
        "-3.29280e-1, 0.0, 0.0 ],",
        "controller.K1[2]",
        "row 2 has 7 entries; expected 8 (inputs × outputs is 3×8)",
    );
}

#[test]
fn controller_gain_that_is_not_finite() {
    bad(
        "controller_nan",
        "K1 = [\n  [ -1.37735e0,",
        "K1 = [\n  [ inf,",
        "[ inf,",
        "controller.K1[1][1]",
        "must be finite",
    );
}

#[test]
fn check_prints_the_stable_closed_loop() {
    let out = check(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )));
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        s.contains(
            "nominal closed loop (u = −(K1 + K2) y): 0 unstable, spectral abscissa -0.10420"
        ),
        "{s}"
    );
}

#[test]
fn mu_points_out_of_range() {
    bad(
        "mu_points",
        "omega_points = 500\n",
        "omega_points = 500\nmu_points = 1\n",
        "mu_points = 1",
        "analysis.mu_points",
        "between 2 and 100000, got 1",
    );
}

#[test]
fn mu_points_sets_the_mu_grid_and_defaults_to_41() {
    let grid_line = |text: &str, name: &str| {
        let out = check(&scratch(name, text));
        assert_eq!(out.status.code(), Some(0));
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .find(|l| l.starts_with("analysis grid:"))
            .unwrap()
            .to_string()
    };
    let text = mach8_text();
    assert!(!text.contains("mu_points"));
    assert!(grid_line(&text, "mu_default.toml").contains("500 frequencies (41 for μ)"));
    let changed = text.replacen(
        "omega_points = 500\n",
        "omega_points = 500\nmu_points = 1000\n",
        1,
    );
    assert!(grid_line(&changed, "mu_1000.toml").contains("500 frequencies (1000 for μ)"));
}

#[test]
fn huge_plant_entry_is_located_not_a_model_error() {
    // found by tests/generated_input.rs: C(1,1) = 1e308 passed validation and overflowed in
    // the closed loop, reported as "matrix A holds a non-finite value" with no location
    bad(
        "huge_entry",
        "  [ 0.0,         0.0,         1.0,         0.0,  0.0,         1.7453e-02,  0.0        ],",
        "  [ 1e308,       0.0,         1.0,         0.0,  0.0,         1.7453e-02,  0.0        ],",
        "[ 1e308,",
        "plant.C[1][1]",
        "too large: matrix entries must lie within ±1e100",
    );
}
