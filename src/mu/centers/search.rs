//! The search of the method of centers (parent module): β² = min over v of
//! λ_max(A(v), X_R(v)) by centering at a decreasing sequence of levels λ_k, each by damped
//! Newton steps on the barrier, until λ_k − λ_max(v_k) ≤ rel_tol·λ_max(v_k) at a center.

use super::*;

/// The scale below which |λ_max| is not taken as the unit of the first gap (λ_max = 0).
const LEVEL_SCALE_FLOOR: f64 = 1e-12;
/// Likewise for the stopping test's relative gap.
const GAP_SCALE_FLOOR: f64 = 1e-300;

/// How a centering ended (see [`Gevp::center`]).
struct Centering {
    /// It could not take a Newton step and left v where it was: the level update would
    /// then pinch λ onto λ_max(v) and fake convergence.
    failed: bool,
    /// It ended at a center (small decrement, or no descent left in round-off) rather than
    /// at the step limit: only at a center does a small gap λ_k − λ_max(v_k) say that
    /// λ_max(v_k) is near the optimum.
    centered: bool,
    /// The curvature at the center, for the tangent predictor.
    last_cur: Option<Curvature>,
}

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
        let mut v = self.feasible_start(v0, st)?;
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
        let mut lam = lm + start_gap * lm.abs().max(LEVEL_SCALE_FLOOR);
        let mut newton = 0;
        let mut status = SolveStatus::IterationLimit;
        let m = self.m;
        let mut prev: Option<(Vec<f64>, f64)> = None;
        // the last finished center with its level and λ_max, for the path model
        let mut last_center: Option<(Vec<f64>, f64, f64)> = None;
        let mut path_point = None;
        let mut converged_center = None;
        let mut pcg = Steps {
            work: NewtonWork::new(),
            use_pcg: (m as f64).powi(3) >= PCG_MIN_RATIO * (self.q.ncols() as f64).powi(3),
            factored_at: f64::NAN,
            force_exact: false,
        };
        for _ in 0..st.max_outer {
            let Some(Centering {
                failed: centering_failed,
                centered,
                last_cur,
            }) = self.center(&mut v, lam, w, st, &mut newton, &mut pcg)
            else {
                break;
            };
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
            if centered && gap <= st.rel_tol * l_new.abs().max(GAP_SCALE_FLOOR) {
                if pcg.factored_at == lam {
                    status = SolveStatus::Converged;
                    if gap > 0.0 {
                        converged_center = Some((v.clone(), gap / l_new, l_new));
                    }
                    break;
                }
                pcg.force_exact = true;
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
                    .zip(pcg.work.precond.as_ref())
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

    /// v shrunk onto the local constraints: G halved until |G̃| ≤ γ holds strictly (set to 0
    /// after `start_zero_after` halvings), an error after `start_halvings`.
    fn feasible_start(&self, v0: Vec<f64>, st: &CentersSettings) -> Result<Vec<f64>, MuError> {
        let mut v = v0;
        self.normalize(&mut v);
        let gidx: Vec<usize> = self
            .g_blocks
            .iter()
            .flat_map(|&(_, r, o)| o..o + r * r)
            .collect();
        let mut tries = 0;
        while !self.locals_ok(&v) {
            tries += 1;
            if tries > st.start_halvings {
                return Err(MuError::NoConvergence {
                    what: "centers start",
                    size: self.m,
                });
            }
            for &i in &gidx {
                v[i] *= 0.5;
            }
            if tries > st.start_zero_after {
                gidx.iter().for_each(|&i| v[i] = 0.0);
            }
        }
        Ok(v)
    }

    /// Damped Newton steps on the barrier of level `lam` from v (moved in place), at most
    /// `max_newton_per_center` of them; None once the search's `max_newton` is spent.
    fn center(
        &self,
        v: &mut Vec<f64>,
        lam: f64,
        w: f64,
        st: &CentersSettings,
        newton: &mut usize,
        steps: &mut Steps,
    ) -> Option<Centering> {
        let mut end = Centering {
            failed: false,
            centered: false,
            last_cur: None,
        };
        for _ in 0..st.max_newton_per_center {
            if *newton >= st.max_newton {
                return None;
            }
            *newton += 1;
            let Some((g, phi0, cur)) = self.gradient(v, lam, w) else {
                end.failed = true;
                break;
            };
            let Some(d) = self.newton_step(&g, &cur, lam, w, steps) else {
                end.failed = true;
                break;
            };
            let dec2: f64 = -g.iter().zip(&d).map(|(a, b)| a * b).sum::<f64>();
            if !(dec2.is_finite()) {
                break;
            }
            if dec2 <= st.newton_tol {
                end.centered = true;
                end.last_cur = Some(cur);
                break;
            }
            match self.line_search(v, &d, lam, w, phi0, dec2, st) {
                Some(vt) => *v = vt,
                None => {
                    end.centered = true;
                    end.last_cur = Some(cur);
                    break;
                }
            }
        }
        Some(end)
    }
}
