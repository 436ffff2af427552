//! What a design must meet, one requirement per file, each a [`Requirement`]
//! ([`contract`]): robust stability ([`robust_stability`], μ of the uncertainty channels,
//! stated for every structure), robust performance ([`robust_performance`], μ with the
//! performance channels and their full block Δ_p, stated by `[design.performance]`), and
//! the kinds of `[[design.requirements]]`: step tracking ([`step`]), coupling
//! ([`coupling`]), disk margins ([`disk_margin`]) and pole damping and decay ([`poles`]),
//! each checked on the exact plant, nominal and over the box ([`check`], on the
//! responses of [`response`]), with a figure normalized so that ≤ 1 is met.
//!
//! A requirement is added by one file here, with a `stated` function ([`Stated`]) and a
//! type implementing [`Requirement`], and one line in the list below. The list's order
//! is the order in which the requirements add their channels to the design model, are
//! certified and are reported.

pub mod check;
pub mod contract;
pub mod response;

pub use contract::{Certification, Objective, Requirement, Stated, Tuned, TuningPoint};

use crate::problem::Problem;
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::plant::design_model::DesignModel;
use crate::synthesis::SynthesisError;

/// Declares each requirement's file and lists its `stated` function, in order.
macro_rules! requirements {
    ($($file:ident,)*) => {
        $(pub mod $file;)*
        /// Every requirement, in the order of [`Requirements`].
        const LISTED: &[Stated] = &[$($file::stated),*];
    };
}

// the requirements, one line each
requirements! {
    robust_stability,
    robust_performance,
    step,
    coupling,
    disk_margin,
    poles,
}

/// The requirements a problem states for one structure, in the listed order.
pub struct Requirements(Vec<Box<dyn Requirement>>);

impl Requirements {
    /// Every listed requirement the problem asks for `structure` (robust stability always).
    pub fn stated(problem: &Problem, structure: &TunableStructure) -> Result<Self, SynthesisError> {
        let mut stated = Vec::with_capacity(LISTED.len());
        for state in LISTED {
            stated.extend(state(problem, structure)?);
        }
        Ok(Self(stated))
    }

    /// `base` (the flexible or rigid model) with every requirement's channels, in order.
    pub fn design_model(
        &self,
        base: DesignModel,
        structure: &TunableStructure,
    ) -> Result<DesignModel, SynthesisError> {
        self.0
            .iter()
            .try_fold(base, |model, r| r.channels(model, structure))
    }

    /// The μ problem of the design model: that of the last requirement that declares one
    /// (its channels were added last, so its μ problem holds every earlier one's blocks);
    /// robust stability when none does.
    pub fn objective(&self) -> Objective {
        self.0
            .iter()
            .rev()
            .find_map(|r| r.objective())
            .unwrap_or(Objective::RobustStability)
    }

    pub fn iter(&self) -> impl Iterator<Item = &dyn Requirement> {
        self.0.iter().map(|r| r.as_ref())
    }
}
