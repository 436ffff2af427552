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
    /// Uncertainty models and open-loop analysis (seed Figs. 5–7, Eq. (8) LFT, assumption
    /// checks); writes report.json, additive.csv, fig5–7.svg and report.md.
    Analyze {
        /// the problem file (TOML)
        problem: PathBuf,
        #[command(flatten)]
        common: CommonArgs,
        /// refine the sampled sup of Δa* by local maximization over the parameter box
        #[arg(long)]
        refine: bool,
    },
    /// The analysis of `analyze`, then fixed-structure synthesis: stabilization and D–K
    /// iteration of each structure asked on the flexible and on the rigid model, both
    /// certified on the flexible uncertain plant and on sampled exact plants, beside the
    /// file's `[controller]`; writes report.json (with `design`), report.md and SVG figures.
    Design {
        /// the problem file (TOML) with a `[design]` section
        problem: PathBuf,
        #[command(flatten)]
        common: CommonArgs,
        /// a structure of the file's `[design]` to design (repeatable; default: the file's
        /// default structure)
        #[arg(long = "structure", value_name = "NAME")]
        structures: Vec<String>,
    },
    /// μ bounds of given complex matrices for a given block structure (JSON in, JSON out;
    /// the contract of architecture.md), or of a frequency response as a warm-started
    /// sweep when the input gives "omega_rad_s".
    Mu {
        /// input JSON: {"blocks": [...], "matrices": [{"re": [[..]], "im": [[..]]}],
        /// "omega_rad_s": [..] (optional: one strictly increasing frequency per matrix)}
        input: PathBuf,
        /// write the result here instead of standard output
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// also solve the optimal-D and D–G bounds to optimality as LMIs in clarabel
        /// (the exact reference; seconds per matrix at 20+ blocks)
        #[arg(long)]
        exact: bool,
        /// worker threads (default: all cores)
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
        threads: Option<u16>,
        /// no progress bar
        #[arg(long)]
        quiet: bool,
    },
}

/// Flags shared by the analysis commands.
#[derive(Debug, clap::Args)]
pub struct CommonArgs {
    /// output directory (default `results/<problem stem>/`)
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// random seed of the parameter samples (default: the problem file's, else 0)
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// worker threads (default: all cores)
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// no progress bars
    #[arg(long)]
    pub quiet: bool,
    /// work in physical units instead of the scaled signals G_s = S_out⁻¹ G S_in
    #[arg(long)]
    pub unscaled: bool,
}
