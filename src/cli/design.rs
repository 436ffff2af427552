//! `hsv-synth design P.toml [--structure NAME ...]`: the analysis of `analyze`, then for
//! each structure asked a design on the flexible and on the rigid model, each certified
//! on the flexible uncertain plant, beside the file's `[controller]`. Writes report.json
//! (the analysis keys plus `design`), report.md, additive.csv and the SVG figures, and
//! prints a comparison table. Exit code 1 when a design failed (a structure that cannot
//! stabilize, or sampled exact plants inside the certified box that are unstable), with
//! everything found written.

use super::analyze::{load, output_dir, progress_bar, run_analysis, set_threads};
use super::args::CommonArgs;
use crate::error::Error;
use crate::problem::design::StructureSpec;
use crate::report::analysis_report::{
    report_json, report_markdown, terminal_summary as analysis_summary, write_analysis_figures,
};
use crate::report::design_report::{
    design_markdown, design_section, history_figure, mu_figure as designs_figure, pole_figure,
    step_figure, terminal_summary, StructureDesigns,
};
use crate::report::OutputDir;
use crate::synthesis::pipeline::{baseline, design, DesignSettings};
use crate::synthesis::plant::design_model::ModelKind;
use crate::synthesis::SynthesisError;
use std::path::Path;
use std::time::Instant;

