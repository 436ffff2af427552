//! tests/report: CSV refuses non-finite values and round-trips exactly; atomic writes; tables.

use hsv_synth::report::{to_db, Align, Border, CsvTable, OutputDir, ReportError, Table, DB_FLOOR};
use std::path::PathBuf;

// ---------- dB ----------

#[test]
fn to_db_has_a_finite_floor() {
    assert_eq!(to_db(1.0), 0.0);
    assert_eq!(to_db(10.0), 20.0);
    assert_eq!(to_db(0.0), DB_FLOOR);
    assert_eq!(to_db(1e-300), DB_FLOOR);
    assert_eq!(to_db(f64::INFINITY), f64::INFINITY);
    assert!(to_db(-1.0).is_nan());
    assert!(to_db(f64::NAN).is_nan());
}

// ---------- CSV ----------

#[test]
fn csv_refuses_nan_naming_column_and_row() {
    let mut t = CsvTable::new(["omega_rad_s", "sigma_G_db"]).unwrap();
    t.push_row([0.1, 3.0]).unwrap();
    let err = t.push_row([0.2, f64::NAN]).unwrap_err();
    match &err {
        ReportError::NonFinite { column, row, .. } => {
            assert_eq!(column, "sigma_G_db");
            assert_eq!(*row, 2);
        }
        e => panic!("unexpected {e:?}"),
    }
    let msg = err.to_string();
    assert!(msg.contains("sigma_G_db") && msg.contains("row 2"), "{msg}");
    assert_eq!(t.rows().len(), 1, "a refused row is not kept");

    let err = t.push_row([f64::NEG_INFINITY, 1.0]).unwrap_err();
    assert!(err.to_string().contains("omega_rad_s"), "{err}");
    assert!(matches!(
        t.push_row([1.0]),
        Err(ReportError::RowLength {
            got: 1,
            expected: 2,
            ..
        })
    ));
}

#[test]
fn csv_header_is_validated() {
    assert!(matches!(
        CsvTable::new(["a", "a"]),
        Err(ReportError::BadHeader { index: 2, .. })
    ));
    assert!(matches!(
        CsvTable::new(["a", "b,c"]),
        Err(ReportError::BadHeader { index: 2, .. })
    ));
    assert!(matches!(
        CsvTable::new([""]),
        Err(ReportError::BadHeader { index: 1, .. })
    ));
    let err = CsvTable::from_columns([("a", vec![1.0, 2.0]), ("b", vec![1.0])]).unwrap_err();
    assert!(err.to_string().contains("`b`"), "{err}");
}

#[test]
fn csv_round_trips_exactly() {
    let values = [
        0.0,
        -0.0,
        1.0,
        -17.6,
        0.1,
        1.0 / 3.0,
        std::f64::consts::PI * 1e-7,
        6.02214076e23,
        f64::MAX,
        f64::MIN_POSITIVE,
        5e-324,
        -1e-5,
        123456789012345.67,
        1e15,
    ];
    let omega: Vec<f64> = (0..values.len())
        .map(|k| 10f64.powf(k as f64 / 3.0))
        .collect();
    let t = CsvTable::from_columns([("omega_rad_s", omega.clone()), ("v_db", values.to_vec())])
        .unwrap();
    let text = t.to_csv_string();
    assert!(text.starts_with("omega_rad_s,v_db\n"));
    // Parse back by hand, not with the writer's own reader.
    let lines: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(lines.len(), values.len());
    for (k, line) in lines.iter().enumerate() {
        let (a, b) = line.split_once(',').unwrap();
        assert_eq!(
            a.parse::<f64>().unwrap().to_bits(),
            omega[k].to_bits(),
            "{line}"
        );
        assert_eq!(
            b.parse::<f64>().unwrap().to_bits(),
            values[k].to_bits(),
            "{line}"
        );
    }
    assert_eq!(CsvTable::parse(&text).unwrap(), t);
    // No 300-digit numbers: large and tiny magnitudes use the exponent form.
    assert!(text.lines().all(|l| l.len() < 60), "{text}");
}

