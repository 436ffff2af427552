//! The `[design]` section of problem files: the Mach 8 structures as validated data, and
//! bad input, both through the real binary (`hsv-synth check`, exit code 2 with
//! `file:line:`, the field and what would be valid) and through `Problem::parse`; random
//! damage to the section never panics.

use assert_cmd::Command;
use hsv_synth::problem::design::{DesignSpec, ElementKindSpec, LoopKind, ParamSpec};
use hsv_synth::problem::{InputError, Problem};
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
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("design_input");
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

/// The Mach 8 file with the first `from` (which must occur) replaced by `to`.
fn changed(case: &str, from: &str, to: &str) -> String {
    let text = mach8_text();
    assert!(
        text.contains(from),
        "{case}: {from:?} not in mach8_flex.toml"
    );
    text.replacen(from, to, 1)
}

/// Replaces `from` by `to` in the Mach 8 file, runs `check`, and expects exit code 2 with
/// `file:line:` at the line holding `at` (in the changed text), the field name and a
/// phrase of the message.
fn bad(case: &str, from: &str, to: &str, at: &str, field: &str, phrase: &str) {
    bad_text(case, &changed(case, from, to), at, field, phrase);
}

fn bad_text(case: &str, changed: &str, at: &str, field: &str, phrase: &str) {
    let path = scratch(&format!("{case}.toml"), changed);
    let out = check(&path);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{case}: exit code; stderr:\n{stderr}"
    );
    let line = line_of(changed, at);
    let loc = format!("{}:{line}:", path.display());
    assert!(
        stderr.contains(&loc),
        "{case}: expected location {loc} in:\n{stderr}"
    );
    assert!(
        stderr.contains(&format!(" {field}: ")),
        "{case}: expected field {field:?} in:\n{stderr}"
    );
    assert!(
        stderr.contains(phrase),
        "{case}: expected {phrase:?} in:\n{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{case}: panicked:\n{stderr}");
}

fn parse(text: &str) -> Result<Problem, InputError> {
    Problem::parse(Path::new("design.toml"), text)
}

/// As [`bad`], through `Problem::parse`: the error's line, its exact field, and a phrase.
fn bad_parse(case: &str, from: &str, to: &str, at: &str, field: &str, phrase: &str) {
    bad_parse_text(case, &changed(case, from, to), at, field, phrase);
}

fn bad_parse_text(case: &str, changed: &str, at: &str, field: &str, phrase: &str) {
    let e = match parse(changed) {
        Ok(_) => panic!("{case}: parsed without error"),
        Err(e) => e,
    };
    assert_eq!(e.line, line_of(changed, at), "{case}: line of {e}");
    assert_eq!(e.field, field, "{case}: field of {e}");
    assert!(
        e.message.contains(phrase),
        "{case}: expected {phrase:?} in {e}"
    );
}

fn mach8() -> Problem {
    parse(&mach8_text()).unwrap()
}

fn design(p: &Problem) -> &DesignSpec {
    p.design
        .as_ref()
        .expect("the Mach 8 file has a [design] section")
}

fn output(p: &Problem, name: &str) -> usize {
    p.outputs.iter().position(|s| s.name == name).unwrap()
}

fn input(p: &Problem, name: &str) -> usize {
    p.inputs.iter().position(|s| s.name == name).unwrap()
}

fn gains(kind: &ElementKindSpec) -> &[ParamSpec] {
    match kind {
        ElementKindSpec::Gain { gain }
        | ElementKindSpec::LeadLag { gain, .. }
        | ElementKindSpec::RollOff { gain, .. }
        | ElementKindSpec::SecondOrder { gain, .. } => gain,
        other => panic!("{} has no gain vector", other.as_str()),
    }
}

fn bounded(initial: f64, lower: f64, upper: f64) -> ParamSpec {
    ParamSpec {
        initial,
        lower,
        upper,
        fixed: false,
    }
}

// ---------------------------------------------------------------------------------------
// The Mach 8 structures

#[test]
fn mach8_design_settings_and_structures() {
    let p = mach8();
    let d = design(&p);
    assert_eq!(d.settings.default_structure, "classical");
    assert_eq!(d.settings.stabilization_margin_rad_s, 0.01);
    assert_eq!(d.settings.random_starts, 20);
    assert_eq!(d.measured, (0..8).collect::<Vec<_>>());
    let names: Vec<&str> = d.structures.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["classical", "full", "notched"]);
    assert_eq!(d.default_structure().name, "classical");
    assert!(d.performance.is_none());
    let text = mach8_text();
    assert_eq!(d.structures[0].line, line_of(&text, "name = \"classical\""));
    assert_eq!(d.structures[2].line, line_of(&text, "name = \"notched\""));
    assert_eq!(
        d.structures[0].elements[0].line,
        line_of(&text, "name = \"pitch\"")
    );
    assert!(!d.structures[0].description.is_empty());
}

