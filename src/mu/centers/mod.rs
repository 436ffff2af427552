//! The optimal-D and D–G upper bounds as a generalized eigenvalue problem (GEVP), solved by
//! the method of centers (Boyd & El Ghaoui 1993) with Newton steps on a log-det barrier.
//!
//! With X = DᴴD in the commutant (X_L, X_R its embeddings on Q's rows and columns, see
//! `structure`) and G Hermitian on the real blocks (G^♮ its transposed embedding, equal to
//! Gᴴ), the D–G condition Qᴴ X_L Q + j(G Q − Qᴴ G^♮) ⪯ λ X_R with λ = β² is linear in
//! v = (X, G) for fixed λ, and
//!
//! β² = min over v of λ_max(A(v), X_R(v)),  A(v) = Qᴴ X_L Q + j(G Q − Qᴴ G^♮)
//!
//! is a quasi-convex GEVP (G = 0 gives the optimal-D bound inf_D σ̄(DQD⁻¹)²). Method: for a
//! level λ_k above the optimum, compute (approximately) the analytic center v_k of
//!
//! S(v) = λ_k X_R − A(v) ≻ 0 (barrier weight w),  X_i ≻ 0 on complex blocks,
//! γ X_i ± G_i ≻ 0 on real blocks,  tr X_R = n (normalisation),
//!
//! by damped Newton with the equality constraint, then set
//! λ_{k+1} = λ_max(v_k) + θ (λ_k − λ_max(v_k)). v_k stays strictly feasible for λ_{k+1}, so
//! each centering is warm-started by the previous one, and λ_max(v_k) decreases to the
//! optimum of the restricted problem (linearly; weight w ≈ the other barriers' parameter
//! makes the rate a constant factor). Where that rate collapses, because the optimum is
//! approached only far away (G̃ of a real block growing without bound, λ_max then falling
//! by about one gap per level), each level also tries v_k + t(v_k − v_{k−1}) for t = 1, 2,
//! 4, … while λ_max keeps falling, and goes on from the best of them.
//!
//! Near an optimum where the top eigenvalue is multiple (4-fold on the random 23×23
//! `[11,1,1,5,5]` sweeps) the centers obey λ_max(v_k) − λ* ≈ ρ (λ_k − λ*) with ρ fixed by
//! the cluster (0.55–0.65 there for θ in 0.01–0.3 and w in 5–80; 0.82–0.86 where G̃ grows
//! without bound), so the update above gains only a factor ρ + θ(1 − ρ) per level. From
//! the first finished centering on, the levels therefore follow that model instead:
//! ρ = (λ_max(v_{k−1}) − λ_max(v_k))/(λ_{k−1} − λ_k) (a fixed guess at the first center),
//! λ* ≈ (λ_max(v_k) − ρ λ_k)/(1 − ρ), next level λ* + κ (λ_k − λ*) (κ =
//! [`CentersSettings::path_factor`]), started from a prediction of its center: along the
//! path's tangent dv/dλ = −H⁻¹ ∂_λ∇Φ (by conjugate gradients with the factored Hessian as
//! preconditioner) or along the secant through the last two centers, whichever is better
//! centred there. That level may lie below λ_max(v_k); it is used only if the predicted
//! point is strictly feasible there, which also proves that it lies above the optimum.
//! Convergence is claimed only at a finished centering. The bound |G̃| ≤ γ (in D-scaled
//! coordinates) keeps the set bounded; where it is active (on repeated real blocks whose
//! optimum is approached only as G̃ grows, as on the random 23×23 `[11,1,1,5,5]` sweeps)
//! the bound is merely less tight, never invalid, and a warm-started D–G search grows γ to
//! what its start needs.
//!
//! The barrier's Hessian is assembled without forming the constraint matrices per unknown:
//! every ∂S/∂v_p is a sum of terms c·U e_xy V with U ∈ {I, Qᴴ}, V ∈ {I, Q} and e_xy an
//! elementary matrix, so tr(W ∂S_p W ∂S_q) = Σ c c' (V W U')[y, x'] (V' W U)[y', x] reads
//! entries of W = S⁻¹, W Qᴴ, Q W and Q W Qᴴ: O(m²) for m unknowns after O(n³).
//!
//! Where there are many more unknowns than rows (m³ ≥ [`PCG_MIN_RATIO`]·n³, as with full
//! D and G blocks on repeated real scalars), most Newton steps neither assemble nor factor
//! H (O(m²) and O(m³)): consecutive Hessians are alike, so the step is found by projected
//! conjugate gradients preconditioned with the last factored H, each iteration one product
//! H d = w tr(∂S_p W S(d) W) + (local parts), read off like the gradient in O(n³ + m).
//! H is assembled and factored anew only when
//! [`PCG_MAX_ITER`] iterations do not reduce the preconditioned residual by [`PCG_TOL`]
//! (an inexact Newton method; the line search and the decrement test are unchanged).
//! Convergence, though, is claimed only where H was factored at the last level: a factor
//! from levels before can miss how flat the barrier has grown along a valley, and the small
//! decrement it gives then marks a point that is no center (on analyze's μ(Q22) at 0.75
//! rad/s, warm-started, "converged" 5.1e-7 above the LMI optimum; at 100 rad/s 2.4e-6
//! above a cold solve). Elsewhere the centering goes on from an exact Newton step.
//!
//! Only the returned X and G matter: the callers recompute the bound from them
//! (σ̄(D Q D⁻¹) by SVD, or λ_max of the congruent D–G matrix), never use λ_k.
//!
//! The parts: `barrier` (S(v), its terms and the barrier with its gradient), `newton`
//! (the Hessian, its factor and the preconditioned solves), `levels` (the level schedule
//! and the predictors of the next center), `search` (the loop over levels); this file
//! holds the settings and what a search returns.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::{c64, Mat, MatRef, Par};

