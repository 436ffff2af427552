//! The face of `hsv-synth design`: the `design` section of report.json (the contract of
//! architecture.md: `Design` per model and structure, every μ figure on the FLEXIBLE
//! plant), the Markdown and terminal tables, and the SVG figures (μ against frequency
//! for each design and the baseline, the D–K history).

use super::analysis_report::{report_json, report_markdown, write_analysis_figures};
use super::cover_series::cover_series;
use super::markdown::{Border, Table};
use super::requirement_report;
use super::svg::{Dash, LinePlot, LineStyle, Series};
use super::{OutputDir, ReportError};
use crate::problem::Problem;
use crate::synthesis::pipeline::Design;
pub use crate::synthesis::pipeline::StructureDesigns;
use crate::synthesis::requirement::Objective;
use crate::synthesis::Certificate;
use crate::uncertainty::Analysis;
use serde_json::{json, Map, Value};

/// Why the run failed, one line per broken rule ([`Design::stabilization_failure`],
/// [`Certificate::verdict`]): a structure that cannot stabilize either model, and every
/// requirement rule the FLEXIBLE design's certificate breaks (the rigid design is the
/// seed's comparison; its certificate's breaches are reported, not failed on).
pub fn failures(structures: &[StructureDesigns]) -> Vec<String> {
    let mut out = Vec::new();
    for s in structures {
        for d in [&s.flexible, &s.rigid] {
            if let Some(f) = d.stabilization_failure() {
                out.push(format!("structure `{}` {}", s.name, f.sentence()));
            }
        }
        if let Some(c) = &s.flexible.certificate {
            for f in c.verdict() {
                out.push(format!(
                    "structure `{}` (flexible design): {}",
                    s.name,
                    f.sentence()
                ));
            }
        }
    }
    out
}

/// Wall-clock seconds of a `design` run: from its start to the report (`design.time_s`),
/// and of the analysis that opens it (`design.analysis_time_s`).
#[derive(Debug, Clone, Copy)]
pub struct RunTimes {
    pub total_s: f64,
    pub analysis_s: f64,
}

/// Everything `design` writes: the analysis's figures, the designs' figures, report.md
/// and report.json (the analysis keys, and `design` with its `failures` and `time_s`).
pub fn write_design(
    out: &mut OutputDir,
    problem: &Problem,
    analysis: &Analysis,
    structures: &[StructureDesigns],
    baseline: Option<&Design>,
    failures: &[String],
    times: RunTimes,
) -> Result<(), ReportError> {
    write_analysis_figures(out, analysis)?;
    out.write_svg("mu_designs.svg", &mu_figure(structures, baseline))?;
    out.write_svg("dk_history.svg", &history_figure(structures))?;
    for st in structures {
        for d in [&st.flexible, &st.rigid] {
            let tag = format!("{}_{}", st.name, d.model.as_str());
            if let Some(p) = pole_figure(d) {
                out.write_svg(&format!("poles_{tag}.svg"), &p)?;
            }
            if let Some(p) = step_figure(d) {
                out.write_svg(&format!("steps_{tag}.svg"), &p)?;
            }
        }
    }
    requirement_report::write_requirement_figures(out, structures, baseline, &problem.outputs)?;
    let md = report_markdown(problem, analysis)
        + &design_markdown(structures, baseline)
        + &requirement_report::requirements_markdown(structures, baseline, &problem.outputs);
    out.write_str("report.md", &md)?;
    let json = design_report_json(problem, analysis, structures, baseline, failures, times);
    out.write_json("report.json", &json)?;
    Ok(())
}

/// report.json of `design`: the analysis keys, and `design` with its `failures` and
/// `time_s`.
pub fn design_report_json(
    problem: &Problem,
    analysis: &Analysis,
    structures: &[StructureDesigns],
    baseline: Option<&Design>,
    failures: &[String],
    times: RunTimes,
) -> Value {
    let mut json = report_json(problem, analysis);
    json["design"] = design_section(structures, baseline);
    requirement_report::add_to_design_section(
        &mut json["design"],
        structures,
        baseline,
        &problem.outputs,
    );
    json["design"]["failures"] = json!(failures);
    json["design"]["time_s"] = json!(times.total_s);
    json["design"]["analysis_time_s"] = json!(times.analysis_s);
    json
}

