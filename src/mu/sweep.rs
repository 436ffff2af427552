//! Frequency sweep: all bounds of μ_Δ(Q(jω_k)) on a grid, in parallel with rayon, and the
//! peak sup_ω μ (seed Eq. (2b): ‖Q₂₂‖_μ = sup_ω μ(Q₂₂(jω))) refined between grid points.
//!
//! Warm starts follow a fixed pattern so that the result does not depend on the number of
//! threads: without a previous sweep the grid is cut into chunks of `sweep_chunk`
//! consecutive frequencies, each chunk starting cold at its first point and warm-starting
//! every next point from the one before; with a previous [`SweepResult`] on the same grid
//! (a D–K loop calling the sweep again) every point warm-starts from the previous result at
//! the same frequency, and the chunks only batch the work.

use rayon::prelude::*;

use crate::linalg::CMat;

use super::structure::BlockStructure;
use super::{mu_bounds, MuBounds, MuError, MuSettings, WarmStart};

/// The largest upper bound of a sweep, possibly refined off the grid.
#[derive(Debug, Clone)]
pub struct PeakInfo {
    /// Grid index of the largest `upper`.
    pub grid_index: usize,
    /// Frequency of the peak (a grid point unless `refined`).
    pub omega_rad_s: f64,
    /// All bounds at `omega_rad_s`.
    pub bounds: MuBounds,
    /// Whether `refine_peak` moved the peak off the grid.
    pub refined: bool,
}

/// Bounds per frequency, in grid order.
#[derive(Debug, Clone)]
pub struct SweepResult {
    pub omega_rad_s: Vec<f64>,
    pub bounds: Vec<MuBounds>,
    pub peak: PeakInfo,
}

fn peak_of(omegas: &[f64], bounds: &[MuBounds]) -> PeakInfo {
    let k = (0..bounds.len())
        .max_by(|&i, &j| bounds[i].upper.total_cmp(&bounds[j].upper))
        .unwrap_or(0);
    PeakInfo {
        grid_index: k,
        omega_rad_s: omegas[k],
        bounds: bounds[k].clone(),
        refined: false,
    }
}

/// μ bounds at every frequency. `q[k]` is Q(jω_k); `warm` is a previous sweep on the same
/// grid (see the module doc).
pub fn sweep(
    omegas: &[f64],
    q: &[CMat],
    s: &BlockStructure,
    settings: &MuSettings,
    warm: Option<&SweepResult>,
) -> Result<SweepResult, MuError> {
    settings.validate()?;
    if omegas.len() != q.len() {
        return Err(MuError::SweepLength {
            omegas: omegas.len(),
            matrices: q.len(),
        });
    }
    if omegas.is_empty() {
        return Err(MuError::SweepLength {
            omegas: 0,
            matrices: 0,
        });
    }
    if let Some(w) = warm {
        if w.bounds.len() != q.len() {
            return Err(MuError::WarmStart {
                reason: format!(
                    "the previous sweep has {} frequencies, this one {}",
                    w.bounds.len(),
                    q.len()
                ),
            });
        }
    }
    let starts: Vec<usize> = (0..q.len()).step_by(settings.sweep_chunk).collect();
    let chunks: Vec<Vec<MuBounds>> = starts
        .par_iter()
        .map(|&k0| -> Result<Vec<MuBounds>, MuError> {
            let k1 = (k0 + settings.sweep_chunk).min(q.len());
            let mut out: Vec<MuBounds> = Vec::with_capacity(k1 - k0);
            for (k, qk) in q.iter().enumerate().take(k1).skip(k0) {
                let ws = match (warm, out.last()) {
                    (Some(w), _) => Some(WarmStart::from(&w.bounds[k])),
                    (None, Some(prev)) => Some(WarmStart::from(prev)),
                    (None, None) => None,
                };
                out.push(mu_bounds(qk.as_ref(), s, settings, ws.as_ref())?);
            }
            Ok(out)
        })
        .collect::<Result<_, _>>()?;
    let bounds: Vec<MuBounds> = chunks.into_iter().flatten().collect();
    let peak = peak_of(omegas, &bounds);
    Ok(SweepResult {
        omega_rad_s: omegas.to_vec(),
        bounds,
        peak,
    })
}

