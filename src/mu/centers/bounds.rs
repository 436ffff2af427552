//! The optimal-D and D–G searches by the method of centers ([`super::super::UpperMethod::Centers`]):
//! the start (the best of the cold and warm scalings and the previous searches' central
//! points), the GEVP solve, and the bound recomputed from its scalings.

use faer::{c64, MatRef};

use super::{factor_of_gram, CentersSettings, CentralPoint, Gevp};
use crate::linalg::kernels;
use crate::linalg::CMat;
use crate::mu::scaling::{self, GScalings, Scalings};
use crate::mu::search_io::{certificate, normalized, DOptimum, DStarts, GParam};
use crate::mu::structure::BlockStructure;
use crate::mu::{MuError, SolveStatus, UpperBound, WarmStart};

/// The optimal D by the method of centers on the GEVP inf λ_max(QᴴXQ, X), from the best of
/// the D's of `starts`, or from one of the previous searches' central points where its
/// first level is no higher (as the D–G search does, see `CentralPoint`). None when Q
/// scales to 0 (nothing to optimise).
pub(crate) fn optimal_d(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    st: &CentersSettings,
    starts: &DStarts<'_>,
) -> Result<Option<DOptimum>, MuError> {
    let mut best: Option<(f64, Vec<CMat>)> = None;
    let mut gap = st.start_gap;
    for (k, proved, rs, ri) in starts.factors() {
        let b = kernels::sigma_max(scaling::scale(q, s, &rs, &ri).as_ref())?;
        if b.is_finite() && best.as_ref().is_none_or(|(bb, _)| b < *bb) {
            best = Some((b, rs));
            gap = if k < starts.n_cold {
                st.start_gap
            } else {
                st.warm_gap(b * b, proved.map(|p| p * p))
            };
        }
    }
    let (b0, r0) = match best {
        Some(b) => b,
        None => {
            let id = Scalings::identity(s).blocks;
            (kernels::sigma_max(q)?, id)
        }
    };
    if !(b0 > 0.0 && b0.is_finite()) {
        return Ok(None);
    }
    let qs = q.to_owned() * faer::Scale(c64::new(1.0 / b0, 0.0));
    let gevp = Gevp::new(qs.as_ref(), s, false, st.g_bound);
    let x0: Vec<CMat> = r0.iter().map(|r| r.adjoint() * r).collect();
    let mut v0 = gevp.pack(&x0, None);
    let mut first_level = gevp.lambda_max(&v0)? * (1.0 + gap);
    // the central point whose `last` center the search starts from, if it does (see
    // `dg`)
    let mut from_last: Option<&CentralPoint> = None;
    let start = |c: &CentralPoint| c.g.is_none().then(|| gevp.start_at(&c.x, None)).flatten();
    for &c in &starts.centers {
        if let Some(vc) = start(c) {
            let level = gevp.lambda_max(&vc)? * (1.0 + c.gap);
            if level <= first_level {
                (v0, gap, first_level, from_last) = (vc, c.gap, level, None);
            }
        }
        let Some(last) = c.last.as_deref() else {
            continue;
        };
        if let Some(vc) = start(last) {
            let lc = gevp.lambda_max(&vc)?;
            let Some(gap_last) = last.last_gap(lc * b0 * b0, st) else {
                continue;
            };
            if lc * (1.0 + gap_last) <= first_level {
                (v0, gap, first_level, from_last) = (vc, gap_last, lc * (1.0 + gap_last), Some(c));
            }
        }
    }
    let sol = match gevp.solve(v0, st, gap, f64::NEG_INFINITY) {
        Ok(r) => r,
        Err(_) => return Ok(None),
    };
    let (iterations, status) = (sol.newton, sol.status);
    let center = sol.kept_center(from_last, b0 * b0, |v| (gevp.unpack(v).0, None));
    let (x, _) = gevp.unpack(&sol.v);
    let rs: Option<Vec<CMat>> = x.iter().map(factor_of_gram).collect();
    let Some(rs) = rs else { return Ok(None) };
    let mut rs = normalized(rs);
    let mut d = Scalings { blocks: rs.clone() };
    let mut scaled = d.apply(q, s)?;
    let mut bound = kernels::sigma_max(scaled.as_ref())?;
    let mut status = status;
    if bound.is_nan() || bound > b0 {
        // never worse than the start
        rs = r0;
        d = Scalings { blocks: rs.clone() };
        scaled = d.apply(q, s)?;
        bound = kernels::sigma_max(scaled.as_ref())?;
        if status != SolveStatus::IterationLimit {
            status = SolveStatus::Stalled;
        }
    }
    Ok(Some(DOptimum {
        bound: UpperBound {
            center,
            bound,
            d,
            g: None,
            iterations,
            status,
        },
        scaled,
        factors: rs,
    }))
}

