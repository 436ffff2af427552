//! tests/report: SVG plots are well-formed and carry their ticks, legend and markers;
//! CSV refuses non-finite values and round-trips exactly; atomic writes; tables.

use hsv_synth::report::{
    to_db, Align, Border, CsvTable, LinePlot, Marker, OutputDir, ReportError, Series, Table,
    DB_FLOOR,
};
use std::path::PathBuf;

// ---------- SVG ----------

fn bode_plot() -> LinePlot {
    let omega: Vec<f64> = (0..=200)
        .map(|k| 10f64.powf(-2.0 + 5.0 * k as f64 / 200.0))
        .collect();
    let mut plot = LinePlot::new("σ̄ of G", "Frequency (rad/s)", "Magnitude (dB)");
    plot.x_log = true;
    for zeta in [0.05, 0.3] {
        let y = omega
            .iter()
            .map(|&w| to_db(324.0 / (324.0 - w * w).hypot(2.0 * zeta * 18.0 * w)))
            .collect();
        plot.series
            .push(Series::new(format!("zeta {zeta}"), omega.clone(), y));
    }
    plot.vertical_markers
        .push(Marker::new(17.6, "elastic mode 17.6 rad/s"));
    plot.vertical_markers
        .push(Marker::new(1.46, "unstable pole 1.46 rad/s"));
    plot
}

/// Parse as XML (panics with the document on failure) and check every number in a
/// coordinate attribute is finite and on the 800×500 canvas (give or take a stroke).
fn check_svg(svg: &str) -> roxmltree::Document<'_> {
    let doc = roxmltree::Document::parse(svg).unwrap_or_else(|e| panic!("invalid XML: {e}\n{svg}"));
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    assert_eq!(root.attribute("viewBox"), Some("0 0 800 500"));
    assert_eq!(root.attribute("font-family"), Some("sans-serif"));
    for node in doc.descendants().filter(|n| n.is_element()) {
        for attr in node.attributes() {
            let numeric = matches!(
                attr.name(),
                "x" | "y" | "x1" | "y1" | "x2" | "y2" | "cx" | "cy" | "width" | "height" | "points"
            );
            if !numeric {
                continue;
            }
            for field in attr.value().split([' ', ',']).filter(|f| !f.is_empty()) {
                let v: f64 = field.parse().unwrap_or_else(|_| {
                    panic!("{}={:?} is not a number", attr.name(), attr.value())
                });
                assert!(
                    v.is_finite() && (-5.0..=805.0).contains(&v),
                    "{}={v} is off the canvas",
                    attr.name()
                );
            }
        }
    }
    doc
}

fn texts(doc: &roxmltree::Document) -> Vec<String> {
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or("").to_string())
        .collect()
}

fn polylines(doc: &roxmltree::Document) -> usize {
    doc.descendants()
        .filter(|n| n.has_tag_name("polyline"))
        .count()
}

#[test]
fn bode_plot_is_well_formed_and_deterministic() {
    let plot = bode_plot();
    let svg = plot.to_svg();
    check_svg(&svg);
    assert_eq!(svg, plot.to_svg());
    assert!(svg.starts_with("<?xml"));
}

#[test]
fn log_axis_0_01_to_1000_labels_every_decade() {
    let doc_text = bode_plot().to_svg();
    let doc = check_svg(&doc_text);
    let t = texts(&doc);
    for label in ["0.01", "0.1", "1", "10", "100", "1000"] {
        assert!(
            t.iter().any(|s| s == label),
            "no tick label {label} in {t:?}"
        );
    }
    // Minor ticks 2..9 × decade: 5 decades × 8 minor grid lines + 6 major ones, drawn
    // once as a grid line and once as a tick mark.
    let vertical = doc
        .descendants()
        .filter(|n| n.has_tag_name("line") && n.attribute("x1") == n.attribute("x2"))
        .filter(|n| n.attribute("stroke-dasharray").is_none())
        .count();
    assert_eq!(vertical, 2 * (5 * 8 + 6));
}

