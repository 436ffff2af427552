//! docs/problem-format.md and README.md against the code: every ```toml example block
//! validates (a whole file on its own and through `hsv-synth check`, a fragment spliced
//! into problems/mach8_flex.toml in place of the sections it names), and every field of
//! the schema (src/problem/schema.rs) has a row in the table of its section.

use assert_cmd::Command;
use hsv_synth::problem::design::DesignSettings;
use hsv_synth::problem::{AnalysisSettings, Problem};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn read(rel: &str) -> String {
    std::fs::read_to_string(Path::new(ROOT).join(rel))
        .unwrap_or_else(|e| panic!("cannot read {rel}: {e}"))
}

/// The ```toml blocks of a Markdown text, with the 1-based line of each opening fence.
fn toml_blocks(md: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut current: Option<(usize, String)> = None;
    for (i, line) in md.lines().enumerate() {
        let t = line.trim();
        match &mut current {
            None if t == "```toml" => current = Some((i + 1, String::new())),
            None => {}
            Some(_) if t == "```" => out.push(current.take().unwrap()),
            Some((_, text)) => {
                text.push_str(line);
                text.push('\n');
            }
        }
    }
    assert!(current.is_none(), "a ```toml block is not closed");
    out
}

/// The first part of a table header's dotted name (`[[design.structures]]` → `design`), or
/// None if the line is no header.
/// A row of a multi-line array (`[ 0.0, 1.0 ],`) is no header: a header's name starts
/// with a letter or `_` and holds only name characters.
fn header_root(line: &str) -> Option<String> {
    let t = line.trim();
    let inner = t.strip_prefix("[[").or_else(|| t.strip_prefix('['))?;
    let (name, rest) = inner.split_once(']')?;
    let rest = rest.trim_start_matches(']').trim();
    let name = name.trim();
    let first_ok = name
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_');
    let chars_ok = name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.');
    if !(first_ok && chars_ok && (rest.is_empty() || rest.starts_with('#'))) {
        return None;
    }
    Some(name.split('.').next().unwrap_or("").to_string())
}

fn is_whole_file(block: &str) -> bool {
    let roots: BTreeSet<String> = block.lines().filter_map(header_root).collect();
    roots.contains("problem") && roots.contains("plant")
}

/// `base` without the sections whose header roots are in `roots` (a section runs from its
/// header to the next header), with `fragment` appended.
fn splice(base: &str, fragment: &str) -> (String, usize) {
    let roots: BTreeSet<String> = fragment.lines().filter_map(header_root).collect();
    assert!(
        !roots.is_empty(),
        "a fragment must name its sections by headers:\n{fragment}"
    );
    let mut out = String::new();
    let mut keep = true;
    let mut removed = 0;
    for line in base.split_inclusive('\n') {
        if let Some(r) = header_root(line) {
            keep = !roots.contains(&r);
            if !keep {
                removed += 1;
            }
        }
        if keep {
            out.push_str(line);
        }
    }
    out.push('\n');
    out.push_str(fragment);
    (out, removed)
}

fn validate(label: &str, text: &str) -> Problem {
    let p = Problem::parse(Path::new(label), text)
        .unwrap_or_else(|e| panic!("{label} does not validate: {e}\n--- text ---\n{text}"));
    assert!(
        p.warnings.is_empty(),
        "{label} validates with warnings: {:?}",
        p.warnings.iter().map(|w| w.to_string()).collect::<Vec<_>>()
    );
    p
}