use super::scaling::Scalings;
use super::search_io::CentralPoint;
use super::structure::BlockStructure;
use super::{MuError, SolveStatus};
use crate::linalg::kernels::{self, dot};
use crate::linalg::CMat;

mod barrier;
mod bounds;
mod levels;
mod newton;
mod search;

use barrier::*;
use levels::*;
use newton::*;

pub(crate) use barrier::Gevp;
pub(crate) use bounds::{dg, optimal_d};
pub use newton::{PCG_MAX_ITER, PCG_MIN_RATIO, PCG_TOL};

/// Settings of the method of centers ([`super::UpperMethod::Centers`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CentersSettings {
    /// Outer iterations (level updates) per bound (default 200).
    pub max_outer: usize,
    /// Newton steps per bound over all outer iterations (default 400).
    pub max_newton: usize,
    /// Newton steps per centering (default 12).
    pub max_newton_per_center: usize,
    /// Converged when λ_k − λ_max(v_k) ≤ rel_tol·λ_max(v_k) (default 1e-9; λ = β²).
    pub rel_tol: f64,
    /// Level update factor θ ∈ (0, 1) (default 0.1).
    pub theta: f64,
    /// Barrier weight of the level constraint relative to the other barriers' parameter
    /// (default 5). A heavier level barrier keeps the centers nearer the level set's
    /// boundary, away from where X ≻ 0 alone would put them, which saves Newton steps
    /// (measured in docs/performance.md).
    pub weight: f64,
    /// γ of |G̃| ≤ γ on the real blocks, relative to the starting bound (default 1e7). A
    /// warm-started D–G search raises it to twice the |G̃| of its start, up to 1e3 times
    /// this. The box costs tightness where it is active; from 1e7 on that cost is below
    /// 3e-8 on the cases of docs/performance.md.
    pub g_bound: f64,
    /// A centering stops when the squared Newton decrement is below this (default 0.1).
    pub newton_tol: f64,
    /// First level: λ₀ = λ_max(v₀)(1 + start_gap) (default 0.05).
    pub start_gap: f64,
    /// The largest first gap when v₀ is a warm start (the neighbouring frequency's optimum)
    /// and beats the cold starts (default 1e-3). The gap used is [`WARM_GAP_FACTOR`] times
    /// the relative change of the warm start's λ_max since it was computed (when that is
    /// known), at least [`WARM_GAP_FLOOR`]·rel_tol: the analytic center of a level far
    /// above a near-optimal v₀ throws its quality away, and from there the levels
    /// converge only linearly (about 11 Newton steps per decade).
    pub warm_start_gap: f64,
    /// The path point kept for the next warm start: the first center whose relative gap
    /// (λ_k − λ_max)/λ_max is at most this (default 1e-4; see [`CentralPoint`]).
    pub center_gap: f64,
    /// κ of the model-based level update (module doc): each level aims at κ times the
    /// previous distance to the estimated optimum (default 0.2; 0 turns the model off).
    /// Smaller κ moves the levels faster, too small ones overshoot into round-off; 0.2 was
    /// the cheapest measured (docs/performance.md).
    pub path_factor: f64,
    /// Halvings of G at most to bring a start inside |G̃| ≤ γ (default 60); G is set to 0
    /// after `start_zero_after` of them (default 50), where halving is not getting there.
    pub start_halvings: usize,
    /// See `start_halvings`.
    pub start_zero_after: usize,
    /// Step halvings of the line search per Newton step (default 40: steps down to 2⁻³⁹,
    /// past which round-off decides).
    pub line_search_halvings: usize,
    /// The Armijo fraction of the decrease the Newton model promises that a step must
    /// achieve (default 0.25, the usual choice for barrier methods).
    pub armijo: f64,
}

