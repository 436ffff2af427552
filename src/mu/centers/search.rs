//! The search of the method of centers (parent module): β² = min over v of
//! λ_max(A(v), X_R(v)) by centering at a decreasing sequence of levels λ_k, each by damped
//! Newton steps on the barrier, until λ_k − λ_max(v_k) ≤ rel_tol·λ_max(v_k) at a center.

use super::*;

/// The scale below which |λ_max| is not taken as the unit of the first gap (λ_max = 0).
const LEVEL_SCALE_FLOOR: f64 = 1e-12;
/// Likewise for the stopping test's relative gap.
const GAP_SCALE_FLOOR: f64 = 1e-300;
/// The secant predictor steps at most this many times the last move between centers: a
/// longer step extrapolates the path of centers further than its last move can tell.
const SECANT_MAX_RATIO: f64 = 4.0;
/// Halvings of the secant predictor's step until it is strictly feasible at the next level,
/// after which the current point is kept.
const SECANT_HALVINGS: usize = 4;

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

/// Where the search stands between centerings: the point the next centering starts from
/// and its level, and the point and level before them (the start of the extrapolation and
/// of the secant predictor).
struct Walk {
    v: Vec<f64>,
    lam: f64,
    prev: Option<(Vec<f64>, f64)>,
}

impl Walk {
    /// On to the predicted center `vt` at the level `lam`: the current point and level
    /// become the previous ones.
    fn advance(&mut self, vt: Vec<f64>, lam: f64) {
        let v = std::mem::replace(&mut self.v, vt);
        self.prev = Some((v, self.lam));
        self.lam = lam;
    }
}

/// A centering that left the level set no lower: its level `lam`, the λ_max `lm` of its
/// point, the gap λ − λ_max > 0 and the next level λ_max + θ·gap of the plain schedule.
#[derive(Clone, Copy)]
struct Reached {
    lam: f64,
    lm: f64,
    gap: f64,
    lam_next: f64,
}

/// The lowest λ_max seen and its point.
type Best = (Vec<f64>, f64);

