//! The D–G search by BFGS: nonsmooth BFGS on h over the D factors (as in [`super::optimal_d`],
//! centred on the optimal complex D) and the Hermitian G̃ blocks, started at G̃ = 0 where h is
//! the square of the complex bound — so the D–G bound never exceeds it. With x the top
//! eigenvector of the Hermitian matrix, y = Nx, z = y − jG̃ᴴx, w = Nᴴz:
//! dh = 2 Re tr(E_L y zᴴ) − 2 Re tr(E_R x wᴴ) − 2 Im tr(dG̃ y xᴴ) on each real block.
//! h < 0 proves μ = 0 (then upper = 0). The reported bound is recomputed from the returned
//! D and G on Q itself.

use faer::{c64, MatRef};

use super::optimal_d::{add_outer_diff, zero_blocks, DParam};
use super::{minimize, BfgsDgSettings, BfgsResult};
use crate::linalg::kernels;
use crate::linalg::CMat;
use crate::mu::scaling::{self, upper_inverse, GScalings};
use crate::mu::search_io::{certificate, embed, lmi_matrix, DOptimum, GParam};
use crate::mu::structure::BlockStructure;
use crate::mu::{MuError, SolveStatus, UpperBound, WarmStart};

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
        let mut k: Vec<CMat> = zero_blocks(s);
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

/// The D–G bound by nonsmooth BFGS from the optimal complex D (`opt`) and the warm G, if
/// any (see the module doc); it stops once h ≤ −`zero_margin`.
pub(crate) fn dg(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    st: &BfgsDgSettings,
    opt: &DOptimum,
    warm: Option<&WarmStart>,
    zero_margin: f64,
) -> Result<UpperBound, MuError> {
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
        let res = minimize(|p, g| pr.eval(p, tau, g), x, &bs, -zero_margin)?;
        x = res.x;
        iterations += res.iterations;
        status = res.status;
        if tau <= st.tau_min || res.f < -zero_margin || iterations >= st.bfgs.max_iter {
            break;
        }
        tau = (tau * st.tau_factor).max(st.tau_min);
    }
    let res = BfgsResult {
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
