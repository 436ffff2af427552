//! Generated inputs through the real binary: problem files mutated from
//! problems/mach8_flex.toml for `check` (and a few for `analyze`), and `mu` inputs with
//! random block structures, ragged and empty matrices, extreme and non-finite entries,
//! rank-one and nearly defective matrices. Properties: no panic; exit code 2 with
//! `file:line:` for input that cannot be used, 0 with finite figures where it can, 1 only
//! with a message naming the numerical cause and what to do; lower ≤ upper; no output file
//! left half-written.
//!
//! proptest, with a fixed seed and `HSV_PROPTEST_CASES` cases per property (default 1000);
//! e.g. `HSV_PROPTEST_CASES=2000 cargo test --release --test generated_input` for a long run.

use assert_cmd::Command;
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};
use std::path::{Path, PathBuf};

const SEED: u64 = 23;

fn cases() -> u32 {
    std::env::var("HSV_PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000)
}

fn runner(cases: u32) -> TestRunner {
    TestRunner::new(Config {
        cases,
        rng_seed: RngSeed::Fixed(SEED),
        // each case runs a process: keep shrinking short and write no regression files
        max_shrink_iters: 64,
        failure_persistence: None,
        ..Config::default()
    })
}

fn scratch_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("generated_input")
        .join(name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn mach8_text() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    ))
    .unwrap()
}

struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

fn run(args: &[&std::ffi::OsStr]) -> Run {
    let o = Command::cargo_bin("hsv-synth")
        .unwrap()
        .args(args)
        .output()
        .unwrap();
    Run {
        code: o.status.code(),
        stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
    }
}

/// The properties every run must have, whatever the command: no panic; a known exit
/// code; exit 2 names `file:line:`; exit 1 is an error message.
fn common_properties(r: &Run, input: &Path) -> Result<(), TestCaseError> {
    let all = format!("{}{}", r.stdout, r.stderr);
    prop_assert!(
        !all.contains("panicked") && !all.contains("RUST_BACKTRACE"),
        "panic:\n{}",
        r.stderr
    );
    match r.code {
        Some(0) => {}
        Some(2) => {
            let loc = format!("{}:", input.display());
            let after = r.stderr.find(&loc).map(|i| &r.stderr[i + loc.len()..]);
            prop_assert!(
                after.is_some_and(|a| a.starts_with(|c: char| c.is_ascii_digit())),
                "exit 2 without `file:line:`:\n{}",
                r.stderr
            );
        }
        Some(1) => prop_assert!(r.stderr.starts_with("error: "), "{}", r.stderr),
        other => prop_assert!(false, "exit code {other:?}:\n{}", r.stderr),
    }
    Ok(())
}

/// Words of a number that is not finite, as the tools would print one.
fn has_non_finite_word(text: &str) -> Option<&str> {
    text.split(|c: char| !(c.is_ascii_alphanumeric() || "._-+".contains(c)))
        .find(|w| {
            let w = w.trim_start_matches(['-', '+']);
            w.eq_ignore_ascii_case("nan") || w.eq_ignore_ascii_case("inf")
        })
}

// ---------------------------------------------------------------------------------------
// Problem files

/// One change to the problem text.
#[derive(Debug, Clone)]
enum Mutation {
    /// drop a `key = value` line
    Drop(Index),
    /// repeat a `key = value` or `[section]` line right after itself
    Duplicate(Index),
    /// give a `key = value` line another value (of another type, or extreme)
    Retype(Index, Index),
    /// replace a number of the file
    Number(Index, Index),
    /// rename a key (non-ASCII, empty-looking or long)
    Rename(Index, Index),
    /// cut the file at a byte (possibly inside a UTF-8 sequence)
    Truncate(Index),
}

const VALUES: &[&str] = &[
    "0",
    "-1",
    "1e300",
    "-1e300",
    "1e-300",
    "1e400",
    "nan",
    "-inf",
    "\"NaN\"",
    "\"1e300\"",
    "true",
    "[]",
    "{}",
    "[1, \"a\"]",
    "\"\"",
    "\"δ_α→β ü 飛行\"",
    "\"LONG\"",
    "{ initial = nan }",
];

const NUMBERS: &[&str] = &[
    "0", "-0.0", "-1", "-1e300", "1e300", "1e-300", "-1e-300", "1e308", "5e-324", "nan", "inf",
    "\"NaN\"", "1e400",
];

const NAMES: &[&str] = &["név_δ", "\"\"", "\"a b\"", "LONGKEY", "omega_rad_s", "name"];

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<Index>().prop_map(Mutation::Drop),
        any::<Index>().prop_map(Mutation::Duplicate),
        (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Mutation::Retype(a, b)),
        (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Mutation::Number(a, b)),
        (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Mutation::Rename(a, b)),
        any::<Index>().prop_map(Mutation::Truncate),
    ]
}

