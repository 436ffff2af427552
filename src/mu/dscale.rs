//! The optimal D-scaled complex upper bound μ(Q) ≤ inf_D σ̄(D_L Q D_R⁻¹) over the whole
//! commutant of Δ (seed, after Eq. (8)): a full invertible r×r D_i for a repeated scalar of
//! size r, d_i I for a full block. Real scalar blocks are treated as complex here.
//!
//! Method (ours): σ̄ depends on D only through DᴴD, so each scalar block is parametrised by
//! an upper-triangular R_i with positive diagonal e^{s_k} (RᴴR runs over every Hermitian
//! positive definite matrix), a full block by ln d_i; the first diagonal entry of the last
//! block is fixed to 1 (σ̄ is invariant under D → cD). We minimise f = ln σ̄(D_L Q D_R⁻¹)
//! with BFGS and a weak Wolfe line search. With M v = σ̄ u (unit u, v) and E = dR R⁻¹,
//! df = Re tr(E_L u uᴴ) − Re tr(E_R v vᴴ), so the gradient per block is read from
//! W_i = R_i⁻¹ (u_i u_iᴴ − v_i v_iᴴ). At a multiple σ̄ this is one element of the Clarke
//! subdifferential, which is what BFGS on nonsmooth functions uses.
//!
//! The start is the best of Osborne, Perron and the caller's warm D. The reported bound is
//! always σ̄(DQD⁻¹) computed (by a full SVD) from the D that is returned, so a
//! non-converged run still returns a valid bound, never below the true infimum.

use faer::{c64, MatRef};

use super::bfgs::{self, BfgsSettings};
use super::centers::{self, CentersSettings, CentralPoint, Gevp};
use super::scaling::{self, upper_inverse, Scalings};
use super::structure::BlockStructure;
use super::{osborne, perron, MuError, MuSettings, SolveStatus, UpperBound, WarmStart};
use crate::linalg::kernels;
use crate::linalg::CMat;

/// Settings of the optimal-D bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DScaleSettings {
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

