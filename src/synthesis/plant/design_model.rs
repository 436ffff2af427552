//! The uncertain loop a design is made on, in scaled signals:
//!
//! - flexible: an LFT of the problem's parametric plant in every parameter, the control
//!   powers included, Δ = diag(δ̃_i I_{k_i}), |δ̃_i| ≤ 1: the exact LFT
//!   ([`crate::uncertainty::exact_lft`], `[analysis] lft = "exact"`, the default), or the
//!   seed's first-order LFT of Eqs. (6)–(8), jointly factored. It is built once per run
//!   and shared ([`DesignModel::flexible_on`]);
//! - rigid: the residualized G_rigid with only the control powers uncertain, the seed's
//!   Δ_cs case: u_eff = (I + diag(δ_c)) u, i.e. y = G_rigid (u + d), z = diag(range_c) u,
//!   d = diag(δ̃_c) z.
//!
//! In both, the parameters are normalized to the box, δ_i = range_i δ̃_i, by scaling the
//! columns of Q = N·R with R = diag(range_i I_{k_i}): μ(Q) < 1 at every frequency is
//! robust stability of the model over the whole box, and 1/sup_ω μ is the fraction of
//! the stated ranges that is guaranteed.
//!
//! With performance channels (seed "Performance Robustness"), the weighted errors and
//! controls z_p and the references r join Q, and the fictitious full complex block Δ_p
//! (r = Δ_p z_p, padded square) joins Δ after the parameters' blocks: by the main loop
//! theorem, μ_Δ̂(Q(jω)) < β at every frequency iff for every δ̃ in the box scaled by 1/β
//! the loop is stable and ‖F_u(Q, Δ(δ̃))‖_∞ < β on the performance channels.

#![allow(non_snake_case)]

use crate::linalg::{c64, CMat};
use crate::model::{FrequencyResponder, StateSpace};
use crate::mu::{Block, BlockStructure};
use crate::problem::Problem;
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::plant::generalized::{GeneralizedPlant, PerformanceWeights};
use crate::synthesis::SynthesisError;
use crate::uncertainty::analysis::perturbation_delta;
use crate::uncertainty::{Factorization, LftModel, SignalScaling};
use faer::Mat;
use rayon::prelude::*;
use serde::Serialize;
use std::sync::Arc;

/// Which model a design is made on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    Flexible,
    Rigid,
}

impl ModelKind {
    pub fn as_str(self) -> &'static str {
        match self {
            ModelKind::Flexible => "flexible",
            ModelKind::Rigid => "rigid",
        }
    }
}

/// One repeated real block of the μ structure: its parameter and size.
#[derive(Debug, Clone, Serialize)]
pub struct ParameterChannel {
    /// index into the problem's parameters (None for the rigid model's control powers,
    /// which stand for the plant's inputs rather than for a parameter of the file)
    pub parameter: Option<usize>,
    pub name: String,
    pub size: usize,
    pub range: f64,
}

/// An uncertain loop to design on.
#[derive(Debug, Clone)]
pub struct DesignModel {
    pub kind: ModelKind,
    /// the nominal plant of the model (scaled signals)
    pub nominal: StateSpace,
    pub channels: Vec<ParameterChannel>,
    /// the μ block structure of Q: Δ = diag(δ̃_i I_{k_i}), and Δ_p last with performance
    /// channels (the controller's structure is a [`crate::synthesis::TunableStructure`])
    pub blocks: BlockStructure,
    /// which LFT of the parametric plant the flexible model is (None for the rigid model)
    pub lft_kind: Option<crate::problem::LftChoice>,
    /// the performance channels closed by Δ_p, when the model is one of robust
    /// performance (the last block of `blocks` is then Δ_p)
    pub performance: Option<PerformanceWeights>,
    lft: Option<Arc<LftModel>>,
}

impl DesignModel {
    /// The flexible model on the seed's first-order Eq. (8) LFT, jointly factored.
    pub fn flexible(problem: &Problem) -> Result<Self, SynthesisError> {
        Self::flexible_with(problem, Factorization::Joint)
    }

    /// The flexible model on the LFT `how` (e.g. [`Factorization::Exact`], whose μ bounds
    /// hold for the parametric plant itself), built here.
    pub fn flexible_with(problem: &Problem, how: Factorization) -> Result<Self, SynthesisError> {
        let scaling = SignalScaling::scaled(problem);
        let lft = LftModel::build(&problem.plant, &scaling, how)?;
        Self::flexible_on(problem, Arc::new(lft))
    }

