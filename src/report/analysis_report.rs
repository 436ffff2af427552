//! What `hsv-synth analyze` writes: report.json (the contract of architecture.md),
//! additive.csv, fig5.svg (Δa*, seed Fig. 5), fig6.svg (Δ_rigid and parametric+rigid,
//! Fig. 6), fig7.svg (Δ_rigid against Δ_cs, Fig. 7) and report.md; and the summary table
//! printed on the terminal.

use super::{
    additive_table, to_db, Align, Border, LinePlot, Marker, OutputDir, ReportError, Series, Table,
};
use crate::model::{Pole, Stability};
use crate::problem::{CertifyOn, Problem};
use crate::uncertainty::{Analysis, CheckStatus, Factorization, LftModel};
use serde_json::{json, Value};
use std::fmt::Write as _;

/// Damping below which a complex pole pair is marked on the plots as a mode.
const MODE_DAMPING: f64 = 0.3;

fn markers(poles: &[Pole]) -> Vec<Marker> {
    let mut out = Vec::new();
    for p in poles {
        if p.im > 0.0 && p.damping < MODE_DAMPING {
            out.push(Marker::new(
                p.omega_rad_s,
                format!("mode {:.2} rad/s", p.omega_rad_s),
            ));
        } else if p.stability == Stability::Unstable && p.im >= 0.0 {
            out.push(Marker::new(
                p.omega_rad_s,
                format!("unstable pole {:.3} rad/s", p.omega_rad_s),
            ));
        }
    }
    out
}

fn db(v: &[f64]) -> Vec<f64> {
    v.iter().map(|&x| to_db(x)).collect()
}

fn check_passed(a: &Analysis, name: &str) -> Value {
    match a
        .assumptions
        .iter()
        .find(|c| c.name == name)
        .map(|c| c.status)
    {
        Some(CheckStatus::Pass) => Value::Bool(true),
        Some(CheckStatus::Violated) => Value::Bool(false),
        _ => Value::Null,
    }
}

fn lft_json(m: &LftModel, a: &Analysis) -> Value {
    json!({
        "factorization": m.factorization.as_str(),
        "blocks": m.structure(),
        "total_size": m.total_size(),
        "max_reconstruction_error": m.max_reconstruction_error(),
        "linearization_error": a.linearization.max_relative,
        "linearization_error_at_omega_rad_s": a.linearization.at_omega_rad_s,
    })
}

/// report.json: the contract keys (problem, plant, lft, assumptions, additive) and more.
pub fn report_json(problem: &Problem, a: &Analysis) -> Value {
    let plant = problem.plant.nominal();
    let delta_a_stable = check_passed(a, "delta_a_stable");
    json!({
        "problem": {
            "name": problem.name,
            "path": problem.path.display().to_string(),
            "seed": a.seed,
            "scaling": a.scaling,
        },
        "plant": {
            "states": plant.n_states(),
            "inputs": plant.n_inputs(),
            "outputs": plant.n_outputs(),
            "poles": a.poles.iter().map(|p| json!({"re": p.re, "im": p.im})).collect::<Vec<_>>(),
            "unstable_poles": a.unstable_poles,
        },
        "lft": lft_json(&a.lft_separate, a),
        "lft_joint": lft_json(&a.lft_joint, a),
        "lft_exact": a.lft_exact.as_ref().map(|(m, r)| json!({
            "factorization": m.factorization.as_str(),
            "blocks": m.structure(),
            "total_size": m.total_size(),
            "repetitions": r.repetitions,
            "total_built": r.total_built,
            "reconstruction_error": r.reconstruction_error,
            "checked_points": r.checked_points,
            "further_tolerance": r.further_tolerance,
            "word_order": r.word_order,
            "linearization_error": a.exact_linearization.as_ref().map(|l| l.max_relative),
        })),
        "lft_exact_unavailable": a.exact_unavailable,
        "assumptions": {
            "nominal_closed_loop_stable": check_passed(a, "nominal_closed_loop_stable"),
            "unstable_pole_count_invariant": check_passed(a, "unstable_pole_count_invariant"),
            "delta_a_unstable": match delta_a_stable { Value::Bool(b) => Value::Bool(!b), v => v },
            "samples": a.additive.total.samples.len(),
            "checks": a.assumptions,
        },
        "additive": {
            "csv": "additive.csv",
            "peak_omega_rad_s": a.additive.peak_omega_rad_s(),
            "peak_db": to_db(a.additive.total.peak(&a.omega_rad_s).1),
            "refinement_max_raise_db": a.additive.refinement.as_ref().map(|r| r.max_raise_db),
        },
        "warnings": a.warnings.iter().map(|w| w.to_string()).collect::<Vec<_>>(),
        "closed_loop": a.closed_loop.as_ref().map(closed_loop_json),
        "limits": limits_json(problem),
    })
}

