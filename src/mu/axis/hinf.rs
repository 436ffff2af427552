//! ‖M‖_∞ = sup_ω σ̄(M(jω)) by the level-set method (Boyd & Balakrishnan 1990, with the
//! midpoint rule of Bruinsma & Steinbuch 1990): the interval test with D = I, G = 0 and
//! one full complex block, where Φ(ω) = MᴴM − β²I ≺ 0 ⇔ σ̄(M(jω)) < β. At a level
//! γ = (1 + 2·tol)·γ_lb the crossings of σ̄ = γ are the Hamiltonian's axis eigenvalues; σ̄
//! at the geometric midpoints between them raises γ_lb, until no crossing is left (γ is
//! then an upper bound). A crossing set whose midpoints do not raise γ_lb (a level within
//! round-off of the peak) raises γ itself.

use crate::linalg::sigma_max;
use crate::model::StateSpace;
use crate::mu::{Block, BlockStructure};

use super::hamiltonian::crossings;
use super::scalings::FixedScalings;
use super::system::{AxisSystem, ScaledLoop};
use super::AxisError;

/// The H∞ norm bracketed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HinfNorm {
    /// σ̄(M(jω)) at `omega_rad_s`: a lower bound on the norm.
    pub lower: f64,
    /// A level with no crossing: an upper bound (lower ≤ upper ≤ (1 + 2 tol)·lower).
    pub upper: f64,
    /// Where `lower` was found (None: at ω = ∞).
    pub omega_rad_s: Option<f64>,
    /// Hamiltonian eigenproblems solved.
    pub levels: usize,
}

/// Level steps at most.
const MAX_LEVELS: usize = 200;

/// ‖sys‖_∞ to the relative tolerance `rel_tol` (> 0); `sys` stable.
pub fn hinf_norm(sys: &StateSpace, rel_tol: f64) -> Result<HinfNorm, AxisError> {
    if !(rel_tol.is_finite() && rel_tol > 0.0) {
        return Err(AxisError::Settings {
            field: "rel_tol",
            reason: format!("must be finite and > 0, got {rel_tol}"),
        });
    }
    let s = BlockStructure::new(vec![Block::FullComplex {
        rows: sys.n_inputs(),
        cols: sys.n_outputs(),
    }])?;
    let system = AxisSystem::new(sys, &s)?;
    let unit = FixedScalings::identity(&s)?;
    let lp = ScaledLoop::new(&system, &unit);
    let sigma_at = |w: f64| sigma_max(system.response(w).as_ref());
    let mut lower = sigma_max(system.feedthrough().as_ref())?;
    let mut at = None;
    // ω = 0 and the frequency of the least damped pole
    let mut start = vec![0.0];
    if let Some(p) = sys
        .pole_values()?
        .into_iter()
        .filter(|p| p.im != 0.0)
        .min_by(|a, b| (a.re.abs() / a.norm()).total_cmp(&(b.re.abs() / b.norm())))
    {
        start.push(p.norm());
    }
    for w in start {
        let v = sigma_at(w)?;
        if v > lower {
            (lower, at) = (v, Some(w));
        }
    }
    let mut level = (1.0 + 2.0 * rel_tol) * lower;
    for levels in 1..=MAX_LEVELS {
        if level == 0.0 {
            // M = 0: every level proves
            return Ok(HinfNorm {
                lower,
                upper: 0.0,
                omega_rad_s: at,
                levels,
            });
        }
        let set = crossings(&lp, level)?;
        let mut freqs: Vec<f64> = match &set {
            Some(set) => set
                .crossings
                .iter()
                .map(|c| c.omega_rad_s.max(0.0))
                .collect(),
            // σ̄(D_M) equals the level to round-off: raise it
            None => vec![f64::NAN],
        };
        if freqs.is_empty() {
            return Ok(HinfNorm {
                lower,
                upper: level,
                omega_rad_s: at,
                levels,
            });
        }
        freqs.retain(|w| w.is_finite());
        freqs.sort_by(f64::total_cmp);
        freqs.dedup();
        let before = lower;
        for pair in freqs.windows(2) {
            let mid = if pair[0] > 0.0 {
                (pair[0] * pair[1]).sqrt()
            } else {
                0.5 * pair[1]
            };
            let v = sigma_at(mid)?;
            if v > lower {
                (lower, at) = (v, Some(mid));
            }
        }
        level = if lower > before {
            (1.0 + 2.0 * rel_tol) * lower
        } else {
            (1.0 + 2.0 * rel_tol) * level
        };
    }
    Err(AxisError::Incomplete {
        frontier_rad_s: at.unwrap_or(f64::INFINITY),
        intervals: MAX_LEVELS,
        why: "the H∞ level search did not end",
        setting: "rel_tol",
    })
}
