//! `hsv-synth check P.toml`: the problem's warnings on stderr, then the text of
//! [`crate::command::check::summary`].

use crate::command::check::summary;
use crate::error::Error;
use crate::problem::Problem;
use std::path::Path;

pub fn run(path: &Path, unscaled: bool) -> Result<(), Error> {
    let problem = Problem::load(path)?;
    for w in &problem.warnings {
        eprintln!("warning: {w}");
    }
    print!("{}", summary(&problem, unscaled)?);
    Ok(())
}
