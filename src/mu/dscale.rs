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
use super::kernels;
use super::scaling::{self, Scalings};
use super::structure::BlockStructure;
use super::{osborne, perron, MuError, MuSettings, SolveStatus, UpperBound, WarmStart};
use crate::linalg::CMat;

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
    /// Parameters of given factors (upper-triangular, positive diagonal), gauge removed
    /// after dividing everything by the last block's (0, 0) entry.
    pub fn params_of(&self, rs: &[CMat]) -> Vec<f64> {
        let scale = rs.last().unwrap()[(0, 0)].re.ln();
        let mut f = Vec::with_capacity(self.full_len);
        for (&r, m) in self.dims.iter().zip(rs) {
            let c = rs.last().unwrap()[(0, 0)].re;
            for k in 0..r {
                f.push(m[(k, k)].re.ln() - scale);
            }
            for k in 0..r {
                for l in k + 1..r {
                    f.push(m[(k, l)].re / c);
                    f.push(m[(k, l)].im / c);
                }
            }
        }
        f.remove(self.gauge);
        f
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

pub(crate) fn upper_inverse(r: &CMat) -> CMat {
    let n = r.nrows();
    let mut inv = CMat::zeros(n, n);
    for j in 0..n {
        // solve R x = e_j by back substitution
        for i in (0..=j).rev() {
            let mut acc = if i == j {
                c64::new(1.0, 0.0)
            } else {
                c64::new(0.0, 0.0)
            };
            for k in i + 1..=j {
                acc -= r[(i, k)] * inv[(k, j)];
            }
            inv[(i, j)] = acc / r[(i, i)];
        }
    }
    inv
}

/// K_i = u_i u_iᴴ − v_i v_iᴴ per block (u on Q's row ranges, v on its column ranges).
pub(crate) fn outer_diff(s: &BlockStructure, u: &[c64], v: &[c64], cu: f64, cv: f64) -> Vec<CMat> {
    (0..s.len())
        .map(|i| {
            let b = s.blocks()[i];
            let (rr, cc) = (s.q_rows(i), s.q_cols(i));
            if b.is_scalar() {
                let r = b.scaling_dim();
                CMat::from_fn(r, r, |a, bb| {
                    u[rr.start + a] * u[rr.start + bb].conj() * cu
                        - v[cc.start + a] * v[cc.start + bb].conj() * cv
                })
            } else {
                let nu: f64 = u[rr].iter().map(|z| z.norm_sqr()).sum();
                let nv: f64 = v[cc].iter().map(|z| z.norm_sqr()).sum();
                CMat::from_fn(1, 1, |_, _| c64::new(cu * nu - cv * nv, 0.0))
            }
        })
        .collect()
}

/// Internal result: the bound with its scaled matrix and singular vectors (seeds for the
/// lower bound and the D–G bound).
pub(crate) struct DOptimum {
    pub bound: UpperBound,
    /// D_L Q D_R⁻¹ at the returned D
    pub scaled: CMat,
    /// upper-triangular factors with RᴴR = D², for warm-starting the D–G search
    pub factors: Vec<CMat>,
}

/// ln σ̄ of D_L Q D_R⁻¹ and its gradient.
fn objective(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    dp: &DParam,
    p: &[f64],
    g: &mut [f64],
) -> Result<f64, MuError> {
    let (rs, ris) = dp.factors(p);
    let m = scaling::scale(q, s, &rs, &ris);
    let (sig, u, v) = kernels::sigma_max_vec(m.as_ref())?;
    if sig <= 0.0 {
        g.iter_mut().for_each(|x| *x = 0.0);
        return Ok(f64::NEG_INFINITY);
    }
    let k = outer_diff(s, &u, &v, 1.0, 1.0);
    dp.gradient(&rs, &ris, &k, g);
    Ok(sig.ln())
}

pub(crate) fn optimize(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    st: &BfgsSettings,
    starts: &[&Scalings],
) -> Result<DOptimum, MuError> {
    let dp = DParam::new(s);
    let mut best: Option<(f64, Vec<f64>)> = None;
    let mut g = vec![0.0; dp.len()];
    for d in starts {
        let rs: Result<Vec<CMat>, MuError> =
            d.blocks.iter().map(scaling::factor_from_any).collect();
        let Ok(rs) = rs else { continue };
        let p = dp.params_of(&rs);
        if p.iter().any(|x| !x.is_finite()) {
            continue;
        }
        let f = objective(q, s, &dp, &p, &mut g)?;
        if best.as_ref().is_none_or(|(bf, _)| f < *bf) {
            best = Some((f, p));
        }
    }
    let p0 = match best {
        Some((_, p)) => p,
        None => vec![0.0; dp.len()],
    };
    let res = bfgs::minimize(|p, g| objective(q, s, &dp, p, g), p0, st, f64::MIN)?;
    let (rs, _) = dp.factors(&res.x);
    let d = Scalings { blocks: rs.clone() };
    let scaled = d.apply(q, s)?;
    let bound = kernels::sigma_max_value(scaled.as_ref())?;
    Ok(DOptimum {
        bound: UpperBound {
            bound,
            d,
            g: None,
            iterations: res.iterations,
            status: res.status,
        },
        scaled,
        factors: rs,
    })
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
    let mut starts = vec![&o.d, &p.d];
    if let Some(d) = warm.and_then(|w| w.d.as_ref()) {
        d.check(s)?;
        starts.push(d);
    }
    let r = optimize(q, s, &settings.upper, &starts)?;
    let mut b = r.bound;
    // Osborne's D is in the search set too: never report worse than it
    if o.bound < b.bound {
        b = UpperBound {
            status: SolveStatus::Stalled,
            ..o
        };
    }
    Ok(b)
}
