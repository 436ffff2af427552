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
//! Method (ours): nonsmooth BFGS on h over the D factors (as in `dscale`, centred on the
//! optimal complex D) and the Hermitian G̃ blocks, started at G̃ = 0 where h is the square of
//! the complex bound — so the mixed bound never exceeds it. With x the top eigenvector of
//! the Hermitian matrix, y = Nx, z = y − jG̃ᴴx, w = Nᴴz:
//! dh = 2 Re tr(E_L y zᴴ) − 2 Re tr(E_R x wᴴ) − 2 Im tr(dG̃ y xᴴ) on each real block.
//! h < 0 proves μ = 0 (then upper = 0). The reported bound is recomputed from the returned
//! D and G on Q itself.

use faer::{c64, MatRef};

use super::bfgs::{self, BfgsSettings};
use super::centers::{CentralPoint, Gevp};
use super::dscale::{add_outer_diff, DOptimum, DParam};
use super::scaling::{self, upper_inverse, GScalings, Scalings};
use super::structure::BlockStructure;
use super::{MuError, MuSettings, SolveStatus, UpperBound, WarmStart};
use crate::linalg::kernels;
use crate::linalg::CMat;

/// Settings of the D–G bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixedSettings {
    /// Compute the D–G bound for structures with real blocks (default true).
    pub enabled: bool,
    /// BFGS stopping rules, `max_iter` over all stages (default 400, otherwise
    /// [`BfgsSettings`]).
    pub bfgs: BfgsSettings,
    /// Stop as soon as h ≤ −zero_margin (default 1e-9): the LMI then holds with β = 0.
    pub zero_margin: f64,
    /// Smoothing continuation of λ_max (on Q scaled to a complex bound of 1): first τ
    /// (default 1e-2), factor between stages (default 0.1), last τ (default 1e-10).
    pub tau_start: f64,
    pub tau_factor: f64,
    pub tau_min: f64,
}

impl Default for MixedSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            bfgs: BfgsSettings {
                max_iter: 400,
                ..BfgsSettings::default()
            },
            zero_margin: 1e-9,
            tau_start: 1e-2,
            tau_factor: 0.1,
            tau_min: 1e-10,
        }
    }
}

impl MixedSettings {
    pub fn validate(&self) -> Result<(), MuError> {
        self.bfgs.validate("mixed.bfgs")?;
        if !(self.zero_margin.is_finite() && self.zero_margin >= 0.0) {
            return Err(MuError::Settings {
                field: "mixed.zero_margin",
                reason: "must be finite and ≥ 0".into(),
            });
        }
        if !(self.tau_min > 0.0
            && self.tau_min <= self.tau_start
            && self.tau_start.is_finite()
            && self.tau_factor > 0.0
            && self.tau_factor < 1.0)
        {
            return Err(MuError::Settings {
                field: "mixed.tau",
                reason: "need 0 < tau_min ≤ tau_start and 0 < tau_factor < 1".into(),
            });
        }
        Ok(())
    }
}

/// Parameter layout of the Hermitian G̃ blocks: per real block r diagonal entries, then
/// (re, im) of the strictly upper entries.
struct GParam {
    /// (structure block index, size, offset)
    blocks: Vec<(usize, usize, usize)>,
    len: usize,
}

