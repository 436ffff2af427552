//! Frequency sweep: all bounds of μ_Δ(Q(jω_k)) on a grid, in parallel with rayon, and the
//! peak sup_ω μ (seed Eq. (2b): ‖Q₂₂‖_μ = sup_ω μ(Q₂₂(jω))) refined between grid points.
//!
//! Warm starts follow a fixed pattern so that the result does not depend on the number of
//! threads: without a previous sweep the grid is cut into chunks of `sweep_chunk`
//! consecutive frequencies, each chunk starting cold at its first point and warm-starting
//! every next point from the one before (and, from its third point on, also from the
//! scalings extrapolated in ln ω from the two before: [`WarmStart::extrapolated`]); with a
//! previous [`SweepResult`] on the same grid
//! (a D–K loop calling the sweep again) every point warm-starts from the previous result at
//! the same frequency, from the center where its searches converged where Q moved little
//! ([`super::CentralPoint::last`]), and the chunks only batch the work.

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

/// Index of the largest upper bound (0 when there is none).
fn index_of_largest_upper<'a>(bounds: impl Iterator<Item = &'a MuBounds>) -> usize {
    bounds
        .enumerate()
        .max_by(|(_, a), (_, b)| a.upper.total_cmp(&b.upper))
        .map_or(0, |(i, _)| i)
}

fn peak_of(omegas: &[f64], bounds: &[MuBounds]) -> PeakInfo {
    let k = index_of_largest_upper(bounds.iter());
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
    sweep_with_progress(omegas, q, s, settings, warm, &|| {})
}

