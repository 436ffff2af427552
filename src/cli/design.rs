//! `hsv-synth design P.toml [--structure NAME ...]`: [`crate::command::design`] with
//! progress bars, then a comparison table on the terminal. Exit code 1 when a design failed
//! ([`crate::report::design_report::failures`]), with everything found written.

use super::analyze::{load, options, output_dir, set_threads, Bars};
use super::args::CommonArgs;
use crate::command;
use crate::error::Error;
use crate::report::analysis_report::terminal_summary as analysis_summary;
use crate::report::design_report::terminal_summary;
use crate::report::requirement_report::requirements_terminal;
use std::path::Path;
use std::time::Instant;

pub fn run(path: &Path, common: &CommonArgs, asked: &[String]) -> Result<(), Error> {
    set_threads(common.threads)?;
    let start = Instant::now();
    let problem = load(path)?;
    let specs = command::design::structures(&problem, asked)?;
    if common.unscaled {
        eprintln!(
            "note: design works in scaled signals; --unscaled applies to the analysis part only"
        );
    }
    let out = output_dir(path, common.out.as_deref());
    let run = command::design::run(
        &problem,
        &specs,
        &options(common, false),
        Some(&out),
        &Bars::new(common.quiet),
        start,
    )?;
    for st in &run.structures {
        if let Some(first) = st.flexible.dk_stalled_at() {
            eprintln!(
                "note: the D–K iteration of `{}` did not improve on its start ({first:.4})",
                st.name
            );
        }
    }
    print!("{}", analysis_summary(&run.analysis));
    print!(
        "{}",
        terminal_summary(&run.structures, run.baseline.as_ref())
    );
    print!(
        "{}",
        requirements_terminal(&run.structures, run.baseline.as_ref(), &problem.outputs)
    );
    if let Some(out) = &run.out {
        print!("{}", out.summary());
    }
    println!("design finished in {:.1} s", start.elapsed().as_secs_f64());
    if !run.failures.is_empty() {
        return Err(Error::Analysis(format!(
            "design failed (everything found is written):\n  {}",
            run.failures.join("\n  ")
        )));
    }
    Ok(())
}