/// `best` becomes v where its λ_max `l` is lower.
fn keep_best(best: &mut Best, v: &[f64], l: f64) {
    if l < best.1 {
        *best = (v.to_vec(), l);
    }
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
        let v = self.feasible_start(v0, st)?;
        let lm = self.lambda_max(&v)?;
        if !lm.is_finite() {
            return Err(MuError::NoConvergence {
                what: "centers start",
                size: self.m,
            });
        }
        let mut best = (v.clone(), lm);
        let w = self.level_weight(st);
        let mut walk = Walk {
            lam: lm + start_gap * lm.abs().max(LEVEL_SCALE_FLOOR),
            v,
            prev: None,
        };
        let mut newton = 0;
        let mut status = SolveStatus::IterationLimit;
        // the last finished center with its level and λ_max, for the path model
        let mut last_center: Option<(Vec<f64>, f64, f64)> = None;
        let mut path_point = None;
        let mut converged_center = None;
        let mut pcg = Steps::new(self.m, self.q.ncols());
        for _ in 0..st.max_outer {
            let Some(Centering {
                failed,
                centered,
                last_cur,
            }) = self.center(&mut walk.v, walk.lam, w, st, &mut newton, &mut pcg)
            else {
                break;
            };
            self.normalize(&mut walk.v);
            let lm = self.lambda_max(&walk.v)?;
            keep_best(&mut best, &walk.v, lm);
            if lm < stop_below {
                status = SolveStatus::Converged;
                break;
            }
            if failed {
                status = SolveStatus::Stalled;
                break;
            }
            let lam = walk.lam;
            let gap = lam - lm;
            if centered && path_point.is_none() && gap > 0.0 && gap <= st.center_gap * lm {
                path_point = Some((walk.v.clone(), gap / lm));
            }
            if centered && gap <= st.rel_tol * lm.abs().max(GAP_SCALE_FLOOR) {
                if pcg.factored_at == lam {
                    status = SolveStatus::Converged;
                    if gap > 0.0 {
                        converged_center = Some((walk.v.clone(), gap / lm, lm));
                    }
                    break;
                }
                pcg.force_exact = true;
                continue;
            }
            if gap.is_nan() || gap <= 0.0 {
                // the centering left the level set (round-off): restart just above
                walk.lam = best.1 + st.rel_tol * best.1.abs();
                walk.v = best.0.clone();
                status = SolveStatus::Stalled;
                if walk.lam <= best.1 {
                    break;
                }
                continue;
            }
            let at = Reached {
                lam,
                lm,
                gap,
                lam_next: lm + st.theta * gap,
            };
            // the predictors of the next center, in order: the path model (at a center),
            // the extrapolation, the secant, and else v itself at a level it holds
            let before = last_center.take();
            let mut next = None;
            if centered {
                last_center = Some((walk.v.clone(), lam, lm));
                let cur = last_cur.as_ref().zip(pcg.work.precond.as_ref());
                next = self.path_prediction(&walk.v, at, before.as_ref(), cur, st, w);
            }
            if next.is_none() {
                next = self.extrapolated(&walk, at, &mut best, st, w)?;
            }
            let next = next
                .or_else(|| {
                    let vt = self.secant_prediction(&walk, at.lam_next, w)?;
                    Some((vt, at.lam_next))
                })
                .or_else(|| {
                    // v itself stays, at a level it holds (not even at the old one: round-off
                    // allows no further progress)
                    let l = self.level_holding(&walk.v, at.lam_next, lam, w)?;
                    (l < lam).then(|| (walk.v.clone(), l))
                });
            let Some((vt, l)) = next else {
                status = SolveStatus::Stalled;
                break;
            };
            walk.advance(vt, l);
        }
        Ok(Solution {
            v: best.0,
            newton,
            status,
            path_point,
            last_center: converged_center,
        })
    }

    /// The weight of the level barrier: `weight` times the local barriers' parameter (their
    /// total dimension) per column of Q.
    fn level_weight(&self, st: &CentersSettings) -> f64 {
        let nu_local: f64 = self.locals.iter().map(|l| l.dim as f64).sum();
        st.weight * nu_local.max(1.0) / self.q.ncols().max(1) as f64
    }

    /// The path model's next level and predicted center (see [`Gevp::path_model_step`])
    /// from the center v reached `at`, with the path's tangent there (from the center's
    /// curvature and the preconditioner `cur`, when the model is on) and the center before
    /// it (point, level, λ_max) for the path's ρ and the secant; without that center ρ is
    /// [`FIRST_RHO`] where there is a tangent.
    fn path_prediction(
        &self,
        v: &[f64],
        at: Reached,
        before: Option<&(Vec<f64>, f64, f64)>,
        cur: Option<(&Curvature, &Precond)>,
        st: &CentersSettings,
        w: f64,
    ) -> Option<(Vec<f64>, f64)> {
        let tan = cur
            .filter(|_| st.path_factor > 0.0)
            .and_then(|(c, pre)| self.tangent(v, c, at.lam, w, pre));
        let rho = match before {
            Some((_, lp, lmp)) => Some((lmp - at.lm) / (lp - at.lam)),
            None => tan.as_ref().map(|_| FIRST_RHO),
        };
        let secant = before.map(|(vp, lp, _)| (vp.as_slice(), *lp));
        rho.and_then(|rho| {
            self.path_model_step(
                v,
                (at.lam, at.lm),
                rho,
                secant,
                at.lam_next,
                st,
                w,
                tan.as_deref(),
            )
        })
    }

    /// The extrapolation along the last move between centers (see [`Gevp::extrapolate`]),
    /// kept in `best` where it is the lowest, at a level it holds from λ_max + θ·gap
    /// towards λ_max + gap of its own λ_max.
    ///
    /// Where the optimum is approached only far away (G̃ of a real block growing without
    /// bound) the centers creep along a straight valley, about one gap per level, and this
    /// jumps ahead (the secant predictor is then skipped: v is already ahead of the next
    /// center).
    fn extrapolated(
        &self,
        walk: &Walk,
        at: Reached,
        best: &mut Best,
        st: &CentersSettings,
        w: f64,
    ) -> Result<Option<(Vec<f64>, f64)>, MuError> {
        let Some((vp, _)) = walk.prev.as_ref() else {
            return Ok(None);
        };
        let Some((mut vt, lt)) = self.extrapolate(&walk.v, vp, at.lm)? else {
            return Ok(None);
        };
        self.normalize(&mut vt);
        keep_best(best, &vt, lt);
        let l = self.level_holding(&vt, lt + st.theta * at.gap, lt + at.gap, w);
        Ok(l.map(|l| (vt, l)))
    }

    /// The secant predictor of the center at `lam_next` along λ ↦ v_c(λ), through the
    /// previous point and the current one, its step halved until it is strictly feasible
    /// at `lam_next`; None if it never is (or there is no previous point).
    fn secant_prediction(&self, walk: &Walk, lam_next: f64, w: f64) -> Option<Vec<f64>> {
        let (vp, lp) = walk.prev.as_ref()?;
        let r = (lam_next - walk.lam) / (walk.lam - lp);
        let mut r = if r.is_finite() {
            r.clamp(0.0, SECANT_MAX_RATIO)
        } else {
            0.0
        };
        for _ in 0..SECANT_HALVINGS {
            let vt = ahead(&walk.v, vp, r);
            if self.barrier(&vt, lam_next, w).is_finite() {
                return Some(vt);
            }
            r *= 0.5;
        }
        None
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