/// The limits of performance of every `[design]` structure
/// ([`crate::synthesis::limits`]; the scaled signals), or why a structure has none.
fn limits_json(problem: &Problem) -> Value {
    let Some(d) = &problem.design else {
        return json!([]);
    };
    let plant = match problem.nominal_scaled() {
        Ok(p) => p,
        Err(e) => return json!([{ "unavailable": e.to_string() }]),
    };
    json!(d
        .structures
        .iter()
        .map(
            |spec| match crate::synthesis::limits::structure_limits(problem, &plant, spec) {
                Ok(l) => l.json(problem),
                Err(e) => json!({ "structure": spec.name, "unavailable": e.to_string() }),
            }
        )
        .collect::<Vec<_>>())
}

/// One line per `[design]` structure: its tracked channel's RHP zeros with the ‖S‖∞ bound,
/// each input loop's disk-margin ceiling, and the stated requirements ruled out together.
pub fn limits_text(problem: &Problem) -> String {
    let Some(d) = &problem.design else {
        return String::new();
    };
    let Ok(plant) = problem.nominal_scaled() else {
        return String::new();
    };
    let mut out = String::new();
    for spec in &d.structures {
        let Ok(l) = crate::synthesis::limits::structure_limits(problem, &plant, spec) else {
            continue;
        };
        let mut parts = Vec::new();
        if let Some(Ok(c)) = &l.tracked {
            parts.push(format!(
                "tracked channel RHP zeros [{}] (‖S‖∞ ≥ {:.3})",
                c.zeros
                    .iter()
                    .map(|z| format!("{:.4}", z.zero.value().norm()))
                    .collect::<Vec<_>>()
                    .join(", "),
                c.zeros
                    .iter()
                    .map(|z| z.peak_sensitivity_bound())
                    .fold(1.0, f64::max)
            ));
        }
        for lp in l
            .loops
            .iter()
            .filter(|lp| lp.disk_margin_ceiling_db.is_finite())
        {
            parts.push(format!(
                "loop at {} (initial blend, other loops open) disk margin ≤ {:.2} dB",
                problem.inputs[lp.input].name, lp.disk_margin_ceiling_db
            ));
        }
        for u in &l.unreachable {
            parts.push(format!(
                "UNREACHABLE together: {} ({})",
                u.requirements.join(" and "),
                u.why
            ));
        }
        if !parts.is_empty() {
            out += &format!("Limits of `{}`: {}.\n", l.structure, parts.join("; "));
        }
    }
    out
}

fn lft_mu_json(m: &crate::uncertainty::LftMu) -> Value {
    json!({
        "structure": m.structure.blocks().iter().map(|b| json!({"kind": "real", "size": b.rows()})).collect::<Vec<_>>(),
        "peak_upper": m.mu.peak.bounds.upper,
        "peak_lower": m.mu.peak.bounds.lower,
        "omega_peak_rad_s": m.mu.peak.omega_rad_s,
        "worst_delta": m.worst_delta,
        "worst_delta_exact_closed_loop_stable": m.worst_exact.as_ref().map(|p| p.stable),
        "crossing": m.crossing,
    })
}

