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

use super::centers::CentralPoint;
use super::scaling::{self, Scalings};
use super::structure::BlockStructure;
use super::{osborne, perron, MuError, MuSettings, SolveStatus, UpperBound, WarmStart};
use crate::linalg::kernels;
use crate::linalg::CMat;

/// The optimal-D search's result: the bound with its scaled matrix (whose singular vectors
/// seed the lower bound) and D's factors (the D–G search's start).
pub(crate) struct DOptimum {
    pub bound: UpperBound,
    /// D_L Q D_R⁻¹ at the returned D
    pub scaled: CMat,
    /// the returned D as upper-triangular factors (for warm-starting the D–G search)
    pub factors: Vec<CMat>,
}

impl DOptimum {
    /// The best of the scalings of `bounds` (σ̄(D Q D⁻¹) recomputed for each) in the place
    /// of the optimal-D search's result, with status `NotRun`.
    pub fn best_of(
        q: MatRef<'_, c64>,
        s: &BlockStructure,
        bounds: &[&UpperBound],
    ) -> Result<Self, MuError> {
        let mut best: Option<Self> = None;
        for b in bounds {
            let scaled = b.d.apply(q, s)?;
            let bound = kernels::sigma_max(scaled.as_ref())?;
            if best.as_ref().is_some_and(|o| o.bound.bound <= bound) {
                continue;
            }
            let factors =
                b.d.blocks
                    .iter()
                    .map(scaling::factor_from_any)
                    .collect::<Result<_, _>>()?;
            best = Some(Self {
                bound: UpperBound {
                    bound,
                    status: SolveStatus::NotRun,
                    center: None,
                    ..(*b).clone()
                },
                scaled,
                factors: normalized(factors),
            });
        }
        best.ok_or(MuError::NoConvergence {
            what: "scalings to start from",
            size: 0,
        })
    }
}

/// Where the optimal-D search may start: the cold D's (computed from Q itself: Osborne's,
/// Perron's), then the warm ones (the previous upper bound's and the previous optimal
/// complex D, then those of its `ahead`), each with the bound σ̄(D Q D⁻¹) it proved where it
/// was computed, if known; and the central points of the previous optimal-D searches.
pub(crate) struct DStarts<'a> {
    pub ds: Vec<(&'a Scalings, Option<f64>)>,
    /// How many of `ds` are cold.
    pub n_cold: usize,
    pub centers: Vec<&'a CentralPoint>,
}

impl<'a> DStarts<'a> {
    /// The starts from `cold` and from `warm`, whose D's are checked against the structure.
    pub fn new(
        cold: &[&'a Scalings],
        warm: Option<&'a WarmStart>,
        s: &BlockStructure,
    ) -> Result<Self, MuError> {
        if let Some(w) = warm {
            w.check(s)?;
        }
        let mut ds: Vec<_> = cold.iter().map(|&d| (d, None)).collect();
        let mut centers = Vec::new();
        for w in warm.into_iter().flat_map(WarmStart::candidates) {
            centers.extend(w.center_complex.as_ref());
            // `d` proved `upper` as a σ̄ bound only when it is not a D–G bound's D
            if let Some(d) = &w.d {
                ds.push((d, w.upper.filter(|_| w.g.is_none())));
            }
            if let Some(d) = &w.d_complex {
                ds.push((d, w.upper_complex));
            }
        }
        Ok(Self {
            ds,
            n_cold: cold.len(),
            centers,
        })
    }

    /// Each start's D as normalized upper-triangular factors R with their inverses, beside
    /// its index in `ds` and the bound it proved; a start without finite factors is skipped.
    pub fn factors(&self) -> impl Iterator<Item = (usize, Option<f64>, Vec<CMat>, Vec<CMat>)> + '_ {
        self.ds.iter().enumerate().filter_map(|(k, &(d, proved))| {
            let rs: Vec<CMat> = d
                .blocks
                .iter()
                .map(scaling::factor_from_any)
                .collect::<Result<_, MuError>>()
                .ok()?;
            let rs = normalized(rs);
            if rs.iter().any(|r| !r.norm_max().is_finite()) {
                return None;
            }
            let ri = rs.iter().map(scaling::upper_inverse).collect();
            Some((k, proved, rs, ri))
        })
    }
}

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

/// Divide all blocks by the last block's (0, 0) entry (real positive for our factors).
pub(crate) fn normalized(rs: Vec<CMat>) -> Vec<CMat> {
    let c = rs.last().map_or(1.0, |r| r[(0, 0)].re);
    if c.is_nan() || c <= 0.0 {
        return rs;
    }
    rs.into_iter()
        .map(|r| &r * faer::Scale(c64::new(1.0 / c, 0.0)))
        .collect()
}
