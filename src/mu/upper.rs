//! How the optimal-D ([`super::dscale`]) and D–G ([`super::mixed`]) upper bounds are
//! searched. A method is one module with the two searches
//!
//! `optimal_d(Q, &BlockStructure, &Settings, &DStarts) -> Result<DOptimum, _>` and
//! `dg(Q, &BlockStructure, &Settings, &DOptimum, Option<&WarmStart>, zero_margin) -> Result<UpperBound, _>`
//!
//! (`Option`-valued where the method can fail numerically and another takes over), and one
//! arm of [`UpperMethod`] carrying its settings: this file is the one place that dispatches
//! on it.

use faer::{c64, MatRef};

use super::bfgs::{self, BfgsUpperSettings};
use super::centers::{self, CentersSettings};
use super::search_io::{DOptimum, DStarts};
use super::structure::BlockStructure;
use super::{MuError, UpperBound, WarmStart};

/// The search of the optimal-D and D–G bounds, with its settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UpperMethod {
    /// The method of centers on the generalized eigenvalue problem in X = DᴴD and G
    /// ([`centers`]; the default). Where it fails numerically (Q scales to 0, a Newton step
    /// fails, a Gram matrix has no factor) the BFGS search with its default settings runs.
    Centers(CentersSettings),
    /// Nonsmooth BFGS on ln σ̄ and λ_max over D's triangular factors and G̃ ([`bfgs`]).
    Bfgs(BfgsUpperSettings),
}

impl Default for UpperMethod {
    fn default() -> Self {
        Self::Centers(CentersSettings::default())
    }
}

impl std::str::FromStr for UpperMethod {
    type Err = String;
    /// The method by name, with its default settings.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "bfgs" => Ok(Self::Bfgs(BfgsUpperSettings::default())),
            "centers" => Ok(Self::default()),
            _ => Err(format!("unknown upper-bound method {s:?} (bfgs, centers)")),
        }
    }
}

impl UpperMethod {
    /// The search the method of centers falls back on.
    fn fallback() -> Self {
        Self::Bfgs(BfgsUpperSettings::default())
    }

    pub fn validate(&self) -> Result<(), MuError> {
        match self {
            Self::Centers(st) => st.validate(),
            Self::Bfgs(st) => st.validate(),
        }
    }

    /// The settings of the method of centers, if that is the method.
    pub fn centers(&self) -> Option<&CentersSettings> {
        match self {
            Self::Centers(st) => Some(st),
            Self::Bfgs(_) => None,
        }
    }

    /// Likewise, to change them.
    pub fn centers_mut(&mut self) -> Option<&mut CentersSettings> {
        match self {
            Self::Centers(st) => Some(st),
            Self::Bfgs(_) => None,
        }
    }

    /// The optimal-D search from the best of `starts`.
    pub(crate) fn optimal_d(
        &self,
        q: MatRef<'_, c64>,
        s: &BlockStructure,
        starts: &DStarts<'_>,
    ) -> Result<DOptimum, MuError> {
        match self {
            Self::Centers(st) => match centers::optimal_d(q, s, st, starts) {
                Ok(Some(o)) => Ok(o),
                _ => Self::fallback().optimal_d(q, s, starts),
            },
            Self::Bfgs(st) => bfgs::optimal_d(q, s, &st.optimal_d, starts),
        }
    }

    /// The D–G search from the optimal complex D `opt` and the warm (D, G), if any; it may
    /// stop once λ_max ≤ −`zero_margin` (μ = 0 proved).
    pub(crate) fn dg(
        &self,
        q: MatRef<'_, c64>,
        s: &BlockStructure,
        opt: &DOptimum,
        warm: Option<&WarmStart>,
        zero_margin: f64,
    ) -> Result<UpperBound, MuError> {
        match self {
            Self::Centers(st) => match centers::dg(q, s, st, opt, warm, zero_margin)? {
                Some(b) => Ok(b),
                None => Self::fallback().dg(q, s, opt, warm, zero_margin),
            },
            Self::Bfgs(st) => bfgs::dg(q, s, &st.dg, opt, warm, zero_margin),
        }
    }
}
