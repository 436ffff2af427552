//! The commands as library calls: what `check`, `analyze`, `design` and `mu` compute and
//! write, without the terminal. The command-line program ([`crate::cli`]) and the Python
//! bindings (python/) both call these, so that the two give the same report bit for bit.
//!
//! Each takes a validated input, an [`Observer`] that is told the progress (the program's
//! progress bars; the bindings' `progress=` callback), and writes files only where it is
//! given a directory. Stopping a run between its steps is [`crate::interrupt`]'s.

pub mod analyze;
pub mod check;
pub mod design;
pub mod mu;

/// What a long run tells its caller while it works. Every method has an empty default, so
/// an observer takes what it shows. Called from any worker thread.
pub trait Observer: Sync {
    /// A phase of `len` steps begins (`what`: "sampling", "designs", "μ bounds").
    fn start(&self, _what: &str, _len: u64) {}
    /// `n` more steps of the current phase are done.
    fn advance(&self, _n: u64) {}
    /// What the current phase is doing now (a design's stage, its D–K peak).
    fn message(&self, _text: &str) {}
    /// The current phase is over.
    fn finish(&self) {}
    /// A warning about the input or the results (the program prints `warning: TEXT`).
    fn warning(&self, _text: &str) {}
}

/// An observer that shows nothing.
pub struct Quiet;

impl Observer for Quiet {}

/// Options shared by `analyze` and `design` (the program's flags).
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions {
    /// seed of the random parameter samples (default: the problem file's)
    pub seed: Option<u64>,
    /// physical units instead of the scaled signals G_s = S_out⁻¹ G S_in (analysis only)
    pub unscaled: bool,
    /// refine the sampled sup of Δa* by local maximization (`analyze --refine`)
    pub refine: bool,
}