fn closed_loop_json(c: &crate::uncertainty::ClosedLoopAnalysis) -> Value {
    let mu = &c.mu;
    json!({
        "nominal_stable": c.poles.stable,
        "poles": c.poles.poles.iter().map(|p| json!({"re": p.re, "im": p.im})).collect::<Vec<_>>(),
        "nonsquare": {
            "input": c.nonsquare.input,
            "output": c.nonsquare.output,
            "verdict": c.nonsquare.verdict,
            "frequencies": c.nonsquare.omega_rad_s.len(),
            "caveat": c.nonsquare.caveat,
        },
        "lft_used": c.lft_used.as_str(),
        "certified_on": c.certified_upper().1.as_str(),
        "axis_certificate": match &c.axis { Some(Ok(cert)) => json!(cert), _ => Value::Null },
        "axis_unavailable": match &c.axis { Some(Err(why)) => json!(why), _ => Value::Null },
        "stability_margin": c.stability_margin(),
        "contradiction": c.contradiction,
        "mu_q22_first_order": lft_mu_json(&c.first_order),
        "mu_q22_exact": c.exact.as_ref().map(lft_mu_json),
        "mu_q22": {
            "structure": c.structure.blocks().iter().map(|b| json!({"kind": "real", "size": b.rows()})).collect::<Vec<_>>(),
            "peak_upper": mu.peak.bounds.upper,
            "peak_lower": mu.peak.bounds.lower,
            "peak_upper_complex": mu.peak.bounds.upper_complex,
            "omega_peak_rad_s": mu.peak.omega_rad_s,
            "worst_delta": c.worst_delta,
            "worst_delta_exact_closed_loop_stable": c.worst_exact.as_ref().map(|p| p.stable),
            "worst_delta_exact_spectral_abscissa": c.worst_exact.as_ref().map(|p| p.poles.iter().map(|q| q.re).fold(f64::NEG_INFINITY, f64::max)),
            "points": mu.omega_rad_s.iter().zip(&mu.bounds).map(|(w, b)| json!({
                "omega_rad_s": w, "lower": b.lower, "upper": b.upper, "upper_complex": b.upper_complex,
                "status": format!("{:?}", b.status.upper).to_lowercase(),
            })).collect::<Vec<_>>(),
        },
    })
}

/// μ of the structured Q22 over frequency (seed Eq. (2b)): D–G upper bound, the complex
/// bound and the lower bound, linear scale.
pub fn mu_figure(a: &Analysis) -> Option<LinePlot> {
    let c = a.closed_loop.as_ref()?;
    let w = c.mu.omega_rad_s.clone();
    let pick = |f: fn(&crate::mu::MuBounds) -> f64| c.mu.bounds.iter().map(f).collect::<Vec<f64>>();
    let mut p = LinePlot::new(
        "μ of the structured Q22 with the Eq. (8) structure (seed Eq. (2b))",
        "frequency ω (rad/s)",
        "μ",
    );
    p.x_log = true;
    p.series = vec![
        Series::new(
            "upper bound, D–G (real parameters)",
            w.clone(),
            pick(|b| b.upper),
        ),
        Series::new(
            "upper bound, parameters taken as complex",
            w.clone(),
            pick(|b| b.upper_complex),
        ),
        Series::new(
            "lower bound (destabilizing real δ)",
            w.clone(),
            pick(|b| b.lower),
        ),
    ];
    if let Some(Ok(cert)) = &c.axis {
        p.series.push(super::cover_series::cover_series(
            "",
            cert,
            (w[0], w[w.len() - 1]),
            super::cover_series::COVER_STYLE,
        ));
    }
    p.vertical_markers = markers(&a.poles);
    p.x_range = Some((w[0], w[w.len() - 1]));
    Some(p)
}