/// Byte ranges of the numbers of a text: a digit run (with . e E + -) not inside a word.
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b"_.\"".contains(&b[i - 1])));
        if starts {
            let j0 = if i > 0 && b[i - 1] == b'-' { i - 1 } else { i };
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_digit() || b".eE+-".contains(&b[j])) {
                j += 1;
            }
            out.push((j0, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

fn long(s: &str) -> String {
    s.replace("LONGKEY", &"k".repeat(5000))
        .replace("LONG", &"x".repeat(20_000))
}

/// The mutated bytes (not always UTF-8).
fn apply(text: &str, muts: &[Mutation]) -> Vec<u8> {
    let mut t = text.to_string();
    for m in muts {
        let lines: Vec<&str> = t.split_inclusive('\n').collect();
        let keyed: Vec<usize> = (0..lines.len())
            .filter(|&i| {
                let l = lines[i].trim_start();
                !l.starts_with('#') && l.contains('=')
            })
            .collect();
        let joined = |ls: Vec<String>| ls.concat();
        let owned = || lines.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        t = match m {
            Mutation::Drop(a) => {
                let mut ls = owned();
                ls.remove(keyed[a.index(keyed.len())]);
                joined(ls)
            }
            Mutation::Duplicate(a) => {
                let heads: Vec<usize> = (0..lines.len())
                    .filter(|&i| lines[i].starts_with('[') || keyed.contains(&i))
                    .collect();
                let i = heads[a.index(heads.len())];
                let mut ls = owned();
                ls.insert(i, lines[i].to_string());
                joined(ls)
            }
            Mutation::Retype(a, v) => {
                let i = keyed[a.index(keyed.len())];
                let l = lines[i];
                let eq = l.find('=').unwrap();
                let mut ls = owned();
                ls[i] = format!("{}= {}\n", &l[..eq], long(VALUES[v.index(VALUES.len())]));
                joined(ls)
            }
            Mutation::Number(a, v) => {
                let nums = numbers(&t);
                let (s, e) = nums[a.index(nums.len())];
                format!("{}{}{}", &t[..s], NUMBERS[v.index(NUMBERS.len())], &t[e..])
            }
            Mutation::Rename(a, v) => {
                let i = keyed[a.index(keyed.len())];
                let l = lines[i];
                let eq = l.find('=').unwrap();
                let indent = &l[..l.len() - l.trim_start().len()];
                let mut ls = owned();
                ls[i] = format!("{indent}{} {}", long(NAMES[v.index(NAMES.len())]), &l[eq..]);
                joined(ls)
            }
            Mutation::Truncate(a) => {
                let at = a.index(t.len());
                return t.as_bytes()[..at].to_vec();
            }
        };
    }
    t.into_bytes()
}

/// Runs `check` on mutated Mach 8 files: the properties above, and every printed number
/// finite on success. Returns the accepted mutants.
fn check_mutants(n: u32) -> Vec<Vec<u8>> {
    let text = mach8_text();
    let dir = scratch_dir("check");
    let accepted = std::cell::RefCell::new(Vec::new());
    let k = std::cell::Cell::new(0u32);
    runner(n)
        .run(&prop::collection::vec(mutation(), 1..4), |muts| {
            k.set(k.get() + 1);
            let k = k.get();
            let bytes = apply(&text, &muts);
            let path = dir.join(format!("case{k}.toml"));
            std::fs::write(&path, &bytes).unwrap();
            let r = run(&["check".as_ref(), path.as_os_str()]);
            common_properties(&r, &path)?;
            if r.code == Some(0) {
                prop_assert!(
                    has_non_finite_word(&r.stdout).is_none(),
                    "{muts:?}: non-finite number printed:\n{}",
                    r.stdout
                );
                accepted.borrow_mut().push(bytes);
            }
            Ok(())
        })
        .unwrap();
    accepted.into_inner()
}

#[test]
fn mutated_problem_files_through_check_and_analyze() {
    let accepted = check_mutants(cases());
    // analyze takes seconds: the first two accepted mutants, on a coarse grid
    let dir = scratch_dir("analyze");
    let coarse = |b: &[u8]| {
        String::from_utf8_lossy(b)
            .replacen("omega_points = 500", "omega_points = 40\nmu_points = 4", 1)
            .replacen("samples = 200", "samples = 10", 1)
    };
    for (k, bytes) in accepted.iter().take(2).enumerate() {
        let path = dir.join(format!("case{k}.toml"));
        std::fs::write(&path, coarse(bytes)).unwrap();
        let out = dir.join(format!("out{k}"));
        let r = run(&[
            "analyze".as_ref(),
            path.as_os_str(),
            "--quiet".as_ref(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        common_properties(&r, &path).unwrap();
        if r.code == Some(0) {
            let json = std::fs::read_to_string(out.join("report.json")).unwrap();
            let v: serde_json::Value = serde_json::from_str(&json).expect("complete report.json");
            assert!(!json.contains("null") || v.is_object());
            let csv = std::fs::read_to_string(out.join("additive.csv")).unwrap();
            assert!(
                has_non_finite_word(&csv).is_none(),
                "non-finite in additive.csv"
            );
        }
        for entry in std::fs::read_dir(&out).into_iter().flatten().flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            assert!(!name.contains(".tmp-"), "temporary file left: {name}");
        }
    }
}

// ---------------------------------------------------------------------------------------
// `mu` inputs

#[derive(Debug, Clone)]
enum Shape {
    /// a structure block as JSON: kind, and size or rows/cols (0 is invalid on purpose)
    Real(usize),
    Complex(usize),
    Full(usize, usize),
    /// an unknown kind, or a block missing its sizes
    Bogus(u8),
}

#[derive(Debug, Clone, Copy)]
enum Kind {
    Random,
    RankOne,
    /// a Jordan block plus ε: nearly defective
    Jordan,
    Identity,
    Zero,
    /// one exact zero row and one zero column
    ZeroLines,
    /// large coupling above the diagonal, σ̄ ≫ μ
    Triangular,
}

#[derive(Debug, Clone)]
struct MuCase {
    blocks: Vec<Shape>,
    matrices: Vec<(Kind, i32, Vec<f64>, bool)>,
    /// make the matrices ragged or mis-sized: (matrix, row, change)
    damage: Option<(Index, Index, i8)>,
    /// an entry written as this token (non-finite or out of range in JSON)
    token: Option<(Index, &'static str)>,
    sweep: bool,
    out: bool,
}

fn shape() -> impl Strategy<Value = Shape> {
    prop_oneof![
        6 => (1usize..3).prop_map(Shape::Real),
        6 => (1usize..3).prop_map(Shape::Complex),
        6 => (1usize..3, 1usize..3).prop_map(|(r, c)| Shape::Full(r, c)),
        1 => prop_oneof![Just(Shape::Real(0)), Just(Shape::Full(1, 0))],
        1 => (0u8..3).prop_map(Shape::Bogus),
    ]
}

fn kind() -> impl Strategy<Value = Kind> {
    prop_oneof![
        Just(Kind::Random),
        Just(Kind::RankOne),
        Just(Kind::Jordan),
        Just(Kind::Identity),
        Just(Kind::Zero),
        Just(Kind::ZeroLines),
        Just(Kind::Triangular),
    ]
}

/// Decimal exponents of the matrix scale: mostly moderate, often extreme.
fn exponent() -> impl Strategy<Value = i32> {
    prop_oneof![
        3 => Just(0),
        1 => -3i32..4,
        1 => prop_oneof![Just(-320), Just(-308), Just(-300), Just(-150), Just(150), Just(300), Just(307)],
    ]
}

fn mu_case() -> impl Strategy<Value = MuCase> {
    (
        prop::collection::vec(shape(), 0..4),
        prop::collection::vec(
            (
                kind(),
                exponent(),
                prop::collection::vec(-1.0f64..1.0, 72),
                any::<bool>(),
            ),
            0..3,
        ),
        prop::option::weighted(0.15, (any::<Index>(), any::<Index>(), -1i8..2)),
        prop::option::weighted(
            0.1,
            (
                any::<Index>(),
                prop_oneof![
                    Just("NaN"),
                    Just("1e400"),
                    Just("\"NaN\""),
                    Just("null"),
                    Just("-Infinity")
                ],
            ),
        ),
        any::<bool>(),
        any::<bool>(),
    )
        .prop_map(|(blocks, matrices, damage, token, sweep, out)| MuCase {
            blocks,
            matrices,
            damage,
            token,
            sweep,
            out,
        })
}

fn block_json(b: &Shape) -> String {
    match b {
        Shape::Real(r) => format!(r#"{{"kind": "real", "size": {r}}}"#),
        Shape::Complex(r) => format!(r#"{{"kind": "complex", "size": {r}}}"#),
        Shape::Full(r, c) => format!(r#"{{"kind": "full", "rows": {r}, "cols": {c}}}"#),
        Shape::Bogus(0) => r#"{"kind": "diagonal", "size": 1}"#.into(),
        Shape::Bogus(1) => r#"{"kind": "full", "size": 2}"#.into(),
        Shape::Bogus(_) => r#"{"kind": "real"}"#.into(),
    }
}

/// Q's shape for the blocks (rows = Σ cols, cols = Σ rows), as the engine expects.
fn q_shape(blocks: &[Shape]) -> (usize, usize) {
    blocks.iter().fold((0, 0), |(r, c), b| match b {
        Shape::Real(n) | Shape::Complex(n) => (r + n, c + n),
        Shape::Full(m, n) => (r + n, c + m),
        Shape::Bogus(_) => (r + 1, c + 1),
    })
}

/// The entries (re, im) of a matrix of that kind, row-major.
fn entries(kind: Kind, exp10: i32, u: &[f64], rows: usize, cols: usize) -> Vec<(f64, f64)> {
    // 10^exp10 in two steps, so 1e-320 (subnormal) is reached without a 0 on the way
    let c = 10f64.powi(exp10 / 2) * 10f64.powi(exp10 - exp10 / 2);
    let at = |k: usize| u[k % u.len()];
    (0..rows * cols)
        .map(|k| {
            let (i, j) = (k / cols, k % cols);
            let (re, im) = match kind {
                Kind::Random => (at(2 * k), at(2 * k + 1)),
                Kind::RankOne => (at(i) * at(20 + j), at(40 + i) * at(60 + j)),
                Kind::Jordan => match j as isize - i as isize {
                    0 => (at(0), 0.0),
                    1 => (1.0, 0.0),
                    _ if i == rows - 1 && j == 0 => (1e-12, 0.0),
                    _ => (0.0, 0.0),
                },
                Kind::Identity => ((i == j) as u8 as f64, 0.0),
                Kind::Zero => (0.0, 0.0),
                Kind::ZeroLines if i == 0 || j == cols - 1 => (0.0, 0.0),
                Kind::ZeroLines => (at(2 * k), at(2 * k + 1)),
                Kind::Triangular if j > i => (1e8, 0.0),
                Kind::Triangular if j == i => (at(i), 0.0),
                Kind::Triangular => (0.0, 0.0),
            };
            (re * c, im * c)
        })
        .collect()
}

fn num(x: f64) -> String {
    // Rust's shortest round-trip form; JSON has no "inf": never produced here
    format!("{x:e}")
}

/// The input text and the (rows, cols) the structure asks for.
fn mu_json(case: &MuCase) -> String {
    let (qr, qc) = q_shape(&case.blocks);
    let mut mats = Vec::new();
    for (k, (kind, exp10, u, with_im)) in case.matrices.iter().enumerate() {
        let e = entries(*kind, *exp10, u, qr, qc);
        let mut re: Vec<Vec<String>> = (0..qr)
            .map(|i| (0..qc).map(|j| num(e[i * qc + j].0)).collect())
            .collect();
        let im: Vec<Vec<String>> = (0..qr)
            .map(|i| (0..qc).map(|j| num(e[i * qc + j].1)).collect())
            .collect();
        if let Some((m, row, change)) = &case.damage {
            if m.index(case.matrices.len()) == k {
                match (*change, re.len()) {
                    (_, 0) => {}
                    (-1, _) => {
                        let i = row.index(re.len());
                        re[i].pop();
                    }
                    (0, _) => re.clear(),
                    _ => re.push(vec!["1".into(); qc]),
                }
            }
        }
        if let Some((at, token)) = &case.token {
            let cells = re.iter().map(Vec::len).sum::<usize>();
            if cells > 0 {
                let mut n = at.index(cells);
                for row in re.iter_mut() {
                    if n < row.len() {
                        row[n] = token.to_string();
                        break;
                    }
                    n -= row.len();
                }
            }
        }
        let rows = |m: &Vec<Vec<String>>| {
            let r: Vec<String> = m.iter().map(|r| format!("[{}]", r.join(", "))).collect();
            format!("[{}]", r.join(", "))
        };
        mats.push(if *with_im {
            format!(r#"{{"re": {}, "im": {}}}"#, rows(&re), rows(&im))
        } else {
            format!(r#"{{"re": {}}}"#, rows(&re))
        });
    }
    let blocks: Vec<String> = case.blocks.iter().map(block_json).collect();
    let omega = if case.sweep && !case.matrices.is_empty() {
        let w: Vec<String> = (0..case.matrices.len())
            .map(|k| format!("{}", 10f64.powi(k as i32)))
            .collect();
        format!(r#", "omega_rad_s": [{}]"#, w.join(", "))
    } else {
        String::new()
    };
    format!(
        "{{\"blocks\": [{}],\n \"matrices\": [\n{}]{omega}}}\n",
        blocks.join(", "),
        mats.join(",\n")
    )
}

fn finite_number(v: &serde_json::Value) -> bool {
    v.as_f64().is_some_and(f64::is_finite)
}

/// Every number of a `mu` result finite, lower ≤ upper ≤ upper_complex, σ̄(Δ) given when
/// lower > 0.
fn check_result(r: &serde_json::Value) -> Result<(), TestCaseError> {
    for key in [
        "lower",
        "upper",
        "upper_complex",
        "upper_osborne",
        "upper_perron",
        "sigma_max",
        "solve_time_s",
    ] {
        prop_assert!(finite_number(&r[key]), "{key} = {} in {r}", r[key]);
        prop_assert!(r[key].as_f64().unwrap() >= 0.0, "{key} < 0 in {r}");
    }
    for key in ["d", "g"] {
        let a = r[key].as_array().unwrap();
        prop_assert!(a.iter().all(finite_number), "{key} not finite in {r}");
    }
    let (lower, upper) = (r["lower"].as_f64().unwrap(), r["upper"].as_f64().unwrap());
    prop_assert!(lower <= upper, "lower {lower} > upper {upper}");
    let cplx = r["upper_complex"].as_f64().unwrap();
    prop_assert!(upper <= cplx, "upper {upper} > upper_complex {cplx}");
    match &r["perturbation"] {
        serde_json::Value::Null => prop_assert!(lower == 0.0, "lower {lower} without Δ"),
        p => {
            for part in ["re", "im"] {
                let rows = p[part].as_array().unwrap();
                prop_assert!(
                    rows.iter()
                        .all(|row| row.as_array().unwrap().iter().all(finite_number)),
                    "Δ not finite: {p}"
                );
            }
        }
    }
    Ok(())
}

#[test]
fn generated_mu_inputs() {
    let dir = scratch_dir("mu");
    use std::cell::Cell;
    let k = Cell::new(0u32);
    let (ok, bad, failed) = (Cell::new(0), Cell::new(0), Cell::new(0));
    let bump = |c: &Cell<u32>| c.set(c.get() + 1);
    runner(cases())
        .run(&mu_case(), |case| {
            bump(&k);
            let k = k.get();
            let path = dir.join(format!("case{k}.json"));
            std::fs::write(&path, mu_json(&case)).unwrap();
            let out = dir.join(format!("case{k}.out.json"));
            // an earlier complete file, which a failed run must leave as it was
            std::fs::write(&out, "{\"before\": true}\n").unwrap();
            let mut args = vec!["mu".as_ref(), path.as_os_str(), "--quiet".as_ref()];
            if case.out {
                args.extend(["--out".as_ref(), out.as_os_str()]);
            }
            let r = run(&args);
            common_properties(&r, &path)?;
            let written = std::fs::read_to_string(&out).unwrap();
            match r.code {
                Some(0) => {
                    bump(&ok);
                    let text = if case.out { &written } else { &r.stdout };
                    let v: serde_json::Value = serde_json::from_str(text)
                        .map_err(|e| TestCaseError::fail(format!("output not JSON: {e}")))?;
                    let results = v["results"].as_array().unwrap();
                    prop_assert_eq!(results.len(), case.matrices.len());
                    for res in results {
                        check_result(res)?;
                    }
                }
                Some(1) => {
                    bump(&failed);
                    // the cause and the remedy
                    prop_assert!(
                        r.stderr.contains("μ bounds failed on matrices[")
                            || r.stderr.contains("μ bounds failed:"),
                        "{}",
                        r.stderr
                    );
                    prop_assert!(
                        ["divide the matrices", "multiply the matrices", "rescale"]
                            .iter()
                            .any(|p| r.stderr.contains(p)),
                        "exit 1 without a remedy:\n{}",
                        r.stderr
                    );
                    prop_assert_eq!(&written, "{\"before\": true}\n");
                }
                _ => {
                    bump(&bad);
                    prop_assert_eq!(&written, "{\"before\": true}\n");
                }
            }
            let leftovers: Vec<String> = std::fs::read_dir(&dir)
                .unwrap()
                .flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.contains(".tmp-"))
                .collect();
            prop_assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
            Ok(())
        })
        .unwrap();
    // the generator reaches all three outcomes' worth of input, not only the rejections
    let (ok, bad, failed) = (ok.get(), bad.get(), failed.get());
    assert!(
        ok > 0 && bad > 0,
        "{ok} solved, {bad} rejected, {failed} failed"
    );
}