// ---------- files ----------

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hsv-synth-report-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn dir_listing(dir: &std::path::Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn output_dir_writes_atomically_and_lists_what_it_wrote() {
    let root = scratch("outdir").join("mach8_flex");
    let mut out = OutputDir::create(&root).unwrap();
    let report =
        serde_json::json!({ "plant": { "states": 12, "poles": [{ "re": 1.46, "im": 0.0 }] } });
    out.write_json("report.json", &report).unwrap();
    let mut t = CsvTable::new(["omega_rad_s", "sigma_G_db"]).unwrap();
    t.push_row([1.0, -3.0]).unwrap();
    out.write_csv("additive.csv", &t).unwrap();
    out.write_str("plots/sigma.txt", "σ̄\n").unwrap();

    // Overwrite: new content, listed once, no temporary files left.
    out.write_str("report.json", "{}\n").unwrap();
    assert_eq!(
        std::fs::read_to_string(root.join("report.json")).unwrap(),
        "{}\n"
    );
    assert_eq!(dir_listing(&root), ["additive.csv", "plots", "report.json"]);
    assert_eq!(dir_listing(&root.join("plots")), ["sigma.txt"]);
    assert_eq!(
        out.written(),
        [
            root.join("report.json"),
            root.join("additive.csv"),
            root.join("plots/sigma.txt")
        ]
    );
    let summary = out.summary();
    assert!(summary.starts_with(&format!("wrote {}\n", root.join("report.json").display())));
    assert_eq!(summary.lines().count(), 3);

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("report.json")).unwrap()).unwrap();
    assert_eq!(json, serde_json::json!({}));

    for bad in ["../escape.json", "/abs.json", "", "a/../b.json"] {
        assert!(
            matches!(out.write_str(bad, "x"), Err(ReportError::BadName { .. })),
            "{bad:?}"
        );
    }
    std::fs::remove_dir_all(root.parent().unwrap()).unwrap();
}

#[test]
fn write_errors_name_the_path() {
    let root = scratch("errors");
    std::fs::create_dir_all(&root).unwrap();
    let file = root.join("not_a_dir");
    std::fs::write(&file, "x").unwrap();
    let err = OutputDir::create(file.join("sub")).unwrap_err();
    assert!(err.to_string().contains("not_a_dir"), "{err}");
    let err = hsv_synth::report::write_json_pretty(&file.join("r.json"), &1).unwrap_err();
    assert!(err.to_string().contains("r.json"), "{err}");
    // The error converts into the crate error, with a failed-analysis exit code.
    let crate_err: hsv_synth::Error = err.into();
    assert_eq!(crate_err.exit_code(), 1);
    std::fs::remove_dir_all(&root).unwrap();
}

// ---------- tables ----------

fn sample_table() -> Table {
    let mut t = Table::new(["quantity", "value", "unit"]).with_align(&[
        Align::Left,
        Align::Right,
        Align::Center,
    ]);
    t.push_row(["σ̄ peak", "12.5", "dB"]);
    t.push_row(["ω peak", "17.6", "rad/s"]);
    t.push_row(["δ_CL|x", "-0.25"]);
    t
}

#[test]
fn markdown_table_alignment() {
    let md = sample_table().to_markdown();
    let expected = "\
| quantity | value | unit  |
| :------- | ----: | :---: |
| σ̄ peak   |  12.5 |  dB   |
| ω peak   |  17.6 | rad/s |
| δ_CL\\|x  | -0.25 |       |
";
    assert_eq!(md, expected, "\n{md}");
}

#[test]
fn terminal_table_counts_characters_not_bytes() {
    let boxed = sample_table().to_terminal(Border::Box);
    let expected = "\
┌──────────┬───────┬───────┐
│ quantity │ value │ unit  │
├──────────┼───────┼───────┤
│ σ̄ peak   │  12.5 │  dB   │
│ ω peak   │  17.6 │ rad/s │
│ δ_CL|x   │ -0.25 │       │
└──────────┴───────┴───────┘
";
    assert_eq!(boxed, expected, "\n{boxed}");

    let plain = sample_table().to_terminal(Border::Plain);
    let expected = "\
quantity  value  unit
--------  -----  -----
σ̄ peak     12.5   dB
ω peak     17.6  rad/s
δ_CL|x    -0.25
";
    assert_eq!(plain, expected, "\n{plain}");
}
