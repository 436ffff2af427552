//! Bad input for the exact LFT, through the real binary: a non-integer or variable
//! exponent, a denominator that vanishes inside the box (in a rule or in a definition),
//! and a bad `[analysis] lft` value each exit with code 2 and a message naming the file,
//! line, field and what would be valid; `lft = "first_order"` accepts what the exact LFT
//! cannot represent.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn mach8_text() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    ))
    .unwrap()
}

fn scratch(name: &str, text: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("exact_lft_input");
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

fn run(cmd: &str, path: &Path) -> std::process::Output {
    let out = std::env::temp_dir().join("hsv_exact_lft_input_out");
    Command::cargo_bin("hsv-synth")
        .unwrap()
        .args([cmd, path.to_str().unwrap(), "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap()
}

fn changed(edits: &[(&str, &str)]) -> String {
    let mut text = mach8_text();
    for (from, to) in edits {
        assert!(text.contains(from), "{from:?} not in mach8_flex.toml");
        text = text.replacen(from, to, 1);
    }
    text
}

/// Applies `edits`, runs `cmd`, expects exit 2 at the line of `at` with `field` and
/// `phrase` in the message.
fn bad(cmd: &str, case: &str, edits: &[(&str, &str)], at: &str, field: &str, phrase: &str) {
    let text = changed(edits);
    let path = scratch(&format!("{case}.toml"), &text);
    let out = if cmd == "check" {
        Command::cargo_bin("hsv-synth")
            .unwrap()
            .args(["check", path.to_str().unwrap()])
            .output()
            .unwrap()
    } else {
        run(cmd, &path)
    };
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{case}: exit code; stderr:\n{stderr}"
    );
    let loc = format!("{}:{}:", path.display(), line_of(&text, at));
    assert!(
        stderr.contains(&loc),
        "{case}: expected {loc} in:\n{stderr}"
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
fn non_integer_exponent_is_located() {
    bad(
        "check",
        "powf",
        &[(r#"expr = "X0*t1""#, r#"expr = "X0*t1^0.5""#)],
        r#"expr = "X0*t1^0.5""#,
        "dependence[14].expr",
        "is not an integer",
    );
}

#[test]
fn non_integer_exponent_stops_analyze_too() {
    bad(
        "analyze",
        "powf_analyze",
        &[(r#"expr = "X0*t1""#, r#"expr = "X0*t1^0.5""#)],
        r#"expr = "X0*t1^0.5""#,
        "dependence[14].expr",
        "lft = \"first_order\"",
    );
}

#[test]
fn variable_exponent_is_located() {
    bad(
        "check",
        "pow_var",
        &[(r#"expr = "X0*t1""#, r#"expr = "X0*t1^w""#)],
        r#"expr = "X0*t1^w""#,
        "dependence[14].expr",
        "depends on the parameters",
    );
}

#[test]
fn denominator_vanishing_in_the_box_is_located() {
    // (f − 1.05) is −0.05 at nominal and 0 at δ = 0.05, inside ±10 %
    bad(
        "check",
        "vanishing",
        &[(
            r#"expr = "X0*f*c1""#,
            r#"expr = "X0*f*c1*(-0.05)/(f - 1.05)""#,
        )],
        r#"expr = "X0*f*c1*(-0.05)/(f - 1.05)""#,
        "dependence[8].expr",
        "denominator",
    );
}

#[test]
fn an_error_inside_a_definition_points_at_the_definition() {
    bad(
        "check",
        "in_definition",
        &[(r#"tm = "(t1 + t2)/2""#, r#"tm = "((t1 + t2)/2)^1.5""#)],
        r#"tm = "((t1 + t2)/2)^1.5""#,
        "definitions.tm",
        "in definition 'tm'",
    );
}

#[test]
fn unknown_lft_value_is_located() {
    bad(
        "check",
        "lft_value",
        &[(
            "control_power_uncertainty = 0.2\n",
            "control_power_uncertainty = 0.2\nlft = \"exactly\"\n",
        )],
        "lft = \"exactly\"",
        "analysis.lft",
        "\"first_order\"",
    );
}

#[test]
fn lft_of_the_wrong_type_is_located() {
    bad(
        "check",
        "lft_type",
        &[(
            "control_power_uncertainty = 0.2\n",
            "control_power_uncertainty = 0.2\nlft = 1\n",
        )],
        "lft = 1",
        "lft",
        "string",
    );
}

#[test]
fn first_order_accepts_what_the_exact_lft_cannot_represent() {
    let text = changed(&[
        (r#"expr = "X0*t1""#, r#"expr = "X0*t1^0.5""#),
        (
            "control_power_uncertainty = 0.2\n",
            "control_power_uncertainty = 0.2\nlft = \"first_order\"\n",
        ),
    ]);
    let path = scratch("first_order_ok.toml", &text);
    let out = Command::cargo_bin("hsv-synth")
        .unwrap()
        .args(["check", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
