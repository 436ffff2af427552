//! The level schedule of the method of centers (parent module): from a center v_k at
//! level λ_k, the next level λ_{k+1} = λ_max(v_k) + θ(λ_k − λ_max(v_k)) or the path model's
//! λ* + κ(λ_k − λ*), and the predictors of the next center: the path's tangent
//! dv/dλ = −H⁻¹ ∂_λ∇Φ, the secant through the last two centers, and the extrapolation
//! v_k + t(v_k − v_{k−1}).

use super::*;

impl<'a> Gevp<'a> {
    /// The tangent dv/dλ of the path of centers at the center v of level λ (curvature
    /// `cur`): H dv = −∂_λ∇Φ on aᵀdv = 0, with ∂_λ∇Φ_p = w tr(W X_R W S_p) − w tr(W ∂X_R/∂v_p).
    pub(super) fn tangent(
        &self,
        v: &[f64],
        cur: &Curvature,
        lam: f64,
        w: f64,
        pre: &Precond,
    ) -> Option<Vec<f64>> {
        let wm = cur.mats.at(false, false);
        let xr = self.s_matrix_xr(&self.elementary(v));
        let t = wm * &xr * wm;
        let tm = self.products(CMat::from_fn(t.nrows(), t.ncols(), |a, b| {
            (t[(a, b)] + t[(b, a)].conj()) * 0.5
        }));
        let a = self.read_off(&tm, lam, w);
        let r1 = self.read_off(&cur.mats, 1.0, w);
        let r0 = self.read_off(&cur.mats, 0.0, w);
        let e: Vec<c64> = a
            .iter()
            .zip(r1.iter().zip(&r0))
            .map(|(a, (x, y))| a - (x - y))
            .collect();
        let rhs: Vec<f64> = self.pmap.iter().map(|pm| pm.pick(&e).re).collect();
        let d = pcg(
            pre,
            &rhs,
            |p| self.hessian_times(cur, lam, w, p),
            TANGENT_PCG_TOL,
            TANGENT_PCG_MAX_ITER,
        )
        .unwrap_or_else(|| {
            let mut d = pre.project_solve(&rhs);
            d.iter_mut().for_each(|x| *x = -*x);
            d
        });
        d.iter().all(|x| x.is_finite()).then_some(d)
    }

    /// v + t (v − v_prev) for the largest t ∈ {1, 2, 4, …, 2^(EXTRAPOLATION_DOUBLINGS−1)}
    /// up to which λ_max keeps falling below `l_v` = λ_max(v) (the local constraints
    /// holding), with its λ_max; None if already t = 1 does not improve.
    pub(super) fn extrapolate(
        &self,
        v: &[f64],
        v_prev: &[f64],
        l_v: f64,
    ) -> Result<Option<(Vec<f64>, f64)>, MuError> {
        let mut found: Option<(Vec<f64>, f64)> = None;
        let mut t = 1.0;
        for _ in 0..EXTRAPOLATION_DOUBLINGS {
            let vt = ahead(v, v_prev, t);
            if !self.locals_ok(&vt) {
                break;
            }
            let lt = self.lambda_max(&vt)?;
            // (a NaN λ_max stops the search too)
            let below = lt < found.as_ref().map_or(l_v, |f| f.1);
            if !below {
                break;
            }
            found = Some((vt, lt));
            t *= 2.0;
        }
        Ok(found)
    }

    /// The level nearest `target` towards `top` at which v is strictly feasible in floating
    /// point, None if not even `top`. Near round-off λ_max(v) < λ does not ensure that
    /// λ X_R − A(v) factors as positive definite, and a centering could not start there.
    pub(super) fn level_holding(&self, v: &[f64], target: f64, top: f64, w: f64) -> Option<f64> {
        let mut lam = target;
        for _ in 0..LEVEL_HALVINGS {
            if self.barrier(v, lam, w).is_finite() {
                return Some(lam);
            }
            lam = 0.5 * (lam + top);
        }
        self.barrier(v, top, w).is_finite().then_some(top)
    }

    /// The model-based next level and its predicted center (module doc), from the center
    /// v at (level, λ_max) `at` with the path's ρ, its tangent dv/dλ and the previous
    /// center (vp at level lp) for the secant; None where the model does not apply (ρ
    /// outside (0, 0.95), a target not below `lam_next`, or no strictly feasible
    /// prediction after raising the target twice by a factor 3 in distance).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn path_model_step(
        &self,
        v: &[f64],
        at: (f64, f64),
        rho: f64,
        secant: Option<(&[f64], f64)>,
        lam_next: f64,
        st: &CentersSettings,
        w: f64,
        tangent: Option<&[f64]>,
    ) -> Option<(Vec<f64>, f64)> {
        let (lam, lm) = at;
        if st.path_factor == 0.0 || !(rho > 0.0 && rho < PATH_RHO_MAX) {
            return None;
        }
        let l_star = (lm - rho * lam) / (1.0 - rho);
        if !l_star.is_finite() {
            return None;
        }
        let mut target = l_star + st.path_factor * (lam - l_star);
        for _ in 0..3 {
            if target >= lam_next {
                return None;
            }
            // the tangent's and the secant's predictions of the center at the target; the
            // better centred (lower barrier) of those strictly feasible there
            let along_tangent = tangent.map(|dv| {
                v.iter()
                    .zip(dv)
                    .map(|(a, b)| a + (target - lam) * b)
                    .collect()
            });
            let along_secant = secant.map(|(vp, lp)| ahead(v, vp, (target - lam) / (lam - lp)));
            let best = [along_tangent, along_secant]
                .into_iter()
                .flatten()
                .map(|vt: Vec<f64>| (self.barrier(&vt, target, w), vt))
                .filter(|(phi, _)| phi.is_finite())
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((_, vt)) = best {
                return Some((vt, target));
            }
            target = l_star + 3.0 * (target - l_star);
        }
        None
    }
}

/// v + t (v − v_prev): t steps ahead of v_prev → v along the path.
pub(super) fn ahead(v: &[f64], v_prev: &[f64], t: f64) -> Vec<f64> {
    v.iter().zip(v_prev).map(|(a, b)| a + t * (a - b)).collect()
}

/// The path model is used only while its ρ is below this: near 1 the levels would barely
/// move and its λ* estimate is ill-conditioned.
pub(super) const PATH_RHO_MAX: f64 = 0.95;

/// The path model's ρ at the first center, before two centers give an estimate (the
/// tangent is then the only predictor). An underestimate only puts the first target
/// higher (measured in docs/performance.md).
pub(super) const FIRST_RHO: f64 = 0.6;

/// The tangent's conjugate gradients (see [`Gevp::tangent`]): relative residual and
/// iteration limit, then the stale factor's solve alone.
pub(super) const TANGENT_PCG_TOL: f64 = 0.01;
/// See [`TANGENT_PCG_TOL`].
pub(super) const TANGENT_PCG_MAX_ITER: usize = 20;

/// Halvings of the distance to the top in [`Gevp::level_holding`].
pub(super) const LEVEL_HALVINGS: usize = 8;

/// Doublings of the extrapolation step between centers (steps 1, 2, …, 64).
pub(super) const EXTRAPOLATION_DOUBLINGS: usize = 7;