impl GParam {
    fn new(s: &BlockStructure) -> Self {
        let mut blocks = Vec::new();
        let mut o = 0;
        for (i, b) in s.blocks().iter().enumerate() {
            if b.is_real() {
                let r = b.rows();
                blocks.push((i, r, o));
                o += r * r;
            }
        }
        Self { blocks, len: o }
    }
    /// Whether `g` has one r×r block per real block of the structure.
    fn fits(&self, g: &GScalings) -> bool {
        g.blocks.len() == self.blocks.len()
            && g.blocks
                .iter()
                .zip(&self.blocks)
                .all(|(m, &(_, r, _))| m.nrows() == r && m.ncols() == r)
    }
    /// G̃ = R⁻ᴴ G R⁻¹ on each real block, R the upper-triangular factor of its X = RᴴR
    /// (`rs` one per structure block).
    fn tilde(&self, rs: &[CMat], g: &[CMat]) -> Vec<CMat> {
        g.iter()
            .zip(&self.blocks)
            .map(|(gi, &(bi, _, _))| scaling::congruence(&upper_inverse(&rs[bi]), gi))
            .collect()
    }
    fn matrices(&self, p: &[f64]) -> Vec<CMat> {
        self.blocks
            .iter()
            .map(|&(_, r, o)| {
                let mut m = CMat::zeros(r, r);
                for k in 0..r {
                    m[(k, k)] = c64::new(p[o + k], 0.0);
                }
                let mut idx = o + r;
                for k in 0..r {
                    for l in k + 1..r {
                        m[(k, l)] = c64::new(p[idx], p[idx + 1]);
                        m[(l, k)] = c64::new(p[idx], -p[idx + 1]);
                        idx += 2;
                    }
                }
                m
            })
            .collect()
    }
    fn params_of(&self, gs: &[CMat]) -> Vec<f64> {
        let mut p = vec![0.0; self.len];
        for (&(_, r, o), m) in self.blocks.iter().zip(gs) {
            for k in 0..r {
                p[o + k] = m[(k, k)].re;
            }
            let mut idx = o + r;
            for k in 0..r {
                for l in k + 1..r {
                    // the Hermitian part of a possibly slightly non-Hermitian warm G
                    let z = (m[(k, l)] + m[(l, k)].conj()) * 0.5;
                    p[idx] = z.re;
                    p[idx + 1] = z.im;
                    idx += 2;
                }
            }
        }
        p
    }
}

/// The (Σ rows)×(Σ cols) block-diagonal embedding of the G̃ blocks.
fn embed(s: &BlockStructure, gp: &GParam, gs: &[CMat]) -> CMat {
    GScalings {
        blocks: gs.to_vec(),
    }
    .embed_with(s, &gp.blocks.iter().map(|b| b.0).collect::<Vec<_>>())
}

/// The Hermitian matrix NᴴN + j(G N − Nᴴ Gᴴ).
fn lmi_matrix(n: &CMat, g: &CMat) -> CMat {
    let gn = g * n;
    let nn = n.adjoint() * n;
    let j = c64::new(0.0, 1.0);
    CMat::from_fn(nn.nrows(), nn.ncols(), |a, b| {
        nn[(a, b)] + j * (gn[(a, b)] - gn[(b, a)].conj())
    })
}

struct Problem<'a> {
    m0: MatRef<'a, c64>,
    s: &'a BlockStructure,
    dp: DParam,
    gp: GParam,
    base: Vec<CMat>,
    base_inv: Vec<CMat>,
}

