//! The optimal-D and D–G upper bounds by nonsmooth BFGS ([`UpperMethod::Bfgs`]): the
//! searches `optimal_d` and `dg`, on the minimiser `minimize`.
//!
//! The method of centers ([`super::centers`]) is the default: on the tests it reaches the
//! clarabel LMI optimum (tests/mu_lmi.rs) where BFGS stops above it. BFGS stays as the
//! search that needs no GEVP — the one the method of centers falls back on where it fails
//! numerically (see [`UpperMethod`]) — and as an independent second method that
//! tests/mu_bounds.rs and benches/mu_sweep.rs compare the default against.
//!
//! [`UpperMethod`]: super::UpperMethod
//! [`UpperMethod::Bfgs`]: super::UpperMethod::Bfgs

mod dg;
mod minimize;
mod optimal_d;

pub(crate) use dg::dg;
pub use minimize::BfgsSettings;
pub(crate) use minimize::{minimize, BfgsResult};
pub(crate) use optimal_d::optimal_d;

use super::MuError;

/// Settings of both BFGS searches.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BfgsUpperSettings {
    /// The optimal-D search.
    pub optimal_d: BfgsDSettings,
    /// The D–G search.
    pub dg: BfgsDgSettings,
}

impl BfgsUpperSettings {
    pub fn validate(&self) -> Result<(), MuError> {
        self.optimal_d.validate("bfgs.optimal_d")?;
        self.dg.validate()
    }
}

/// Settings of the BFGS optimal-D search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BfgsDSettings {
    /// BFGS stopping rules (defaults of [`BfgsSettings`]); `max_iter` is the total budget
    /// over all re-centring rounds (default 1000 here).
    pub bfgs: BfgsSettings,
    /// Re-centre the coordinates (D = F(x)·D₀ with D₀ the current D, x = 0) every this many
    /// BFGS iterations (default `usize::MAX`: never). Centred coordinates have sensitivities
    /// independent of how graded D₀ is, but each re-centring discards the BFGS curvature;
    /// on random repeated-scalar tests re-centring every 20–100 iterations stopped earlier
    /// at worse bounds, so it is off by default.
    pub recenter_every: usize,
    /// Smoothing temperature τ of f_τ = τ ln Σ exp(ln σ_i/τ) (default 1e-12, i.e.
    /// essentially ln σ̄; coalesced singular values then share the gradient symmetrically).
    /// ln σ̄ ≤ f_τ ≤ ln σ̄ + τ ln n. A continuation from τ = 0.1 down was tried and was both
    /// slower and reached higher values than plain nonsmooth BFGS.
    pub tau: f64,
}

impl Default for BfgsDSettings {
    fn default() -> Self {
        Self {
            bfgs: BfgsSettings {
                max_iter: 1000,
                ..BfgsSettings::default()
            },
            recenter_every: usize::MAX,
            tau: 1e-12,
        }
    }
}

impl BfgsDSettings {
    pub fn validate(&self, field: &'static str) -> Result<(), MuError> {
        self.bfgs.validate(field)?;
        if self.recenter_every == 0 || !(self.tau.is_finite() && self.tau > 0.0) {
            return Err(MuError::Settings {
                field,
                reason: "need recenter_every ≥ 1 and a finite tau > 0".into(),
            });
        }
        Ok(())
    }
}

/// Settings of the BFGS D–G search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BfgsDgSettings {
    /// BFGS stopping rules, `max_iter` over all stages (default 400, otherwise
    /// [`BfgsSettings`]).
    pub bfgs: BfgsSettings,
    /// Smoothing continuation of λ_max (on Q scaled to a complex bound of 1): first τ
    /// (default 1e-2), factor between stages (default 0.1), last τ (default 1e-10).
    pub tau_start: f64,
    pub tau_factor: f64,
    pub tau_min: f64,
}

impl Default for BfgsDgSettings {
    fn default() -> Self {
        Self {
            bfgs: BfgsSettings {
                max_iter: 400,
                ..BfgsSettings::default()
            },
            tau_start: 1e-2,
            tau_factor: 0.1,
            tau_min: 1e-10,
        }
    }
}

impl BfgsDgSettings {
    pub fn validate(&self) -> Result<(), MuError> {
        self.bfgs.validate("bfgs.dg.bfgs")?;
        if !(self.tau_min > 0.0
            && self.tau_min <= self.tau_start
            && self.tau_start.is_finite()
            && self.tau_factor > 0.0
            && self.tau_factor < 1.0)
        {
            return Err(MuError::Settings {
                field: "bfgs.dg.tau",
                reason: "need 0 < tau_min ≤ tau_start and 0 < tau_factor < 1".into(),
            });
        }
        Ok(())
    }
}
