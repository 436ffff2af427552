//! Scalings that hold at several frequencies at once. The D–G scalings optimal at one
//! frequency often lean on a large G and prove a level only on a sliver around it (real
//! blocks whose μ lies far below the complex bound); the cover then asks for one (D, G̃)
//! that keeps the bound low at frequencies ω_1 … ω_K spread over the interval it wants:
//!
//! minimize over D, G̃:  max_k λ_max(N_kᴴN_k + j(G̃N_k − N_kᴴG̃ᴴ)),  N_k = D M(jω_k) D⁻¹ / β,
//!
//! a value below 1 proving the level β at every ω_k (between them the interval test
//! decides). The max is smoothed as τ ln Σ_k Σ_i exp(λ_{k,i}/τ) and minimised by the
//! nonsmooth BFGS of [`crate::mu::bfgs`], from the scalings that did best at the frontier.
//! D = R·D₀ per block with R upper triangular (diagonal exp(a), strict upper entries
//! free; the last block's scale fixed, as N does not change when D is scaled), G̃ Hermitian
//! per real block. With x a unit eigenvector of L_k, y = N_k x, z = y − jG̃ᴴx, w = N_kᴴz,
//! dλ = 2 Re tr(dR R⁻¹ K) with K = (y zᴴ) on the rows of each block − (x wᴴ) on its
//! columns (the trace on a full block), and dλ/dG̃ = −2 Im(xᴴ dG̃ y).
//!
//! (An LMI with one inequality per frequency, solved by clarabel, gives the best such
//! scalings but costs seconds per solve at the sizes of a flexible vehicle's closed loop:
//! its KKT system carries one dense block per cone.)

use faer::c64;

use crate::linalg::{kernels, CMat};
use crate::mu::bfgs::{minimize, BfgsSettings};
use crate::mu::scaling::{scale, upper_inverse};
use crate::mu::{BlockStructure, GScalings, MuError, Scalings};

use super::AxisError;

/// Settings of the joint scalings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSettings {
    /// Frequencies the bound is held low at (default 5), spread over the interval wanted.
    pub points: usize,
    /// τ of the smoothed max, relative to the level (default 1e-3).
    pub smoothing: f64,
    /// The search stops once every bound is below this times β (default 0.9): a margin
    /// at the points that the interval between them needs.
    pub target: f64,
    /// The BFGS search (default 80 iterations at most).
    pub bfgs: BfgsSettings,
}

impl Default for JointSettings {
    fn default() -> Self {
        Self {
            points: 5,
            smoothing: 1e-3,
            target: 0.9,
            bfgs: BfgsSettings {
                max_iter: 80,
                ..BfgsSettings::default()
            },
        }
    }
}

impl JointSettings {
    pub fn validate(&self) -> Result<(), AxisError> {
        if self.points < 2 {
            return Err(AxisError::Settings {
                field: "joint.points",
                reason: "must be at least 2".into(),
            });
        }
        if !(self.smoothing.is_finite() && self.smoothing > 0.0) {
            return Err(AxisError::Settings {
                field: "joint.smoothing",
                reason: "must be finite and > 0".into(),
            });
        }
        if !(self.target > 0.0 && self.target <= 1.0) {
            return Err(AxisError::Settings {
                field: "joint.target",
                reason: "must lie in (0, 1]".into(),
            });
        }
        self.bfgs.validate("joint.bfgs")?;
        Ok(())
    }
}

/// The parameters: per block the r diagonal logarithms and the (re, im) of the strictly
/// upper entries of R (the last block's first logarithm left out), then per real block
/// the r diagonal and (re, im) of the strictly upper entries of G̃.
struct Layout {
    dims: Vec<usize>,
    /// offsets of each block's R parameters in the full vector (gauge included)
    offsets: Vec<usize>,
    /// index of the gauge (the last block's first logarithm) in the full vector
    gauge: usize,
    full_len: usize,
    /// (structure block, size, offset into the G part)
    g_blocks: Vec<(usize, usize, usize)>,
    g_len: usize,
}

impl Layout {
    fn new(s: &BlockStructure) -> Self {
        let dims = s.scaling_dims();
        let mut offsets = Vec::with_capacity(dims.len());
        let mut o = 0;
        for &r in &dims {
            offsets.push(o);
            o += r * r;
        }
        let mut g_blocks = Vec::new();
        let mut go = 0;
        for (i, b) in s.blocks().iter().enumerate() {
            if b.is_real() {
                let r = b.scaling_dim();
                g_blocks.push((i, r, go));
                go += r * r;
            }
        }
        Self {
            gauge: *offsets.last().unwrap_or(&0),
            dims,
            offsets,
            full_len: o,
            g_blocks,
            g_len: go,
        }
    }

