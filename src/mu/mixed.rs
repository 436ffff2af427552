//! Mixed real/complex D–G upper bound (Fan–Tits–Doyle): μ(Q) ≤ β if there are D ≻ 0 and
//! G = Gᴴ in the commutant, G nonzero only on real blocks, with
//! Qᴴ D Q + j(G Q − Qᴴ G) − β² D ⪯ 0. (Placeholder: not yet implemented.)

use super::dscale::DOptimum;
use super::structure::BlockStructure;
use super::{BfgsSettings, MuError, MuSettings, SolveStatus, UpperBound, WarmStart};
use faer::{c64, MatRef};

/// Settings of the D–G bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixedSettings {
    /// Compute the D–G bound for structures with real blocks (default true).
    pub enabled: bool,
    pub bfgs: BfgsSettings,
}

impl Default for MixedSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            bfgs: BfgsSettings::default(),
        }
    }
}

impl MixedSettings {
    pub fn validate(&self) -> Result<(), MuError> {
        self.bfgs.validate("mixed.bfgs")
    }
}

pub(crate) fn upper_mixed_from(
    _q: MatRef<'_, c64>,
    _s: &BlockStructure,
    _settings: &MuSettings,
    opt: &DOptimum,
    _warm: Option<&WarmStart>,
) -> Result<UpperBound, MuError> {
    Ok(UpperBound {
        status: SolveStatus::NotRun,
        ..opt.bound.clone()
    })
}