impl Default for CentersSettings {
    fn default() -> Self {
        Self {
            max_outer: 200,
            max_newton: 400,
            max_newton_per_center: 12,
            rel_tol: 1e-9,
            theta: 0.1,
            weight: 5.0,
            g_bound: 1e7,
            newton_tol: 0.1,
            start_gap: 0.05,
            warm_start_gap: 1e-3,
            center_gap: 1e-4,
            path_factor: 0.2,
            start_halvings: 60,
            start_zero_after: 50,
            line_search_halvings: 40,
            armijo: 0.25,
        }
    }
}

/// See [`CentersSettings::warm_start_gap`]: a warm start is assumed to be about as far
/// from the new optimum as its own λ_max moved, within this factor.
pub const WARM_GAP_FACTOR: f64 = 10.0;
/// See [`CentersSettings::warm_start_gap`].
pub const WARM_GAP_FLOOR: f64 = 100.0;

impl CentersSettings {
    /// The first level's relative gap for a warm start whose λ_max is `l_warm` now and was
    /// `l_proved` where it was computed (see [`Self::warm_start_gap`]).
    pub(crate) fn warm_gap(&self, l_warm: f64, l_proved: Option<f64>) -> f64 {
        let floor = (WARM_GAP_FLOOR * self.rel_tol).min(self.warm_start_gap);
        match l_proved {
            Some(lp) if lp > 0.0 && lp.is_finite() && l_warm.is_finite() => {
                (WARM_GAP_FACTOR * (l_warm / lp - 1.0).abs()).clamp(floor, self.warm_start_gap)
            }
            _ => self.warm_start_gap,
        }
    }

    pub fn validate(&self) -> Result<(), MuError> {
        let bad = |reason: &str| MuError::Settings {
            field: "centers",
            reason: reason.to_string(),
        };
        if self.max_outer == 0
            || self.max_newton == 0
            || self.max_newton_per_center == 0
            || self.line_search_halvings == 0
        {
            return Err(bad("iteration limits must be at least 1"));
        }
        if !(self.theta > 0.0 && self.theta < 1.0) {
            return Err(bad("theta must lie in (0, 1)"));
        }
        if !(self.armijo > 0.0 && self.armijo < 1.0) {
            return Err(bad("armijo must lie in (0, 1)"));
        }
        if !(self.path_factor >= 0.0 && self.path_factor < 1.0) {
            return Err(bad("path_factor must lie in [0, 1)"));
        }
        for (v, what) in [
            (self.rel_tol, "rel_tol"),
            (self.weight, "weight"),
            (self.g_bound, "g_bound"),
            (self.newton_tol, "newton_tol"),
            (self.start_gap, "start_gap"),
            (self.warm_start_gap, "warm_start_gap"),
            (self.center_gap, "center_gap"),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(&format!("{what} must be finite and > 0")));
            }
        }
        Ok(())
    }
}

/// What [`Gevp::solve`] found.
pub(crate) struct Solution {
    /// The best v (lowest λ_max).
    pub v: Vec<f64>,
    /// Newton steps taken.
    pub newton: usize,
    pub status: SolveStatus,
    /// The first center with relative gap ≤ `center_gap`, and that gap (see
    /// [`CentralPoint`]).
    pub path_point: Option<(Vec<f64>, f64)>,
    /// The center where convergence was claimed, its relative gap and λ_max (see
    /// [`CentralPoint::last`]).
    pub last_center: Option<(Vec<f64>, f64, f64)>,
}

