//! What a requirement is: a [`Requirement`] states
//!
//! - its channels: what it adds to the design model before the D–K iteration (robust
//!   performance: the weighted errors and controls z_p and the references r, closed by
//!   the fictitious full block Δ_p);
//! - its part of the K-step objective. Every K step minimizes the μ upper bound of the
//!   design model with every requirement's channels, so a requirement declares which μ
//!   problem its channels make ([`Objective`]), or none when it is only certified;
//! - its certification on the flexible uncertain plant ([`Certification`]: the LFT's μ,
//!   the exact plant's closed loops), with the rules whose breach fails the design.
//!
//! Each requirement is stated for a structure by its file's `stated` function
//! ([`Stated`]), which returns None when the problem file does not ask for it.

use crate::problem::Problem;
use crate::synthesis::certify::certificate::{Certified, CertifySettings};
use crate::synthesis::certify::exact_plant::{ExactClosedLoop, ExactLoop};
use crate::synthesis::certify::grid::dense_grid;
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::plant::design_model::DesignModel;
use crate::synthesis::SynthesisError;
use serde::Serialize;

/// What a D–K iteration minimizes: μ of the design model, named after the μ problem its
/// requirements' channels make.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// μ of the uncertainty channels
    RobustStability,
    /// μ with the performance channels and their full block Δ_p
    RobustPerformance,
}

/// What a requirement is certified on: one controller (the structure at x) on the
/// flexible uncertain plant, whose nominal exact loop is stable (μ certifies nothing
/// otherwise).
pub struct Certification<'a> {
    pub problem: &'a Problem,
    /// the flexible model without any requirement's channels (a requirement adds its own,
    /// [`Requirement::channels`])
    pub model: &'a DesignModel,
    pub structure: &'a TunableStructure,
    pub x: &'a [f64],
    pub settings: &'a CertifySettings,
    /// the exact plant closed by the structure at x
    pub exact: &'a ExactClosedLoop<'a>,
    /// its nominal loop (δ = 0), stable
    pub nominal: &'a ExactLoop,
    /// the dense certification grid ([`dense_grid`])
    pub grid: Vec<f64>,
}

impl<'a> Certification<'a> {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        problem: &'a Problem,
        model: &'a DesignModel,
        structure: &'a TunableStructure,
        x: &'a [f64],
        settings: &'a CertifySettings,
        exact: &'a ExactClosedLoop<'a>,
        nominal: &'a ExactLoop,
    ) -> Self {
        Self {
            problem,
            model,
            structure,
            x,
            settings,
            exact,
            nominal,
            grid: dense_grid(settings, structure),
        }
    }
}

/// One requirement of a design (see the module documentation).
pub trait Requirement: Send + Sync {
    /// Its name in reports: the name of its file under `requirement/`.
    fn name(&self) -> &'static str;

    /// The design model with this requirement's channels added (default: none).
    fn channels(
        &self,
        model: DesignModel,
        _structure: &TunableStructure,
    ) -> Result<DesignModel, SynthesisError> {
        Ok(model)
    }

    /// The μ problem this requirement's channels make the K step minimize (default: none,
    /// the requirement is only certified).
    fn objective(&self) -> Option<Objective> {
        None
    }

    /// Its certification: the findings, and every rule found broken.
    fn certify(&self, on: &Certification<'_>) -> Result<Certified, SynthesisError>;
}

/// How a requirement file states its requirement for a structure: None when the problem
/// does not ask for it.
pub type Stated =
    fn(&Problem, &TunableStructure) -> Result<Option<Box<dyn Requirement>>, SynthesisError>;