#[test]
fn mach8_classical_structure() {
    let p = mach8();
    let s = design(&p).structure("classical").unwrap();
    let e = &s.elements;
    assert_eq!(e.len(), 4);
    let names: Vec<&str> = e.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, ["pitch", "inlet", "mach_hold", "alpha_track"]);
    let kinds: Vec<&str> = e.iter().map(|e| e.kind.as_str()).collect();
    assert_eq!(kinds, ["gain", "gain", "pi", "pi"]);
    let loops: Vec<LoopKind> = e.iter().map(|e| e.loop_kind).collect();
    use LoopKind::{Feedback, Tracking};
    assert_eq!(loops, [Feedback, Feedback, Tracking, Tracking]);
    let o = |n| output(&p, n);
    assert_eq!(e[0].inputs, [o("alpha_m"), o("q_f"), o("q_a"), o("n_z")]);
    assert_eq!(e[0].inputs, [0, 1, 2, 7]);
    assert_eq!(e[0].outputs, [input(&p, "delta_pitch")]);
    assert_eq!(e[1].inputs, [3]);
    assert_eq!(e[1].outputs, [input(&p, "A_d")]);
    assert_eq!(e[2].inputs, [4]);
    assert_eq!(e[2].outputs, [input(&p, "mdot_f")]);
    assert_eq!(e[3].inputs, [0]);
    assert_eq!(e[3].outputs, [0]);

    let counts: Vec<usize> = e.iter().map(|e| e.kind.n_parameters()).collect();
    assert_eq!(counts, [4, 1, 2, 2]);
    assert_eq!(s.n_parameters(), 9);
    assert_eq!(s.n_tunable(), 9);
    assert_eq!(s.tracked_outputs(), [0, 4]);

    // pitch: the [controller]'s first row on α, q_f, q_a; ±20; n_z within ±0.15
    let k1 = &p.controller.as_ref().unwrap().K1;
    let g = gains(&e[0].kind);
    for (j, col) in [0, 1, 2].into_iter().enumerate() {
        assert_eq!(g[j], bounded(k1[(0, col)], -20.0, 20.0));
    }
    assert_eq!(g[0].initial, -1.37735);
    assert_eq!(g[3], bounded(0.0, -0.15, 0.15));
    // the n_z bound keeps 1 + k·D(n_z, δ_pitch)·1.1·1.2 away from 0
    let d_nz = p.plant.nominal().d()[(7, 0)];
    assert!(0.15 * d_nz.abs() * 1.1 * 1.2 < 1.0);
    assert!(0.21 * d_nz.abs() * 1.1 * 1.2 < 1.0 && 0.22 * d_nz.abs() * 1.32 > 1.0);
    // inlet: ±0.08, |D(P2, A_d)|·1.32·0.08 < 1
    assert_eq!(gains(&e[1].kind), [bounded(0.0, -0.08, 0.08)]);
    assert!(0.08 * p.plant.nominal().d()[(3, 1)].abs() * 1.32 < 1.0);
    // mach_hold: kp from the [controller]'s M → fuel gain, ±50
    match &e[2].kind {
        ElementKindSpec::Pi { kp, ki } => {
            assert_eq!(kp, &[bounded(0.400768, -50.0, 50.0)]);
            assert_eq!(kp[0].initial, k1[(2, 4)]);
            assert_eq!(ki, &[bounded(0.0, -50.0, 50.0)]);
        }
        other => panic!("mach_hold is {}", other.as_str()),
    }
    match &e[3].kind {
        ElementKindSpec::Pi { kp, ki } => {
            assert_eq!(kp, &[bounded(0.0, -20.0, 20.0)]);
            assert_eq!(ki, &[bounded(0.0, -20.0, 20.0)]);
        }
        other => panic!("alpha_track is {}", other.as_str()),
    }
}

#[test]
fn mach8_full_structure_bounds_follow_the_row_sum_rule() {
    let p = mach8();
    let s = design(&p).structure("full").unwrap();
    assert_eq!(s.elements.len(), 3);
    assert_eq!(s.n_parameters(), 24);
    assert!(s.tracked_outputs().is_empty());
    let k1 = &p.controller.as_ref().unwrap().K1;
    let d = p.plant.nominal().d();
    for (i, e) in s.elements.iter().enumerate() {
        assert_eq!(e.loop_kind, LoopKind::Feedback);
        assert_eq!(e.inputs, (0..8).collect::<Vec<_>>());
        assert_eq!(e.outputs, [i]);
        let g = gains(&e.kind);
        assert_eq!(g.len(), 8);
        for (j, gj) in g.iter().enumerate() {
            assert_eq!(gj.initial, k1[(i, j)], "K1({i}, {j})");
            assert!(!gj.fixed);
            assert_eq!(gj.lower, -gj.upper);
            let row_sum: f64 = (0..3).map(|l| d[(j, l)].abs()).sum();
            if row_sum == 0.0 {
                assert_eq!(gj.upper, 100.0, "column {j}");
            } else {
                // 0.9/(4·1.32·Σ|D_jl|), rounded down to 3 significant digits
                let exact = 0.9 / (4.0 * 1.32 * row_sum);
                assert!(
                    gj.upper <= exact && gj.upper > 0.99 * exact,
                    "column {j}: {}",
                    gj.upper
                );
            }
        }
    }
    let upper: Vec<f64> = gains(&s.elements[0].kind).iter().map(|g| g.upper).collect();
    assert_eq!(
        upper,
        [100.0, 100.0, 100.0, 0.0235, 100.0, 1.50e-6, 0.0176, 0.0206]
    );
    // with every feedthrough column at its bound, each row of K D(δ) sums below 0.9
    let worst: f64 = [3, 5, 6, 7]
        .iter()
        .map(|&j| upper[j] * 1.32 * (0..3).map(|l| d[(j, l)].abs()).sum::<f64>())
        .sum();
    assert!(worst < 0.9, "{worst}");
}