/// Refine the peak of `result` between the grid neighbours of its largest upper bound (in
/// ln ω when the bracket is positive) by bisection about the best point: each step
/// evaluates the midpoints of the best point's two half-brackets at once (two threads),
/// each warm-started from the best point, and keeps the half-width bracket around the best
/// of the three, until the upper bound varies by less than `peak_refine_tol` (relative)
/// over the bracket, ends included, or after `peak_refine_iter` steps. `q_of(ω)` = Q(jω).
/// The peak is replaced only if the refined upper bound is larger; its lower bound is then
/// recomputed there.
pub fn refine_peak<F>(
    result: &mut SweepResult,
    q_of: F,
    s: &BlockStructure,
    settings: &MuSettings,
) -> Result<PeakInfo, MuError>
where
    F: Fn(f64) -> CMat + Sync,
{
    let n = result.omega_rad_s.len();
    let k = result.peak.grid_index;
    let (k_lo, k_hi) = (k.saturating_sub(1), (k + 1).min(n - 1));
    let (lo, hi) = (result.omega_rad_s[k_lo], result.omega_rad_s[k_hi]);
    if lo == hi {
        return Ok(result.peak.clone());
    }
    let use_log = lo > 0.0 && hi > 0.0;
    let (to, from) = if use_log {
        (f64::ln as fn(f64) -> f64, f64::exp as fn(f64) -> f64)
    } else {
        ((|x| x) as fn(f64) -> f64, (|x| x) as fn(f64) -> f64)
    };
    let mut upper_only = *settings;
    upper_only.skip_lower = true;
    let eval = |x: f64, warm: &MuBounds| -> Result<MuBounds, MuError> {
        let qm = q_of(from(x));
        mu_bounds(qm.as_ref(), s, &upper_only, Some(&WarmStart::from(warm)))
    };
    // (x, bounds) at the bracket's ends and at its midpoint, the best point so far
    let (mut a, mut b) = (to(lo), to(hi));
    let (mut fa, mut fb) = (result.bounds[k_lo].upper, result.bounds[k_hi].upper);
    let mut x_mid = 0.5 * (a + b);
    let mut mid =
        if k_lo < k && k < k_hi && (to(result.omega_rad_s[k]) - x_mid).abs() <= 1e-9 * (b - a) {
            result.bounds[k].clone()
        } else {
            eval(x_mid, &result.bounds[k])?
        };
    for _ in 0..settings.peak_refine_iter {
        let (hi_v, lo_v) = [fa, fb, mid.upper]
            .iter()
            .fold((f64::NEG_INFINITY, f64::INFINITY), |(h, l), &v| {
                (h.max(v), l.min(v))
            });
        if hi_v - lo_v <= settings.peak_refine_tol * hi_v.abs() {
            break;
        }
        let (xl, xr) = (0.5 * (a + x_mid), 0.5 * (x_mid + b));
        let (left, right) = rayon::join(|| eval(xl, &mid), || eval(xr, &mid));
        let (left, right) = (left?, right?);
        if left.upper > mid.upper && left.upper >= right.upper {
            (b, fb) = (x_mid, mid.upper);
            (x_mid, mid) = (xl, left);
        } else if right.upper > mid.upper {
            (a, fa) = (x_mid, mid.upper);
            (x_mid, mid) = (xr, right);
        } else {
            (a, fa) = (xl, left.upper);
            (b, fb) = (xr, right.upper);
        }
    }
    if mid.upper > result.peak.bounds.upper {
        let omega = from(x_mid);
        let qm = q_of(omega);
        let full = mu_bounds(qm.as_ref(), s, settings, Some(&WarmStart::from(&mid)))?;
        result.peak = PeakInfo {
            grid_index: k,
            omega_rad_s: omega,
            bounds: full,
            refined: true,
        };
    }
    Ok(result.peak.clone())
}
