//! `hsv-synth mu INPUT.json [--out FILE]`: [`crate::command::mu`] with a progress bar, its
//! JSON on standard output or in FILE.

use super::analyze::Bars;
use crate::command::mu::{read_input, solve};
use crate::error::Error;
use std::path::Path;

pub fn run(input: &Path, out: Option<&Path>, exact_lmi: bool, quiet: bool) -> Result<(), Error> {
    let parsed = read_input(input)?;
    let output = solve(&parsed, exact_lmi, &Bars::new(quiet))?;
    let json = serde_json::to_string_pretty(&output).map_err(|e| Error::Analysis(e.to_string()))?;
    match out {
        // atomic: a reader (or a run stopped half-way) never sees half a file
        Some(p) => crate::report::write_atomic(p, (json + "\n").as_bytes())?,
        None => println!("{json}"),
    }
    Ok(())
}