#[test]
fn mach8_notched_structure() {
    let p = mach8();
    let s = design(&p).structure("notched").unwrap();
    let kinds: Vec<&str> = s.elements.iter().map(|e| e.kind.as_str()).collect();
    assert_eq!(kinds, ["second_order", "roll_off", "pi", "pi"]);
    assert_eq!(s.n_parameters(), 7 + 2 + 2 + 2);
    assert_eq!(s.tracked_outputs(), [0, 4]);
    let classical = design(&p).structure("classical").unwrap();
    assert_eq!(
        gains(&s.elements[0].kind),
        gains(&classical.elements[0].kind)
    );
    match &s.elements[0].kind {
        ElementKindSpec::SecondOrder {
            omega_n_rad_s,
            zeta_zero,
            zeta_pole,
            ..
        } => {
            assert_eq!(*omega_n_rad_s, bounded(18.0, 12.0, 25.0));
            assert_eq!(*zeta_zero, bounded(0.05, 0.0, 1.0));
            assert_eq!(*zeta_pole, bounded(0.5, 0.05, 2.0));
        }
        other => panic!("notched pitch is {}", other.as_str()),
    }
    match &s.elements[1].kind {
        ElementKindSpec::RollOff { gain, pole_rad_s } => {
            assert_eq!(gain, &[bounded(0.0, -0.08, 0.08)]);
            assert_eq!(*pole_rad_s, bounded(20.0, 1.0, 200.0));
        }
        other => panic!("notched inlet is {}", other.as_str()),
    }
}

#[test]
fn the_binary_accepts_the_mach8_design() {
    let out = check(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )));
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The Mach 8 file up to (not including) its [design] section.
fn without_design() -> String {
    let text = mach8_text();
    let at = text.find("\n[design]").unwrap();
    let start = text[..at].rfind("# -----").unwrap();
    text[..start].to_string()
}

#[test]
fn defaults_of_a_minimal_design() {
    let text = without_design()
        + r#"
[[design.structures]]
name = "small"
[[design.structures.elements]]
name = "k"
loop = "K1"
inputs = ["alpha_m", "q_f"]
output = "delta_pitch"
kind = "lead_lag"
gain = [1.0, 2]
zero_rad_s = 3.0
pole_rad_s = { initial = 30.0, upper = 100.0, fixed = true }
[[design.structures.elements]]
name = "j"
loop = "K2"
inputs = ["M"]
output = "mdot_f"
kind = "pi"
kp = { lower = -1.0, fixed = [true] }
ki = { upper = [5.0] }
"#;
    let p = parse(&text).unwrap();
    let d = design(&p);
    assert_eq!(d.settings.default_structure, "small");
    assert_eq!(d.settings.stabilization_margin_rad_s, 0.01);
    assert_eq!(d.settings.random_starts, 20);
    assert_eq!(d.measured.len(), 8);
    let s = &d.structures[0];
    assert_eq!(s.description, "");
    match &s.elements[0].kind {
        ElementKindSpec::LeadLag {
            gain,
            zero_rad_s,
            pole_rad_s,
        } => {
            assert_eq!(gain, &[ParamSpec::free(1.0), ParamSpec::free(2.0)]);
            assert_eq!(*zero_rad_s, bounded(3.0, 0.0, f64::INFINITY));
            assert_eq!(
                *pole_rad_s,
                ParamSpec {
                    initial: 30.0,
                    lower: 0.0,
                    upper: 100.0,
                    fixed: true
                }
            );
        }
        other => panic!("{}", other.as_str()),
    }
    match &s.elements[1].kind {
        ElementKindSpec::Pi { kp, ki } => {
            assert_eq!(
                kp,
                &[ParamSpec {
                    initial: 0.0,
                    lower: -1.0,
                    upper: f64::INFINITY,
                    fixed: true
                }]
            );
            assert_eq!(ki, &[bounded(0.0, f64::NEG_INFINITY, 5.0)]);
        }
        other => panic!("{}", other.as_str()),
    }
    assert_eq!(s.n_parameters(), 6);
    assert_eq!(s.n_tunable(), 4);
    assert_eq!(s.tracked_outputs(), [4]);
}

/// A state-space element: two states, reading α_m and q_f, driving δ_pitch.
const STATE_SPACE: &str = r#"
[[design.structures]]
name = "dynamic"
[[design.structures.elements]]
name = "ss"
loop = "K1"
inputs = ["alpha_m", "q_f"]
outputs = ["delta_pitch"]
kind = "state_space"
order = 2
A = { initial = [[-1.0, 0.5], [0.0, -2.0]] }
B = { initial = [[1.0, 0.0], [0.0, 1.0]], pattern = [[1, 0], [0, 1]] }
C = { initial = [[0.1, 0.2]] }
D = { initial = [[0.0, 0.0]], fixed = true }
"#;

