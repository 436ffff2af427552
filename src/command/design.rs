//! `design`: the analysis of `analyze`, then for each structure asked a design on the
//! flexible and on the rigid model, each certified on the flexible uncertain plant, beside
//! the file's `[controller]`; as report.json's value (the analysis keys plus `design`) and,
//! when given a directory, every file `hsv-synth design` writes. A run whose designs break
//! a rule ([`crate::report::design_report::failures`]) still returns everything found,
//! with the failures listed.

use super::analyze::run_analysis;
use super::{Observer, RunOptions};
use crate::error::Error;
use crate::problem::design::StructureSpec;
use crate::problem::Problem;
use crate::report::design_report::{design_report_json, failures, write_design, RunTimes};
use crate::report::OutputDir;
use crate::synthesis::pipeline::{Design, DesignSettings, Pipeline, StructureDesigns};
use crate::synthesis::SynthesisError;
use crate::uncertainty::Analysis;
use serde_json::Value;
use std::path::Path;
use std::time::Instant;

/// A finished `design`.
pub struct DesignRun {
    pub analysis: Analysis,
    pub structures: Vec<StructureDesigns>,
    pub baseline: Option<Design>,
    /// one line per broken rule; empty when the run succeeded
    pub failures: Vec<String>,
    /// report.json's value
    pub report: Value,
    /// where the files went, when a directory was given
    pub out: Option<OutputDir>,
    /// seconds from `start` to the report (report.json's `design.time_s`)
    pub time_s: f64,
}

/// The structures asked by name (default: the file's default structure).
pub fn structures<'a>(
    problem: &'a Problem,
    asked: &[String],
) -> Result<Vec<&'a StructureSpec>, Error> {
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

/// Designs `specs` of `problem`: the analysis, then the pipeline, shown as the phases
/// "sampling" and "designs" (a message per stage); with `out`, every file written there.
/// `start` is when the run began, for `design.time_s`.
pub fn run(
    problem: &Problem,
    specs: &[&StructureSpec],
    options: &RunOptions,
    out: Option<&Path>,
    observer: &dyn Observer,
    start: Instant,
) -> Result<DesignRun, Error> {
    let seed = options.seed.unwrap_or(problem.seed);
    let analysis_start = Instant::now();
    let analysis = run_analysis(
        problem,
        &RunOptions {
            refine: false,
            ..*options
        },
        observer,
    )?;
    let analysis_s = analysis_start.elapsed().as_secs_f64();
    let settings = DesignSettings::from_problem(problem, seed)?;
    let pipeline = Pipeline::new(problem, settings, Some(&analysis))?;

    let stages = 2 * specs.len() as u64 + u64::from(problem.controller.is_some());
    observer.start("designs", stages);
    let (structures, baseline) = pipeline.run(specs, &|m: &str| observer.message(m), &|| {
        observer.advance(1)
    })?;
    observer.finish();

    let failures = failures(&structures);
    let time_s = start.elapsed().as_secs_f64();
    let times = RunTimes {
        total_s: time_s,
        analysis_s,
    };
    let out = match out {
        Some(dir) => {
            let mut out = OutputDir::create(dir)?;
            write_design(
                &mut out,
                problem,
                &analysis,
                &structures,
                baseline.as_ref(),
                &failures,
                times,
            )?;
            Some(out)
        }
        None => None,
    };
    let report = design_report_json(
        problem,
        &analysis,
        &structures,
        baseline.as_ref(),
        &failures,
        times,
    );
    Ok(DesignRun {
        analysis,
        structures,
        baseline,
        failures,
        report,
        out,
        time_s,
    })
}