impl Default for DScaleSettings {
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

impl DScaleSettings {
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

/// The parametrisation of the commutant's D by a real vector (see the module doc).
pub(crate) struct DParam {
    dims: Vec<usize>,
    offsets: Vec<usize>,
    full_len: usize,
    gauge: usize,
}

impl DParam {
    pub fn new(s: &BlockStructure) -> Self {
        let dims = s.scaling_dims();
        let mut offsets = Vec::with_capacity(dims.len());
        let mut o = 0;
        for &r in &dims {
            offsets.push(o);
            o += r * r;
        }
        let gauge = *offsets.last().unwrap();
        Self {
            dims,
            offsets,
            full_len: o,
            gauge,
        }
    }
    pub fn len(&self) -> usize {
        self.full_len - 1
    }
    fn full(&self, p: &[f64]) -> Vec<f64> {
        let mut f = Vec::with_capacity(self.full_len);
        f.extend_from_slice(&p[..self.gauge]);
        f.push(0.0);
        f.extend_from_slice(&p[self.gauge..]);
        f
    }
    /// Factors R_i and their inverses.
    pub fn factors(&self, p: &[f64]) -> (Vec<CMat>, Vec<CMat>) {
        let f = self.full(p);
        let mut rs = Vec::with_capacity(self.dims.len());
        let mut ris = Vec::with_capacity(self.dims.len());
        for (&r, &o) in self.dims.iter().zip(&self.offsets) {
            let mut m = CMat::zeros(r, r);
            for k in 0..r {
                m[(k, k)] = c64::new(f[o + k].exp(), 0.0);
            }
            let mut idx = o + r;
            for k in 0..r {
                for l in k + 1..r {
                    m[(k, l)] = c64::new(f[idx], f[idx + 1]);
                    idx += 2;
                }
            }
            ris.push(upper_inverse(&m));
            rs.push(m);
        }
        (rs, ris)
    }
    /// Gradient of a function whose differential is Σ_i Re tr(dR_i R_i⁻¹ K_i) with respect
    /// to the parameters; `k` holds the K_i.
    pub fn gradient(&self, rs: &[CMat], ris: &[CMat], k: &[CMat], g: &mut [f64]) {
        let mut full = vec![0.0; self.full_len];
        for (i, (&r, &o)) in self.dims.iter().zip(&self.offsets).enumerate() {
            if r == 1 {
                full[o] = k[i][(0, 0)].re;
                continue;
            }
            let w = &ris[i] * &k[i];
            for kk in 0..r {
                full[o + kk] = rs[i][(kk, kk)].re * w[(kk, kk)].re;
            }
            let mut idx = o + r;
            for kk in 0..r {
                for l in kk + 1..r {
                    full[idx] = w[(l, kk)].re;
                    full[idx + 1] = -w[(l, kk)].im;
                    idx += 2;
                }
            }
        }
        g[..self.gauge].copy_from_slice(&full[..self.gauge]);
        g[self.gauge..].copy_from_slice(&full[self.gauge + 1..]);
    }
}

/// Adds w·(a_i b_iᴴ − c_i d_iᴴ) per block to `k` (a, b on Q's row ranges, c, d on its
/// column ranges; a full block takes the trace). The gradient of σ̄ with respect to D is
/// the case a = b = u, c = d = v; the D–G gradient uses distinct vectors.
pub(crate) fn add_outer_diff(
    s: &BlockStructure,
    (a, b): (&[c64], &[c64]),
    (c, d): (&[c64], &[c64]),
    w: f64,
    k: &mut [CMat],
) {
    for (i, blk) in s.blocks().iter().enumerate() {
        let (rr, cc) = (s.q_rows(i), s.q_cols(i));
        if blk.is_scalar() {
            let r = blk.scaling_dim();
            for bb in 0..r {
                for aa in 0..r {
                    k[i][(aa, bb)] += (a[rr.start + aa] * b[rr.start + bb].conj()
                        - c[cc.start + aa] * d[cc.start + bb].conj())
                        * w;
                }
            }
        } else {
            let t1: c64 = rr.map(|q| a[q] * b[q].conj()).sum();
            let t2: c64 = cc.map(|q| c[q] * d[q].conj()).sum();
            k[i][(0, 0)] += (t1 - t2) * w;
        }
    }
}

pub(crate) fn zero_blocks(s: &BlockStructure) -> Vec<CMat> {
    s.scaling_dims()
        .iter()
        .map(|&r| CMat::zeros(r, r))
        .collect()
}

/// Internal result: the bound with its scaled matrix and singular vectors (seeds for the
/// lower bound and the D–G bound).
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
            let bound = kernels::sigma_max_value(scaled.as_ref())?;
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

/// The smoothed objective f_τ = τ ln Σ_i exp(ln σ_i / τ) ≥ ln σ̄ of M = D_L Q D_R⁻¹ and
/// its gradient: with softmax weights w_i, df_τ = Σ_i w_i (Re tr(E_L u_i u_iᴴ) −
/// Re tr(E_R v_i v_iᴴ)). Unlike σ̄ it is smooth where singular values coalesce (the weighted
/// sum over a cluster does not depend on the basis chosen in it), and
/// ln σ̄ ≤ f_τ ≤ ln σ̄ + τ ln n.
#[allow(clippy::too_many_arguments)]
fn objective(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    dp: &DParam,
    base: &[CMat],
    base_inv: &[CMat],
    p: &[f64],
    tau: f64,
    g: &mut [f64],
) -> Result<f64, MuError> {
    // D = F(p)·D₀; E = dD D⁻¹ = dF F⁻¹, so the gradient is read from F alone
    let (rs, ris) = dp.factors(p);
    let d: Vec<CMat> = rs.iter().zip(base).map(|(f, b)| f * b).collect();
    let di: Vec<CMat> = ris.iter().zip(base_inv).map(|(fi, bi)| bi * fi).collect();
    let m = scaling::scale(q, s, &d, &di);
    let (nr, nc) = (m.nrows(), m.ncols());
    // eigenpairs of the smaller Gram matrix: σ_i² with v_i (MᴴM) or u_i (MMᴴ)
    let right = nc <= nr;
    let gram = if right {
        m.adjoint() * &m
    } else {
        &m * m.adjoint()
    };
    let (vals, vecs) = kernels::herm_eig(gram.as_ref())?;
    let n = vals.len();
    let lmax = vals[n - 1];
    if lmax.is_nan() || lmax <= 0.0 {
        g.iter_mut().for_each(|x| *x = 0.0);
        return Ok(f64::NEG_INFINITY);
    }
    let lsmax = 0.5 * lmax.ln();
    let mut wsum = 0.0;
    let mut terms: Vec<(usize, f64)> = Vec::new();
    for i in (0..n).rev() {
        if vals[i].is_nan() || vals[i] <= 0.0 {
            break;
        }
        let w = ((0.5 * vals[i].ln() - lsmax) / tau).exp();
        if w < 1e-18 {
            break;
        }
        terms.push((i, w));
        wsum += w;
    }
    let mut k = zero_blocks(s);
    for &(i, w) in &terms {
        let sig = vals[i].sqrt();
        let x: Vec<c64> = (0..n).map(|r| vecs[(r, i)]).collect();
        let (u, v) = if right {
            let u: Vec<c64> = kernels::matvec(m.as_ref(), &x)
                .into_iter()
                .map(|z| z / sig)
                .collect();
            (u, x)
        } else {
            let v: Vec<c64> = kernels::matvec_adj(m.as_ref(), &x)
                .into_iter()
                .map(|z| z / sig)
                .collect();
            (x, v)
        };
        add_outer_diff(s, (&u, &u), (&v, &v), w / wsum, &mut k);
    }
    dp.gradient(&rs, &ris, &k, g);
    Ok(lsmax + tau * wsum.ln())
}

pub(crate) fn optimize(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    st: &DScaleSettings,
    starts: &[&Scalings],
) -> Result<DOptimum, MuError> {
    let dp = DParam::new(s);
    let mut best: Option<(f64, Vec<CMat>)> = None;
    let mut g = vec![0.0; dp.len()];
    let zero = vec![0.0; dp.len()];
    for d in starts {
        let rs: Result<Vec<CMat>, MuError> =
            d.blocks.iter().map(scaling::factor_from_any).collect();
        let Ok(rs) = rs else { continue };
        let rs = normalized(rs);
        if rs.iter().any(|r| !r.norm_max().is_finite()) {
            continue;
        }
        let ri: Vec<CMat> = rs.iter().map(upper_inverse).collect();
        let f = objective(q, s, &dp, &rs, &ri, &zero, st.tau, &mut g)?;
        if best.as_ref().is_none_or(|(bf, _)| f < *bf) {
            best = Some((f, rs));
        }
    }
    let (mut fbest, mut base) = match best {
        Some(b) => b,
        None => {
            let id = Scalings::identity(s).blocks;
            let ri = id.clone();
            (objective(q, s, &dp, &id, &ri, &zero, st.tau, &mut g)?, id)
        }
    };
    let mut iterations = 0;
    let mut status = SolveStatus::IterationLimit;
    while iterations < st.bfgs.max_iter {
        let mut bs = st.bfgs;
        bs.max_iter = st.recenter_every.min(st.bfgs.max_iter - iterations);
        let base_inv: Vec<CMat> = base.iter().map(upper_inverse).collect();
        let res = bfgs::minimize(
            |p, g| objective(q, s, &dp, &base, &base_inv, p, st.tau, g),
            zero.clone(),
            &bs,
            f64::MIN,
        )?;
        iterations += res.iterations;
        let (fs, _) = dp.factors(&res.x);
        base = normalized(fs.iter().zip(&base).map(|(f, b)| f * b).collect());
        let gain = fbest - res.f;
        fbest = fbest.min(res.f);
        if res.status == SolveStatus::Converged && gain <= st.bfgs.f_tol * fbest.abs().max(1.0) {
            status = SolveStatus::Converged;
            break;
        }
        if !fbest.is_finite() {
            status = SolveStatus::Converged;
            break;
        }
    }
    let rs = base;
    let d = Scalings { blocks: rs.clone() };
    let scaled = d.apply(q, s)?;
    let bound = kernels::sigma_max_value(scaled.as_ref())?;
    Ok(DOptimum {
        bound: UpperBound {
            bound,
            d,
            g: None,
            iterations,
            status,
            center: None,
        },
        scaled,
        factors: rs,
    })
}

/// What a warm start offers the optimal-D search: the D's (the previous upper bound's and
/// the previous optimal complex D, then those of its `ahead`), each checked against the
/// structure, and the central points of the previous optimal-D search.
pub(crate) struct WarmDs<'a> {
    pub ds: Vec<WarmD<'a>>,
    pub centers: Vec<&'a CentralPoint>,
}

/// See [`WarmDs`].
pub(crate) fn warm_ds<'a>(
    warm: Option<&'a WarmStart>,
    s: &BlockStructure,
) -> Result<WarmDs<'a>, MuError> {
    let mut ds = Vec::new();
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
    for (d, _) in &ds {
        d.check(s)?;
    }
    Ok(WarmDs { ds, centers })
}