fn with_state_space(from: &str, to: &str) -> String {
    assert!(STATE_SPACE.contains(from), "{from:?}");
    mach8_text() + &STATE_SPACE.replacen(from, to, 1)
}

#[test]
fn state_space_element() {
    let p = parse(&with_state_space("", "")).unwrap();
    let s = design(&p).structure("dynamic").unwrap();
    let e = &s.elements[0];
    assert_eq!(e.outputs, [0]);
    assert_eq!(e.inputs, [0, 1]);
    match &e.kind {
        ElementKindSpec::StateSpace { order, A, B, C, D } => {
            assert_eq!(*order, 2);
            assert_eq!(A.initial[(0, 1)], 0.5);
            assert_eq!(A.pattern, [[true, true], [true, true]]);
            assert_eq!(B.pattern, [[true, false], [false, true]]);
            assert_eq!(C.initial[(0, 1)], 0.2);
            assert!(D.fixed && !C.fixed);
        }
        other => panic!("{}", other.as_str()),
    }
    // A: 4, B: 2 free by pattern, C: 2, D: 2 (fixed)
    assert_eq!(s.n_parameters(), 10);
    assert_eq!(s.n_tunable(), 8);

    // D left out: zeros, tunable
    let p = parse(&with_state_space(
        "D = { initial = [[0.0, 0.0]], fixed = true }\n",
        "",
    ))
    .unwrap();
    match &design(&p).structure("dynamic").unwrap().elements[0].kind {
        ElementKindSpec::StateSpace { D, .. } => {
            assert_eq!((D.initial.nrows(), D.initial.ncols()), (1, 2));
            assert_eq!(D.initial[(0, 0)], 0.0);
            assert!(!D.fixed && D.pattern == [[true, true]]);
        }
        other => panic!("{}", other.as_str()),
    }
}

#[test]
fn performance_weights() {
    let text = mach8_text()
        + r#"
[design.performance]
tracking_error = [ { output = "M", m = 2.0, a = 0.001, omega_b_rad_s = 0.1 }, { output = "alpha_m", m = 2, a = 0.01, omega_b_rad_s = 1 } ]
control = [ { input = "mdot_f", m = 0.1, a = 10.0, omega_b_rad_s = 10.0 } ]
"#;
    let p = parse(&text).unwrap();
    let w = design(&p).performance.as_ref().unwrap();
    assert_eq!(w.tracking_error.len(), 2);
    assert_eq!(w.tracking_error[0].signal, 4);
    assert_eq!(w.tracking_error[0].m, 2.0);
    assert_eq!(w.tracking_error[0].a, 0.001);
    assert_eq!(w.tracking_error[0].omega_b_rad_s, 0.1);
    assert_eq!(w.tracking_error[1].signal, 0);
    assert_eq!(w.control.len(), 1);
    assert_eq!(w.control[0].signal, 2);
}

// ---------------------------------------------------------------------------------------
// Bad input through the real binary

#[test]
fn unknown_output_name() {
    bad(
        "unknown_output",
        "inputs = [\"alpha_m\", \"q_f\", \"q_a\", \"n_z\"]",
        "inputs = [\"alpha_m\", \"q_f\", \"q_a\", \"nz\"]",
        "\"nz\"]",
        "design.structures[1].elements[1].inputs[4]",
        "unknown plant output `nz`; valid plant outputs are: alpha_m, q_f, q_a, P2, M, Th_eng, n_x, n_z",
    );
}

#[test]
fn unknown_input_name() {
    bad(
        "unknown_input",
        "output = \"A_d\"",
        "output = \"A_dd\"",
        "output = \"A_dd\"",
        "design.structures[1].elements[2].output",
        "unknown plant input `A_dd`; valid plant inputs are: delta_pitch, A_d, mdot_f",
    );
}

#[test]
fn element_reads_an_output_that_is_not_measured() {
    bad(
        "not_measured",
        "measured = [\"alpha_m\", \"q_f\", \"q_a\", \"P2\", ",
        "measured = [\"alpha_m\", \"q_f\", \"q_a\", ",
        "inputs = [\"P2\"]",
        "design.structures[1].elements[2].inputs[1]",
        "`P2` is not measured",
    );
}

#[test]
fn unknown_kind() {
    bad(
        "unknown_kind",
        "kind = \"pi\"",
        "kind = \"pid\"",
        "kind = \"pid\"",
        "design.structures[1].elements[3].kind",
        "unknown kind \"pid\"; valid kinds are: \"gain\", \"pi\", \"lead_lag\", \"roll_off\", \"second_order\", \"state_space\"",
    );
}

#[test]
fn required_field_missing() {
    bad(
        "missing_ki",
        "ki = { initial = [0.0], lower = -50.0, upper = 50.0 }\n",
        "",
        "kind = \"pi\"",
        "design.structures[1].elements[3].ki",
        "a pi element needs `ki`",
    );
}

#[test]
fn field_that_does_not_belong_to_the_kind() {
    bad(
        "foreign_field",
        "gain = { initial = [0.0], lower = -0.08, upper = 0.08 }\n",
        "gain = { initial = [0.0], lower = -0.08, upper = 0.08 }\npole_rad_s = 5.0\n",
        "pole_rad_s = 5.0",
        "design.structures[1].elements[2].pole_rad_s",
        "`pole_rad_s` does not belong to a gain element, whose parameters are: gain",
    );
}