impl Problem<'_> {
    /// h_τ = τ ln Σ exp(λ_i/τ) ≥ λ_max (the smoothed h; τ → 0 gives h) and its gradient.
    fn eval(&self, p: &[f64], tau: f64, grad: &mut [f64]) -> Result<f64, MuError> {
        let nd = self.dp.len();
        let (fs, fis) = self.dp.factors(&p[..nd]);
        let d: Vec<CMat> = fs.iter().zip(&self.base).map(|(f, b)| f * b).collect();
        let di: Vec<CMat> = fis
            .iter()
            .zip(&self.base_inv)
            .map(|(fi, bi)| bi * fi)
            .collect();
        let n = scaling::scale(self.m0, self.s, &d, &di);
        let gs = self.gp.matrices(&p[nd..]);
        let g = embed(self.s, &self.gp, &gs);
        let x_mat = lmi_matrix(&n, &g);
        let (vals, vecs) = kernels::herm_eig(x_mat.as_ref())?;
        let dim = vals.len();
        let lmax = vals[dim - 1];
        let mut terms: Vec<(usize, f64)> = Vec::new();
        let mut wsum = 0.0;
        for i in (0..dim).rev() {
            let w = ((vals[i] - lmax) / tau).exp();
            if w < 1e-18 {
                break;
            }
            terms.push((i, w));
            wsum += w;
        }
        let s = self.s;
        let mut k: Vec<CMat> = super::dscale::zero_blocks(s);
        grad[nd..].iter_mut().for_each(|v| *v = 0.0);
        let j = c64::new(0.0, 1.0);
        for &(ti, w) in &terms {
            let wt = w / wsum;
            let x: Vec<c64> = (0..dim).map(|r| vecs[(r, ti)]).collect();
            let y = kernels::matvec(n.as_ref(), &x);
            let gx = kernels::matvec_adj(g.as_ref(), &x);
            let z: Vec<c64> = y.iter().zip(&gx).map(|(a, b)| a - j * b).collect();
            let wv = kernels::matvec_adj(n.as_ref(), &z);
            // D part: K_i += 2 (y_i z_iᴴ − x_i w_iᴴ) (trace on full blocks)
            add_outer_diff(s, (&y, &z), (&x, &wv), 2.0 * wt, &mut k);
            // G part: C = y_i x_iᴴ on each real block
            for &(bi, r, o) in &self.gp.blocks {
                let (r0, c0) = (s.q_rows(bi).start, s.q_cols(bi).start);
                let c = |a: usize, b: usize| y[r0 + a] * x[c0 + b].conj();
                for kk in 0..r {
                    grad[nd + o + kk] += -2.0 * wt * c(kk, kk).im;
                }
                let mut idx = o + r;
                for kk in 0..r {
                    for l in kk + 1..r {
                        let (clk, ckl) = (c(l, kk), c(kk, l));
                        grad[nd + idx] += -2.0 * wt * (clk + ckl).im;
                        grad[nd + idx + 1] += -2.0 * wt * (clk - ckl).re;
                        idx += 2;
                    }
                }
            }
        }
        self.dp.gradient(&fs, &fis, &k, &mut grad[..nd]);
        Ok(lmax + tau * wsum.ln())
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
    if settings.upper_method == super::UpperMethod::Centers {
        if let Some(b) = upper_mixed_centers(q, s, settings, opt, warm)? {
            return Ok(b);
        }
    }
    upper_mixed_bfgs(q, s, settings, opt, warm)
}

