//! The command-line program: clap arguments → validated options → library calls →
//! terminal output and reports.

mod analyze;
mod args;
mod check;
mod design;
mod mu;

pub use args::{Cli, Command, CommonArgs};

use crate::error::Error;
use clap::Parser;

/// Runs the program with the process arguments; `main` only prints the error chain.
pub fn run() -> Result<(), Error> {
    let cli = Cli::parse();
    match cli.command {
        Command::Check { problem, unscaled } => check::run(&problem, unscaled),
        Command::Analyze {
            problem,
            common,
            refine,
        } => analyze::run(&problem, &common, refine),
        Command::Design {
            problem,
            common,
            structures,
        } => design::run(&problem, &common, &structures),
        Command::Mu {
            input,
            out,
            exact,
            threads,
            quiet,
        } => {
            analyze::set_threads(threads)?;
            mu::run(&input, out.as_deref(), exact, quiet)
        }
    }
}