fn plot(title: &str, a: &Analysis, series: Vec<(String, &[f64])>) -> LinePlot {
    let mut p = LinePlot::new(title, "frequency ω (rad/s)", "σ̄ (dB)");
    p.x_log = true;
    p.series = series
        .into_iter()
        .map(|(name, y)| Series::new(name, a.omega_rad_s.clone(), db(y)))
        .collect();
    p.vertical_markers = markers(&a.poles);
    p.x_range = Some((a.omega_rad_s[0], a.omega_rad_s[a.omega_rad_s.len() - 1]));
    p
}

/// The three figures of the seed, in its signals (scaled unless --unscaled).
pub fn figures(a: &Analysis) -> [(&'static str, LinePlot); 3] {
    let add = &a.additive;
    let mut fig5 = vec![
        ("σ̄(Ḡ)".to_string(), add.sigma_nominal.as_slice()),
        (
            "σ̄(Δa*), all parameters".to_string(),
            add.total.sigma.as_slice(),
        ),
    ];
    for g in &add.per_group {
        fig5.push((format!("σ̄(Δa*), group {}", g.name), g.sigma.as_slice()));
    }
    let fig6 = vec![
        ("σ̄(Ḡ)".to_string(), add.sigma_nominal.as_slice()),
        ("σ̄(Δa*) parametric".to_string(), add.total.sigma.as_slice()),
        (
            "σ̄(Δ_rigid) = σ̄(Ḡ − G_rigid)".to_string(),
            a.rigid.sigma_rigid_error.as_slice(),
        ),
        (
            "sup σ̄(G^i − G_rigid) parametric + rigid".to_string(),
            a.rigid.sigma_param_plus_rigid.as_slice(),
        ),
    ];
    let c = 100.0 * a.rigid.control_power_uncertainty;
    let fig7 = vec![
        (
            "σ̄(G_rigid)".to_string(),
            a.rigid.sigma_rigid_plant.as_slice(),
        ),
        (
            "σ̄(Δ_rigid)".to_string(),
            a.rigid.sigma_rigid_error.as_slice(),
        ),
        (
            format!("σ̄(Δ_cs), control power ±{c:.0} %"),
            a.rigid.sigma_control_power.as_slice(),
        ),
    ];
    [
        (
            "fig5.svg",
            plot(
                "Additive uncertainty Δa* from random parameter samples (seed Fig. 5)",
                a,
                fig5,
            ),
        ),
        (
            "fig6.svg",
            plot(
                "Neglected elastic dynamics and parametric uncertainty (seed Fig. 6)",
                a,
                fig6,
            ),
        ),
        (
            "fig7.svg",
            plot(
                "Rigid-body error against control-effectiveness uncertainty (seed Fig. 7)",
                a,
                fig7,
            ),
        ),
    ]
}

fn status_word(s: CheckStatus) -> &'static str {
    match s {
        CheckStatus::Pass => "PASS",
        CheckStatus::Violated => "VIOLATED",
        CheckStatus::NotChecked => "not checked",
    }
}

/// The assumption table (terminal and Markdown): name, status, the numbers behind it.
pub fn assumption_table(a: &Analysis) -> Table {
    let mut t = Table::new(["assumption", "status", "numbers"]);
    for c in &a.assumptions {
        let numbers = c
            .numbers
            .iter()
            .map(|(k, v)| format!("{k} = {}", short(*v)))
            .collect::<Vec<_>>()
            .join(", ");
        t.push_row([
            c.name.to_string(),
            status_word(c.status).to_string(),
            numbers,
        ]);
    }
    t
}

