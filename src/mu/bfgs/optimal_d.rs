//! The optimal-D search by BFGS. σ̄ depends on D only through DᴴD, so each scalar block is
//! parametrised by an upper-triangular R_i with positive diagonal e^{s_k} (RᴴR runs over every Hermitian
//! positive definite matrix), a full block by ln d_i; the first diagonal entry of the last
//! block is fixed to 1 (σ̄ is invariant under D → cD). We minimise f = ln σ̄(D_L Q D_R⁻¹)
//! with BFGS and a weak Wolfe line search. With M v = σ̄ u (unit u, v) and E = dR R⁻¹,
//! df = Re tr(E_L u uᴴ) − Re tr(E_R v vᴴ), so the gradient per block is read from
//! W_i = R_i⁻¹ (u_i u_iᴴ − v_i v_iᴴ). At a multiple σ̄ this is one element of the Clarke
//! subdifferential, which is what BFGS on nonsmooth functions uses.
//!
//! The start is the best of the cold and warm D's of [`DStarts`]. The reported bound is
//! always σ̄(DQD⁻¹) computed (by a full SVD) from the D that is returned, so a
//! non-converged run still returns a valid bound, never below the true infimum.

use faer::{c64, MatRef};

use super::{minimize, BfgsDSettings};
use crate::linalg::kernels;
use crate::linalg::CMat;
use crate::mu::scaling::{self, upper_inverse, Scalings};
use crate::mu::search_io::{normalized, DOptimum, DStarts};
use crate::mu::structure::BlockStructure;
use crate::mu::{MuError, SolveStatus, UpperBound};

/// The parametrisation of the commutant's D by a real vector (see the module doc).
pub(super) struct DParam {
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
pub(super) fn add_outer_diff(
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

pub(super) fn zero_blocks(s: &BlockStructure) -> Vec<CMat> {
    s.scaling_dims()
        .iter()
        .map(|&r| CMat::zeros(r, r))
        .collect()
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

/// The optimal-D search by BFGS from the best of `starts` (see the module doc).
pub(crate) fn optimal_d(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    st: &BfgsDSettings,
    starts: &DStarts<'_>,
) -> Result<DOptimum, MuError> {
    let dp = DParam::new(s);
    let mut best: Option<(f64, Vec<CMat>)> = None;
    let mut g = vec![0.0; dp.len()];
    let zero = vec![0.0; dp.len()];
    for (_, _, rs, ri) in starts.factors() {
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
        let res = minimize(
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
    let bound = kernels::sigma_max(scaled.as_ref())?;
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
