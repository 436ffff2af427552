//! The crate's error: one variant family per module, and the exit code each maps to
//! (0 success, 1 failed analysis, 2 bad input; architecture.md).

use thiserror::Error;

#[derive(Debug, Error)]
pub enum Error {
    /// A problem or input file that is not valid (exit code 2).
    #[error(transparent)]
    Input(#[from] crate::problem::InputError),
    /// A model operation on valid input that cannot be carried out (exit code 2: the
    /// input asks for something undefined, such as a frequency on a pole).
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    /// An uncertainty model that cannot be built: bad settings or controller sizes (exit
    /// code 2), or a controller whose loop is singular or ill posed (exit code 1).
    #[error(transparent)]
    Uncertainty(#[from] crate::uncertainty::UncertaintyError),
    /// A controller structure that cannot be built (exit code 2) or a synthesis step that
    /// failed numerically (exit code 1).
    #[error(transparent)]
    Synthesis(#[from] crate::synthesis::SynthesisError),
    /// A file could not be written (exit code 1).
    #[error("cannot write {path}: {source}")]
    Write {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    /// A report that could not be built or written: a non-finite value for the output,
    /// or a file system error naming the path (exit code 1).
    #[error(transparent)]
    Report(#[from] crate::report::ReportError),
    /// μ bounds of given matrices (`hsv-synth mu`) that failed, on the matrix of that index
    /// when one is named: exit code 2 for a bad setting or shape, 1 for a numerical failure
    /// ([`crate::mu::MuError::exit_code`]).
    #[error("μ bounds failed{}: {source}{}", matrix.map_or(String::new(), |k| format!(" on matrices[{k}]")), source.advice())]
    Mu {
        matrix: Option<usize>,
        source: crate::mu::MuError,
    },
    /// An analysis that ran but failed (exit code 1).
    #[error("{0}")]
    Analysis(String),
}

impl From<crate::mu::MuError> for Error {
    fn from(source: crate::mu::MuError) -> Self {
        Error::Mu {
            matrix: None,
            source,
        }
    }
}

impl Error {
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) | Error::Model(_) => 2,
            Error::Uncertainty(e) => e.exit_code(),
            Error::Synthesis(e) => e.exit_code(),
            Error::Mu { source, .. } => source.exit_code(),
            Error::Write { .. } | Error::Report(_) | Error::Analysis(_) => 1,
        }
    }
}