fn short(v: f64) -> String {
    if v == v.trunc() && v.abs() < 1e9 {
        format!("{v:.0}")
    } else if v.abs() < 1e-3 {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

fn value_at(a: &Analysis, v: &[f64], omega: f64) -> f64 {
    let k = a
        .omega_rad_s
        .iter()
        .enumerate()
        .min_by(|x, y| {
            (x.1.ln() - omega.ln())
                .abs()
                .total_cmp(&(y.1.ln() - omega.ln()).abs())
        })
        .map(|(k, _)| k)
        .unwrap_or(0);
    to_db(v[k])
}

/// The key figures: one row per uncertainty source with its peak and value at a few frequencies.
pub fn summary_table(a: &Analysis) -> Table {
    let probes = [1.0, 18.0, 60.0];
    let mut header = vec![
        "σ̄ of (dB)".to_string(),
        "peak".into(),
        "at ω (rad/s)".into(),
    ];
    header.extend(probes.iter().map(|w| format!("ω = {w}")));
    let mut t = Table::new(header).with_align(&[
        Align::Left,
        Align::Right,
        Align::Right,
        Align::Right,
        Align::Right,
        Align::Right,
    ]);
    let mut row = |name: String, v: &[f64]| {
        let k = (0..v.len())
            .max_by(|&i, &j| v[i].total_cmp(&v[j]))
            .unwrap_or(0);
        let mut r = vec![
            name,
            format!("{:.2}", to_db(v[k])),
            format!("{:.3}", a.omega_rad_s[k]),
        ];
        r.extend(probes.iter().map(|&w| format!("{:.2}", value_at(a, v, w))));
        t.push_row(r);
    };
    row("Ḡ".into(), &a.additive.sigma_nominal);
    row("Δa* (all parameters)".into(), &a.additive.total.sigma);
    for s in a.additive.per_group.iter().chain(&a.additive.per_parameter) {
        row(format!("Δa* {}", s.name), &s.sigma);
    }
    row("Δ_rigid".into(), &a.rigid.sigma_rigid_error);
    row("parametric + rigid".into(), &a.rigid.sigma_param_plus_rigid);
    row("Δ_cs".into(), &a.rigid.sigma_control_power);
    t
}

fn lft_table(a: &Analysis) -> Table {
    let mut t = Table::new(["parameter", "separate (seed Fig. 4)", "joint [A B; C D]"])
        .with_align(&[Align::Left, Align::Right, Align::Right]);
    for (s, j) in a.lft_separate.blocks.iter().zip(&a.lft_joint.blocks) {
        t.push_row([s.name.clone(), s.size.to_string(), j.size.to_string()]);
    }
    t.push_row([
        "total".to_string(),
        a.lft_separate.total_size().to_string(),
        a.lft_joint.total_size().to_string(),
    ]);
    t
}

/// report.md: what was run, the tables and the figures.
pub fn report_markdown(problem: &Problem, a: &Analysis) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Uncertainty analysis of `{}`\n", problem.name);
    if !problem.description.is_empty() {
        let _ = writeln!(s, "{}\n", problem.description);
    }
    let _ = writeln!(
        s,
        "Problem file `{}`, seed {}, {} random samples, {} frequencies from {} to {} rad/s, signals {}.\n",
        problem.path.display(),
        a.seed,
        a.additive.total.samples.len(),
        a.omega_rad_s.len(),
        a.omega_rad_s[0],
        a.omega_rad_s[a.omega_rad_s.len() - 1],
        match a.scaling.kind {
            crate::uncertainty::ScalingKind::Scaled => "scaled (G_s = S_out⁻¹ G S_in)",
            crate::uncertainty::ScalingKind::Raw => "in physical units (--unscaled)",
        }
    );
    let _ = writeln!(s, "## Open-loop poles\n");
    let mut poles = Table::new(["real", "imag", "ω (rad/s)", "damping", "stability"])
        .with_align(&[Align::Right; 5]);
    for p in &a.poles {
        poles.push_row([
            format!("{:.5}", p.re),
            format!("{:.5}", p.im),
            format!("{:.5}", p.omega_rad_s),
            format!("{:.4}", p.damping),
            format!("{:?}", p.stability).to_lowercase(),
        ]);
    }
    let _ = writeln!(s, "{}", poles.to_markdown());
    let _ = writeln!(
        s,
        "## Uncertainty sizes\n\n{}",
        summary_table(a).to_markdown()
    );
    if let Some(r) = &a.additive.refinement {
        let _ = writeln!(s, "Local maximization over the parameter box raised the sampled bound by up to {:.2} dB (sampling underestimates a sup).\n", r.max_raise_db);
    }
    let _ = writeln!(
        s,
        "![Fig. 5](fig5.svg)\n\n![Fig. 6](fig6.svg)\n\n![Fig. 7](fig7.svg)\n"
    );
    let _ = writeln!(
        s,
        "## Structured model (seed Eqs. (6)–(8))\n\nRepeated real scalar block sizes:\n\n{}",
        lft_table(a).to_markdown()
    );
    let _ = writeln!(
        s,
        "Largest reconstruction error ‖J_i − L_i R_i‖/‖J_i‖: {:.2e} (separate), {:.2e} (joint). \
         Linearization error max σ̄(F_u(P,δ) − G(δ))/σ̄(G(δ)) over the samples: {:.4} at {:.3} rad/s.\n",
        a.lft_separate.max_reconstruction_error(),
        a.lft_joint.max_reconstruction_error(),
        a.linearization.max_relative,
        a.linearization.at_omega_rad_s
    );
    let _ = writeln!(s, "## Assumptions\n\n{}", assumption_table(a).to_markdown());
    for c in &a.assumptions {
        let _ = writeln!(
            s,
            "- **{}** ({}): {}",
            c.name,
            status_word(c.status),
            c.explanation
        );
        for d in &c.details {
            let _ = writeln!(s, "  - {d}");
        }
    }
    if let Some(c) = &a.closed_loop {
        let _ = writeln!(s, "\n## Closed loop with the problem's controller\n");
        let _ = writeln!(
            s,
            "{}\n",
            problem
                .controller
                .as_ref()
                .map_or("", |k| k.description.as_str())
        );
        let _ = writeln!(s, "{}\n", closed_loop_text(c));
        let _ = writeln!(s, "![μ of Q22](mu_q22.svg)\n\n{}", c.nonsquare.caveat);
    }
    if !a.warnings.is_empty() {
        let _ = writeln!(s, "\n## Warnings\n");
        for w in &a.warnings {
            let _ = writeln!(s, "- {w}");
        }
    }
    s
}

/// Writes the analysis's CSV and figures into `out` (everything but report.md and
/// report.json, which `design` extends).
pub fn write_analysis_figures(out: &mut OutputDir, a: &Analysis) -> Result<(), ReportError> {
    out.write_csv("additive.csv", &additive_table(&a.additive, &a.rigid)?)?;
    for (name, plot) in figures(a) {
        out.write_svg(name, &plot)?;
    }
    if let Some(p) = mu_figure(a) {
        out.write_svg("mu_q22.svg", &p)?;
    }
    Ok(())
}

/// Writes every file of the analysis into `out`.
pub fn write_analysis(
    out: &mut OutputDir,
    problem: &Problem,
    a: &Analysis,
) -> Result<(), ReportError> {
    write_analysis_figures(out, a)?;
    out.write_str("report.md", &report_markdown(problem, a))?;
    out.write_json("report.json", &report_json(problem, a))?;
    Ok(())
}

fn closed_loop_text(c: &crate::uncertainty::ClosedLoopAnalysis) -> String {
    let b = &c.mu.peak.bounds;
    let model = match c.lft_used {
        Factorization::Exact => "the exact plant",
        _ => "the first-order model",
    };
    format!(
        "Nominal closed loop {}. Non-square criteria (seed Eqs. (3a)/(3b), {} frequencies): input peak {:.4} at {:.3} rad/s, output peak {:.4} at {:.3} rad/s, verdict {:?}. \
         μ(Q22) on the {} LFT with real blocks [{}]: peak upper {:.4} (D–G), {:.4} (as complex), lower {:.4}, at {:.3} rad/s{}",
        if c.poles.stable { "stable" } else { "UNSTABLE" },
        c.nonsquare.omega_rad_s.len(),
        c.nonsquare.input.peak,
        c.nonsquare.input.peak_omega_rad_s,
        c.nonsquare.output.peak,
        c.nonsquare.output.peak_omega_rad_s,
        c.nonsquare.verdict,
        lft_name(c.lft_used),
        c.structure.blocks().iter().map(|b| b.rows().to_string()).collect::<Vec<_>>().join(", "),
        b.upper,
        b.upper_complex,
        b.lower,
        c.mu.peak.omega_rad_s,
        verdict_clause(c, model),
    ) + &match (&c.worst_delta, &c.worst_exact) {
        (Some(d), Some(p)) => format!(
            " The exact plant at the lower bound's δ ({}) has closed-loop spectral abscissa {:.4} ({}).",
            d.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", "),
            p.poles.iter().map(|q| q.re).fold(f64::NEG_INFINITY, f64::max),
            if p.stable { "stable" } else { "UNSTABLE" }
        ),
        _ => String::new(),
    } + &unconverged_text(&c.mu)
        + &side_by_side_text(c)
}