/// [`sweep`], calling `done()` as each frequency is finished (from any worker thread), for a
/// progress bar.
pub fn sweep_with_progress(
    omegas: &[f64],
    q: &[CMat],
    s: &BlockStructure,
    settings: &MuSettings,
    warm: Option<&SweepResult>,
    done: &(dyn Fn() + Sync),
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
    // the variable the scalings are extrapolated in: ln ω on a positive grid
    let x_of = |w: f64| if omegas[0] > 0.0 { w.ln() } else { w };
    let starts: Vec<usize> = (0..q.len()).step_by(settings.sweep_chunk).collect();
    let chunks: Vec<Vec<MuBounds>> = starts
        .par_iter()
        .map(|&k0| -> Result<Vec<MuBounds>, MuError> {
            let k1 = (k0 + settings.sweep_chunk).min(q.len());
            let mut out: Vec<MuBounds> = Vec::with_capacity(k1 - k0);
            for (k, qk) in q.iter().enumerate().take(k1).skip(k0) {
                let ws = match (warm, out.as_slice()) {
                    (Some(w), _) => Some(WarmStart::from(&w.bounds[k])),
                    (None, [.., before, prev]) => {
                        let t = (x_of(omegas[k]) - x_of(omegas[k - 1]))
                            / (x_of(omegas[k - 1]) - x_of(omegas[k - 2]));
                        Some(WarmStart::extrapolated(before, prev, t))
                    }
                    (None, [prev]) => Some(WarmStart::from(prev)),
                    (None, []) => None,
                };
                out.push(mu_bounds(qk.as_ref(), s, settings, ws.as_ref())?);
                done();
                crate::interrupt::checkpoint()?;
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
/// ln ω when the grid is positive), keeping every point evaluated. With m the best point,
/// a, b its neighbours and a', b' theirs, the sup on [m, b] of a peak that is concave on
/// each side of its apex (a smooth maximum, or a kink where two branches cross) is at most
/// the top of min(line(a, m), line(b, b')) there, and likewise on [a, m]. While the upper
/// bound varies by more than [`REFINE_SECANT_BELOW`] over [a, b], each step evaluates the
/// midpoints of [a, m] and [m, b] (far from the apex the flanks need not be concave: a
/// real-μ peak's often are convex); after that, each step evaluates, in parallel, the
/// point where that top lies on every side whose top exceeds
/// the best by more than `peak_refine_tol` (relative), each warm-started from the best
/// point and kept off the side's ends; it stops when neither side can rise above the best
/// by more than that, or when the upper bound varies by less than that over [a, b], or
/// after `peak_refine_iter` steps. (Bisection needs one step per halving at a kink, and μ
/// peaks of real structures are kinks; these steps converge like a secant method.)
/// `q_of(ω)` = Q(jω). The peak is replaced only if the refined upper bound is larger; its
/// lower bound is then recomputed there.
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
    let (k_lo, k_hi) = (k.saturating_sub(2), (k + 2).min(n - 1));
    let use_log = result.omega_rad_s[k_lo] > 0.0;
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
    // (x, bounds), x increasing: the grid points around the peak, then every evaluation
    let mut pts: Vec<(f64, MuBounds)> = (k_lo..=k_hi)
        .map(|i| (to(result.omega_rad_s[i]), result.bounds[i].clone()))
        .collect();
    pts.dedup_by(|p, q| p.0 == q.0);
    let tol = settings.peak_refine_tol;
    for _ in 0..settings.peak_refine_iter {
        let i = index_of_largest_upper(pts.iter().map(|p| &p.1));
        let fm = pts[i].1.upper;
        let f = |j: usize| (pts[j].0, pts[j].1.upper);
        let lo = i.checked_sub(1).map(f);
        let hi = (i + 1 < pts.len()).then(|| f(i + 1));
        let (hi_v, lo_v) = [lo, Some((pts[i].0, fm)), hi]
            .iter()
            .flatten()
            .fold((f64::NEG_INFINITY, f64::INFINITY), |(h, l), &(_, v)| {
                (h.max(v), l.min(v))
            });
        if hi_v - lo_v <= tol * hi_v.abs() {
            break;
        }
        // the top of each side and where it lies (None: nothing left to find there)
        let m = (pts[i].0, fm);
        let side =
            |inner: Option<(f64, f64)>, outer: Option<(f64, f64)>, other: Option<(f64, f64)>| {
                let inner = inner?;
                let top = match (outer, other) {
                    (Some(o), Some(t)) => secant_top(t, m, inner, o),
                    // no point beyond: nothing bounds the side, look at its middle
                    _ => Some((0.5 * (m.0 + inner.0), f64::INFINITY)),
                };
                let (x, v) = top?;
                if v - fm <= tol * fm.abs() {
                    return None;
                }
                // at least 5 % of the side away from its ends, so every step shrinks it
                let (l, r) = (m.0.min(inner.0), m.0.max(inner.0));
                let margin = 0.05 * (r - l);
                Some(x.clamp(l + margin, r - margin))
            };
        let (left, right) = if hi_v - lo_v > REFINE_SECANT_BELOW * hi_v.abs() {
            // far from the apex the sides need not be concave (a real-μ peak is often
            // convex on its flanks): bisect both halves
            (lo.map(|p| 0.5 * (p.0 + m.0)), hi.map(|p| 0.5 * (p.0 + m.0)))
        } else {
            (
                side(lo, i.checked_sub(2).map(f), hi),
                side(hi, (i + 2 < pts.len()).then(|| f(i + 2)), lo),
            )
        };
        let best = &pts[i].1;
        let new: Vec<(f64, MuBounds)> = match (left, right) {
            (None, None) => break,
            (Some(x), None) | (None, Some(x)) => vec![(x, eval(x, best)?)],
            (Some(xl), Some(xr)) => {
                let (l, r) = rayon::join(|| eval(xl, best), || eval(xr, best));
                vec![(xl, l?), (xr, r?)]
            }
        };
        for p in new {
            let at = pts.partition_point(|q| q.0 < p.0);
            pts.insert(at, p);
        }
    }
    let i = index_of_largest_upper(pts.iter().map(|p| &p.1));
    let (x_mid, mid) = pts.swap_remove(i);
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

/// The local maxima of a sweep's upper bound that [`refine_peaks`] refines by default:
/// those within this share of the grid peak...
pub const LOCAL_PEAK_SHARE: f64 = 0.5;
/// ...and at most this many of them, highest first.
pub const MAX_LOCAL_PEAKS: usize = 16;

/// [`refine_peak`] around every local maximum of the grid's upper bound (a point at least
/// as high as each neighbour) that reaches `share` of the grid peak, highest first and at
/// most `max_peaks` of them; the peak becomes the highest of the refined ones. A real-μ
/// peak is a sharp kink: one that is second on the grid can be first between its points,
/// and refining only the grid's highest point would miss it.
pub fn refine_peaks<F>(
    result: &mut SweepResult,
    q_of: F,
    s: &BlockStructure,
    settings: &MuSettings,
    share: f64,
    max_peaks: usize,
) -> Result<PeakInfo, MuError>
where
    F: Fn(f64) -> CMat + Sync,
{
    let u: Vec<f64> = result.bounds.iter().map(|b| b.upper).collect();
    let top = result.peak.bounds.upper;
    let mut local: Vec<usize> = (0..u.len())
        .filter(|&k| {
            (k == 0 || u[k] >= u[k - 1])
                && (k + 1 == u.len() || u[k] >= u[k + 1])
                && u[k] >= share * top
        })
        .collect();
    local.sort_by(|&a, &b| u[b].total_cmp(&u[a]));
    local.truncate(max_peaks.max(1));
    let mut best = result.peak.clone();
    for k in local {
        result.peak = PeakInfo {
            grid_index: k,
            omega_rad_s: result.omega_rad_s[k],
            bounds: result.bounds[k].clone(),
            refined: false,
        };
        let p = refine_peak(result, &q_of, s, settings)?;
        if p.bounds.upper > best.bounds.upper {
            best = p;
        }
    }
    result.peak = best;
    Ok(result.peak.clone())
}

/// The secant steps of `refine_peak` start once the upper bound varies by less than this
/// (relative) over the best point's bracket; before, the bracket is bisected.
pub const REFINE_SECANT_BELOW: f64 = 1e-3;

/// The top of min(ℓ₁, ℓ₂) between m and `inner`, where ℓ₁ is the line through `other`
/// (m's neighbour on the far side) and m, and ℓ₂ the line through `inner` and `outer`
/// (the next point beyond it): its position and value. For a function concave on each
/// side of its apex this bounds its sup between m and `inner` from above.
fn secant_top(
    other: (f64, f64),
    m: (f64, f64),
    inner: (f64, f64),
    outer: (f64, f64),
) -> Option<(f64, f64)> {
    let line = |p: (f64, f64), q: (f64, f64)| {
        let s = (q.1 - p.1) / (q.0 - p.0);
        move |x: f64| p.1 + s * (x - p.0)
    };
    let (l1, l2) = (line(other, m), line(inner, outer));
    let g = |x: f64| l1(x).min(l2(x));
    // min of two lines is concave: its top on the interval is at an end or where they cross
    let (a, b) = (m.0.min(inner.0), m.0.max(inner.0));
    let mut cands = vec![a, b];
    let (d_a, d_b) = (l1(a) - l2(a), l1(b) - l2(b));
    if d_a * d_b < 0.0 {
        cands.push(a + (b - a) * d_a / (d_a - d_b));
    }
    cands
        .into_iter()
        .map(|x| (x, g(x)))
        .filter(|(_, v)| v.is_finite())
        .max_by(|p, q| p.1.total_cmp(&q.1))
}