#[test]
fn unknown_field() {
    bad(
        "unknown_field",
        "kind = \"gain\"\ngain = {",
        "kind = \"gain\"\ngains = {",
        "gains = {",
        "design.structures[1].elements[1].gains",
        "unknown field `gains`",
    );
}

#[test]
fn vector_of_the_wrong_length() {
    bad(
        "vector_length",
        "[-1.37735, -0.136831, -0.524700, 0.0]",
        "[-1.37735, -0.136831, -0.524700]",
        "[-1.37735, -0.136831, -0.524700]",
        "design.structures[1].elements[1].gain.initial",
        "3 entries given, but the element has 4 inputs (alpha_m, q_f, q_a, n_z)",
    );
}

#[test]
fn nan_initial_value() {
    bad(
        "nan",
        "kp = { initial = [0.400768]",
        "kp = { initial = [nan]",
        "kp = { initial = [nan]",
        "design.structures[1].elements[3].kp.initial[1]",
        "NaN is not a valid value",
    );
}

#[test]
fn pole_not_in_the_left_half_plane() {
    bad(
        "pole_negative",
        "pole_rad_s = { initial = 20.0",
        "pole_rad_s = { initial = -20.0",
        "pole_rad_s = { initial = -20.0",
        "design.structures[3].elements[2].pole_rad_s.initial",
        "the element's pole would not be in the open left half-plane",
    );
}

#[test]
fn state_space_with_an_unstable_initial_a() {
    bad_text(
        "unstable_a",
        &with_state_space("[[-1.0, 0.5], [0.0, -2.0]]", "[[1.0, 0.5], [0.0, -2.0]]"),
        "A = { initial = [[1.0",
        "design.structures[4].elements[1].A.initial",
        "an element whose initial pole is unstable",
    );
}

#[test]
fn structure_with_nothing_to_tune() {
    let text = mach8_text()
        + "\n[[design.structures]]\nname = \"frozen\"\n[[design.structures.elements]]\nname = \"k\"\nloop = \"K1\"\ninputs = [\"alpha_m\"]\noutput = \"delta_pitch\"\nkind = \"gain\"\ngain = { initial = [1.0], fixed = true }\n";
    bad_text(
        "frozen",
        &text,
        "name = \"frozen\"",
        "design.structures[4].name",
        "structure `frozen` has no tunable parameter",
    );
}

#[test]
fn duplicate_element_name() {
    bad(
        "duplicate_element",
        "name = \"inlet\"",
        "name = \"pitch\"",
        "name = \"pitch\"\nloop = \"K1\"\ninputs = [\"P2\"]",
        "design.structures[1].elements[2].name",
        "element `pitch` is defined twice in structure `classical`",
    );
}

#[test]
fn default_structure_that_does_not_exist() {
    bad(
        "default_structure",
        "default_structure = \"classical\"",
        "default_structure = \"classic\"",
        "default_structure = \"classic\"",
        "design.default_structure",
        "default_structure `classic` names no structure; the file defines: classical, full, notched",
    );
}

// ---------------------------------------------------------------------------------------
// Bad input through Problem::parse

#[test]
fn input_listed_twice() {
    bad_parse(
        "input_twice",
        "inputs = [\"alpha_m\", \"q_f\", \"q_a\", \"n_z\"]",
        "inputs = [\"alpha_m\", \"q_f\", \"q_a\", \"q_f\"]",
        "\"q_a\", \"q_f\"]",
        "design.structures[1].elements[1].inputs[4]",
        "plant output `q_f` is listed twice",
    );
}

#[test]
fn tracked_output_that_is_not_measured() {
    bad_parse(
        "tracked_not_measured",
        "\"P2\", \"M\", \"Th_eng\"",
        "\"P2\", \"Th_eng\"",
        "inputs = [\"M\"]",
        "design.structures[1].elements[3].inputs[1]",
        "`M` is a tracked output that is not measured",
    );
}

#[test]
fn unknown_loop() {
    bad_parse(
        "unknown_loop",
        "loop = \"K2\"\ninputs = [\"M\"]",
        "loop = \"K3\"\ninputs = [\"M\"]",
        "loop = \"K3\"",
        "design.structures[1].elements[3].loop",
        "loop must be \"K1\" (feedback of measured outputs, u = −K1 y) or \"K2\"",
    );
}

#[test]
fn missing_kind_loop_inputs_output_and_name() {
    let pitch = "name = \"pitch\"\nloop = \"K1\"\ninputs = [\"alpha_m\", \"q_f\", \"q_a\", \"n_z\"]\noutput = \"delta_pitch\"\nkind = \"gain\"\n";
    let cases = [
        ("kind = \"gain\"\n", "kind", "an element needs a `kind`"),
        (
            "loop = \"K1\"\n",
            "loop",
            "an element needs `loop = \"K1\"`",
        ),
        (
            "output = \"delta_pitch\"\n",
            "output",
            "a gain element needs `output = \"...\"`",
        ),
        (
            "inputs = [\"alpha_m\", \"q_f\", \"q_a\", \"n_z\"]\n",
            "inputs",
            "an element needs `inputs = [..]`",
        ),
    ];
    for (cut, field, phrase) in cases {
        let to = pitch.replacen(cut, "", 1);
        let at = if field == "output" {
            "kind = \"gain\""
        } else {
            "name = \"pitch\""
        };
        bad_parse(
            &format!("missing_{field}"),
            pitch,
            &to,
            at,
            &format!("design.structures[1].elements[1].{field}"),
            phrase,
        );
    }
    bad_parse(
        "missing_name",
        pitch,
        &pitch.replacen("name = \"pitch\"\n", "", 1),
        "[[design.structures.elements]]",
        "design.structures[1].elements[1].name",
        "an element needs a `name`",
    );
}

