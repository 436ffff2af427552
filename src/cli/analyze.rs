//! `hsv-synth analyze P.toml [--out DIR]`: the seed's uncertainty models and open-loop
//! analysis, written as report.json, additive.csv, fig5–7.svg and report.md, with a
//! progress bar on the sampling and a summary table on the terminal.

use super::args::CommonArgs;
use crate::error::Error;
use crate::problem::Problem;
use crate::report::analysis_report::{terminal_summary, write_analysis};
use crate::report::OutputDir;
use crate::uncertainty::{
    additive_sample_count, analyze, AdditiveSettings, Analysis, AnalysisSettings,
};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// results/<problem stem>/ unless --out is given.
pub fn output_dir(problem: &Path, out: Option<&Path>) -> PathBuf {
    match out {
        Some(p) => p.to_path_buf(),
        None => {
            let stem = problem
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "problem".into());
            Path::new("results").join(stem)
        }
    }
}

/// Sets the global rayon pool once (--threads).
pub fn set_threads(threads: Option<u16>) -> Result<(), Error> {
    if let Some(n) = threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n as usize)
            .build_global()
            .map_err(|e| Error::Analysis(format!("cannot start {n} worker threads: {e}")))?;
    }
    Ok(())
}

/// A progress bar on stderr, hidden with --quiet or when stderr is not a terminal.
pub fn progress_bar(len: u64, quiet: bool, what: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    if let Ok(style) = ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} ({elapsed})")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}

/// Loads a problem file, printing its warnings.
pub fn load(path: &Path) -> Result<Problem, Error> {
    let problem = Problem::load(path)?;
    for w in &problem.warnings {
        eprintln!("warning: {w}");
    }
    Ok(problem)
}

/// The analysis with a progress bar on the sampling, printing its warnings; `analyze`
/// and `design` both run it.
pub fn run_analysis(
    problem: &Problem,
    common: &CommonArgs,
    refine: bool,
) -> Result<Analysis, Error> {
    let settings = AnalysisSettings {
        seed: common.seed.unwrap_or(problem.seed),
        unscaled: common.unscaled,
        refine,
    };
    let n = additive_sample_count(
        &problem.plant,
        &AdditiveSettings {
            samples: problem.analysis.samples,
            ..Default::default()
        },
    );
    let bar = progress_bar(n, common.quiet, "sampling");
    let analysis = analyze(problem, &settings, &|k| bar.inc(k))?;
    bar.finish_and_clear();
    for w in &analysis.warnings {
        eprintln!("warning: {w}");
    }
    Ok(analysis)
}

pub fn run(path: &Path, common: &CommonArgs, refine: bool) -> Result<(), Error> {
    set_threads(common.threads)?;
    let problem = load(path)?;
    let analysis = run_analysis(&problem, common, refine)?;
    let mut out = OutputDir::create(output_dir(path, common.out.as_deref()))?;
    write_analysis(&mut out, &problem, &analysis)?;
    print!("{}", terminal_summary(&analysis));
    print!("{}", out.summary());
    Ok(())
}
