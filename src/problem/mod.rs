//! Problem files: the TOML schema (serde, with spans), and its validation into a
//! [`Problem`] whose every error names the file, line, column, field and what would be
//! valid. A problem declares the signals (with scales), the nominal A, B, C, D, the
//! uncertain parameters δ_i (range as a fraction of nominal, group such as p1/p2), how
//! matrix entries depend on the multipliers 1 + δ_i, the states to residualize for the
//! rigid-body model, the analysis grid, and optionally a constant controller.

pub mod design;
mod fields;
pub mod json_path;
mod location;
pub mod requirements;
mod schema;
mod validate;
mod validate_design;
mod validate_requirements;

pub use location::{InputError, Source};

use crate::linalg::RMat;
use crate::model::{ParametricPlant, StateSpace};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// A named signal with its unit and scale (largest expected change; 1 when unscaled).
#[derive(Debug, Clone, Serialize)]
pub struct Signal {
    pub name: String,
    pub unit: String,
    pub scale: f64,
}

/// Frequency grid and sampling settings of the analyses.
#[derive(Debug, Clone, Serialize)]
pub struct AnalysisSettings {
    /// lowest frequency of the grid, rad/s (default 0.01)
    pub omega_min_rad_s: f64,
    /// highest frequency of the grid, rad/s (default 1000)
    pub omega_max_rad_s: f64,
    /// number of logarithmically spaced frequencies (default 500)
    pub omega_points: usize,
    /// number of logarithmically spaced frequencies of the μ(Q22) sweep, on the same range
    /// (default 41; its peak is refined between grid points)
    pub mu_points: usize,
    /// number of random parameter samples (default 200, as the seed)
    pub samples: usize,
    /// control-effectiveness uncertainty of Δ_cs = G_rigid·diag(±c) (default 0.2)
    pub control_power_uncertainty: f64,
    /// which structured LFT μ(Q22) is computed on (default exact, see [`LftChoice`])
    pub lft: LftChoice,
    /// how μ's certificates cover frequency (default the whole axis, see [`CertifyOn`])
    pub certify: CertifyOn,
}

/// `[analysis] certify`: what a μ certificate covers.
///
/// `Axis` (the default) proves sup over ω ∈ [0, ∞] of μ with D–G scalings held over
/// frequency intervals ([`crate::mu::axis`]): no frequency is left unchecked, so the
/// margin 1/upper holds between grid points too. `Grid` bounds μ at the grid's
/// frequencies and refined peaks only: a sharp real-μ peak between them is missed, and
/// the margin printed is then larger than the truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CertifyOn {
    #[default]
    Axis,
    Grid,
}

impl CertifyOn {
    pub fn as_str(self) -> &'static str {
        match self {
            CertifyOn::Axis => "axis",
            CertifyOn::Grid => "grid",
        }
    }
}

/// `[analysis] lft`: the structured model μ(Q22) is computed on.
///
/// The default is `Exact`: F_u(M, Δ(δ)) is then the plant the file describes at every δ
/// of the box, so μ < 1 is robust stability of that plant, and the lower bound's
/// destabilizing δ destabilizes it; the first-order model of seed Eqs. (6)–(8) is off by
/// its linearization error (0.22 on Mach 8) and bounds a different plant. The price is
/// larger repeated blocks. `FirstOrder` is the seed's model, and the choice for a file
/// whose dependence is not rational (non-integer or variable exponents) or has a
/// denominator that vanishes in the box; validation refuses those under `Exact`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LftChoice {
    #[default]
    Exact,
    FirstOrder,
}

impl LftChoice {
    pub fn as_str(self) -> &'static str {
        match self {
            LftChoice::Exact => "exact",
            LftChoice::FirstOrder => "first_order",
        }
    }
}

impl Default for AnalysisSettings {
    fn default() -> Self {
        Self {
            omega_min_rad_s: 0.01,
            omega_max_rad_s: 1000.0,
            omega_points: 500,
            mu_points: 41,
            samples: 200,
            control_power_uncertainty: 0.2,
            lft: LftChoice::Exact,
            certify: CertifyOn::Axis,
        }
    }
}

/// A constant controller u = −K1 y + K2 e, e = r − y (seed section "Constructing the
/// Linear Fractional Transformation and Scaling"), in the PHYSICAL units of the problem's
/// signals. Both gains are m×p (plant inputs × plant outputs); a gain the file leaves out
/// is zero. With r = 0 the loop is u = −(K1 + K2) y.
#[derive(Debug, Clone)]
#[allow(non_snake_case)]
pub struct Controller {
    pub K1: RMat,
    pub K2: RMat,
    /// where the gains come from (script and command), as the file states it
    pub description: String,
}

impl Controller {
    /// The feedback gain K = K1 + K2 of u = −K y (r = 0).
    pub fn feedback(&self) -> RMat {
        &self.K1 + &self.K2
    }

    /// K1 and K2 in scaled signals, S_in⁻¹ K S_out: u_s = S_in⁻¹ u and y = S_out y_s.
    pub fn scaled(&self, input_scales: &[f64], output_scales: &[f64]) -> Controller {
        let s = |k: &RMat| {
            RMat::from_fn(k.nrows(), k.ncols(), |i, j| {
                k[(i, j)] * output_scales[j] / input_scales[i]
            })
        };
        Controller {
            K1: s(&self.K1),
            K2: s(&self.K2),
            description: self.description.clone(),
        }
    }
}

/// A validated problem.
#[derive(Debug, Clone)]
pub struct Problem {
    pub path: PathBuf,
    pub name: String,
    pub description: String,
    pub seed: u64,
    pub states: Vec<Signal>,
    pub inputs: Vec<Signal>,
    pub outputs: Vec<Signal>,
    pub plant: ParametricPlant,
    /// states eliminated (residualized) in the rigid-body model
    pub rigid_states: Vec<String>,
    pub analysis: AnalysisSettings,
    /// the `[controller]` section, if any
    pub controller: Option<Controller>,
    /// the `[design]` section (tunable controller structures), if any
    pub design: Option<design::DesignSpec>,
    /// things that are allowed but probably not meant (e.g. a parameter nothing depends on)
    pub warnings: Vec<InputError>,
}

impl Problem {
    /// Reads and validates a problem file.
    pub fn load(path: &Path) -> Result<Problem, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| InputError {
            file: path.to_path_buf(),
            line: 1,
            column: 1,
            field: String::new(),
            message: format!("cannot read the problem file: {e}"),
        })?;
        Self::parse(path, &text)
    }

    /// Validates problem text; `path` is used in error messages.
    pub fn parse(path: &Path, text: &str) -> Result<Problem, InputError> {
        validate::validate(&Source::new(path, text))
    }

    pub fn input_scales(&self) -> Vec<f64> {
        self.inputs.iter().map(|s| s.scale).collect()
    }
    pub fn output_scales(&self) -> Vec<f64> {
        self.outputs.iter().map(|s| s.scale).collect()
    }

    /// The nominal model in scaled signals G_s = S_out⁻¹ Ḡ S_in.
    pub fn nominal_scaled(&self) -> Result<StateSpace, crate::model::ModelError> {
        self.plant
            .nominal()
            .scaled(&self.input_scales(), &self.output_scales())
    }
}
