//! `analyze`: the seed's uncertainty models and open-loop analysis of a problem, as
//! report.json's value and, when given a directory, every file `hsv-synth analyze` writes
//! (report.json, report.md, additive.csv, fig5–7.svg, mu_q22.svg).

use super::{Observer, RunOptions};
use crate::error::Error;
use crate::problem::Problem;
use crate::report::analysis_report::{report_json, write_analysis};
use crate::report::OutputDir;
use crate::uncertainty::{
    additive_sample_count, analyze, AdditiveSettings, Analysis, AnalysisSettings,
};
use serde_json::Value;
use std::path::Path;

/// A finished `analyze`.
pub struct AnalyzeRun {
    pub analysis: Analysis,
    /// report.json's value
    pub report: Value,
    /// where the files went, when a directory was given
    pub out: Option<OutputDir>,
}

/// The analysis, its sampling shown as the phase "sampling" and its warnings passed on;
/// `analyze` and `design` both run it.
pub fn run_analysis(
    problem: &Problem,
    options: &RunOptions,
    observer: &dyn Observer,
) -> Result<Analysis, Error> {
    let settings = AnalysisSettings {
        seed: options.seed.unwrap_or(problem.seed),
        unscaled: options.unscaled,
        refine: options.refine,
    };
    let n = additive_sample_count(
        &problem.plant,
        &AdditiveSettings {
            samples: problem.analysis.samples,
            ..Default::default()
        },
    );
    observer.start("sampling", n);
    let analysis = analyze(problem, &settings, &|k| observer.advance(k))?;
    observer.finish();
    for w in &analysis.warnings {
        observer.warning(&w.to_string());
    }
    Ok(analysis)
}

/// The analysis of `problem` and its report; with `out`, every file written there.
pub fn run(
    problem: &Problem,
    options: &RunOptions,
    out: Option<&Path>,
    observer: &dyn Observer,
) -> Result<AnalyzeRun, Error> {
    let analysis = run_analysis(problem, options, observer)?;
    let out = match out {
        Some(dir) => {
            let mut out = OutputDir::create(dir)?;
            write_analysis(&mut out, problem, &analysis)?;
            Some(out)
        }
        None => None,
    };
    let report = report_json(problem, &analysis);
    Ok(AnalyzeRun {
        analysis,
        report,
        out,
    })
}