fn finite(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

/// One `Design` of the contract, plus the full record of how it was reached.
pub fn design_json(d: &Design) -> Value {
    let c = d.certificate.as_ref();
    let mut v = design_record(d);
    v["certified_on"] = json!(c.map(|c| c.certified_on.as_str()));
    v["axis_certificate"] = json!(c.and_then(|c| c.axis_certificate.as_ref()));
    v["axis_unavailable"] = json!(c.and_then(|c| c.axis_unavailable.as_ref()));
    v["contradiction"] = json!(c.and_then(|c| c.contradiction.as_ref()));
    v["stage_time_s"] = json!(d.stage_time_s);
    v["tuning"] = json!(d.tuning.as_ref().map(|t| json!({
        "rounds": t.rounds,
        "worst_plants": t.worst_plants,
        "time_s": t.time_s,
    })));
    v
}

/// [`design_json`] but for the certificate's frequency cover.
fn design_record(d: &Design) -> Value {
    let c = d.certificate.as_ref();
    json!({
        "model": d.model.as_str(),
        "objective": d.objective,
        "structure": d.structure,
        "gains": d.gains,
        "parameters": d.parameters.iter().map(|(l, v)| json!({"name": l, "value": finite(*v)})).collect::<Vec<_>>(),
        "controller": d.controller.feedback,
        "controller_tracking": d.controller.tracking,
        "tracked_outputs": d.controller.tracked,
        "iterations": d.iterations.iter().map(|i| json!({
            "k": i.k, "mu_peak": finite(i.mu_peak), "omega_peak": i.omega_peak,
            "step": i.step, "grid_points": i.grid_points, "k_step_iterations": i.k_step_iterations,
            "k_step_status": i.k_step_status, "time_s": i.time_s,
        })).collect::<Vec<_>>(),
        "dk_status": d.dk_status,
        "design_model_peak": d.design_peak.map(finite),
        "dk_starts": d.starts.iter().map(|s| json!({
            "start_damping_rad_s": s.start_damping_rad_s,
            "abscissa": finite(s.abscissa),
            "stable": s.stable,
            "design_model_peak": s.design_peak.map(finite),
            "iterations": s.iterations,
            "dk_status": s.dk_status,
            "kept": s.kept,
        })).collect::<Vec<_>>(),
        "stabilization": d.stabilization.as_ref().map(|s| json!({
            "stable": s.stable,
            "abscissa": finite(s.abscissa),
            "margin_rad_s": s.margin_rad_s,
            "start": s.start,
            "starts": s.starts.len(),
        })),
        "nominally_stable_on_flexible": d.nominally_stable_on_flexible,
        "closed_loop_poles": d.nominal_flexible.as_ref().map(|l| l.poles.iter().map(|p| json!({"re": p[0], "im": p[1]})).collect::<Vec<_>>()),
        "lft": c.and_then(|c| c.lft).map(|l| l.as_str()),
        "mu_peak_upper": c.map(|c| finite(c.mu_peak_upper)),
        "mu_peak_lower": c.map(|c| finite(c.mu_peak_lower)),
        "omega_peak": c.map(|c| c.omega_peak),
        "stability_margin": c.and_then(|c| c.stability_margin).map(finite),
        "worst_delta": c.map(|c| c.worst_delta.iter().map(|(n, v)| (n.clone(), json!(v))).collect::<Map<_, _>>()),
        "worst_delta_exact_closed_loop": c.and_then(|c| c.worst_exact.as_ref()).map(|l| json!({"stable": l.stable, "abscissa": l.abscissa})),
        "certified_on_grid": c.map(|c| c.certified_on_grid),
        "lower_below_upper": c.map(|c| c.lower_below_upper),
        "sampled_exact_plants": c.map(|c| json!({
            "count": c.sampled.count,
            "box_scale": c.sampled.box_scale,
            "all_stable": c.sampled.all_stable,
            "unstable": c.sampled.unstable,
            "unstable_deltas": c.sampled.unstable_deltas,
            "worst_abscissa": c.sampled.worst_abscissa,
        })),
        "exact_destabilizing_scale": c.map(|c| json!({
            "smallest": c.destabilizing.smallest.as_ref().and_then(|s| s.scale),
            "along_lower_bound": c.destabilizing.along_lower_bound.as_ref().and_then(|s| s.scale),
            "vertices": c.destabilizing.vertices.as_ref().and_then(|s| s.scale),
            "random": c.destabilizing.random.as_ref().and_then(|s| s.scale),
            "refined": c.destabilizing.refined.as_ref().and_then(|s| s.scale),
            "smallest_direction": c.destabilizing.smallest.as_ref().filter(|s| s.scale.is_some()).map(|s| s.direction.iter().zip(&c.worst_delta).map(|(d, (n, _))| (n.clone(), json!(d))).collect::<Map<_, _>>()),
            "crossing_omega_rad_s": c.destabilizing.crossing_omega_rad_s,
            "directions_searched": c.destabilizing.directions_searched,
        })),
        "robust_performance": c.and_then(|c| c.performance.as_ref()).map(|p| json!({
            "mu_peak_upper": finite(p.mu_peak_upper),
            "mu_peak_lower": finite(p.mu_peak_lower),
            "omega_peak": p.omega_peak,
            "robust_performance": p.robust_performance,
            "worst_delta": p.worst_delta.iter().map(|(n, v)| (n.clone(), json!(v))).collect::<Map<_, _>>(),
            "worst_delta_exact_norm": p.worst_norm.map(finite),
            "sampled_exact_plants": {
                "count": p.sampled.count,
                "box_scale": p.sampled.box_scale,
                "unstable": p.sampled.unstable,
                "worst_norm": finite(p.sampled.worst_norm),
                "worst_delta": p.sampled.worst_delta,
                "within_bound": p.sampled.within_bound,
            },
            "mu_points": p.omega_rad_s.iter().zip(&p.mu_upper).zip(&p.mu_lower).map(|((w, u), l)| json!({"omega_rad_s": w, "upper": finite(*u), "lower": finite(*l)})).collect::<Vec<_>>(),
        })),
        "mu_points": c.map(|c| c.omega_rad_s.iter().zip(&c.mu_upper).zip(&c.mu_lower).map(|((w, u), l)| json!({"omega_rad_s": w, "upper": finite(*u), "lower": finite(*l)})).collect::<Vec<_>>()),
    })
}

/// The `design` key of report.json.
pub fn design_section(structures: &[StructureDesigns], baseline: Option<&Design>) -> Value {
    let first = &structures[0];
    let mut all = Map::new();
    for s in structures {
        all.insert(
            s.name.clone(),
            json!({"flexible": design_json(&s.flexible), "rigid": design_json(&s.rigid)}),
        );
    }
    json!({
        "flexible": design_json(&first.flexible),
        "rigid": design_json(&first.rigid),
        "structures": all,
        "baseline": baseline.map(design_json),
    })
}

fn opt(x: Option<f64>, digits: usize) -> String {
    match x {
        Some(v) if v.is_finite() => format!("{v:.digits$}"),
        _ => "—".into(),
    }
}

/// The comparison table: one row per design and the baseline.
pub fn comparison_table(structures: &[StructureDesigns], baseline: Option<&Design>) -> Table {
    let mut t = Table::new([
        "design",
        "model",
        "nominal (flexible)",
        "μ upper (grid)",
        "μ upper (axis)",
        "μ lower",
        "ω peak (rad/s)",
        "margin",
        "exact plants in box",
        "exact destab. scale",
    ]);
    let mut row = |name: &str, d: &Design| {
        let c: Option<&Certificate> = d.certificate.as_ref();
        t.push_row([
            name.to_string(),
            d.model.as_str().to_string(),
            if d.nominally_stable_on_flexible {
                "stable".into()
            } else {
                "UNSTABLE".into()
            },
            opt(c.map(|c| c.mu_peak_upper), 4),
            match c {
                Some(c) => match (&c.axis_certificate, &c.axis_unavailable) {
                    (Some(a), _) => format!("{:.4} ({} intervals)", a.upper, a.intervals.len()),
                    (None, Some(_)) => "not obtained".into(),
                    (None, None) => "not asked".into(),
                },
                None => "—".into(),
            },
            opt(c.map(|c| c.mu_peak_lower), 4),
            opt(c.map(|c| c.omega_peak), 3),
            opt(c.and_then(|c| c.stability_margin), 3),
            c.map(|c| {
                format!(
                    "{}/{} unstable (box {:.3})",
                    c.sampled.unstable, c.sampled.count, c.sampled.box_scale
                )
            })
            .unwrap_or_else(|| "—".into()),
            opt(
                c.and_then(|c| c.destabilizing.smallest.as_ref().and_then(|s| s.scale)),
                3,
            ),
        ]);
    };
    for s in structures {
        row(&s.name, &s.flexible);
        row(&s.name, &s.rigid);
    }
    if let Some(b) = baseline {
        row("[controller]", b);
    }
    t
}

/// The robust-performance table (None when no design has performance channels): μ of
/// the structure with Δ_p, and the exact plants' weighted performance ‖T_p‖ beside it.
pub fn performance_table(
    structures: &[StructureDesigns],
    baseline: Option<&Design>,
) -> Option<Table> {
    let mut t = Table::new([
        "design",
        "model",
        "D–K objective",
        "μ_RP upper",
        "μ_RP lower",
        "ω peak (rad/s)",
        "‖T_p‖ at lower bound's δ",
        "sampled exact ‖T_p‖ max (box)",
    ]);
    let mut any = false;
    let mut row = |name: &str, d: &Design| {
        let p = d.certificate.as_ref().and_then(|c| c.performance.as_ref());
        any |= p.is_some();
        t.push_row([
            name.to_string(),
            d.model.as_str().to_string(),
            match d.objective {
                Objective::RobustStability => "stability".into(),
                Objective::RobustPerformance => "performance".into(),
            },
            opt(p.map(|p| p.mu_peak_upper), 4),
            opt(p.map(|p| p.mu_peak_lower), 4),
            opt(p.map(|p| p.omega_peak), 3),
            opt(p.and_then(|p| p.worst_norm), 4),
            p.map(|p| {
                format!(
                    "{:.4} ({}/{} unstable, box {:.3})",
                    p.sampled.worst_norm, p.sampled.unstable, p.sampled.count, p.sampled.box_scale
                )
            })
            .unwrap_or_else(|| "—".into()),
        ]);
    };
    for s in structures {
        row(&s.name, &s.flexible);
        row(&s.name, &s.rigid);
    }
    if let Some(b) = baseline {
        row("[controller]", b);
    }
    any.then_some(t)
}

/// μ upper and lower bounds against frequency for each certified design.
pub fn mu_figure(structures: &[StructureDesigns], baseline: Option<&Design>) -> LinePlot {
    let mut p = LinePlot::new(
        "μ of Q22 on the flexible uncertain plant (Eq. (8) structure, box-normalized)",
        "frequency ω (rad/s)",
        "μ",
    );
    p.x_log = true;
    let mut add = |name: &str, d: &Design| {
        if let Some(c) = &d.certificate {
            // ω = 0 has no place on a log axis
            let pts: Vec<(f64, f64, f64)> = c
                .omega_rad_s
                .iter()
                .zip(&c.mu_upper)
                .zip(&c.mu_lower)
                .filter(|((w, _), _)| **w > 0.0)
                .map(|((w, u), l)| (*w, *u, *l))
                .collect();
            let w: Vec<f64> = pts.iter().map(|t| t.0).collect();
            p.series.push(Series::new(
                format!("{name}: upper"),
                w.clone(),
                pts.iter().map(|t| t.1).collect(),
            ));
            p.series.push(Series::new(
                format!("{name}: lower"),
                w.clone(),
                pts.iter().map(|t| t.2).collect(),
            ));
            // the cover in the upper bound's colour, dotted
            if let (Some(a), Some((lo, hi))) = (&c.axis_certificate, w.first().zip(w.last())) {
                let style = LineStyle {
                    dash: Dash::Dotted,
                    ..LineStyle::nth(p.series.len() - 2)
                };
                p.series
                    .push(cover_series(&format!("{name}: "), a, (*lo, *hi), style));
            }
        }
    };
    for s in structures {
        add(&format!("{} flexible", s.name), &s.flexible);
        add(&format!("{} rigid", s.name), &s.rigid);
    }
    if let Some(b) = baseline {
        add("[controller]", b);
    }
    p
}

/// The D–K history: the design-grid peak against iteration.
pub fn history_figure(structures: &[StructureDesigns]) -> LinePlot {
    let mut p = LinePlot::new(
        "D–K iteration: peak of the mixed-μ upper bound on the design grid",
        "iteration",
        "μ peak (design model)",
    );
    for s in structures {
        for d in [&s.flexible, &s.rigid] {
            if d.iterations.is_empty() {
                continue;
            }
            p.series.push(Series::new(
                format!("{} {}", s.name, d.model.as_str()),
                d.iterations.iter().map(|i| i.k as f64).collect(),
                d.iterations.iter().map(|i| i.mu_peak).collect(),
            ));
        }
    }
    p
}

/// Crosses at (re, im) of half-size (hx, hy), as one series broken by NaN between them.
fn crosses(points: &[[f64; 2]], hx: f64, hy: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for p in points {
        for (dx, dy) in [(-hx, 0.0), (hx, 0.0)] {
            x.push(p[0] + dx);
            y.push(p[1] + dy);
        }
        x.push(f64::NAN);
        y.push(f64::NAN);
        for (dx, dy) in [(0.0, -hy), (0.0, hy)] {
            x.push(p[0] + dx);
            y.push(p[1] + dy);
        }
        x.push(f64::NAN);
        y.push(f64::NAN);
    }
    (x, y)
}

/// Sampled exact plants drawn in the pole map (of the 1000 certified).
pub const POLE_MAP_SAMPLES: usize = 200;

/// A pole's cross spans this fraction of the map's range on each axis: small enough that
/// the crosses of a sampled cluster stay apart, large enough to see…
const CROSS_SIZE: f64 = 0.006;
/// …and a nominal pole's cross is this much larger, to stand out of its samples' cloud.
const NOMINAL_CROSS: f64 = 2.5;
/// The map's range on an axis is at least this (1/s or rad/s): poles all on the real axis
/// still get crosses of a visible height.
const MIN_POLE_SPAN: f64 = 1e-3;

/// The closed-loop pole map of one design: its nominal flexible loop and sampled exact
/// plants inside the margin box.
pub fn pole_figure(d: &Design) -> Option<LinePlot> {
    let nominal = d.nominal_flexible.as_ref()?;
    let mut p = LinePlot::new(
        format!(
            "closed-loop poles: {}, {} design, on the flexible plant",
            d.structure,
            d.model.as_str()
        ),
        "real part (1/s)",
        "imaginary part (rad/s)",
    );
    let all: Vec<[f64; 2]> = nominal
        .poles
        .iter()
        .chain(
            d.certificate
                .iter()
                .flat_map(|c| c.sampled.poles.iter().take(POLE_MAP_SAMPLES).flatten()),
        )
        .copied()
        .collect();
    let span = |k: usize| {
        let (lo, hi) = all
            .iter()
            .map(|q| q[k])
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        (hi - lo).max(MIN_POLE_SPAN)
    };
    let (hx, hy) = (CROSS_SIZE * span(0), CROSS_SIZE * span(1));
    if let Some(c) = &d.certificate {
        let pts: Vec<[f64; 2]> = c
            .sampled
            .poles
            .iter()
            .take(POLE_MAP_SAMPLES)
            .flatten()
            .copied()
            .collect();
        let (x, y) = crosses(&pts, hx, hy);
        p.series.push(Series::new(
            format!(
                "{} sampled exact plants (box {:.3} of the ranges)",
                c.sampled.poles.len().min(POLE_MAP_SAMPLES),
                c.sampled.box_scale
            ),
            x,
            y,
        ));
    }
    let (x, y) = crosses(&nominal.poles, NOMINAL_CROSS * hx, NOMINAL_CROSS * hy);
    p.series.push(Series::new("nominal flexible plant", x, y));
    p.vertical_markers = vec![super::svg::Marker::new(0.0, "Re = 0")];
    Some(p)
}

/// Step responses of the tracked outputs (unit step on each one's reference, scaled
/// signals): nominal and sampled exact plants.
pub fn step_figure(d: &Design) -> Option<LinePlot> {
    let steps = d.steps.as_ref()?;
    let mut p = LinePlot::new(
        format!(
            "tracked outputs' step responses: {}, {} design, flexible plant",
            d.structure,
            d.model.as_str()
        ),
        "time (s)",
        "output / its scale (step r = 1 scale)",
    );
    for (name, y) in &steps.nominal.outputs {
        p.series.push(Series::new(
            format!("{name}, nominal"),
            steps.nominal.t_s.clone(),
            y.clone(),
        ));
    }
    for (k, (_, s)) in steps.sampled.iter().enumerate() {
        for (name, y) in &s.outputs {
            let label = if k == 0 {
                format!("{name}, {} sampled exact plants", steps.sampled.len())
            } else {
                String::new()
            };
            p.series.push(Series::new(label, s.t_s.clone(), y.clone()));
        }
    }
    Some(p)
}

/// The design part of report.md.
pub fn design_markdown(structures: &[StructureDesigns], baseline: Option<&Design>) -> String {
    let mut s = String::from("\n## Designs\n\n");
    let lft = structures
        .iter()
        .flat_map(|st| [&st.flexible, &st.rigid])
        .chain(baseline)
        .find_map(|d| d.certificate.as_ref().and_then(|c| c.lft))
        .map(|l| match l {
            crate::problem::LftChoice::Exact => "the exact LFT of the parametric plant",
            crate::problem::LftChoice::FirstOrder => "the first-order Eq. (8) LFT",
        })
        .unwrap_or("its LFT");
    s += &format!("Every μ figure is on the FLEXIBLE uncertain plant ({lft}, box-normalized: margin = fraction of the stated ranges guaranteed); the exact-plant columns test the parametric model itself.\n\n");
    s += &comparison_table(structures, baseline).to_markdown();
    if let Some(t) = performance_table(structures, baseline) {
        s += "\n### Robust performance\n\nμ_RP is μ with the performance channels closed by the fictitious full block Δ_p (seed \"Performance Robustness\"): μ_RP < 1 means ‖T_p‖_∞ < 1 on the weighted errors and controls for every δ in the box, and every exact plant in the box scaled by min(1, 1/μ_RP) has ‖T_p‖ ≤ μ_RP (main loop theorem); the lower bound's δ leaves ‖T_p‖ ≥ μ_RP lower at its frequency.\n\n";
        s += &t.to_markdown();
    }
    s += "\n![μ of each design](mu_designs.svg)\n\n![D–K history](dk_history.svg)\n";
    for st in structures {
        for d in [&st.flexible, &st.rigid] {
            let tag = format!("{}_{}", st.name, d.model.as_str());
            if d.nominal_flexible.is_some() {
                s += &format!("\n![closed-loop poles](poles_{tag}.svg)\n");
            }
            if d.steps.is_some() {
                s += &format!("\n![step responses](steps_{tag}.svg)\n");
            }
        }
    }
    for st in structures {
        for d in [&st.flexible, &st.rigid] {
            s += &format!(
                "\n### {} designed on the {} model\n\n",
                st.name,
                d.model.as_str()
            );
            if let Some(f) = d.stabilization_failure() {
                s += &format!("Stabilization FAILED: {}.\n", f.consequence);
                continue;
            }
            let mut t = Table::new(["parameter", "value (physical units)"]);
            for (l, v) in &d.parameters {
                t.push_row([l.clone(), format!("{v:.6}")]);
            }
            s += &t.to_markdown();
            if d.starts.len() > 1 {
                let mut t = Table::new([
                    "start: abscissa below (rad/s)",
                    "reached (rad/s)",
                    "design-grid peak",
                    "D–K iterations",
                    "kept",
                ]);
                for st in &d.starts {
                    t.push_row([
                        format!("−{}", st.start_damping_rad_s),
                        format!("{:.4}", st.abscissa),
                        st.design_peak
                            .map_or("not stabilized".into(), |p| format!("{p:.4}")),
                        st.iterations.to_string(),
                        if st.kept { "yes" } else { "" }.into(),
                    ]);
                }
                s += "\nD–K starts (the design with the lowest design-grid peak is kept):\n\n";
                s += &t.to_markdown();
            }
            let mut h = Table::new(["k", "μ peak", "ω (rad/s)", "step", "time (s)"]);
            for i in &d.iterations {
                h.push_row([
                    i.k.to_string(),
                    format!("{:.4}", i.mu_peak),
                    format!("{:.3}", i.omega_peak),
                    format!("{:.2e}", i.step),
                    format!("{:.1}", i.time_s),
                ]);
            }
            s += "\n";
            s += &h.to_markdown();
            for f in d.certificate.iter().flat_map(|c| c.verdict()) {
                s += &format!("\n**{}**: {}.\n", f.finding, f.consequence);
            }
        }
    }
    s
}

/// The terminal summary of the designs.
pub fn terminal_summary(structures: &[StructureDesigns], baseline: Option<&Design>) -> String {
    let mut s = comparison_table(structures, baseline).to_terminal(Border::Box);
    if let Some(t) = performance_table(structures, baseline) {
        s += "\nrobust performance (μ with the performance block Δ_p):\n";
        s += &t.to_terminal(Border::Box);
    }
    s
}
