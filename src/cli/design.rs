//! `hsv-synth design P.toml [--structure NAME ...]`: the analysis of `analyze`, then for
//! each structure asked a design on the flexible and on the rigid model, each certified
//! on the flexible uncertain plant, beside the file's `[controller]`. Writes report.json
//! (the analysis keys plus `design`), report.md, additive.csv and the SVG figures, and
//! prints a comparison table. Exit code 1 when a design failed
//! ([`crate::report::design_report::failures`]), with everything found written.

use super::analyze::{load, output_dir, progress_bar, run_analysis, set_threads};
use super::args::CommonArgs;
use crate::error::Error;
use crate::problem::design::StructureSpec;
use crate::problem::Problem;
use crate::report::analysis_report::terminal_summary as analysis_summary;
use crate::report::design_report::{failures, terminal_summary, write_design};
use crate::report::requirement_report::requirements_terminal;
use crate::report::OutputDir;
use crate::synthesis::pipeline::{DesignSettings, Pipeline};
use crate::synthesis::SynthesisError;
use std::path::Path;
use std::time::Instant;

pub fn run(path: &Path, common: &CommonArgs, asked: &[String]) -> Result<(), Error> {
    set_threads(common.threads)?;
    let start = Instant::now();
    let problem = load(path)?;
    let specs = structures(&problem, asked)?;
    if common.unscaled {
        eprintln!(
            "note: design works in scaled signals; --unscaled applies to the analysis part only"
        );
    }
    let seed = common.seed.unwrap_or(problem.seed);
    let analysis = run_analysis(&problem, common, false)?;
    let settings = DesignSettings::from_problem(&problem, seed)?;
    let pipeline = Pipeline::new(&problem, settings, Some(&analysis))?;

    let stages = 2 * specs.len() as u64 + u64::from(problem.controller.is_some());
    let bar = progress_bar(stages, common.quiet, "designs");
    let (results, baseline) =
        pipeline.run(&specs, &|m: &str| bar.set_message(m.to_string()), &|| {
            bar.inc(1)
        })?;
    bar.finish_and_clear();
    for st in &results {
        if let Some(first) = st.flexible.dk_stalled_at() {
            eprintln!(
                "note: the D–K iteration of `{}` did not improve on its start ({first:.4})",
                st.name
            );
        }
    }

    let failures = failures(&results);
    let mut out = OutputDir::create(output_dir(path, common.out.as_deref()))?;
    let elapsed = || start.elapsed().as_secs_f64();
    write_design(
        &mut out,
        &problem,
        &analysis,
        &results,
        baseline.as_ref(),
        &failures,
        elapsed(),
    )?;
    print!("{}", analysis_summary(&analysis));
    print!("{}", terminal_summary(&results, baseline.as_ref()));
    print!(
        "{}",
        requirements_terminal(&results, baseline.as_ref(), &problem.outputs)
    );
    print!("{}", out.summary());
    println!("design finished in {:.1} s", elapsed());
    if !failures.is_empty() {
        return Err(Error::Analysis(format!(
            "design failed (everything found is written):\n  {}",
            failures.join("\n  ")
        )));
    }
    Ok(())
}

/// The structures asked (`--structure`, default the file's default structure).
fn structures<'a>(problem: &'a Problem, asked: &[String]) -> Result<Vec<&'a StructureSpec>, Error> {
    let spec = problem.design.as_ref().ok_or(SynthesisError::NoDesign)?;
    if asked.is_empty() {
        return Ok(vec![spec.default_structure()]);
    }
    let valid = || {
        spec.structures
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    asked
        .iter()
        .map(|n| {
            spec.structure(n).ok_or_else(|| {
                SynthesisError::UnknownStructure {
                    name: n.clone(),
                    valid: valid(),
                }
                .into()
            })
        })
        .collect()
}