/// A warm-start D with the bound σ̄(D Q D⁻¹) it proved where it was computed, if known.
pub(crate) type WarmD<'a> = (&'a Scalings, Option<f64>);

/// The optimal-D search by the method chosen in the settings (see [`super::UpperMethod`]),
/// from the best of the `cold` starts (computed from Q itself: Osborne, Perron) and the
/// `warm` ones.
pub(crate) fn optimize_with(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &MuSettings,
    cold: &[&Scalings],
    warm: &WarmDs<'_>,
) -> Result<DOptimum, MuError> {
    let starts: Vec<WarmD<'_>> = cold
        .iter()
        .map(|&d| (d, None))
        .chain(warm.ds.iter().copied())
        .collect();
    let bfgs = || {
        let ds: Vec<&Scalings> = starts.iter().map(|&(d, _)| d).collect();
        optimize(q, s, &settings.upper, &ds)
    };
    match settings.upper_method {
        super::UpperMethod::Bfgs => bfgs(),
        super::UpperMethod::Centers => {
            match optimize_centers(q, s, &settings.centers, &starts, cold.len(), &warm.centers) {
                Ok(Some(o)) => Ok(o),
                // degenerate (σ̄ = 0) or numerically failed: the BFGS search
                _ => bfgs(),
            }
        }
    }
}

