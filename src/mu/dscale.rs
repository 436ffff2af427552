//! The optimal D-scaled complex upper bound μ(Q) ≤ inf_D σ̄(D_L Q D_R⁻¹) over the whole
//! commutant of Δ (seed, after Eq. (8)): a full invertible r×r D_i for a repeated scalar of
//! size r, d_i I for a full block. Real scalar blocks are treated as complex here.
//!
//! The search starts from the best of Osborne's and Perron's D and the warm ones
//! (`DStarts`) and runs by the method of [`MuSettings::upper_method`]. The reported bound
//! is always σ̄(DQD⁻¹) computed (by a full SVD) from the D that is returned, so a
//! non-converged run still returns a valid bound, never below the true infimum, and never
//! above Osborne's.

use faer::{c64, MatRef};

use super::scaling::Scalings;
use super::search_io::{DOptimum, DStarts};
use super::structure::BlockStructure;
use super::{osborne, perron, MuError, MuSettings, SolveStatus, UpperBound, WarmStart};

/// The optimal-D search from the best of the `cold` D's (Osborne's, Perron's) and those of
/// `warm`.
pub(crate) fn optimal_d_from(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &MuSettings,
    cold: &[&Scalings],
    warm: Option<&WarmStart>,
) -> Result<DOptimum, MuError> {
    let starts = DStarts::new(cold, warm, s)?;
    settings.upper_method.optimal_d(q, s, &starts)
}

/// The search's bound `b`, or Osborne's `osb` where that is lower (Osborne's D is in the
/// search set too: never report worse than it).
pub(crate) fn not_above_osborne(b: &UpperBound, osb: &UpperBound) -> UpperBound {
    if osb.bound < b.bound {
        UpperBound {
            status: osborne_status(b.status),
            ..osb.clone()
        }
    } else {
        b.clone()
    }
}

/// inf_D σ̄(DQD⁻¹) over the commutant (real blocks treated as complex).
pub fn upper_complex(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &MuSettings,
    warm: Option<&WarmStart>,
) -> Result<UpperBound, MuError> {
    s.validate_q(q)?;
    let o = osborne::osborne(q, s, settings, None)?;
    let p = perron::perron(q, s, settings, None)?;
    let r = optimal_d_from(q, s, settings, &[&o.d, &p.d], warm)?;
    Ok(not_above_osborne(&r.bound, &o))
}

/// The status reported when Osborne's D beats the search: `Stalled`, unless the search ran
/// out of iterations (then it is still `IterationLimit`).
fn osborne_status(search: SolveStatus) -> SolveStatus {
    if search == SolveStatus::IterationLimit {
        SolveStatus::IterationLimit
    } else {
        SolveStatus::Stalled
    }
}