    fn d_len(&self) -> usize {
        self.full_len.saturating_sub(1)
    }

    fn len(&self) -> usize {
        self.d_len() + self.g_len
    }

    fn factors(&self, p: &[f64]) -> Vec<CMat> {
        let mut f = p[..self.gauge].to_vec();
        f.push(0.0);
        f.extend_from_slice(&p[self.gauge..self.d_len()]);
        self.dims
            .iter()
            .zip(&self.offsets)
            .map(|(&r, &o)| {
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
                m
            })
            .collect()
    }

    /// The G̃ blocks from the parameters.
    fn g_blocks(&self, p: &[f64]) -> Vec<CMat> {
        let gp = &p[self.d_len()..];
        self.g_blocks
            .iter()
            .map(|&(_, r, o)| {
                let mut m = CMat::zeros(r, r);
                for k in 0..r {
                    m[(k, k)] = c64::new(gp[o + k], 0.0);
                }
                let mut idx = o + r;
                for k in 0..r {
                    for l in k + 1..r {
                        m[(k, l)] = c64::new(gp[idx], gp[idx + 1]);
                        m[(l, k)] = c64::new(gp[idx], -gp[idx + 1]);
                        idx += 2;
                    }
                }
                m
            })
            .collect()
    }

    /// The G part of the parameters of the Hermitian blocks `g` (their Hermitian part).
    fn g_params(&self, g: &[CMat], out: &mut [f64]) {
        for (&(_, r, o), m) in self.g_blocks.iter().zip(g) {
            for k in 0..r {
                out[o + k] = m[(k, k)].re;
            }
            let mut idx = o + r;
            for k in 0..r {
                for l in k + 1..r {
                    let z = (m[(k, l)] + m[(l, k)].conj()) * 0.5;
                    out[idx] = z.re;
                    out[idx + 1] = z.im;
                    idx += 2;
                }
            }
        }
    }