/// What μ says of the box: robust stability only from a bound that holds (the axis
/// certificate's, or the grid's named as such), instability from the lower bound.
fn verdict_clause(c: &crate::uncertainty::ClosedLoopAnalysis, model: &str) -> String {
    let (upper, on) = c.certified_upper();
    let cover = match &c.axis {
        Some(Ok(cert)) => format!(
            " Over the whole frequency axis: sup_ω μ ≤ {:.4} ({} intervals of held D–G scalings, {} fallbacks; lower bound {:.4}{}).",
            cert.upper,
            cert.intervals.len(),
            cert.fallbacks.count,
            cert.lower.value,
            cert.lower.omega_rad_s.map_or(String::new(), |w| format!(" at {w:.4} rad/s")),
        ),
        Some(Err(why)) => format!(" No certificate over the whole axis ({why}): the bound holds at the grid's frequencies and refined peaks only."),
        None => " (`certify = \"grid\"`: the bound holds at the grid's frequencies and refined peaks only.)".to_string(),
    };
    if let Some(x) = &c.contradiction {
        return format!(
            ". CONTRADICTION: μ's upper bound {:.4} ({}) calls the loop robustly stable on {:.4} of the ranges, but {} of the {} sampled exact plants inside that box have an unstable closed loop, the first at δ = ({}) (scale {:.4}); along that δ the exact loop loses stability at scale {:.4}, its pole crossing the axis at {:.4} rad/s, where μ lies in [{:.4}, {:.4}]. No margin holds.",
            x.claimed_upper,
            if x.claimed_on == CertifyOn::Axis { "over the whole axis" } else { "on the grid only" },
            if x.claimed_upper > 0.0 { 1.0 / x.claimed_upper } else { f64::INFINITY },
            x.unstable,
            x.of,
            x.delta.iter().map(|d| format!("{d:.4}")).collect::<Vec<_>>().join(", "),
            x.scale,
            x.crossing_scale,
            x.crossing_omega_rad_s,
            x.mu_lower_at_crossing,
            x.mu_upper_at_crossing,
        ) + &cover;
    }
    let verdict = if c.mu.peak.bounds.lower >= 1.0 {
        format!(": {model} has a destabilizing parameter combination inside the box (lower ≥ 1)")
    } else if upper < 1.0 {
        match on {
            CertifyOn::Axis => format!(": {model} is robustly stable on the parameter box (certified upper {upper:.4} < 1 over [0, ∞]; margin {:.4})", 1.0 / upper),
            CertifyOn::Grid => format!(": upper < 1 on the grid ({model} robustly stable on the parameter box if no peak lies between grid points)"),
        }
    } else {
        String::new()
    };
    verdict + "." + &cover
}

