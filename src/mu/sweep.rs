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

/// Refine the peak of `result` between the grid neighbours of its largest upper bound by a
/// golden-section search on the upper bound (in ln ω when the bracket is positive),
/// evaluating `q_of(ω)` = Q(jω), warm-started from the grid peak. The peak is replaced only
/// if the refined upper bound is larger; its lower bound is then recomputed there.
pub fn refine_peak<F>(
    result: &mut SweepResult,
    q_of: F,
    s: &BlockStructure,
    settings: &MuSettings,
) -> Result<PeakInfo, MuError>
where
    F: Fn(f64) -> CMat,
{
    let n = result.omega_rad_s.len();
    let k = result.peak.grid_index;
    let lo = result.omega_rad_s[k.saturating_sub(1)];
    let hi = result.omega_rad_s[(k + 1).min(n - 1)];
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
    let warm = WarmStart::from(&result.bounds[k]);
    let eval = |x: f64| -> Result<MuBounds, MuError> {
        let qm = q_of(from(x));
        mu_bounds(qm.as_ref(), s, &upper_only, Some(&warm))
    };
    let (mut a, mut b) = (to(lo), to(hi));
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = b - r * (b - a);
    let mut x2 = a + r * (b - a);
    let mut f1 = eval(x1)?;
    let mut f2 = eval(x2)?;
    let mut best: (f64, f64) = (result.peak.bounds.upper, to(result.peak.omega_rad_s));
    for _ in 0..settings.peak_refine_iter {
        for (x, f) in [(x1, &f1), (x2, &f2)] {
            if f.upper > best.0 {
                best = (f.upper, x);
            }
        }
        if f1.upper >= f2.upper {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - r * (b - a);
            f1 = eval(x1)?;
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + r * (b - a);
            f2 = eval(x2)?;
        }
    }
    for (x, f) in [(x1, &f1), (x2, &f2)] {
        if f.upper > best.0 {
            best = (f.upper, x);
        }
    }
    if best.0 > result.peak.bounds.upper {
        let omega = from(best.1);
        let qm = q_of(omega);
        let full = mu_bounds(qm.as_ref(), s, settings, Some(&warm))?;
        result.peak = PeakInfo {
            grid_index: k,
            omega_rad_s: omega,
            bounds: full,
            refined: true,
        };
    }
    Ok(result.peak.clone())
}
