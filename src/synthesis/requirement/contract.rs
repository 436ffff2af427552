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

use crate::model::StateSpace;
use crate::problem::requirements::{Over, RequirementSpec};
use crate::problem::Problem;
use crate::synthesis::certify::certificate::{Certified, CertifySettings};
use crate::synthesis::certify::exact_plant::{ExactClosedLoop, ExactLoop};
use crate::synthesis::certify::grid::dense_grid;
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::plant::design_model::DesignModel;
use crate::synthesis::requirement::response::{Loops, TimeGrid};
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

    /// Its figures at the tuning point, normalized (≤ 1 is met, [`super::check`]) with
    /// their gradients along every tuning coordinate: one per figure, plant and (for a
    /// frequency-domain figure) frequency, on the nominal plant and, for `over = "box"`,
    /// on every plant of the tuner's worst-plant set. Default: none (the requirement is
    /// held by μ, or only certified).
    fn tuned(&self, _at: &TuningPoint<'_>) -> Result<Vec<Tuned>, SynthesisError> {
        Ok(Vec::new())
    }
}

/// Where the tuner evaluates the requirements: the structure at x with its derivatives,
/// closed around the nominal plant and the worst plants found so far.
pub struct TuningPoint<'a> {
    /// the law at x, [`Loops::with_derivatives`]
    pub loops: &'a Loops<'a>,
    /// the nominal plant first, then the worst-plant set (scaled signals)
    pub plants: &'a [StateSpace],
    /// the common time grid of the step and coupling responses
    pub time: &'a TimeGrid,
    /// the frequency range of the disk margins' peak search (rad/s)
    pub omega_rad_s: [f64; 2],
}

impl TuningPoint<'_> {
    /// The plants a requirement over `over` is held on: the nominal one, or all.
    pub fn plants_for(&self, over: Over) -> &[StateSpace] {
        match over {
            Over::Nominal => &self.plants[..1],
            Over::Box => self.plants,
        }
    }
}

/// One normalized figure at the tuning point with its gradient.
#[derive(Debug, Clone)]
pub struct Tuned {
    /// the requirement's index in the file
    pub index: usize,
    pub hard: bool,
    /// ≤ 1 is met; +∞ where the loop at some plant is unstable or ill posed
    pub value: f64,
    pub gradient: Vec<f64>,
}

impl Tuned {
    /// The figure of `spec` (index `index`) read as v with ∂v = `dv`, against an "at most"
    /// (`at_most`) or "at least" target t, normalized as [`super::check::Figure`] does:
    /// v/t or 2 − v/t (t > 0), 1 + v or 1 − v (t = 0); the "at least" floor at 0 is left
    /// out, where it would only flatten the gradient.
    pub fn of(
        spec: &RequirementSpec,
        index: usize,
        v: f64,
        dv: Vec<f64>,
        target: f64,
        at_most: bool,
    ) -> Self {
        let slope = match (at_most, target > 0.0) {
            (true, true) => 1.0 / target,
            (true, false) => 1.0,
            (false, true) => -1.0 / target,
            (false, false) => -1.0,
        };
        let value = match (at_most, target > 0.0) {
            (true, true) => v / target,
            (true, false) => 1.0 + v,
            (false, true) => 2.0 - v / target,
            (false, false) => 1.0 - v,
        };
        Self {
            index,
            hard: spec.hard,
            value: if value.is_nan() { f64::INFINITY } else { value },
            gradient: dv.into_iter().map(|g| g * slope).collect(),
        }
    }

    /// A figure that does not exist at some plant (unstable or ill-posed loop).
    pub fn missing(spec: &RequirementSpec, index: usize, n: usize) -> Self {
        Self {
            index,
            hard: spec.hard,
            value: f64::INFINITY,
            gradient: vec![0.0; n],
        }
    }
}

/// How a requirement file states its requirement for a structure: None when the problem
/// does not ask for it.
pub type Stated =
    fn(&Problem, &TunableStructure) -> Result<Option<Box<dyn Requirement>>, SynthesisError>;