/// The D–G bound by the method of centers (see `centers`) on Q/β_c, started from the
/// better of (X = DᴴD of `opt`, G = 0) and the warm (D, G). None when it fails numerically
/// (the caller then runs the BFGS search).
fn upper_mixed_centers(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &MuSettings,
    opt: &DOptimum,
    warm: Option<&WarmStart>,
) -> Result<Option<UpperBound>, MuError> {
    let beta_c = opt.bound.bound;
    if beta_c <= 0.0 || !beta_c.is_finite() {
        return Ok(None);
    }
    let st = &settings.centers;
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
    let sol = match gevp.solve(v0, st, gap, -settings.mixed.zero_margin) {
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
    let rs: Option<Vec<CMat>> = x.iter().map(super::centers::factor_of_gram).collect();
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

/// γ covers the warm candidates' |G̃| with this margin (see `upper_mixed_centers`).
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
    let rs: Vec<CMat> = x
        .iter()
        .map(super::centers::factor_of_gram)
        .collect::<Option<_>>()?;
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

/// The bound proven by D and G̃ (in Q's coordinates), recomputed on Q itself, with G
/// reported in the LMI coordinates of D.
fn certificate(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    gp: &GParam,
    d: Vec<CMat>,
    gprime: Vec<CMat>,
    iterations: usize,
    status: SolveStatus,
) -> Result<UpperBound, MuError> {
    let dsc = Scalings { blocks: d };
    let nq = dsc.apply(q, s)?;
    let xq = lmi_matrix(&nq, &embed(s, gp, &gprime));
    let (lam, _) = kernels::herm_max(xq.as_ref())?;
    let bound = lam.max(0.0).sqrt();
    let g_lmi: Vec<CMat> = gprime
        .iter()
        .zip(&gp.blocks)
        .map(|(m, &(bi, _, _))| scaling::congruence(&dsc.blocks[bi], m))
        .collect();
    Ok(UpperBound {
        center: None,
        bound,
        d: dsc,
        g: Some(GScalings { blocks: g_lmi }),
        iterations,
        status,
    })
}

/// The D–G bound by nonsmooth BFGS (see the module doc).
fn upper_mixed_bfgs(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &MuSettings,
    opt: &DOptimum,
    warm: Option<&WarmStart>,
) -> Result<UpperBound, MuError> {
    let st = &settings.mixed;
    let beta_c = opt.bound.bound;
    if beta_c <= 0.0 || !beta_c.is_finite() {
        return Ok(UpperBound {
            g: Some(GScalings {
                blocks: GParam::new(s)
                    .blocks
                    .iter()
                    .map(|&(_, r, _)| CMat::zeros(r, r))
                    .collect(),
            }),
            status: SolveStatus::Converged,
            ..opt.bound.clone()
        });
    }
    let m0 = q.to_owned() * faer::Scale(c64::new(1.0 / beta_c, 0.0));
    let base = opt.factors.clone();
    let base_inv: Vec<CMat> = base.iter().map(upper_inverse).collect();
    let pr = Problem {
        m0: m0.as_ref(),
        s,
        dp: DParam::new(s),
        gp: GParam::new(s),
        base,
        base_inv,
    };
    let nd = pr.dp.len();
    let mut x0 = vec![0.0; nd + pr.gp.len];
    let mut grad = vec![0.0; x0.len()];
    let mut f0 = pr.eval(&x0, st.tau_min, &mut grad)?;
    // a previous G (LMI coordinates, for the previous D): G̃ = D⁻ᴴ G D⁻¹ / β_c at our D
    if let Some(wg) = warm.and_then(|w| w.g.as_ref()) {
        if pr.gp.fits(wg) {
            let gt: Vec<CMat> = wg
                .blocks
                .iter()
                .zip(&pr.gp.blocks)
                .map(|(m, &(bi, _, _))| {
                    let inv = &pr.base_inv[bi];
                    &scaling::congruence(inv, m) * faer::Scale(c64::new(1.0 / beta_c, 0.0))
                })
                .collect();
            let mut xw = x0.clone();
            xw[nd..].copy_from_slice(&pr.gp.params_of(&gt));
            if xw.iter().all(|v| v.is_finite()) {
                let fw = pr.eval(&xw, st.tau_min, &mut grad)?;
                if fw < f0 {
                    x0 = xw;
                    f0 = fw;
                }
            }
        }
    }
    let _ = f0;
    // continuation in τ: at G̃ = 0 the top eigenvalue is usually multiple (the complex
    // optimum is a kink), where plain nonsmooth BFGS can stall at its first step
    let mut x = x0;
    let mut tau = st.tau_start;
    let mut iterations = 0;
    let mut status;
    loop {
        let mut bs = st.bfgs;
        bs.max_iter = st.bfgs.max_iter.saturating_sub(iterations).max(1);
        bs.g_tol = bs.g_tol.max(0.01 * tau);
        let res = bfgs::minimize(|p, g| pr.eval(p, tau, g), x, &bs, -st.zero_margin)?;
        x = res.x;
        iterations += res.iterations;
        status = res.status;
        if tau <= st.tau_min || res.f < -st.zero_margin || iterations >= st.bfgs.max_iter {
            break;
        }
        tau = (tau * st.tau_factor).max(st.tau_min);
    }
    let res = bfgs::BfgsResult {
        x,
        f: 0.0,
        iterations,
        status,
    };
    // the certificate in Q's coordinates
    let (fs, _) = pr.dp.factors(&res.x[..nd]);
    let d: Vec<CMat> = fs.iter().zip(&pr.base).map(|(f, b)| f * b).collect();
    let gt = pr.gp.matrices(&res.x[nd..]);
    let gprime: Vec<CMat> = gt
        .iter()
        .map(|m| m * faer::Scale(c64::new(beta_c, 0.0)))
        .collect();
    certificate(q, s, &pr.gp, d, gprime, res.iterations, res.status)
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
    let warm_ds = super::dscale::warm_ds(warm, s)?;
    let opt = super::dscale::optimize_with(q, s, settings, &[&o.d, &p.d], &warm_ds)?;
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