#[test]
fn lead_lag_without_its_pole() {
    bad_parse(
        "lead_lag_pole",
        "kind = \"roll_off\"\ngain = { initial = [0.0], lower = -0.08, upper = 0.08 }\npole_rad_s",
        "kind = \"lead_lag\"\ngain = { initial = [0.0], lower = -0.08, upper = 0.08 }\nzero_rad_s",
        "kind = \"lead_lag\"",
        "design.structures[3].elements[2].pole_rad_s",
        "a lead_lag element needs `pole_rad_s`",
    );
}

#[test]
fn bounds_not_in_order() {
    bad_parse(
        "bounds_order",
        "gain = { initial = [0.0], lower = -0.08, upper = 0.08 }",
        "gain = { initial = [0.0], lower = 0.08, upper = -0.08 }",
        "lower = 0.08, upper = -0.08",
        "design.structures[1].elements[2].gain.lower",
        "the lower bound 0.08 is not below the upper bound -0.08",
    );
}

#[test]
fn bound_array_of_the_wrong_length() {
    bad_parse(
        "bound_length",
        "lower = [-20.0, -20.0, -20.0, -0.15]",
        "lower = [-20.0, -20.0, -0.15]",
        "lower = [-20.0, -20.0, -0.15]",
        "design.structures[1].elements[1].gain.lower",
        "3 entries given, but the element has 4 inputs",
    );
}

#[test]
fn initial_value_outside_the_bounds() {
    bad_parse(
        "initial_outside",
        "-0.524700, 0.0], lower",
        "-0.524700, 0.3], lower",
        "-0.524700, 0.3], lower",
        "design.structures[1].elements[1].gain.initial[4]",
        "gain for input `n_z`: the initial value 0.3 is outside the bounds [-0.15, 0.15]",
    );
    // a defaulted initial value (0) outside the bounds
    bad_parse(
        "default_initial_outside",
        "ki = { initial = [0.0], lower = -50.0, upper = 50.0 }",
        "ki = { lower = 1.0, upper = 50.0 }",
        "ki = { lower = 1.0",
        "design.structures[1].elements[3].ki.initial",
        "no `initial` given, so it starts at 0",
    );
}

#[test]
fn negative_lower_bound_of_a_positive_parameter() {
    bad_parse(
        "lower_negative",
        "omega_n_rad_s = { initial = 18.0, lower = 12.0",
        "omega_n_rad_s = { initial = 18.0, lower = -1.0",
        "lower = -1.0",
        "design.structures[3].elements[1].omega_n_rad_s.lower",
        "the lower bound must be ≥ 0",
    );
}

#[test]
fn scalar_parameter_without_an_initial_value() {
    bad_parse(
        "no_initial",
        "pole_rad_s = { initial = 20.0, lower = 1.0, upper = 200.0 }",
        "pole_rad_s = { lower = 1.0, upper = 200.0 }",
        "pole_rad_s = { lower",
        "design.structures[3].elements[2].pole_rad_s.initial",
        "`pole_rad_s` needs an initial value",
    );
}

