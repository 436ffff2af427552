//! The search of the method of centers (parent module): β² = min over v of
//! λ_max(A(v), X_R(v)) by centering at a decreasing sequence of levels λ_k, each by damped
//! Newton steps on the barrier, until λ_k − λ_max(v_k) ≤ rel_tol·λ_max(v_k) at a center.

use super::*;

impl<'a> Gevp<'a> {
    /// The method of centers from v0 (must satisfy the local constraints; G is shrunk
    /// otherwise), with the first level `start_gap` (relative) above λ_max(v0).
    pub fn solve(
        &self,
        v0: Vec<f64>,
        st: &CentersSettings,
        start_gap: f64,
        stop_below: f64,
    ) -> Result<Solution, MuError> {
        let mut v = v0;
        self.normalize(&mut v);
        // shrink G until |G̃| ≤ γ holds strictly
        let gidx: Vec<usize> = self
            .g_blocks
            .iter()
            .flat_map(|&(_, r, o)| o..o + r * r)
            .collect();
        let mut tries = 0;
        while !self.locals_ok(&v) {
            tries += 1;
            if tries > 60 {
                return Err(MuError::NoConvergence {
                    what: "centers start",
                    size: self.m,
                });
            }
            for &i in &gidx {
                v[i] *= 0.5;
            }
            if tries > 50 {
                gidx.iter().for_each(|&i| v[i] = 0.0);
            }
        }
        let mut lm = self.lambda_max(&v)?;
        if !lm.is_finite() {
            return Err(MuError::NoConvergence {
                what: "centers start",
                size: self.m,
            });
        }
        let mut best = (v.clone(), lm);
        let nu_local: f64 = self.locals.iter().map(|l| l.dim as f64).sum();
        let w = st.weight * nu_local.max(1.0) / self.q.ncols().max(1) as f64;
        let mut lam = lm + start_gap * lm.abs().max(1e-12);
        let mut newton = 0;
        let mut status = SolveStatus::IterationLimit;
        let m = self.m;
        let mut prev: Option<(Vec<f64>, f64)> = None;
        // the last finished center with its level and λ_max, for the path model
        let mut last_center: Option<(Vec<f64>, f64, f64)> = None;
        let mut work = NewtonWork::new();
        let mut path_point = None;
        let mut converged_center = None;
        let use_pcg = (m as f64).powi(3) >= PCG_MIN_RATIO * (self.q.ncols() as f64).powi(3);
        // the level at which H was last factored (see the module doc): convergence is
        // claimed only at that level, else the centering goes on from an exact Newton step
        let mut factored_at = f64::NAN;
        let mut force_exact = false;
        'outer: for _ in 0..st.max_outer {
            // a centering that cannot take a Newton step leaves v where it is; the level
            // update would then pinch λ onto λ_max(v) and fake convergence
            let mut centering_failed = false;
            // whether the centering ended at a center (small decrement, or no descent left
            // in round-off) rather than at the step limit: only at a center does a small
            // gap λ_k − λ_max(v_k) say that λ_max(v_k) is near the optimum
            let mut centered = false;
            let mut last_cur = None;
            for _ in 0..st.max_newton_per_center {
                if newton >= st.max_newton {
                    break 'outer;
                }
                newton += 1;
                let Some((g, phi0, cur)) = self.gradient(&v, lam, w) else {
                    centering_failed = true;
                    break;
                };
                // the step by conjugate gradients preconditioned with the last factored
                // Hessian (H d costs O(n³ + m), assembling and factoring H O(m²) and
                // O(m³)); refactored when they do not converge quickly
                let pre = work.precond.as_ref().filter(|_| use_pcg && !force_exact);
                force_exact = false;
                let inexact = pre.and_then(|pre| {
                    pcg(
                        pre,
                        &g,
                        |p| self.hessian_times(&cur, lam, w, p),
                        PCG_TOL,
                        PCG_MAX_ITER,
                    )
                });
                let d = match inexact {
                    Some(d) => d,
                    None => {
                        self.hessian(&cur, lam, w, &mut work);
                        let storage = work.factor_storage();
                        let Some(chol) =
                            ScaledCholesky::new(&work.h, m, storage, &mut work.ridge_at)
                        else {
                            centering_failed = true;
                            break;
                        };
                        let pre = Precond::new(chol, &self.norm_a);
                        let mut d = pre.project_solve(&g);
                        d.iter_mut().for_each(|x| *x = -*x);
                        work.precond = Some(pre);
                        factored_at = lam;
                        d
                    }
                };
                let dec2: f64 = -g.iter().zip(&d).map(|(a, b)| a * b).sum::<f64>();
                if !(dec2.is_finite()) {
                    break;
                }
                if dec2 <= st.newton_tol {
                    centered = true;
                    last_cur = Some(cur);
                    break;
                }
                let mut t = 1.0;
                let mut moved = false;
                for _ in 0..40 {
                    let vt: Vec<f64> = v.iter().zip(&d).map(|(a, b)| a + t * b).collect();
                    let phi = self.barrier(&vt, lam, w);
                    if phi <= phi0 - 0.25 * t * dec2 {
                        v = vt;
                        moved = true;
                        break;
                    }
                    t *= 0.5;
                }
                if !moved {
                    centered = true;
                    last_cur = Some(cur);
                    break;
                }
            }
            self.normalize(&mut v);
            let l_new = self.lambda_max(&v)?;
            if l_new < best.1 {
                best = (v.clone(), l_new);
            }
            if l_new < stop_below {
                status = SolveStatus::Converged;
                break;
            }
            if centering_failed {
                status = SolveStatus::Stalled;
                break;
            }
            let gap = lam - l_new;
            if centered && path_point.is_none() && gap > 0.0 && gap <= st.center_gap * l_new {
                path_point = Some((v.clone(), gap / l_new));
            }
            if centered && gap <= st.rel_tol * l_new.abs().max(1e-300) {
                if factored_at == lam {
                    status = SolveStatus::Converged;
                    if gap > 0.0 {
                        converged_center = Some((v.clone(), gap / l_new, l_new));
                    }
                    break;
                }
                force_exact = true;
                continue;
            }
            if gap.is_nan() || gap <= 0.0 {
                // the centering left the level set (round-off): restart just above
                lam = best.1 + st.rel_tol * best.1.abs();
                v = best.0.clone();
                status = SolveStatus::Stalled;
                if lam <= best.1 {
                    break;
                }
                continue;
            }
            lm = l_new;
            let mut lam_next = lm + st.theta * gap;
            let before = last_center.take();
            if centered {
                last_center = Some((v.clone(), lam, lm));
                let tan = last_cur
                    .as_ref()
                    .zip(work.precond.as_ref())
                    .filter(|_| st.path_factor > 0.0)
                    .and_then(|(c, pre)| self.tangent(&v, c, lam, w, pre));
                let rho = match &before {
                    Some((_, lp, lmp)) => Some((lmp - lm) / (lp - lam)),
                    None => tan.as_ref().map(|_| FIRST_RHO),
                };
                let secant = before.as_ref().map(|(vp, lp, _)| (vp.as_slice(), *lp));
                if let Some((vt, l)) = rho.and_then(|rho| {
                    self.path_model_step(
                        &v,
                        (lam, lm),
                        rho,
                        secant,
                        lam_next,
                        st,
                        w,
                        tan.as_deref(),
                    )
                }) {
                    prev = Some((v, lam));
                    v = vt;
                    lam = l;
                    continue;
                }
            }
            // extrapolation along the last move between centers, doubling the step while
            // λ_max keeps falling: where the optimum is approached only far away (G̃ of a
            // real block growing without bound) the centers creep along a straight valley,
            // about one gap per level, and this jumps ahead (then the secant predictor is
            // skipped: v is already ahead of the next center)
            if let Some((vp, _)) = prev.as_ref() {
                if let Some((mut vt, lt)) = self.extrapolate(&v, vp, lm)? {
                    self.normalize(&mut vt);
                    if lt < best.1 {
                        best = (vt.clone(), lt);
                    }
                    if let Some(l) = self.level_holding(&vt, lt + st.theta * gap, lt + gap, w) {
                        prev = Some((v, lam));
                        v = vt;
                        lm = lt;
                        lam = l;
                        continue;
                    }
                }
            }
            // secant predictor of the next center along λ ↦ v_c(λ), halved until it is
            // strictly feasible at the new level (else the current point)
            if let Some((vp, lp)) = prev.take() {
                let r = (lam_next - lam) / (lam - lp);
                let mut r = if r.is_finite() {
                    r.clamp(0.0, 4.0)
                } else {
                    0.0
                };
                for _ in 0..4 {
                    let vt = ahead(&v, &vp, r);
                    if self.barrier(&vt, lam_next, w).is_finite() {
                        prev = Some((v.clone(), lam));
                        v = vt;
                        break;
                    }
                    r *= 0.5;
                }
            }
            if prev.is_none() {
                prev = Some((v.clone(), lam));
                // v itself stays, and must hold at the new level (not even at the old one
                // means that round-off allows no further progress)
                match self.level_holding(&v, lam_next, lam, w) {
                    Some(l) if l < lam => lam_next = l,
                    _ => {
                        status = SolveStatus::Stalled;
                        break;
                    }
                }
            }
            lam = lam_next;
        }
        let _ = lm;
        Ok(Solution {
            v: best.0,
            newton,
            status,
            path_point,
            last_center: converged_center,
        })
    }
}