pub fn run(path: &Path, common: &CommonArgs, asked: &[String]) -> Result<(), Error> {
    set_threads(common.threads)?;
    let start = Instant::now();
    let problem = load(path)?;
    let spec = problem.design.as_ref().ok_or(SynthesisError::NoDesign)?;
    let names: Vec<String> = if asked.is_empty() {
        vec![spec.default_structure().name.clone()]
    } else {
        asked.to_vec()
    };
    let valid = spec
        .structures
        .iter()
        .map(|s| s.name.as_str())
        .collect::<Vec<_>>()
        .join(", ");
    let mut specs = Vec::new();
    for n in &names {
        specs.push(
            spec.structure(n)
                .ok_or_else(|| SynthesisError::UnknownStructure {
                    name: n.clone(),
                    valid: valid.clone(),
                })?,
        );
    }
    if common.unscaled {
        eprintln!(
            "note: design works in scaled signals; --unscaled applies to the analysis part only"
        );
    }
    let seed = common.seed.unwrap_or(problem.seed);
    let analysis = run_analysis(&problem, common, false)?;

    let a = &problem.analysis;
    let mut ds = DesignSettings::default();
    ds.stabilize.margin_rad_s = spec.settings.stabilization_margin_rad_s;
    ds.stabilize.random_starts = spec.settings.random_starts;
    ds.stabilize.seed = seed;
    ds.dk.omega_min_rad_s = a.omega_min_rad_s;
    ds.dk.omega_max_rad_s = a.omega_max_rad_s;
    ds.certify.omega_min_rad_s = a.omega_min_rad_s;
    ds.certify.omega_max_rad_s = a.omega_max_rad_s;
    ds.certify.points = ds.dk.grid_points * ds.dk.dense_factor;
    ds.certify.exact.seed = seed;

    let stages = 2 * specs.len() as u64 + u64::from(problem.controller.is_some());
    let bar = progress_bar(stages, common.quiet, "designs");
    let note = |m: &str| bar.set_message(m.to_string());
    // the designs on the two models and the baseline's certification share nothing and
    // each has stretches that keep one core only: run them side by side (the results do
    // not depend on it)
    let one = |s: &StructureSpec, kind| {
        let d = design(&problem, s, kind, &ds, &note);
        bar.inc(1);
        d
    };
    let (designs, baseline) = rayon::join(
        || {
            specs
                .iter()
                .map(|s| {
                    let (f, r) =
                        rayon::join(|| one(s, ModelKind::Flexible), || one(s, ModelKind::Rigid));
                    Ok::<_, SynthesisError>((*s, f?, r?))
                })
                .collect::<Result<Vec<_>, _>>()
        },
        || {
            problem.controller.as_ref().map(|c| {
                note("[controller]: certifying");
                let b = baseline(&problem, c, &ds.certify);
                bar.inc(1);
                b
            })
        },
    );
    let baseline = baseline.transpose()?;
    let mut results = Vec::new();
    let mut failures = Vec::new();
    for (s, flexible, rigid) in designs? {
        for d in [&flexible, &rigid] {
            if let Some(st) = d.stabilization.as_ref().filter(|st| !st.stable) {
                failures.push(format!(
                    "structure `{}` cannot stabilize the {} model: best nominal spectral abscissa {:.4} rad/s after {} starts (needed < −{})",
                    s.name,
                    d.model.as_str(),
                    st.abscissa,
                    st.starts.len(),
                    st.margin_rad_s
                ));
            }
        }
        if let Some(c) = &flexible.certificate {
            if c.sampled.unstable > 0 {
                failures.push(format!(
                    "structure `{}` (flexible design): {} of {} sampled exact plants inside the certified box (scale {:.3} of the ranges) are unstable: the LFT's linearization error (with the exact LFT, a defect); the μ margin does not hold for the exact plant",
                    s.name, c.sampled.unstable, c.sampled.count, c.sampled.box_scale
                ));
            }
            if let Some(scale) = c.exact_unstable_inside() {
                failures.push(format!(
                    "structure `{}` (flexible design): the exact plant is unstable at {:.4} of the ranges, inside the certified box (scale {:.3}): the LFT's linearization error (with the exact LFT, a defect); the μ margin does not hold for the exact plant",
                    s.name, scale, c.sampled.box_scale
                ));
            }
            if let Some(p) = c.performance.as_ref().filter(|p| !p.sampled.within_bound) {
                failures.push(format!(
                    "structure `{}` (flexible design): robust performance does not hold as certified: of {} sampled exact plants in the box scaled by {:.3}, {} are unstable and the largest weighted ‖T_p‖ is {:.4} against μ_RP upper {:.4}",
                    s.name, p.sampled.count, p.sampled.box_scale, p.sampled.unstable, p.sampled.worst_norm, p.mu_peak_upper
                ));
            }
        }
        if flexible.iterations.len() > 1
            && flexible
                .iterations
                .iter()
                .skip(1)
                .all(|i| i.mu_peak >= flexible.iterations[0].mu_peak)
        {
            eprintln!(
                "note: the D–K iteration of `{}` did not improve on its start ({:.4})",
                s.name, flexible.iterations[0].mu_peak
            );
        }
        results.push(StructureDesigns {
            name: s.name.clone(),
            flexible,
            rigid,
        });
    }
    bar.finish_and_clear();

    let mut out = OutputDir::create(output_dir(path, common.out.as_deref()))?;
    write_analysis_figures(&mut out, &analysis)?;
    out.write_svg(
        "mu_designs.svg",
        &designs_figure(&results, baseline.as_ref()),
    )?;
    out.write_svg("dk_history.svg", &history_figure(&results))?;
    for st in &results {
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
    let md = report_markdown(&problem, &analysis) + &design_markdown(&results, baseline.as_ref());
    out.write_str("report.md", &md)?;
    let mut json = report_json(&problem, &analysis);
    json["design"] = design_section(&results, baseline.as_ref());
    json["design"]["failures"] = serde_json::json!(failures);
    json["design"]["time_s"] = serde_json::json!(start.elapsed().as_secs_f64());
    out.write_json("report.json", &json)?;
    print!("{}", analysis_summary(&analysis));
    print!("{}", terminal_summary(&results, baseline.as_ref()));
    print!("{}", out.summary());
    println!("design finished in {:.1} s", start.elapsed().as_secs_f64());
    if !failures.is_empty() {
        return Err(Error::Analysis(format!(
            "design failed (everything found is written):\n  {}",
            failures.join("\n  ")
        )));
    }
    Ok(())
}