    /// The flexible model on an LFT already built (in the scaled signals,
    /// [`SignalScaling::scaled`]): a run builds it once, or takes the analysis's.
    pub fn flexible_on(problem: &Problem, lft: Arc<LftModel>) -> Result<Self, SynthesisError> {
        let channels: Vec<ParameterChannel> = lft
            .blocks
            .iter()
            .filter(|b| b.size > 0)
            .map(|b| ParameterChannel {
                parameter: Some(b.parameter),
                name: b.name.clone(),
                size: b.size,
                range: problem.plant.parameters()[b.parameter].range,
            })
            .collect();
        Ok(Self {
            kind: ModelKind::Flexible,
            nominal: lft.nominal.clone(),
            blocks: blocks_of(&channels)?,
            channels,
            lft_kind: Some(match lft.factorization {
                Factorization::Exact => crate::problem::LftChoice::Exact,
                _ => crate::problem::LftChoice::FirstOrder,
            }),
            performance: None,
            lft: Some(lft),
        })
    }

    /// The rigid model: G_rigid with the control powers (the parameters named in
    /// `control_powers`, one per plant input, in input order) uncertain.
    pub fn rigid(problem: &Problem, control_power_range: f64) -> Result<Self, SynthesisError> {
        let names: Vec<&str> = problem.rigid_states.iter().map(|s| s.as_str()).collect();
        let rigid = problem.nominal_scaled()?.residualize(&names)?;
        let channels = (0..rigid.n_inputs())
            .map(|i| ParameterChannel {
                parameter: None,
                name: format!("{}_power", problem.inputs[i].name),
                size: 1,
                range: control_power_range,
            })
            .collect::<Vec<_>>();
        Ok(Self {
            kind: ModelKind::Rigid,
            nominal: rigid,
            blocks: blocks_of(&channels)?,
            channels,
            lft_kind: None,
            performance: None,
            lft: None,
        })
    }

    /// This model with the performance channels of `weights` closed by the fictitious
    /// full complex block Δ_p, so that its μ is that of robust performance. The
    /// structure must track an output (the references r are Δ_p's outputs).
    pub fn with_performance(
        mut self,
        weights: PerformanceWeights,
        structure: &TunableStructure,
    ) -> Result<Self, SynthesisError> {
        let inputs = structure.tracked.len();
        if inputs == 0 || weights.is_empty() {
            return Err(SynthesisError::NoPerformanceChannel {
                structure: structure.name.clone(),
            });
        }
        let n = inputs.max(weights.tracking_error.len() + weights.control.len());
        let mut blocks = self.blocks.blocks().to_vec();
        blocks.push(Block::FullComplex { rows: n, cols: n });
        self.blocks = BlockStructure::new(blocks).map_err(SynthesisError::Mu)?;
        self.performance = Some(weights);
        Ok(self)
    }

    /// The side of the (padded) performance block Δ_p; 0 without one.
    pub fn performance_size(&self) -> usize {
        match (&self.performance, self.blocks.blocks().last()) {
            (Some(_), Some(Block::FullComplex { rows, .. })) => *rows,
            _ => 0,
        }
    }

    /// R = diag(range_i I_{k_i}), the column scaling of Q (and 1 on the performance
    /// inputs).
    pub fn column_ranges(&self) -> Vec<f64> {
        self.channels
            .iter()
            .flat_map(|c| std::iter::repeat_n(c.range, c.size))
            .chain(std::iter::repeat_n(1.0, self.performance_size()))
            .collect()
    }

    /// A μ lower bound's Δ̃ on this model's channels in parameter order: its direction
    /// Δ̃_i and the relative variations δ_i = range_i Δ̃_i, which on the model's LFT put a
    /// closed-loop pole at jω_peak (0 for parameters without a block;
    /// [`crate::uncertainty::analysis::perturbation_delta`]).
    pub fn perturbation_delta(
        &self,
        parameters: usize,
        perturbation: &CMat,
    ) -> (Vec<f64>, Vec<f64>) {
        let channels = self.channels.iter().map(|c| (c.parameter, c.size, c.range));
        perturbation_delta(channels, parameters, perturbation)
    }