impl Solution {
    /// The central point to keep for the next warm start, with the last center as its
    /// `last` (see [`CentralPoint`]): the path point, or, if the search started from the
    /// `last` of `from_last`, that point itself (the search then kept no central point at
    /// the usual gap). `point` gives X (and G) of v in the caller's units, in which λ_max
    /// is `lambda_unit` times the search's.
    pub fn kept_center(
        &self,
        from_last: Option<&CentralPoint>,
        lambda_unit: f64,
        point: impl Fn(&[f64]) -> (Vec<CMat>, Option<Vec<CMat>>),
    ) -> Option<CentralPoint> {
        let at = |v: &[f64], gap: f64, lambda_max: Option<f64>, last| {
            let (x, g) = point(v);
            CentralPoint {
                x,
                g,
                gap,
                lambda_max,
                last,
            }
        };
        let last = self
            .last_center
            .as_ref()
            .map(|(v, gap, l)| Box::new(at(v, *gap, Some(l * lambda_unit), None)));
        match from_last {
            Some(c) => Some(CentralPoint {
                x: c.x.clone(),
                g: c.g.clone(),
                gap: c.gap,
                lambda_max: c.lambda_max,
                last,
            }),
            None => self
                .path_point
                .as_ref()
                .map(|(v, gap)| at(v, *gap, None, last)),
        }
    }
}

// The type is shared with the bounds that keep it; how far above it a search starts is
// the method of centers' own.
impl CentralPoint {
    /// The first level's relative gap from this point, a `last` one, when its λ_max is
    /// now `l_now` (β², on Q; see the type's doc).
    pub(crate) fn last_gap(&self, l_now: f64, st: &CentersSettings) -> Option<f64> {
        let l_then = self.lambda_max.filter(|l| *l > 0.0 && l.is_finite())?;
        let moved = WARM_GAP_FACTOR * (l_now / l_then - 1.0).abs();
        // centering from it lowers λ_max a little: half the tolerance leaves room for that
        let gap = self.gap.min(0.5 * st.rel_tol).max(moved);
        (gap.is_finite() && gap < st.warm_start_gap).then_some(gap)
    }
}

/// An upper-triangular R with RᴴR = X (X Hermitian positive definite), or None.
pub(crate) fn factor_of_gram(x: &CMat) -> Option<CMat> {
    let n = x.nrows();
    let h = CMat::from_fn(n, n, |a, b| (x[(a, b)] + x[(b, a)].conj()) * 0.5);
    let l = chol(h)?;
    Some(CMat::from_fn(n, n, |i, j| {
        if i <= j {
            l[(j, i)].conj()
        } else {
            Z
        }
    }))
}

#[cfg(test)]
mod tests {
    //! The conjugate-gradient Newton steps against independent routes: H d against the
    //! assembled Hessian and against central differences of the gradient, and the projected
    //! CG against the direct solve with the factored H.
    use super::*;
    use crate::mu::structure::Block;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn rand_mat(rng: &mut ChaCha8Rng, r: usize, c: usize) -> CMat {
        CMat::from_fn(r, c, |_, _| {
            c64::new(rng.gen::<f64>() * 2.0 - 1.0, rng.gen::<f64>() * 2.0 - 1.0)
        })
    }

    /// A mixed structure (repeated real, real, repeated complex, full) with Q 7×7, a point
    /// v with X = I and a small G, and a level 1.5 λ_max(v) above it.
    fn case(rng: &mut ChaCha8Rng) -> (CMat, BlockStructure) {
        let s = BlockStructure::new(vec![
            Block::RealScalar { repeat: 3 },
            Block::RealScalar { repeat: 1 },
            Block::ComplexScalar { repeat: 2 },
            Block::FullComplex { rows: 1, cols: 1 },
        ])
        .unwrap();
        (rand_mat(rng, 7, 7), s)
    }