fn lft_name(f: Factorization) -> &'static str {
    match f {
        Factorization::Exact => "exact",
        _ => "first-order",
    }
}

/// Both μ(Q22) peaks, and the exact LFT's certificate: the lower bound's δ puts an
/// eigenvalue of the exact closed loop at jω_peak.
fn side_by_side_text(c: &crate::uncertainty::ClosedLoopAnalysis) -> String {
    let peak = |m: &crate::uncertainty::LftMu| {
        let b = &m.mu.peak.bounds;
        format!(
            "{}: upper {:.4}, lower {:.4} at {:.3} rad/s (Q {}×{})",
            lft_name(m.factorization),
            b.upper,
            b.lower,
            m.mu.peak.omega_rad_s,
            m.structure.q_shape().0,
            m.structure.q_shape().1
        )
    };
    let mut s = format!("\nμ(Q22) peaks side by side: {}", peak(&c.first_order));
    if let Some(e) = &c.exact {
        s += &format!("; {}.", peak(e));
        if let Some(x) = &e.crossing {
            s += &format!(
                " With the exact LFT, the lower bound's δ (scaled to the box by 1/μ) gives the exact plant's closed loop the eigenvalue {:.6} {} {:.6}j, |λ − jω_peak|/ω_peak = {:.1e}: {}.",
                x.eigenvalue_re,
                if x.eigenvalue_im < 0.0 { '-' } else { '+' },
                x.eigenvalue_im.abs(),
                x.relative_distance,
                if x.relative_distance < 1e-8 { "the exact plant is destabilized inside the box at that δ (the lower bound is a real certificate)" } else { "NOT at jω_peak to 1e-8 (the lower bound's perturbation did not meet det(I − Q22 Δ) = 0 closely)" }
            );
        }
    } else {
        s += " (no exact LFT for this file).";
    }
    s
}