#[test]
fn y_ticks_are_1_2_5_steps() {
    let mut plot = LinePlot::new("", "", "");
    plot.series
        .push(Series::new("s", vec![0.0, 1.0], vec![-73.0, 28.0]));
    let svg = plot.to_svg();
    let doc = check_svg(&svg);
    let t = texts(&doc);
    // span 101 / 6 ≈ 17 → step 20, axis widened to −80..40.
    for label in ["−80", "−60", "−40", "−20", "0", "20", "40"] {
        assert!(t.iter().any(|s| s == label), "no y label {label} in {t:?}");
    }
}

#[test]
fn legend_names_each_series_and_markers_appear() {
    let svg = bode_plot().to_svg();
    let doc = check_svg(&svg);
    let t = texts(&doc);
    for name in [
        "zeta 0.05",
        "zeta 0.3",
        "elastic mode 17.6 rad/s",
        "unstable pole 1.46 rad/s",
    ] {
        assert!(t.iter().any(|s| s == name), "no text {name:?} in {t:?}");
    }
    let dashed_markers = doc
        .descendants()
        .filter(|n| n.has_tag_name("line") && n.attribute("stroke-dasharray") == Some("5 4"))
        .count();
    assert_eq!(dashed_markers, 2);
}

#[test]
fn xml_special_characters_are_escaped() {
    let mut plot = LinePlot::new("a < b & c > d", "x \"q\"", "y 'q'");
    plot.series
        .push(Series::new("<K&L>", vec![1.0, 2.0], vec![0.0, 1.0]));
    plot.vertical_markers
        .push(Marker::new(1.5, "pole <&> \u{1} here"));
    let svg = plot.to_svg();
    assert!(svg.contains("&lt;K&amp;L&gt;"));
    let doc = check_svg(&svg);
    let t = texts(&doc);
    for s in [
        "a < b & c > d",
        "x \"q\"",
        "y 'q'",
        "<K&L>",
        "pole <&>  here",
    ] {
        assert!(t.iter().any(|x| x == s), "no text {s:?} in {t:?}");
    }
}

#[test]
fn non_finite_values_break_the_line() {
    let x: Vec<f64> = (1..=9).map(f64::from).collect();
    let y = vec![
        1.0,
        2.0,
        f64::NAN,
        3.0,
        4.0,
        f64::INFINITY,
        5.0,
        f64::NEG_INFINITY,
        6.0,
    ];
    let mut plot = LinePlot::new("gaps", "x", "y");
    plot.series.push(Series::new("s", x, y));
    let svg = plot.to_svg();
    assert!(!svg.contains("NaN") && !svg.contains("inf"), "{svg}");
    let doc = check_svg(&svg);
    // Runs [1,2], [4,5] are lines; 7 and 9 are isolated points, drawn as dots.
    assert_eq!(polylines(&doc), 2);
    assert_eq!(
        doc.descendants()
            .filter(|n| n.has_tag_name("circle"))
            .count(),
        2
    );
}

#[test]
fn db_of_zero_and_non_positive_frequencies_on_a_log_axis() {
    let mut plot = LinePlot::new("", "ω (rad/s)", "dB");
    plot.x_log = true;
    let x = vec![-1.0, 0.0, 0.1, 1.0, 10.0];
    let y = vec![0.0, 0.0, to_db(0.0), to_db(1.0), to_db(f64::INFINITY)];
    plot.series.push(Series::new("s", x, y));
    check_svg(&plot.to_svg());
}

#[test]
fn empty_single_point_and_all_nan_series() {
    let mut empty = LinePlot::new("empty", "x", "y");
    check_svg(&empty.to_svg());
    empty.x_log = true;
    empty.series.push(Series::new("nothing", vec![], vec![]));
    empty
        .series
        .push(Series::new("all nan", vec![1.0, 2.0], vec![f64::NAN; 2]));
    let doc_text = empty.to_svg();
    let doc = check_svg(&doc_text);
    assert_eq!(polylines(&doc), 0);

    for x_log in [false, true] {
        let mut single = LinePlot::new("one", "x", "y");
        single.x_log = x_log;
        single.series.push(Series::new("p", vec![10.0], vec![-3.0]));
        let svg = single.to_svg();
        let doc = check_svg(&svg);
        assert_eq!(
            doc.descendants()
                .filter(|n| n.has_tag_name("circle"))
                .count(),
            1
        );
    }
}