#[test]
fn state_space_errors() {
    let s = "design.structures[4].elements[1]";
    let cases: [(&str, &str, &str, &str, &str, &str); 8] = [
        (
            "order",
            "order = 2",
            "order = 0",
            "order = 0",
            "order",
            "an integer between 1 and 1000, got 0",
        ),
        (
            "a_shape",
            "[[-1.0, 0.5], [0.0, -2.0]]",
            "[[-1.0, 0.5], [0.0, -2.0], [0.0, 0.0]]",
            "A = {",
            "A.initial",
            "expected 2 rows (order × order is 2×2), found 3",
        ),
        (
            "c_shape",
            "C = { initial = [[0.1, 0.2]] }",
            "C = { initial = [[0.1]] }",
            "C = {",
            "C.initial[1]",
            "row 1 has 1 entries; expected 2",
        ),
        (
            "pattern_shape",
            "pattern = [[1, 0], [0, 1]]",
            "pattern = [[1, 0]]",
            "pattern = [[1, 0]]",
            "B.pattern",
            "expected 2 rows",
        ),
        (
            "pattern_value",
            "pattern = [[1, 0], [0, 1]]",
            "pattern = [[1, 0], [0, 2]]",
            "pattern = [[1, 0], [0, 2]]",
            "B.pattern[2][2]",
            "pattern entries are 1 (tunable) or 0 (held at zero), got 2",
        ),
        (
            "pattern_nonzero",
            "B = { initial = [[1.0, 0.0]",
            "B = { initial = [[1.0, 0.3]",
            "B = {",
            "B.initial[1][2]",
            "pattern[1][2] = 0 holds it at zero",
        ),
        (
            "pattern_on_a",
            "A = { initial = [[-1.0, 0.5], [0.0, -2.0]] }",
            "A = { initial = [[-1.0, 0.5], [0.0, -2.0]], pattern = [[1, 1], [0, 1]] }",
            "A = {",
            "A.pattern",
            "`pattern` is not allowed on A",
        ),
        (
            "output_not_outputs",
            "outputs = [\"delta_pitch\"]",
            "output = \"delta_pitch\"",
            "output = \"delta_pitch\"\nkind = \"state_space\"",
            "output",
            "write `outputs = [\"...\"]`, not `output`",
        ),
    ];
    for (case, from, to, at, field, phrase) in cases {
        bad_parse_text(
            case,
            &with_state_space(from, to),
            at,
            &format!("{s}.{field}"),
            phrase,
        );
    }
    // `outputs` on an element that is not state_space
    bad_parse(
        "outputs_on_gain",
        "output = \"A_d\"",
        "outputs = [\"A_d\"]",
        "outputs = [\"A_d\"]",
        "design.structures[1].elements[2].outputs",
        "only a state_space element drives several plant inputs",
    );
    // a missing matrix
    bad_parse_text(
        "missing_c",
        &with_state_space("C = { initial = [[0.1, 0.2]] }\n", ""),
        "kind = \"state_space\"",
        &format!("{s}.C"),
        "a state_space element needs `C = { initial = [[..]] }` (outputs × order = 1×2)",
    );
}

#[test]
fn structure_without_elements() {
    let text = mach8_text() + "\n[[design.structures]]\nname = \"empty\"\n";
    bad_parse_text(
        "no_elements",
        &text,
        "name = \"empty\"",
        "design.structures[4].elements",
        "structure `empty` has no elements",
    );
}

#[test]
fn duplicate_structure_name() {
    bad_parse(
        "duplicate_structure",
        "name = \"notched\"",
        "name = \"full\"",
        "name = \"full\"\ndescription = \"classical with",
        "design.structures[3].name",
        "structure `full` is defined twice (first at line",
    );
}

#[test]
fn design_without_structures() {
    let text = mach8_text();
    let cut = &text[..text.find("[[design.structures]]").unwrap()];
    bad_parse_text(
        "no_structures",
        cut,
        "[design]",
        "design.structures",
        "a [design] section needs at least one structure",
    );
}

#[test]
fn dk_starts_default_and_errors() {
    let p = mach8();
    let d = design(&p);
    let starts = |name: &str| d.structure(name).unwrap().start_damping_rad_s.clone();
    assert_eq!(starts("classical"), vec![0.1]);
    assert_eq!(starts("full"), vec![0.1, 0.15, 0.3]);
    let from = "start_damping_rad_s = [0.1, 0.15, 0.3]";
    bad_parse(
        "no_starts",
        from,
        "start_damping_rad_s = []",
        "start_damping_rad_s = []",
        "design.structures[2].start_damping_rad_s",
        "list 1 to 16 start dampings in rad/s",
    );
    let many = format!("start_damping_rad_s = [{}]", vec!["0.1"; 17].join(", "));
    bad_parse(
        "too_many_starts",
        from,
        &many,
        &many,
        "design.structures[2].start_damping_rad_s",
        "got 17",
    );
    for (to, phrase) in [
        ("start_damping_rad_s = [0.1, -0.3]", "got -0.3"),
        ("start_damping_rad_s = [0.1, 0.0]", "got 0"),
        ("start_damping_rad_s = [0.1, inf]", "got inf"),
    ] {
        bad_parse(
            "bad_start",
            from,
            to,
            to,
            "design.structures[2].start_damping_rad_s[2]",
            phrase,
        );
    }
}

#[test]
fn settings_out_of_range() {
    for (to, phrase) in [
        (
            "stabilization_margin_rad_s = 0.0",
            "finite number > 0 rad/s",
        ),
        ("stabilization_margin_rad_s = inf", "got inf"),
        ("stabilization_margin_rad_s = -0.5", "got -0.5"),
    ] {
        bad_parse(
            "margin",
            "stabilization_margin_rad_s = 0.01",
            to,
            to,
            "design.stabilization_margin_rad_s",
            phrase,
        );
    }
    for to in ["random_starts = -1", "random_starts = 10001"] {
        bad_parse(
            "random_starts",
            "random_starts = 20",
            to,
            to,
            "design.random_starts",
            "an integer between 0 and 10000",
        );
    }
}

#[test]
fn measured_list_errors() {
    bad_parse(
        "measured_unknown",
        "measured = [\"alpha_m\"",
        "measured = [\"alpha\"",
        "measured = [",
        "design.measured[1]",
        "unknown plant output `alpha`",
    );
    bad_parse(
        "measured_twice",
        "\"Th_eng\", \"n_x\", \"n_z\"]\n\n# (a)",
        "\"Th_eng\", \"n_x\", \"n_x\"]\n\n# (a)",
        "measured = [",
        "design.measured[8]",
        "is listed twice",
    );
}