/// The D–G bound by the method of centers on Q/β_c, started from the
/// better of (X = DᴴD of `opt`, G = 0) and the warm (D, G). None when it fails numerically
/// (the caller then runs the BFGS search).
pub(crate) fn dg(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    st: &CentersSettings,
    opt: &DOptimum,
    warm: Option<&WarmStart>,
    zero_margin: f64,
) -> Result<Option<UpperBound>, MuError> {
    let beta_c = opt.bound.bound;
    if beta_c <= 0.0 || !beta_c.is_finite() {
        return Ok(None);
    }
    let m0 = q.to_owned() * faer::Scale(c64::new(1.0 / beta_c, 0.0));
    // the warm candidates (the neighbour's D and G, and those extrapolated from it) in
    // the units of Q/β_c, with the bound each proved there and their |G̃|
    let gp = GParam::new(s);
    let cands: Vec<WarmCandidate> = warm
        .into_iter()
        .flat_map(WarmStart::candidates)
        .filter_map(|w| warm_candidate(s, &gp, w, beta_c))
        .collect();
    // |G̃| ≤ γ only keeps the set bounded, and on repeated real blocks the optimum often
    // lies on it (G̃ of a block growing without bound, the bound still falling): γ grows
    // to cover what the warm candidates need, so that a sweep goes on where its last point
    // stopped, up to MAX_G_GROWTH·g_bound. A larger γ can only tighten the bound.
    let need = cands.iter().map(|c| c.g_tilde).fold(0.0, f64::max);
    let gamma = (WARM_G_MARGIN * need).clamp(st.g_bound, MAX_G_GROWTH * st.g_bound);
    let gevp = Gevp::new(m0.as_ref(), s, true, gamma);
    let x0: Vec<CMat> = opt.factors.iter().map(|r| r.adjoint() * r).collect();
    let mut v0 = gevp.pack(&x0, None);
    let mut l0 = gevp.lambda_max(&v0)?;
    let mut gap = st.start_gap;
    for mut c in cands {
        // a candidate beyond even the grown γ is pulled back radially to just inside (the
        // solver's own fallback, halving G until it fits, throws the start away)
        if c.g_tilde >= WARM_G_INSIDE * gamma {
            let shrink = faer::Scale(c64::new(WARM_G_INSIDE * gamma / c.g_tilde, 0.0));
            c.g.iter_mut().for_each(|g| *g = &*g * shrink);
        }
        let vw = gevp.pack(&c.x, Some(&c.g));
        if !(vw.iter().all(|x| x.is_finite()) && gevp.locals_ok(&vw)) {
            continue;
        }
        let lw = gevp.lambda_max(&vw)?;
        if lw < l0 {
            v0 = vw;
            l0 = lw;
            gap = st.warm_gap(lw, c.proved);
        }
    }
    // the central points (the neighbour's, and the one extrapolated from the two before
    // it), if the first level from one is no higher: it starts nearly centred, where the
    // optimum above would first be moved off its boundary
    let centers = warm
        .into_iter()
        .flat_map(WarmStart::candidates)
        .filter_map(|w| w.center.as_ref());
    // the central point whose `last` center the search starts from, if it does
    let mut from_last: Option<&CentralPoint> = None;
    for c in centers {
        if let Some(vc) = central_start(&gevp, &gp, c, beta_c) {
            let lc = gevp.lambda_max(&vc)?;
            if lc * (1.0 + c.gap) <= l0 * (1.0 + gap) {
                (v0, l0, gap, from_last) = (vc, lc, c.gap, None);
            }
        }
        let Some(last) = c.last.as_deref() else {
            continue;
        };
        if let Some(vc) = central_start(&gevp, &gp, last, beta_c) {
            let lc = gevp.lambda_max(&vc)?;
            let Some(gap_last) = last.last_gap(lc * beta_c * beta_c, st) else {
                continue;
            };
            if lc * (1.0 + gap_last) <= l0 * (1.0 + gap) {
                (v0, l0, gap, from_last) = (vc, lc, gap_last, Some(c));
            }
        }
    }
    let sol = match gevp.solve(v0, st, gap, -zero_margin) {
        Ok(r) => r,
        Err(_) => return Ok(None),
    };
    let (iterations, status) = (sol.newton, sol.status);
    let in_q = faer::Scale(c64::new(beta_c, 0.0));
    let center = sol.kept_center(from_last, beta_c * beta_c, |v| {
        let (x, g) = gevp.unpack(v);
        (x, Some(g.iter().map(|m| m * in_q).collect()))
    });
    let (x, g) = gevp.unpack(&sol.v);
    let rs: Option<Vec<CMat>> = x.iter().map(factor_of_gram).collect();
    let Some(rs) = rs else { return Ok(None) };
    // G̃ (invariant under the common scaling of X and G), in Q's units
    let gprime: Vec<CMat> = gp
        .tilde(&rs, &g)
        .iter()
        .map(|gt| gt * faer::Scale(c64::new(beta_c, 0.0)))
        .collect();
    let c = rs.last().map_or(1.0, |r| r[(0, 0)].re);
    let d: Vec<CMat> = rs
        .iter()
        .map(|r| r * faer::Scale(c64::new(1.0 / c, 0.0)))
        .collect();
    Ok(Some(UpperBound {
        center,
        ..certificate(q, s, &gp, d, gprime, iterations, status)?
    }))
}

