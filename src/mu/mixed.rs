//! The mixed real/complex D–G upper bound (Fan, Tits & Doyle 1991): μ(Q) ≤ β if there are D
//! in the commutant and G = Gᴴ, nonzero only on the real blocks, with
//!
//! Qᴴ D_LᴴD_L Q + j(G Q − Qᴴ Gᴴ) − β² D_RᴴD_R ⪯ 0
//!
//! (G is (Σ rows)×(Σ cols), block diagonal, square on the real blocks; for a square
//! structure this is the familiar Qᴴ P Q + j(GQ − QᴴG) − β² P ⪯ 0). Congruence with D_R⁻¹
//! turns it into λ_max(NᴴN + j(G̃N − NᴴG̃ᴴ)) ≤ β² with N = D_L Q D_R⁻¹ and
//! G̃ = D_R⁻ᴴ G D_L⁻¹ (the same structure as G), so
//!
//! upper = min over D, G̃ of √max(0, h),  h(D, G̃) = λ_max(NᴴN + j(G̃N − NᴴG̃ᴴ)).
//!
//! The search, by the method of [`MuSettings::upper_method`], starts from the optimal
//! complex D with G = 0, where h is the square of the complex bound. h < 0 proves μ = 0
//! (then upper = 0). The reported bound is recomputed from the returned D and G on Q itself.

use faer::{c64, MatRef};

use super::dscale;
use super::search_io::DOptimum;
use super::structure::BlockStructure;
use super::{MuError, MuSettings, UpperBound, WarmStart};

/// Settings of the D–G bound (those of its search are in [`MuSettings::upper_method`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixedSettings {
    /// Compute the D–G bound for structures with real blocks (default true).
    pub enabled: bool,
    /// Stop as soon as h ≤ −zero_margin (default 1e-9): the LMI then holds with β = 0.
    pub zero_margin: f64,
}

impl Default for MixedSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            zero_margin: 1e-9,
        }
    }
}

impl MixedSettings {
    pub fn validate(&self) -> Result<(), MuError> {
        if !(self.zero_margin.is_finite() && self.zero_margin >= 0.0) {
            return Err(MuError::Settings {
                field: "mixed.zero_margin",
                reason: "must be finite and ≥ 0".into(),
            });
        }
        Ok(())
    }
}

/// The D–G bound started from the optimal complex D (`opt`); `warm` may carry a previous G.
pub(crate) fn upper_mixed_from(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &MuSettings,
    opt: &DOptimum,
    warm: Option<&WarmStart>,
) -> Result<UpperBound, MuError> {
    settings
        .upper_method
        .dg(q, s, opt, warm, settings.mixed.zero_margin)
}

/// The D–G bound of Q (computing the optimal complex D first); for a structure without real
/// blocks it is the complex bound. Same signature as the other bounds.
pub fn upper_mixed(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &MuSettings,
    warm: Option<&WarmStart>,
) -> Result<UpperBound, MuError> {
    s.validate_q(q)?;
    let o = super::osborne::osborne(q, s, settings, None)?;
    let p = super::perron::perron(q, s, settings, None)?;
    let opt = dscale::optimal_d_from(q, s, settings, &[&o.d, &p.d], warm)?;
    if !s.has_real() {
        return Ok(opt.bound);
    }
    let m = upper_mixed_from(q, s, settings, &opt, warm)?;
    Ok(if m.bound <= opt.bound.bound {
        m
    } else {
        opt.bound
    })
}
