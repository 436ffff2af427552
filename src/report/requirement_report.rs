//! The stated requirements of each design (`[[design.requirements]]`) in the reports: the
//! table (requirement, target, nominal, worst in the box, certified, met) for the
//! terminal and report.md, `design.<model>.requirements` and `requirements_met` in
//! report.json, and the figures: one step-response panel per requirement on a
//! (reference, output) pair with its envelope, the disk margin against frequency, and the
//! pole map zoomed to the `poles` bands.

use super::markdown::Table;
use super::svg::{Colour, Dash, LinePlot, LineStyle, Marker, Series};
use crate::problem::requirements::{RequirementKind, RequirementSpec};
use crate::problem::Signal;
use crate::synthesis::pipeline::Design;
use crate::synthesis::requirement::check::{show, AtDelta, Figure, TargetCheck};
use serde_json::{json, Map, Value};

fn finite(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

/// The stated requirements checked for `d`, in the file's order (empty without any).
pub fn targets(d: &Design) -> &[TargetCheck] {
    d.certificate.as_ref().map_or(&[], |c| c.targets.as_slice())
}

/// Every stated requirement of `d` is met: false for a design with no certificate (its
/// nominal flexible loop is unstable, or its structure could not be stabilized).
pub fn requirements_met(d: &Design) -> bool {
    d.certificate.is_some() && targets(d).iter().all(|t| t.met)
}

/// A requirement's targets by field name, with its signals by name.
pub fn target_json(spec: &RequirementSpec, outputs: &[Signal]) -> Value {
    let name = |i: usize| outputs[i].name.clone();
    match spec.kind {
        RequirementKind::Step(t) => json!({
            "output": name(t.output),
            "rise_time_s": t.rise_time_s, "settling_time_s": t.settling_time_s,
            "overshoot_percent": t.overshoot_percent, "undershoot_percent": t.undershoot_percent,
        }),
        RequirementKind::Coupling(c) => json!({
            "reference": name(c.reference), "output": name(c.output), "peak": c.peak,
            "back_within": c.back_within.map(|(b, t)| json!([b, t])),
        }),
        RequirementKind::DiskMargin {
            at,
            all_loops,
            gain_margin_db,
        } => json!({
            "at": at.as_str(), "loops": if all_loops { "all" } else { "each" },
            "gain_margin_db": gain_margin_db,
        }),
        RequirementKind::Poles {
            band_rad_s,
            min_damping,
            min_decay_rad_s,
        } => json!({
            "band_rad_s": [band_rad_s[0], finite(band_rad_s[1])],
            "min_damping": min_damping, "min_decay_rad_s": min_decay_rad_s,
        }),
        RequirementKind::RobustStability { margin } => json!({ "margin": margin }),
    }
}

fn figure_json(f: &Figure) -> Value {
    json!({
        "name": f.name,
        "value": finite(f.value),
        "target": f.target,
        "bound": if f.at_most { "at_most" } else { "at_least" },
        "normalized": finite(f.normalized),
        "note": f.note,
    })
}

fn at_json(a: &AtDelta, names: &[String]) -> Value {
    json!({
        "figures": a.figures.iter().map(figure_json).collect::<Vec<_>>(),
        "normalized": finite(a.normalized),
        "delta": names.iter().zip(&a.delta).map(|(n, v)| (n.clone(), json!(v))).collect::<Map<_, _>>(),
    })
}

/// `design.<model>.requirements`: one object per stated requirement.
pub fn requirements_json(d: &Design, outputs: &[Signal]) -> Value {
    let names: Vec<String> = d
        .certificate
        .as_ref()
        .map(|c| c.worst_delta.iter().map(|(n, _)| n.clone()).collect())
        .unwrap_or_default();
    Value::Array(
        targets(d)
            .iter()
            .map(|t| {
                let worst = (t.sampled.is_some() || t.searched.is_some()).then(|| {
                    let mut w = at_json(t.worst(), &names);
                    w["sampled_plants"] = json!(t.sampled.as_ref().map(|s| s.count));
                    w["sampled_missed"] = json!(t.sampled.as_ref().map(|s| s.missed));
                    w["sampled_worst"] = t.sampled.as_ref().map_or(Value::Null, |s| at_json(&s.worst, &names));
                    w["search"] = t.searched.as_ref().map_or(Value::Null, |s| {
                        json!({"starts": s.starts, "evaluations": s.evaluations, "worst": at_json(&s.worst, &names)})
                    });
                    w
                });
                json!({
                    "name": t.spec.name,
                    "kind": t.spec.kind.as_str(),
                    "target": target_json(&t.spec, outputs),
                    "over": t.spec.over.as_str(),
                    "hard": t.spec.hard,
                    "nominal": at_json(&t.nominal, &names),
                    "worst": worst,
                    "certified": t.certified.as_ref().map(|c| json!({"figure": figure_json(&c.figure), "by": c.by, "covers": c.covers})),
                    "normalized": finite(t.normalized),
                    "met": t.met,
                    "time_s": t.time_s,
                })
            })
            .collect(),
    )
}

/// Adds `requirements`, `requirements_met` and `requirements_time_s` to every design
/// object of report.json's `design` section (the designs and the baseline) when the file
/// states requirements (every design then has robust stability among them).
pub fn add_to_design_section(
    section: &mut Value,
    structures: &[crate::synthesis::pipeline::StructureDesigns],
    baseline: Option<&Design>,
    outputs: &[Signal],
) {
    if labelled(structures, baseline)
        .iter()
        .all(|(_, d)| targets(d).is_empty())
    {
        return;
    }
    let add = |v: &mut Value, d: &Design| {
        v["requirements"] = requirements_json(d, outputs);
        v["requirements_met"] = json!(requirements_met(d));
        v["requirements_time_s"] = json!(targets(d).iter().map(|t| t.time_s).sum::<f64>());
    };
    if let Some(first) = structures.first() {
        add(&mut section["flexible"], &first.flexible);
        add(&mut section["rigid"], &first.rigid);
    }
    for s in structures {
        add(&mut section["structures"][&s.name]["flexible"], &s.flexible);
        add(&mut section["structures"][&s.name]["rigid"], &s.rigid);
    }
    if let Some(b) = baseline {
        add(&mut section["baseline"], b);
    }
}

/// The short name and unit of a figure in the table.
fn short(name: &str) -> (&'static str, &'static str) {
    match name {
        "rise_time_s" => ("rise", " s"),
        "settling_time_s" => ("settling", " s"),
        "overshoot_percent" => ("overshoot", " %"),
        "undershoot_percent" => ("undershoot", " %"),
        "peak" => ("peak", ""),
        "back_within" => ("back by", " s"),
        "gain_margin_db" => ("GM", " dB"),
        "min_damping" => ("ζ", ""),
        "min_decay_rad_s" => ("decay", " rad/s"),
        "margin" => ("margin", ""),
        "exact_destabilizing_scale" => ("exact destab. scale", ""),
        _ => ("", ""),
    }
}

/// The target as a phrase: "alpha_m: rise ≤ 2 s, settling ≤ 5 s".
pub fn target_text(spec: &RequirementSpec, outputs: &[Signal]) -> String {
    let n = |i: usize| outputs[i].name.as_str();
    let mut parts = Vec::new();
    let mut push = |field: &str, v: Option<f64>, at_most: bool| {
        if let Some(v) = v {
            let (s, u) = short(field);
            parts.push(format!("{s} {} {v}{u}", if at_most { "≤" } else { "≥" }));
        }
    };
    let head = match spec.kind {
        RequirementKind::Step(t) => {
            push("rise_time_s", t.rise_time_s, true);
            push("settling_time_s", t.settling_time_s, true);
            push("overshoot_percent", t.overshoot_percent, true);
            push("undershoot_percent", t.undershoot_percent, true);
            format!("{} step: ", n(t.output))
        }
        RequirementKind::Coupling(c) => {
            push("peak", Some(c.peak), true);
            if let Some((b, t)) = c.back_within {
                parts.push(format!("within ±{b} from {t} s"));
            }
            format!("{} during the {} step: ", n(c.output), n(c.reference))
        }
        RequirementKind::DiskMargin {
            at,
            all_loops,
            gain_margin_db,
        } => {
            push("gain_margin_db", Some(gain_margin_db), false);
            format!(
                "{} at the {}: ",
                if all_loops { "all loops" } else { "each loop" },
                at.as_str()
            )
        }
        RequirementKind::Poles {
            band_rad_s,
            min_damping,
            min_decay_rad_s,
        } => {
            push("min_damping", min_damping, false);
            push("min_decay_rad_s", min_decay_rad_s, false);
            let hi = band_rad_s[1];
            let hi = if hi.is_finite() {
                hi.to_string()
            } else {
                "∞".into()
            };
            format!("poles {} ≤ |s| ≤ {hi} rad/s: ", band_rad_s[0])
        }
        RequirementKind::RobustStability { margin } => {
            push("margin", Some(margin), false);
            "μ certifies ".to_string()
        }
    };
    head + &parts.join(", ")
}

/// Figures as a table cell: "rise 1.23 s, settling ∞ s"; a disk margin's worst loop only.
fn figures_text(a: &AtDelta, kind: &RequirementKind) -> String {
    if a.figures.is_empty() {
        return "—".into();
    }
    let shown: &[Figure] = match kind {
        RequirementKind::DiskMargin { .. } => &a.figures[..1],
        _ => &a.figures,
    };
    shown
        .iter()
        .map(|f| {
            let (s, u) = short(f.name);
            let at = match kind {
                RequirementKind::DiskMargin { .. } => f
                    .note
                    .as_deref()
                    .and_then(|n| n.split(':').next())
                    .map(|l| format!(" ({l})"))
                    .unwrap_or_default(),
                _ => String::new(),
            };
            let mark = if f.met() { "" } else { "*" };
            if f.value == f64::INFINITY && !f.at_most {
                return format!("{s}: {}", f.note.as_deref().unwrap_or("∞"));
            }
            format!("{s} {}{u}{at}{mark}", show(f.value, 3))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The requirement table of one design.
pub fn requirement_table(d: &Design, outputs: &[Signal]) -> Option<Table> {
    let ts = targets(d);
    if ts.is_empty() {
        return None;
    }
    let mut t = Table::new([
        "requirement",
        "target",
        "over",
        "nominal",
        "worst in box",
        "certified",
        "met",
    ]);
    for c in ts {
        let worst = match (&c.sampled, &c.searched) {
            (None, None) => "—".into(),
            _ => figures_text(c.worst(), &c.spec.kind),
        };
        let certified = c.certified.as_ref().map_or("—".into(), |b| {
            let (s, u) = short(b.figure.name);
            format!("{s} {}{u}", show(b.figure.value, 3))
        });
        let how = match (&c.certified, &c.sampled) {
            (Some(_), _) => "certified".to_string(),
            (None, Some(s)) => format!("on {} sampled plants and the search", s.count),
            (None, None) => "nominal".into(),
        };
        let met = if c.met {
            format!("yes ({how})")
        } else {
            format!(
                "NO{} ({}: {})",
                if c.spec.hard { ", hard" } else { "" },
                how,
                show(c.normalized, 2)
            )
        };
        t.push_row([
            format!(
                "{}{}",
                c.spec.name,
                if c.spec.hard { "" } else { " (soft)" }
            ),
            target_text(&c.spec, outputs),
            c.spec.over.as_str().to_string(),
            figures_text(&c.nominal, &c.spec.kind),
            worst,
            certified,
            met,
        ]);
    }
    Some(t)
}

/// The note under every requirement table.
pub const TABLE_NOTE: &str = "A figure marked * misses its target; \"met\" gives the normalized value of a miss (≤ 1 is met: an \"at most\" figure over its target, 1 + the shortfall of an \"at least\" one relative to its target (at least 0), α_required/α for a disk margin). A time-domain or pole requirement over the box is met on the sampled exact plants and the local worst-case search from the worst of them, which is evidence, not a certificate. Robust stability is certified by μ, and so is a disk margin over the box that the samples meet (its worst-case disk, μ over the whole frequency axis with the disk's complex scalar beside the parameters' blocks); \"—\" where the samples already miss.";

fn bold(c: Colour) -> LineStyle {
    LineStyle {
        colour: c,
        dash: Dash::Solid,
        width_px: 2.6,
    }
}

fn thin(c: Colour) -> LineStyle {
    LineStyle {
        colour: c,
        dash: Dash::Solid,
        width_px: 0.7,
    }
}

fn limit(c: Colour) -> LineStyle {
    LineStyle {
        colour: c,
        dash: Dash::Dashed,
        width_px: 1.2,
    }
}

const NOMINAL: Colour = Colour::rgb(0x00, 0x00, 0x00);
const SAMPLED: Colour = Colour::rgb(0x56, 0xb4, 0xe9);
const ENVELOPE: Colour = Colour::rgb(0xd5, 0x5e, 0x00);
const BAND: Colour = Colour::rgb(0x00, 0x9e, 0x73);

/// Horizontal segments y = level from x0 to x1, one series (NaN-separated).
fn levels(levels: &[f64], x0: f64, x1: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for &l in levels {
        x.extend([x0, x1, f64::NAN]);
        y.extend([l, l, f64::NAN]);
    }
    (x, y)
}

/// The response panel of a `step` or `coupling` requirement: the nominal response bold,
/// the sampled exact plants thin, the envelope dashed, each kind of line once in the
/// legend.
pub fn response_figure(d: &Design, t: &TargetCheck, outputs: &[Signal]) -> Option<LinePlot> {
    let c = t.curves.as_ref().filter(|c| !c.frequency)?;
    let mut p = LinePlot::new(
        format!(
            "{}: {} ({}, {} design, flexible plant)",
            t.spec.name,
            target_text(&t.spec, outputs),
            d.structure,
            d.model.as_str()
        ),
        "time (s)",
        "output / its scale (reference step of one scale)",
    );
    let end = *c.x.last()?;
    for (k, (_, y)) in c.sampled.iter().enumerate() {
        let label = if k == 0 {
            format!("{} sampled exact plants in the box", c.sampled.len())
        } else {
            String::new()
        };
        p.series
            .push(Series::new(label, c.x.clone(), y.clone()).with_style(thin(SAMPLED)));
    }
    match t.spec.kind {
        RequirementKind::Step(s) => {
            if let Some(ts) = s.settling_time_s {
                let (x, y) = levels(&[0.95, 1.05], ts, end);
                p.series.push(
                    Series::new(format!("±5 % settling band from {ts} s"), x, y)
                        .with_style(limit(BAND)),
                );
            }
            let mut env = Vec::new();
            if let Some(o) = s.overshoot_percent {
                env.push(1.0 + o / 100.0);
            }
            if let Some(u) = s.undershoot_percent {
                env.push(-u / 100.0);
            }
            if !env.is_empty() {
                let (x, y) = levels(&env, 0.0, end);
                p.series.push(
                    Series::new("overshoot and undershoot limits", x, y)
                        .with_style(limit(ENVELOPE)),
                );
            }
            if let Some(r) = s.rise_time_s {
                p.vertical_markers
                    .push(Marker::new(r, format!("rise ≤ {r} s")));
            }
        }
        RequirementKind::Coupling(cp) => {
            let (x, y) = levels(&[-cp.peak, cp.peak], 0.0, end);
            p.series.push(
                Series::new(format!("peak limit ±{}", cp.peak), x, y).with_style(limit(ENVELOPE)),
            );
            if let Some((b, ts)) = cp.back_within {
                let (x, y) = levels(&[-b, b], ts, end);
                p.series
                    .push(Series::new(format!("±{b} from {ts} s"), x, y).with_style(limit(BAND)));
            }
        }
        _ => {}
    }
    for (_, y) in &c.nominal {
        p.series
            .push(Series::new("nominal plant", c.x.clone(), y.clone()).with_style(bold(NOMINAL)));
    }
    Some(p)
}

/// The disk margin against frequency of a `disk_margin` requirement: each loop on the
/// nominal plant (solid) and at the worst δ found (dashed), and the required level.
pub fn disk_margin_figure(d: &Design, t: &TargetCheck, outputs: &[Signal]) -> Option<LinePlot> {
    let c = t.curves.as_ref().filter(|c| c.frequency)?;
    let RequirementKind::DiskMargin { gain_margin_db, .. } = t.spec.kind else {
        return None;
    };
    let mut p = LinePlot::new(
        format!(
            "{}: {} ({}, {} design): gain margin of the balanced disk at each frequency",
            t.spec.name,
            target_text(&t.spec, outputs),
            d.structure,
            d.model.as_str()
        ),
        "frequency ω (rad/s)",
        "disk gain margin 20 log10((2 + α)/(2 − α)), α = 2/|2S − 1| (dB, drawn up to 40)",
    );
    p.x_log = true;
    for (k, (name, y)) in c.nominal.iter().enumerate() {
        let mut s = LineStyle::nth(k);
        s.dash = Dash::Solid;
        s.width_px = 2.2;
        p.series
            .push(Series::new(name.clone(), c.x.clone(), y.clone()).with_style(s));
    }
    for (k, (name, y)) in c.sampled.iter().enumerate() {
        let mut s = LineStyle::nth(k);
        s.dash = Dash::Dashed;
        s.width_px = 1.2;
        p.series
            .push(Series::new(name.clone(), c.x.clone(), y.clone()).with_style(s));
    }
    let (x0, x1) = (c.x[0], *c.x.last()?);
    let (x, y) = levels(&[gain_margin_db], x0, x1);
    p.series.push(
        Series::new(format!("required {gain_margin_db} dB"), x, y).with_style(limit(ENVELOPE)),
    );
    Some(p)
}

/// A `poles` requirement with its band, least damping and least decay.
type Band<'a> = (&'a TargetCheck, [f64; 2], Option<f64>, Option<f64>);

/// The pole maps zoomed to the `poles` requirements' bands: one per distinct finite upper
/// end of a band (|s| ≤ it; 1 rad/s when no band has one), named after the first
/// requirement with that end, each with every band's damping and decay limits; the
/// nominal poles outside are listed in the title. Empty without a `poles` requirement.
pub fn zoomed_pole_figures(d: &Design) -> Vec<(String, LinePlot)> {
    let mut radii: Vec<(f64, String)> = Vec::new();
    for t in targets(d) {
        if let RequirementKind::Poles { band_rad_s, .. } = t.spec.kind {
            let r = if band_rad_s[1].is_finite() {
                band_rad_s[1]
            } else {
                1.0
            };
            if !radii.iter().any(|(q, _)| *q == r) {
                radii.push((r, t.spec.name.clone()));
            }
        }
    }
    radii.sort_by(|a, b| a.0.total_cmp(&b.0));
    radii
        .into_iter()
        .filter_map(|(r, name)| zoomed_pole_figure(d, r).map(|p| (name, p)))
        .collect()
}

/// The pole map of |s| ≤ `radius` (see [`zoomed_pole_figures`]).
pub fn zoomed_pole_figure(d: &Design, radius: f64) -> Option<LinePlot> {
    let nominal = d.nominal_flexible.as_ref()?;
    let bands: Vec<Band<'_>> = targets(d)
        .iter()
        .filter_map(|t| match t.spec.kind {
            RequirementKind::Poles {
                band_rad_s,
                min_damping,
                min_decay_rad_s,
            } => Some((t, band_rad_s, min_damping, min_decay_rad_s)),
            _ => None,
        })
        .collect();
    if bands.is_empty() {
        return None;
    }
    let inside = |p: &[f64; 2]| p[0].hypot(p[1]) <= radius * 1.05;
    let sampled: Vec<[f64; 2]> = d
        .certificate
        .iter()
        .flat_map(|c| {
            c.sampled
                .poles
                .iter()
                .take(super::design_report::POLE_MAP_SAMPLES)
                .flatten()
        })
        .copied()
        .filter(inside)
        .collect();
    let near: Vec<[f64; 2]> = nominal.poles.iter().copied().filter(inside).collect();
    let far: Vec<String> = nominal
        .poles
        .iter()
        .filter(|p| !inside(p) && p[1] >= 0.0)
        .map(|p| {
            if p[1] == 0.0 {
                format!("{:.1}", p[0])
            } else {
                format!("{:.1} ± {:.1}j", p[0], p[1])
            }
        })
        .collect();
    let mut p = LinePlot::new(
        format!(
            "closed-loop poles with |s| ≤ {radius} rad/s: {}, {} design, flexible plant{}",
            d.structure,
            d.model.as_str(),
            if far.is_empty() {
                String::new()
            } else {
                format!("; nominal poles beyond: {}", far.join(", "))
            }
        ),
        "real part (1/s)",
        "imaginary part (rad/s)",
    );
    let h = radius * 0.008;
    let cross = |pts: &[[f64; 2]], s: f64| {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for q in pts {
            x.extend([q[0] - s, q[0] + s, f64::NAN, q[0], q[0], f64::NAN]);
            y.extend([q[1], q[1], f64::NAN, q[1] - s, q[1] + s, f64::NAN]);
        }
        (x, y)
    };
    if !sampled.is_empty() {
        let (x, y) = cross(&sampled, h);
        p.series.push(
            Series::new("sampled exact plants (certified box)", x, y).with_style(thin(SAMPLED)),
        );
    }
    for (k, (t, band, zeta, decay)) in bands.iter().enumerate() {
        let style = LineStyle {
            dash: Dash::Dashed,
            width_px: 1.2,
            ..LineStyle::nth(k + 1)
        };
        let (mut x, mut y) = (Vec::new(), Vec::new());
        if let Some(z) = zeta {
            // the rays ζ = z between |s| = lo and hi (clipped to the map)
            let hi = band[1].min(radius);
            let s = (1.0 - z * z).max(0.0).sqrt();
            for sign in [1.0, -1.0] {
                x.extend([-z * band[0], -z * hi, f64::NAN]);
                y.extend([sign * s * band[0], sign * s * hi, f64::NAN]);
            }
        }
        if let Some(dc) = decay {
            x.extend([-dc, -dc, f64::NAN]);
            y.extend([-radius, radius, f64::NAN]);
        }
        p.series.push(
            Series::new(
                format!("{}: {}", t.spec.name, target_text(&t.spec, &[])),
                x,
                y,
            )
            .with_style(style),
        );
    }
    let (x, y) = cross(&near, 2.5 * h);
    p.series
        .push(Series::new("nominal plant", x, y).with_style(bold(NOMINAL)));
    p.vertical_markers = vec![Marker::new(0.0, "Re = 0")];
    p.x_range = Some((-radius, 0.1 * radius));
    p.y_range = Some((-radius, radius));
    Some(p)
}

/// Every design with its label, in report order: each structure's flexible and rigid
/// design, then the baseline.
fn labelled<'a>(
    structures: &'a [crate::synthesis::pipeline::StructureDesigns],
    baseline: Option<&'a Design>,
) -> Vec<(String, &'a Design)> {
    let mut out = Vec::new();
    for s in structures {
        out.push((
            format!("{} designed on the flexible model", s.name),
            &s.flexible,
        ));
        out.push((
            format!(
                "{} designed on the rigid model (on the flexible plant)",
                s.name
            ),
            &s.rigid,
        ));
    }
    if let Some(b) = baseline {
        out.push(("the file's [controller]".into(), b));
    }
    out
}

/// The file name tag of a design's figures.
pub fn tag(d: &Design) -> String {
    format!(
        "{}_{}",
        d.structure.trim_matches(['[', ']']),
        d.model.as_str()
    )
}

/// The requirement part of report.md: each design's table and figures.
pub fn requirements_markdown(
    structures: &[crate::synthesis::pipeline::StructureDesigns],
    baseline: Option<&Design>,
    outputs: &[Signal],
) -> String {
    let all = labelled(structures, baseline);
    if all.iter().all(|(_, d)| targets(d).is_empty()) {
        return String::new();
    }
    let mut s = String::from("\n## Requirements\n\n");
    s += TABLE_NOTE;
    s += "\n";
    for (label, d) in all {
        let Some(t) = requirement_table(d, outputs) else {
            continue;
        };
        s += &format!(
            "\n### Requirements: {label} — {}\n\n",
            if requirements_met(d) {
                "all met"
            } else {
                "NOT all met"
            }
        );
        s += &t.to_markdown();
        for c in targets(d) {
            if response_figure(d, c, outputs).is_some() {
                s += &format!(
                    "\n![{}](steps_{}_{}.svg)\n",
                    c.spec.name,
                    tag(d),
                    c.spec.name
                );
            }
            if disk_margin_figure(d, c, outputs).is_some() {
                s += &format!(
                    "\n![{}](disk_margin_{}_{}.svg)\n",
                    c.spec.name,
                    tag(d),
                    c.spec.name
                );
            }
        }
        for (name, _) in zoomed_pole_figures(d) {
            s += &format!(
                "\n![poles, {name}'s band](poles_zoomed_{}_{name}.svg)\n",
                tag(d)
            );
        }
    }
    s
}

/// The requirement tables for the terminal.
pub fn requirements_terminal(
    structures: &[crate::synthesis::pipeline::StructureDesigns],
    baseline: Option<&Design>,
    outputs: &[Signal],
) -> String {
    let mut s = String::new();
    for (label, d) in labelled(structures, baseline) {
        if let Some(t) = requirement_table(d, outputs) {
            s += &format!(
                "\nrequirements, {label}: {}\n",
                if requirements_met(d) {
                    "all met"
                } else {
                    "NOT all met"
                }
            );
            s += &t.to_terminal(super::markdown::Border::Box);
        }
    }
    s
}

/// Writes each design's requirement figures.
pub fn write_requirement_figures(
    out: &mut super::OutputDir,
    structures: &[crate::synthesis::pipeline::StructureDesigns],
    baseline: Option<&Design>,
    outputs: &[Signal],
) -> Result<(), super::ReportError> {
    for (_, d) in labelled(structures, baseline) {
        for c in targets(d) {
            if let Some(p) = response_figure(d, c, outputs) {
                out.write_svg(&format!("steps_{}_{}.svg", tag(d), c.spec.name), &p)?;
            }
            if let Some(p) = disk_margin_figure(d, c, outputs) {
                out.write_svg(&format!("disk_margin_{}_{}.svg", tag(d), c.spec.name), &p)?;
            }
        }
        for (name, p) in zoomed_pole_figures(d) {
            out.write_svg(&format!("poles_zoomed_{}_{name}.svg", tag(d)), &p)?;
        }
    }
    Ok(())
}
