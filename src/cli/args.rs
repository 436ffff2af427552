//! Command-line definitions (clap). Turned into typed, validated options in the command
//! files; nothing here computes.

use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "hsv-synth",
    version,
    about = "Uncertainty modelling, μ analysis and robust synthesis for elastic high-speed vehicles"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Parse and validate a problem file; print the plant's size, poles and parameters.
    Check {
        /// the problem file (TOML), e.g. problems/mach8_flex.toml
        problem: PathBuf,
        /// print the plant in physical units (default: also the scaling in use)
        #[arg(long)]
        unscaled: bool,
    },
}