    /// The R part of the gradient from Σ_i Re tr(dR_i R_i⁻¹ K_i).
    fn d_gradient(&self, rs: &[CMat], k: &[CMat], g: &mut [f64]) {
        let mut full = vec![0.0; self.full_len];
        for (i, (&r, &o)) in self.dims.iter().zip(&self.offsets).enumerate() {
            let w = upper_inverse(&rs[i]) * &k[i];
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
        g[self.gauge..self.d_len()].copy_from_slice(&full[self.gauge + 1..]);
    }
}

/// One (D, G) keeping the D–G bound of every Q of `qs` below β, started from (`d0`, `g0`)
/// (`g0` in the LMI coordinates of `d0`, None for G = 0), or None when the search ends with
/// a bound of β or more somewhere. D is returned as R·D₀ (only DᴴD matters), G in its LMI
/// coordinates.
pub fn joint_scalings(
    qs: &[CMat],
    s: &BlockStructure,
    beta: f64,
    d0: &Scalings,
    g0: Option<&GScalings>,
    settings: &JointSettings,
) -> Result<Option<(Scalings, Option<GScalings>)>, AxisError> {
    if !(beta.is_finite() && beta > 0.0) {
        return Err(AxisError::Level { beta });
    }
    d0.check(s)?;
    let lay = Layout::new(s);
    let ib = c64::new(1.0 / beta, 0.0);
    // N_k⁰ = D₀ Q_k D₀⁻¹ / β
    let base_inv: Vec<CMat> = d0.blocks.iter().map(invert).collect();
    let n0: Vec<CMat> = qs
        .iter()
        .map(|q| scale(q.as_ref(), s, &d0.blocks, &base_inv) * faer::Scale(ib))
        .collect();
    // G̃₀ = D₀⁻ᴴ G₀ D₀⁻¹ / β on each real block
    let mut p0 = vec![0.0; lay.len()];
    if let Some(g) = g0 {
        let gt: Vec<CMat> = lay
            .g_blocks
            .iter()
            .zip(&g.blocks)
            .map(|(&(bi, _, _), gb)| base_inv[bi].adjoint() * gb * &base_inv[bi] * faer::Scale(ib))
            .collect();
        lay.g_params(&gt, &mut p0[lay.d_len()..]);
    }
    let tau = settings.smoothing;
    let j = c64::new(0.0, 1.0);
    let eval = |p: &[f64], grad: &mut [f64]| -> Result<f64, MuError> {
        let rs = lay.factors(p);
        let ris: Vec<CMat> = rs.iter().map(upper_inverse).collect();
        let gs = lay.g_blocks(p);
        let g = GScalings { blocks: gs }
            .embed_with(s, &lay.g_blocks.iter().map(|b| b.0).collect::<Vec<_>>());
        // all eigenvalues, then the smoothed max with its weights
        let mut parts = Vec::with_capacity(n0.len());
        let mut top = f64::NEG_INFINITY;
        for nk0 in &n0 {
            let n = scale(nk0.as_ref(), s, &rs, &ris);
            let l = super::system::dg_matrix(n.as_ref(), &g);
            let (vals, vecs) = kernels::herm_eig(l.as_ref())?;
            top = top.max(vals.last().copied().unwrap_or(f64::NEG_INFINITY));
            parts.push((n, vals, vecs));
        }
        let mut wsum = 0.0;
        for (_, vals, _) in &parts {
            wsum += vals.iter().map(|v| ((v - top) / tau).exp()).sum::<f64>();
        }
        let mut k: Vec<CMat> = lay.dims.iter().map(|&r| CMat::zeros(r, r)).collect();
        grad.iter_mut().for_each(|v| *v = 0.0);
        let nd = lay.d_len();
        for (n, vals, vecs) in &parts {
            let dim = vals.len();
            for (i, v) in vals.iter().enumerate() {
                let wt = ((v - top) / tau).exp() / wsum;
                if wt < WEIGHT_FLOOR {
                    continue;
                }
                let x: Vec<c64> = (0..dim).map(|r| vecs[(r, i)]).collect();
                let y = kernels::matvec(n.as_ref(), &x);
                let gx = kernels::matvec_adj(g.as_ref(), &x);
                let z: Vec<c64> = y.iter().zip(&gx).map(|(a, b)| a - j * b).collect();
                let w = kernels::matvec_adj(n.as_ref(), &z);
                add_outer_diff(s, (&y, &z), (&x, &w), 2.0 * wt, &mut k);
                for &(bi, r, o) in &lay.g_blocks {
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
        }
        lay.d_gradient(&rs, &k, &mut grad[..nd]);
        Ok(top + tau * wsum.ln())
    };
    let r = minimize(eval, p0, &settings.bfgs, settings.target * settings.target)?;
    let rs = lay.factors(&r.x);
    // the largest point bound² at the result, unsmoothed
    let ris: Vec<CMat> = rs.iter().map(upper_inverse).collect();
    let gs = lay.g_blocks(&r.x);
    let g = GScalings { blocks: gs.clone() }
        .embed_with(s, &lay.g_blocks.iter().map(|b| b.0).collect::<Vec<_>>());
    let mut worst = f64::NEG_INFINITY;
    for nk0 in &n0 {
        let n = scale(nk0.as_ref(), s, &rs, &ris);
        let (lam, _) = kernels::herm_max(super::system::dg_matrix(n.as_ref(), &g).as_ref())?;
        worst = worst.max(lam);
    }
    if worst.is_nan() || worst >= 1.0 {
        return Ok(None);
    }
    // D = R·D₀; G = Dᴴ (β G̃) D on each real block
    let d: Vec<CMat> = rs.iter().zip(&d0.blocks).map(|(r, b)| r * b).collect();
    let g_lmi = (!lay.g_blocks.is_empty()).then(|| GScalings {
        blocks: lay
            .g_blocks
            .iter()
            .zip(&gs)
            .map(|(&(bi, _, _), gt)| {
                d[bi].adjoint() * gt * &d[bi] * faer::Scale(c64::new(beta, 0.0))
            })
            .collect(),
    });
    Ok(Some((Scalings { blocks: d }, g_lmi)))
}

/// Eigen-directions below this weight of the smoothed max do not enter its gradient.
const WEIGHT_FLOOR: f64 = 1e-18;

/// D_i⁻¹ of a D block (triangular or not).
fn invert(d: &CMat) -> CMat {
    use faer::linalg::solvers::DenseSolveCore;
    d.partial_piv_lu().inverse()
}

/// Adds w·(a_i b_iᴴ − c_i d_iᴴ) per block to `k` (a, b on Q's row ranges, c, d on its
/// column ranges; a full block takes the trace).
fn add_outer_diff(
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