    /// Q(s) = N(s, x)·R as a state space (the LFT's Q22 under the structure's feedback
    /// law at x, [`crate::uncertainty::q22_realization`]), for the μ certificate over the
    /// whole axis; the flexible model without performance channels only (None otherwise).
    pub fn q_state_space(
        &self,
        structure: &TunableStructure,
        x: &[f64],
    ) -> Result<Option<StateSpace>, SynthesisError> {
        let (Some(lft), None) = (&self.lft, &self.performance) else {
            return Ok(None);
        };
        Ok(Some(closed_scaled(
            lft,
            structure,
            x,
            &self.column_ranges(),
        )?))
    }

    /// Q(s) with the disk channels of the loops `signals` at `at` after the parameters'
    /// ([`super::disk_channel`]): the parameters' columns scaled by their ranges, the
    /// disks' by a = α/2; with its structure (the model's blocks, then one complex scalar
    /// per disk). The flexible model without performance channels only (None otherwise).
    pub fn disk_state_space(
        &self,
        structure: &TunableStructure,
        x: &[f64],
        at: crate::problem::requirements::LoopPoint,
        signals: &[usize],
        alpha: f64,
    ) -> Result<Option<(StateSpace, BlockStructure)>, SynthesisError> {
        let (Some(lft), None) = (&self.lft, &self.performance) else {
            return Ok(None);
        };
        let with_disks = super::disk_channel::with_disk_channels(lft, at, signals);
        let mut columns = self.column_ranges();
        columns.extend(std::iter::repeat_n(alpha / 2.0, signals.len()));
        let mut blocks = self.blocks.blocks().to_vec();
        blocks.extend(std::iter::repeat_n(
            Block::ComplexScalar { repeat: 1 },
            signals.len(),
        ));
        Ok(Some((
            closed_scaled(&with_disks, structure, x, &columns)?,
            BlockStructure::new(blocks).map_err(SynthesisError::Mu)?,
        )))
    }

    /// The generalized plant on a grid: the uncertainty channels, and the performance
    /// channels (padded square) when the model has them.
    pub fn plant_on(
        &self,
        structure: &TunableStructure,
        omega_rad_s: &[f64],
    ) -> Result<GeneralizedPlant, SynthesisError> {
        Ok(self
            .open_plant_on(structure, omega_rad_s)?
            .with_square_performance())
    }

    fn open_plant_on(
        &self,
        structure: &TunableStructure,
        omega_rad_s: &[f64],
    ) -> Result<GeneralizedPlant, SynthesisError> {
        let weights = self.performance.as_ref();
        match &self.lft {
            Some(lft) => {
                let r = lft.response(omega_rad_s)?;
                GeneralizedPlant::structured(&r, structure, weights)
            }
            None => {
                let fr = FrequencyResponder::new(&self.nominal)?;
                let g = omega_rad_s
                    .par_iter()
                    .map(|&w| fr.eval(w))
                    .collect::<Result<Vec<_>, _>>()?;
                let m = self.nominal.n_inputs();
                // y = G (u + d), z = u: the ranges enter through Q = N·R as for the
                // flexible model
                let ident = Mat::from_fn(m, m, |i, j| c64::new((i == j) as u8 as f64, 0.0));
                let n = omega_rad_s.len();
                GeneralizedPlant::from_blocks(
                    omega_rad_s,
                    &g,
                    &g,
                    &vec![ident; n],
                    &vec![CMat::zeros(m, m); n],
                    structure,
                    weights,
                )
            }
        }
    }
}

/// Q22 of `lft` under the structure's feedback law at x, its columns scaled by `columns`
/// ([`crate::uncertainty::q22_realization`]).
fn closed_scaled(
    lft: &LftModel,
    structure: &TunableStructure,
    x: &[f64],
    columns: &[f64],
) -> Result<StateSpace, SynthesisError> {
    let law = structure.feedback_realization(x)?;
    let law = StateSpace::new(law.A, law.B, law.C, law.D)?;
    let q22 = crate::uncertainty::q22_realization::q22_realization(lft, &law)?;
    Ok(q22.scaled(columns, &vec![1.0; columns.len()])?)
}

fn blocks_of(channels: &[ParameterChannel]) -> Result<BlockStructure, SynthesisError> {
    BlockStructure::new(
        channels
            .iter()
            .map(|c| Block::RealScalar { repeat: c.size })
            .collect(),
    )
    .map_err(SynthesisError::Mu)
}