#[test]
fn huge_and_tiny_ranges_stay_on_the_canvas() {
    let cases: Vec<(bool, Vec<f64>, Vec<f64>)> = vec![
        (true, vec![1e-300, 1e300], vec![-1e300, 1e300]),
        (
            true,
            vec![f64::MIN_POSITIVE, f64::MAX],
            vec![f64::MAX, -f64::MAX],
        ),
        (false, vec![0.0, 1e-12, 2e-12], vec![1.0, 1.0 + 1e-15, 1.0]),
        (false, vec![-1e308, 1e308], vec![5e-324, 0.0]),
        (true, vec![2.0, 3.0, 8.0], vec![1e-7, 3e-7, 2e-7]),
        (false, vec![1.0, 2.0, 3.0], vec![1e9, 3e9, 2e9]),
    ];
    for (x_log, x, y) in cases {
        let mut plot = LinePlot::new("range", "x", "y");
        plot.x_log = x_log;
        plot.series.push(Series::new("s", x.clone(), y.clone()));
        let svg = plot.to_svg();
        check_svg(&svg);
        assert!(svg.len() < 200_000, "{x:?} {y:?}: {} bytes", svg.len());
    }
}

#[test]
fn y_range_clips_data_in_data_space() {
    let mut plot = LinePlot::new("clip", "x", "y");
    plot.y_range = Some((-10.0, 10.0));
    plot.x_range = Some((0.0, 3.0));
    plot.series.push(Series::new(
        "s",
        vec![0.0, 1.0, 2.0, 3.0],
        vec![0.0, 1e200, -1e200, 5.0],
    ));
    plot.vertical_markers
        .push(Marker::new(99.0, "off the axis"));
    let svg = plot.to_svg();
    let doc = check_svg(&svg);
    // The line leaves and re-enters the area twice: three visible pieces.
    assert_eq!(polylines(&doc), 3);
    // A marker beyond the given x range is not drawn (without x_range the axis would
    // widen to show it).
    assert!(!texts(&doc).iter().any(|t| t == "off the axis"));
}

#[test]
fn legend_moves_outside_when_every_corner_has_data() {
    let x: Vec<f64> = (0..=100).map(|k| k as f64 / 100.0).collect();
    let mut plot = LinePlot::new("full", "x", "y");
    for level in [0.03, 0.97] {
        plot.series.push(Series::new(
            format!("flat {level}"),
            x.clone(),
            vec![level; x.len()],
        ));
    }
    plot.y_range = Some((0.0, 1.0));
    let svg = plot.to_svg();
    let doc = check_svg(&svg);
    let frame = doc
        .descendants()
        .find(|n| n.has_tag_name("rect") && n.attribute("stroke") == Some("#333333"))
        .unwrap();
    let right: f64 = frame.attribute("x").unwrap().parse::<f64>().unwrap()
        + frame.attribute("width").unwrap().parse::<f64>().unwrap();
    let legend_text_x: f64 = doc
        .descendants()
        .find(|n| n.has_tag_name("text") && n.text() == Some("flat 0.03"))
        .unwrap()
        .attribute("x")
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        legend_text_x > right,
        "legend at {legend_text_x}, plot ends at {right}"
    );
}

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
    out.write_svg("plots/sigma.svg", &bode_plot()).unwrap();

    // Overwrite: new content, listed once, no temporary files left.
    out.write_str("report.json", "{}\n").unwrap();
    assert_eq!(
        std::fs::read_to_string(root.join("report.json")).unwrap(),
        "{}\n"
    );
    assert_eq!(dir_listing(&root), ["additive.csv", "plots", "report.json"]);
    assert_eq!(dir_listing(&root.join("plots")), ["sigma.svg"]);
    assert_eq!(
        out.written(),
        [
            root.join("report.json"),
            root.join("additive.csv"),
            root.join("plots/sigma.svg")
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