/// The central point `c` as unknowns of `gevp` (on Q/β_c), None unless it has the
/// structure's shapes and satisfies the local constraints.
fn central_start(gevp: &Gevp<'_>, gp: &GParam, c: &CentralPoint, beta_c: f64) -> Option<Vec<f64>> {
    let to_units = faer::Scale(c64::new(1.0 / beta_c, 0.0));
    let g: Vec<CMat> = c.g.as_ref()?.iter().map(|m| m * to_units).collect();
    if !gp.fits(&GScalings { blocks: g.clone() }) {
        return None;
    }
    gevp.start_at(&c.x, Some(&g))
}

/// γ covers the warm candidates' |G̃| with this margin (see `dg`).
const WARM_G_MARGIN: f64 = 2.0;
/// γ grows at most to this multiple of `CentersSettings::g_bound`.
const MAX_G_GROWTH: f64 = 1e3;
/// A warm candidate's |G̃| is pulled back to at most this fraction of γ.
const WARM_G_INSIDE: f64 = 0.99;

/// A warm start of the D–G search in the units of Q/β_c: X = DᴴD, G, the λ = β² its
/// scalings proved where they were computed (if known), and max |eig(D⁻ᴴ G D⁻¹)|.
struct WarmCandidate {
    x: Vec<CMat>,
    g: Vec<CMat>,
    proved: Option<f64>,
    g_tilde: f64,
}

/// The warm (D, G) of `w` as a candidate, None unless both are there and fit `s`.
fn warm_candidate(
    s: &BlockStructure,
    gp: &GParam,
    w: &WarmStart,
    beta_c: f64,
) -> Option<WarmCandidate> {
    let (wd, wg) = (w.d.as_ref()?, w.g.as_ref()?);
    if !(wd.check(s).is_ok() && gp.fits(wg)) {
        return None;
    }
    let x: Vec<CMat> = wd.blocks.iter().map(|d| d.adjoint() * d).collect();
    let scale = faer::Scale(c64::new(1.0 / beta_c, 0.0));
    let g: Vec<CMat> = wg.blocks.iter().map(|m| m * scale).collect();
    let rs: Vec<CMat> = x.iter().map(factor_of_gram).collect::<Option<_>>()?;
    let mut g_tilde = 0.0f64;
    for gt in gp.tilde(&rs, &g) {
        let (vals, _) = kernels::herm_eig(gt.as_ref()).ok()?;
        g_tilde = vals.iter().fold(g_tilde, |m, v| m.max(v.abs()));
    }
    if !g_tilde.is_finite() {
        return None;
    }
    let proved = w.upper.map(|b| (b / beta_c).powi(2));
    Some(WarmCandidate {
        x,
        g,
        proved,
        g_tilde,
    })
}