fn scratch(name: &str, text: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("problem_format_doc");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Checks every ```toml block of `doc`; returns (whole files, fragments).
fn check_blocks(doc: &str) -> (usize, usize) {
    let md = read(doc);
    let mach8 = read("problems/mach8_flex.toml");
    let (mut whole, mut fragments) = (0, 0);
    for (line, block) in toml_blocks(&md) {
        let label = format!("{doc}:{line}");
        if is_whole_file(&block) {
            validate(&label, &block);
            let path = scratch(
                &format!("block_{}_{line}.toml", doc.replace('/', "_")),
                &block,
            );
            let out = Command::cargo_bin("hsv-synth")
                .unwrap()
                .arg("check")
                .arg(&path)
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "hsv-synth check refuses the block at {label}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            whole += 1;
        } else {
            let (text, removed) = splice(&mach8, &block);
            assert!(
                removed > 0,
                "the fragment at {label} names no section of problems/mach8_flex.toml, so it \
                 replaces nothing; say in which sections it goes"
            );
            validate(
                &format!("problems/mach8_flex.toml with the fragment at {label}"),
                &text,
            );
            fragments += 1;
        }
    }
    (whole, fragments)
}

#[test]
fn format_doc_examples_validate() {
    let (whole, fragments) = check_blocks("docs/problem-format.md");
    assert!(whole >= 1, "the format page needs a whole example file");
    assert!(
        fragments >= 5,
        "only {fragments} fragments found on the format page"
    );
}

#[test]
fn readme_examples_validate() {
    let (whole, _) = check_blocks("README.md");
    assert!(whole >= 1, "README.md needs its minimal problem file");
}

#[test]
fn splice_replaces_the_named_sections_only() {
    let base = "[problem]\nname = \"x\"\n[[a]]\nk = 1\n[[a]]\nk = 2\n[a.b]\nz = 0\n[c]\nk = 3\n";
    let (text, removed) = splice(base, "[[a]]\nk = 9\n");
    assert_eq!(removed, 3);
    assert_eq!(
        text,
        "[problem]\nname = \"x\"\n[c]\nk = 3\n\n[[a]]\nk = 9\n"
    );
    assert!(is_whole_file("[problem]\n[plant]\n"));
    assert_eq!(header_root("  [ 0.0, 1.0 ],"), None);
    assert_eq!(header_root("[1.0]"), None);
    assert_eq!(
        header_root("[[design.structures.elements]]").as_deref(),
        Some("design")
    );
    assert!(!is_whole_file("[problem]\nname = \"x\"\n"));
}

/// Every struct of src/problem/schema.rs with the names its fields have in a file.
fn schema_fields() -> Vec<(String, Vec<String>)> {
    let src = read("src/problem/schema.rs");
    let mut out: Vec<(String, Vec<String>)> = Vec::new();
    let mut current: Option<(String, Vec<String>)> = None;
    let mut rename: Option<String> = None;
    for line in src.lines() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix("pub struct ") {
            if let Some(name) = rest.strip_suffix(" {") {
                current = Some((name.trim().to_string(), Vec::new()));
            }
            continue;
        }
        let Some((_, fields)) = &mut current else {
            continue;
        };
        if t == "}" {
            out.push(current.take().unwrap());
            continue;
        }
        if let Some(r) = t.strip_prefix("#[serde(rename = \"") {
            rename = r.split('"').next().map(str::to_string);
            continue;
        }
        if let Some(rest) = t.strip_prefix("pub ") {
            if let Some((name, _)) = rest.split_once(':') {
                fields.push(rename.take().unwrap_or_else(|| name.trim().to_string()));
            }
        }
    }
    assert!(
        out.len() >= 10,
        "found only {} structs in schema.rs; has its layout changed?",
        out.len()
    );
    out
}

/// Where each schema struct is documented: the heading of its section on the page.
const SECTIONS: &[(&str, &str)] = &[
    ("RawProblem", "## Sections"),
    ("RawMeta", "### `[problem]`"),
    ("RawSignal", "### `[[states]]`, `[[inputs]]`, `[[outputs]]`"),
    ("RawPlant", "### `[plant]`"),
    ("RawParameter", "### `[[parameters]]`"),
    ("RawRule", "### `[[dependence]]`"),
    ("RawRigid", "### `[rigid]`"),
    ("RawAnalysis", "### `[analysis]`"),
    ("RawController", "### `[controller]`"),
    ("RawDesign", "### `[design]`"),
    ("RawStructure", "### `[[design.structures]]`"),
    ("RawElement", "### `[[design.structures.elements]]`"),
    ("RawVectorTable", "### Vector parameters"),
    ("RawScalarTable", "### Scalar parameters"),
    ("RawMatrixParam", "### Matrix parameters"),
    ("RawPerformance", "### `[design.performance]`"),
    ("RawWeight", "### Performance weights"),
    ("RawRequirement", "### `[[design.requirements]]`"),
];

/// The text under a heading, up to the next heading.
fn section<'a>(md: &'a str, heading: &str) -> &'a str {
    let start = md
        .lines()
        .scan(0usize, |pos, l| {
            let at = *pos;
            *pos += l.len() + 1;
            Some((at, l))
        })
        .find(|(_, l)| l.trim_end() == heading)
        .map(|(at, l)| at + l.len() + 1)
        .unwrap_or_else(|| panic!("docs/problem-format.md has no heading {heading:?}"));
    let rest = &md[start.min(md.len())..];
    let end = rest
        .lines()
        .scan(0usize, |pos, l| {
            let at = *pos;
            *pos += l.len() + 1;
            Some((at, l))
        })
        .find(|(_, l)| l.starts_with('#'))
        .map_or(rest.len(), |(at, _)| at);
    &rest[..end]
}

/// The field names (first column, in backquotes) of the section's field table: the table
/// whose header row starts with `| field |` or `| section |`.
fn documented_rows(sec: &str) -> Vec<(String, Vec<String>)> {
    let mut rows = Vec::new();
    let mut in_table = false;
    for line in sec.lines() {
        let t = line.trim();
        if !t.starts_with('|') {
            in_table = false;
            continue;
        }
        if t.starts_with("| field |") || t.starts_with("| section |") {
            in_table = true;
            continue;
        }
        if !in_table || t.starts_with("|---") {
            continue;
        }
        let cells: Vec<String> = t
            .trim_matches('|')
            .split('|')
            .map(|c| c.trim().to_string())
            .collect();
        if let Some(name) = cells[0].strip_prefix('`').and_then(|c| c.strip_suffix('`')) {
            rows.push((name.to_string(), cells[1..].to_vec()));
        }
    }
    rows
}

#[test]
fn every_schema_field_is_documented_in_its_section() {
    let md = read("docs/problem-format.md");
    let mut missing = Vec::new();
    for (name, fields) in schema_fields() {
        let Some((_, heading)) = SECTIONS.iter().find(|(s, _)| *s == name) else {
            panic!(
                "schema struct {name} has no section in docs/problem-format.md: document its \
                 fields there and add it to SECTIONS in this test"
            );
        };
        let rows = documented_rows(section(&md, heading));
        let documented: BTreeSet<&str> = rows.iter().map(|(n, _)| n.as_str()).collect();
        for f in &fields {
            if !documented.contains(f.as_str()) {
                missing.push(format!("{name}.{f} (under {heading})"));
            }
        }
        for d in &documented {
            assert!(
                fields.iter().any(|f| f == d),
                "docs/problem-format.md documents `{d}` under {heading}, which {name} does not have"
            );
        }
    }
    assert!(
        missing.is_empty(),
        "schema fields without a row in docs/problem-format.md: {missing:?}"
    );
}

/// The default column of a field table as a number ("1,000" → 1000), if it is one.
fn number(cell: &str) -> Option<f64> {
    cell.replace(',', "").parse().ok()
}

#[test]
fn documented_defaults_are_the_code_defaults() {
    let md = read("docs/problem-format.md");
    let cases = [
        (
            "### `[analysis]`",
            serde_json::to_value(AnalysisSettings::default()).unwrap(),
        ),
        (
            "### `[design]`",
            serde_json::to_value(DesignSettings::default()).unwrap(),
        ),
    ];
    let mut compared = 0;
    for (heading, defaults) in cases {
        for (field, cells) in documented_rows(section(&md, heading)) {
            // cells: type, unit, default, valid, meaning
            let Some(code) = defaults.get(&field).and_then(|v| v.as_f64()) else {
                continue;
            };
            let doc = number(&cells[2]).unwrap_or_else(|| {
                panic!(
                    "the default of `{field}` under {heading} is not a number: {:?}",
                    cells[2]
                )
            });
            assert_eq!(doc, code, "default of `{field}` under {heading}");
            compared += 1;
        }
    }
    assert_eq!(
        compared, 8,
        "expected 6 [analysis] and 2 [design] numeric defaults"
    );
}
