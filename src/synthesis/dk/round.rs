//! One grid round of the D–K iteration: the design model and the tunable controller on a
//! fixed design grid, which every D step and K step of the round evaluates, Q(jω_k, x) =
//! N(jω_k, x)·R with R the parameter ranges.

use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::dk::settings::DkSettings;
use crate::synthesis::plant::design_model::DesignModel;
use crate::synthesis::{GeneralizedPlant, SynthesisError};

/// What a grid round holds fixed.
pub struct Round<'a> {
    pub model: &'a DesignModel,
    pub structure: &'a TunableStructure,
    pub settings: &'a DkSettings,
    /// the design grid (rad/s)
    pub grid: &'a [f64],
    /// the generalized plant on `grid`
    pub plant: GeneralizedPlant,
    /// R's diagonal: the parameter ranges that scale Q's columns
    pub columns: Vec<f64>,
}

impl<'a> Round<'a> {
    pub fn new(
        model: &'a DesignModel,
        structure: &'a TunableStructure,
        settings: &'a DkSettings,
        grid: &'a [f64],
    ) -> Result<Self, SynthesisError> {
        Ok(Self {
            model,
            structure,
            settings,
            grid,
            plant: model.plant_on(structure, grid)?,
            columns: model.column_ranges(),
        })
    }
}