    fn point(gevp: &Gevp<'_>, s: &BlockStructure, rng: &mut ChaCha8Rng) -> (Vec<f64>, f64) {
        let x: Vec<CMat> = (0..s.len())
            .map(|i| {
                let r = block_dim(s, i);
                CMat::from_fn(r, r, |a, b| if a == b { c64::new(1.0, 0.0) } else { Z })
            })
            .collect();
        let g: Vec<CMat> = gevp
            .g_blocks
            .iter()
            .map(|&(_, r, _)| {
                let m = rand_mat(rng, r, r) * faer::Scale(c64::new(0.05, 0.0));
                CMat::from_fn(r, r, |a, b| (m[(a, b)] + m[(b, a)].conj()) * 0.5)
            })
            .collect();
        let v = gevp.pack(&x, Some(&g));
        let lam = 1.5 * gevp.lambda_max(&v).unwrap();
        (v, lam)
    }

    fn full_hessian(h: &[f64], m: usize) -> Vec<f64> {
        let mut f = vec![0.0; m * m];
        for p in 0..m {
            for q in p..m {
                f[p * m + q] = h[p * m + q];
                f[q * m + p] = h[p * m + q];
            }
        }
        f
    }

    #[test]
    fn hessian_times_matches_the_assembled_hessian_and_the_gradient() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (q, s) = case(&mut rng);
        let gevp = Gevp::new(q.as_ref(), &s, true, 10.0);
        let (v, lam) = point(&gevp, &s, &mut rng);
        let (m, w) = (gevp.m, 2.0);
        let (_, _, cur) = gevp.gradient(&v, lam, w).unwrap();
        let mut work = NewtonWork::new();
        gevp.hessian(&cur, lam, w, &mut work);
        let h = full_hessian(&work.h, m);
        for _ in 0..3 {
            let d: Vec<f64> = (0..m).map(|_| rng.gen::<f64>() - 0.5).collect();
            let hv = gevp.hessian_times(&cur, lam, w, &d);
            let hd: Vec<f64> = (0..m).map(|p| dot(&h[p * m..(p + 1) * m], &d)).collect();
            let scale = hd.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            for (a, b) in hv.iter().zip(&hd) {
                assert!((a - b).abs() <= 1e-11 * scale, "H d {a} against {b}");
            }
            // central differences of the gradient, O(ε²) accurate
            let eps = 1e-5;
            let at = |t: f64| {
                let vt: Vec<f64> = v.iter().zip(&d).map(|(x, y)| x + t * y).collect();
                gevp.gradient(&vt, lam, w).unwrap().0
            };
            let (gp, gm) = (at(eps), at(-eps));
            for (p, a) in hv.iter().enumerate() {
                let fd = (gp[p] - gm[p]) / (2.0 * eps);
                assert!(
                    (a - fd).abs() <= 1e-6 * scale,
                    "H d {a} against differences {fd}"
                );
            }
        }
    }

    #[test]
    fn tangent_solves_the_newton_system_of_the_level_derivative() {
        // H dv = −∂_λ∇Φ on aᵀdv = 0, with ∂_λ∇Φ by central differences of the gradient
        // in λ (the tangent forms it analytically)
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let (q, s) = case(&mut rng);
        let gevp = Gevp::new(q.as_ref(), &s, true, 10.0);
        let (v, lam) = point(&gevp, &s, &mut rng);
        let (m, w) = (gevp.m, 2.0);
        let (_, _, cur) = gevp.gradient(&v, lam, w).unwrap();
        let mut work = NewtonWork::new();
        gevp.hessian(&cur, lam, w, &mut work);
        let h = full_hessian(&work.h, m);
        let pre = Precond::new(
            ScaledCholesky::new(&work.h, m, Mat::new(), &mut work.ridge_at).unwrap(),
            &gevp.norm_a,
        );
        let d = gevp.tangent(&v, &cur, lam, w, &pre).unwrap();
        let eps = 1e-6 * lam;
        let (gp, gm) = (
            gevp.gradient(&v, lam + eps, w).unwrap().0,
            gevp.gradient(&v, lam - eps, w).unwrap().0,
        );
        let dl: Vec<f64> = gp
            .iter()
            .zip(&gm)
            .map(|(a, b)| (a - b) / (2.0 * eps))
            .collect();
        // r = H d + ∂_λ∇Φ must be a multiple of a (the normalisation's multiplier)
        let mut r: Vec<f64> = (0..m)
            .map(|p| dot(&h[p * m..(p + 1) * m], &d) + dl[p])
            .collect();
        let a = &gevp.norm_a;
        let nu = dot(a, &r) / dot(a, a);
        r.iter_mut().zip(a).for_each(|(r, a)| *r -= nu * a);
        let scale = dl.iter().fold(0.0f64, |acc, x| acc.max(x.abs()));
        let worst = r.iter().fold(0.0f64, |acc, x| acc.max(x.abs()));
        assert!(worst <= 1e-6 * scale, "residual {worst} (scale {scale})");
        let ad = dot(a, &d);
        let dscale = d.iter().fold(0.0f64, |acc, x| acc.max(x.abs()));
        assert!(ad.abs() <= 1e-10 * dscale, "off aᵀd = 0: {ad}");
        assert!(dscale > 0.0, "a zero tangent");
    }

    #[test]
    fn projected_cg_gives_the_newton_step_on_the_normalisation() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let (q, s) = case(&mut rng);
        let gevp = Gevp::new(q.as_ref(), &s, true, 10.0);
        let (v, lam) = point(&gevp, &s, &mut rng);
        let (m, w) = (gevp.m, 2.0);
        let (g, _, cur) = gevp.gradient(&v, lam, w).unwrap();
        let mut work = NewtonWork::new();
        gevp.hessian(&cur, lam, w, &mut work);
        let exact = Precond::new(
            ScaledCholesky::new(&work.h, m, Mat::new(), &mut work.ridge_at).unwrap(),
            &gevp.norm_a,
        );
        let newton: Vec<f64> = exact.project_solve(&g).iter().map(|x| -x).collect();
        let hv = |p: &[f64]| gevp.hessian_times(&cur, lam, w, p);
        let close = |d: &[f64], tol: f64| {
            let scale = newton.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            let ad = dot(&gevp.norm_a, d);
            assert!(
                ad.abs() <= 1e-10 * scale,
                "off aᵀd = 0: {ad} (scale {scale})"
            );
            for (a, b) in d.iter().zip(&newton) {
                assert!((a - b).abs() <= tol * scale, "step {a} against {b}");
            }
        };
        // with the exact Hessian as preconditioner: the Newton step in one iteration
        close(&pcg(&exact, &g, hv, 1e-7, 1).expect("one iteration"), 1e-9);
        // with the Hessian of another point: the same step after more iterations
        let (v2, _) = point(&gevp, &s, &mut rng);
        let (_, _, cur2) = gevp.gradient(&v2, lam, w).unwrap();
        gevp.hessian(&cur2, lam, w, &mut work);
        let stale = Precond::new(
            ScaledCholesky::new(&work.h, m, Mat::new(), &mut work.ridge_at).unwrap(),
            &gevp.norm_a,
        );
        let d = pcg(&stale, &g, hv, 1e-7, m).expect("converges within m iterations");
        close(&d, 1e-6);
        assert!(
            pcg(&stale, &g, hv, 1e-7, 1).is_none(),
            "a stale preconditioner cannot converge to 1e-7 in one iteration"
        );
    }

    #[test]
    fn the_substitutions_for_every_cpu_agree_bit_for_bit_and_solve_l_lt() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for m in [1, 7, 33, 346] {
            // L with a dominant diagonal, so that L Lᵀ is well conditioned
            let l = Mat::<f64>::from_fn(m, m, |i, j| match i.cmp(&j) {
                std::cmp::Ordering::Less => 0.0,
                std::cmp::Ordering::Equal => 2.0 + rng.gen::<f64>(),
                std::cmp::Ordering::Greater => (rng.gen::<f64>() - 0.5) / (m as f64).sqrt(),
            });
            let b: Vec<f64> = (0..m).map(|_| rng.gen::<f64>() - 0.5).collect();
            let mut x = b.clone();
            substitute(&l, &mut x);
            let mut y = b.clone();
            substitute_portable(&l, &mut y);
            assert_eq!(x, y, "m = {m}: the vectorised and portable versions differ");
            // L Lᵀ x = b
            let lt_x: Vec<f64> = (0..m)
                .map(|i| (i..m).map(|k| l[(k, i)] * x[k]).sum())
                .collect();
            for i in 0..m {
                let r: f64 = (0..=i).map(|k| l[(i, k)] * lt_x[k]).sum::<f64>() - b[i];
                assert!(r.abs() <= 1e-12, "m = {m}: residual {r} in row {i}");
            }
        }
    }
}