#[test]
fn performance_weight_errors() {
    let weights = |te: &str, c: &str| {
        mach8_text()
            + &format!("\n[design.performance]\ntracking_error = [ {te} ]\ncontrol = [ {c} ]\n")
    };
    let ok_te = "{ output = \"M\", m = 2.0, a = 0.001, omega_b_rad_s = 0.1 }";
    let ok_c = "{ input = \"mdot_f\", m = 0.1, a = 10.0, omega_b_rad_s = 10.0 }";
    let f = "design.performance";
    let twice = format!("{ok_te}, {{ output = \"M\", m = 1.0, a = 0.1, omega_b_rad_s = 1.0 }}");
    bad_parse_text(
        "weighted_twice",
        &weights(&twice, ok_c),
        "tracking_error = [",
        &format!("{f}.tracking_error[2].output"),
        "plant output `M` is weighted twice",
    );
    bad_parse_text(
        "weight_m",
        &weights(&ok_te.replace("m = 2.0", "m = 0.0"), ok_c),
        "tracking_error = [",
        &format!("{f}.tracking_error[1].m"),
        "must be a finite number > 0, got 0",
    );
    bad_parse_text(
        "weight_unknown_input",
        &weights(ok_te, &ok_c.replace("mdot_f", "fuel")),
        "control = [",
        &format!("{f}.control[1].input"),
        "unknown plant input `fuel`",
    );
    bad_parse_text(
        "weight_input_for_tracking",
        &weights(&ok_te.replace("output", "input"), ok_c),
        "tracking_error = [",
        &format!("{f}.tracking_error[1].input"),
        "a tracking-error weight names the plant `output`",
    );
    bad_parse_text(
        "weight_missing_a",
        &weights(ok_te, &ok_c.replace("a = 10.0, ", "")),
        "control = [",
        &format!("{f}.control[1].a"),
        "the weight needs `a`",
    );
}

#[test]
fn dotted_key_tables_get_a_message_that_says_how_to_write_them() {
    let e = parse(&changed(
        "dotted",
        "gain = { initial = [0.0], lower = -0.08, upper = 0.08 }",
        "gain.initial = [0.0]",
    ))
    .unwrap_err();
    assert!(e.message.contains("dotted keys"), "{e}");
    assert!(
        e.field.starts_with("design.structures[1].elements[2]"),
        "{e}"
    );
}

// ---------------------------------------------------------------------------------------
// Random damage to the [design] section never panics

#[test]
fn no_panic_on_damaged_design_sections() {
    let text = mach8_text();
    let start = text.find("\n[design]").unwrap() + 1;
    let design = &text[start..];
    // token boundaries inside the section: runs of non-space, non-punctuation characters
    // and single punctuation characters
    let mut tokens: Vec<(usize, usize)> = Vec::new();
    let mut i = 0;
    let b = design.as_bytes();
    while i < b.len() {
        let c = b[i];
        if c.is_ascii_whitespace() {
            i += 1;
        } else if b"[]{}=,\"".contains(&c) {
            tokens.push((i, i + 1));
            i += 1;
        } else {
            let j0 = i;
            while i < b.len() && !b[i].is_ascii_whitespace() && !b"[]{}=,\"".contains(&b[i]) {
                i += 1;
            }
            tokens.push((j0, i));
        }
    }
    let replacements = [
        "0",
        "-1",
        "1",
        "2",
        "1e400",
        "-0.0",
        "nan",
        "inf",
        "-inf",
        "true",
        "\"x\"",
        "\"K2\"",
        "\"state_space\"",
        "\"pi\"",
        "\"M\"",
        "[",
        "]",
        "{",
        "}",
        "[]",
        "{}",
        "=",
        ",",
        "\"",
        "[[1, 0]]",
        "{ initial = 1 }",
        "order",
        "A",
        "pattern",
        "\n[[design.structures]]\n",
        "\n[[design.structures.elements]]\n",
        "",
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut ok, mut errors) = (0, 0);
    for k in 0..300 {
        let damaged = if k % 3 == 0 {
            // truncate at a random byte inside the section
            let at = start + rng.gen_range(0..design.len());
            String::from_utf8_lossy(&text.as_bytes()[..at]).into_owned()
        } else {
            let (a, z) = tokens[rng.gen_range(0..tokens.len())];
            let r = replacements[rng.gen_range(0..replacements.len())];
            format!("{}{r}{}", &text[..start + a], &text[start + z..])
        };
        let r = std::panic::catch_unwind(|| {
            parse(&damaged).map(|p| {
                if let Some(d) = &p.design {
                    let _ = d.default_structure();
                    for s in &d.structures {
                        let _ = (s.n_parameters(), s.n_tunable(), s.tracked_outputs());
                    }
                }
            })
        });
        match r {
            Ok(Ok(())) => ok += 1,
            Ok(Err(e)) => {
                errors += 1;
                assert!(e.line >= 1 && e.column >= 1, "damage {k}: {e}");
            }
            Err(_) => panic!(
                "damage {k} panicked:\n{}",
                &damaged[start.min(damaged.len())..]
            ),
        }
    }
    // the damage is real: most of it is rejected
    assert!(errors > 100, "{ok} accepted, {errors} rejected");
}
