//! `hsv-synth analyze P.toml [--out DIR]`: [`crate::command::analyze`] with a progress bar
//! on the sampling, then a summary table on the terminal; also the pieces every command
//! shares (the output directory, the thread pool, the progress bars).

use super::args::CommonArgs;
use crate::command::{self, Observer, RunOptions};
use crate::error::Error;
use crate::problem::Problem;
use crate::report::analysis_report::{limits_text, terminal_summary};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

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

/// The program's [`Observer`]: a progress bar per phase (none with --quiet), warnings on
/// stderr.
pub struct Bars {
    quiet: bool,
    bar: Mutex<Option<ProgressBar>>,
}

impl Bars {
    pub fn new(quiet: bool) -> Self {
        Self {
            quiet,
            bar: Mutex::new(None),
        }
    }

    fn with(&self, f: impl FnOnce(&ProgressBar)) {
        if let Some(b) = self.bar.lock().unwrap_or_else(|e| e.into_inner()).as_ref() {
            f(b);
        }
    }
}

impl Observer for Bars {
    fn start(&self, what: &str, len: u64) {
        *self.bar.lock().unwrap_or_else(|e| e.into_inner()) =
            Some(progress_bar(len, self.quiet, what));
    }
    fn advance(&self, n: u64) {
        self.with(|b| b.inc(n));
    }
    fn message(&self, text: &str) {
        self.with(|b| b.set_message(text.to_string()));
    }
    fn finish(&self) {
        if let Some(b) = self.bar.lock().unwrap_or_else(|e| e.into_inner()).take() {
            b.finish_and_clear();
        }
    }
    fn warning(&self, text: &str) {
        eprintln!("warning: {text}");
    }
}

/// Loads a problem file, printing its warnings.
pub fn load(path: &Path) -> Result<Problem, Error> {
    let problem = Problem::load(path)?;
    for w in &problem.warnings {
        eprintln!("warning: {w}");
    }
    Ok(problem)
}

/// The flags as the library's options.
pub fn options(common: &CommonArgs, refine: bool) -> RunOptions {
    RunOptions {
        seed: common.seed,
        unscaled: common.unscaled,
        refine,
    }
}

pub fn run(path: &Path, common: &CommonArgs, refine: bool) -> Result<(), Error> {
    set_threads(common.threads)?;
    let problem = load(path)?;
    let out = output_dir(path, common.out.as_deref());
    let run = command::analyze::run(
        &problem,
        &options(common, refine),
        Some(&out),
        &Bars::new(common.quiet),
    )?;
    print!("{}", terminal_summary(&run.analysis));
    print!("{}", limits_text(&problem));
    if let Some(out) = &run.out {
        print!("{}", out.summary());
    }
    Ok(())
}