/// The optimal D by the method of centers on the GEVP inf λ_max(QᴴXQ, X) (see `centers`),
/// from the best of `starts`, or from one of the previous search's `centers` where its
/// first level is no higher (as the D–G search does, see `CentralPoint`). None when Q
/// scales to 0 (nothing to optimise).
fn optimize_centers(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    st: &CentersSettings,
    starts: &[WarmD<'_>],
    n_cold: usize,
    centers: &[&CentralPoint],
) -> Result<Option<DOptimum>, MuError> {
    let mut best: Option<(f64, Vec<CMat>)> = None;
    let mut gap = st.start_gap;
    for (k, &(d, proved)) in starts.iter().enumerate() {
        let rs: Result<Vec<CMat>, MuError> =
            d.blocks.iter().map(scaling::factor_from_any).collect();
        let Ok(rs) = rs else { continue };
        let rs = normalized(rs);
        if rs.iter().any(|r| !r.norm_max().is_finite()) {
            continue;
        }
        let ri: Vec<CMat> = rs.iter().map(upper_inverse).collect();
        let b = kernels::sigma_max_value(scaling::scale(q, s, &rs, &ri).as_ref())?;
        if b.is_finite() && best.as_ref().is_none_or(|(bb, _)| b < *bb) {
            best = Some((b, rs));
            gap = if k < n_cold {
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
            (kernels::sigma_max_value(q)?, id)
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
    // `mixed::upper_mixed_centers`)
    let mut from_last: Option<&CentralPoint> = None;
    let start = |c: &CentralPoint| c.g.is_none().then(|| gevp.start_at(&c.x, None)).flatten();
    for &c in centers {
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
    let rs: Option<Vec<CMat>> = x.iter().map(centers::factor_of_gram).collect();
    let Some(rs) = rs else { return Ok(None) };
    let mut rs = normalized(rs);
    let mut d = Scalings { blocks: rs.clone() };
    let mut scaled = d.apply(q, s)?;
    let mut bound = kernels::sigma_max_value(scaled.as_ref())?;
    let mut status = status;
    if bound.is_nan() || bound > b0 {
        // never worse than the start
        rs = r0;
        d = Scalings { blocks: rs.clone() };
        scaled = d.apply(q, s)?;
        bound = kernels::sigma_max_value(scaled.as_ref())?;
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
    let r = optimize_with(q, s, settings, &[&o.d, &p.d], &warm_ds(warm, s)?)?;
    let mut b = r.bound;
    // Osborne's D is in the search set too: never report worse than it
    if o.bound < b.bound {
        b = UpperBound {
            status: osborne_status(b.status),
            ..o
        };
    }
    Ok(b)
}

/// The status reported when Osborne's D beats the search: `Stalled`, unless the search ran
/// out of iterations (then it is still `IterationLimit`).
pub(crate) fn osborne_status(search: SolveStatus) -> SolveStatus {
    if search == SolveStatus::IterationLimit {
        SolveStatus::IterationLimit
    } else {
        SolveStatus::Stalled
    }
}

/// Divide all blocks by the last block's (0, 0) entry (real positive for our factors).
fn normalized(rs: Vec<CMat>) -> Vec<CMat> {
    let c = rs.last().map_or(1.0, |r| r[(0, 0)].re);
    if c.is_nan() || c <= 0.0 {
        return rs;
    }
    rs.into_iter()
        .map(|r| &r * faer::Scale(c64::new(1.0 / c, 0.0)))
        .collect()
}