/// Where the D–G search ended without meeting its stopping test (empty if nowhere): those
/// bounds are valid, proved by their scalings, but may be less tight.
fn unconverged_text(mu: &crate::mu::SweepResult) -> String {
    let at: Vec<String> = mu
        .omega_rad_s
        .iter()
        .zip(&mu.bounds)
        .filter(|(_, b)| {
            use crate::mu::SolveStatus::{Converged, NotRun};
            !matches!(b.status.upper, Converged | NotRun)
        })
        .map(|(w, b)| format!("{w:.3} rad/s ({:?})", b.status.upper).to_lowercase())
        .collect();
    if at.is_empty() {
        return String::new();
    }
    format!(
        " The D–G search did not meet its stopping test at {} of {} frequencies: {} (valid bounds, possibly less tight).",
        at.len(),
        mu.bounds.len(),
        at.join(", ")
    )
}

/// The terminal summary.
pub fn terminal_summary(a: &Analysis) -> String {
    let cl = a
        .closed_loop
        .as_ref()
        .map(|c| closed_loop_text(c) + "\n")
        .unwrap_or_default();
    cl + &format!(
        "{}\n{}\nLFT blocks: separate {} (total {}), joint total {}; linearization error {:.4}\n{}",
        summary_table(a).to_terminal(Border::Box),
        assumption_table(a).to_terminal(Border::Box),
        a.lft_separate
            .structure()
            .iter()
            .map(|b| b.size.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        a.lft_separate.total_size(),
        a.lft_joint.total_size(),
        a.linearization.max_relative,
        exact_lft_text(a),
    )
}

/// The exact LFT's repetitions beside the first-order sizes, per parameter.
fn exact_lft_text(a: &Analysis) -> String {
    match (&a.lft_exact, &a.exact_unavailable) {
        (Some((m, r)), _) => format!(
            "Exact LFT: repetitions {} (total {}; built {}, reduced exactly), reconstruction error {:.1e} at {} points, linearization error {}\n",
            r.repetitions
                .iter()
                .map(|p| format!("{} {}→{} (first order {}/{})", p.parameter, p.built, p.reduced, p.first_order_joint, p.first_order_separate))
                .collect::<Vec<_>>()
                .join(", "),
            m.total_size(),
            r.total_built,
            r.reconstruction_error,
            r.checked_points,
            a.exact_linearization.as_ref().map_or("not computed".to_string(), |l| format!("{:.1e}", l.max_relative)),
        ),
        (None, Some(why)) => format!("Exact LFT: none ({why})\n"),
        _ => String::new(),
    }
}
