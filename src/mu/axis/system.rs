//! The closed loop M(s) = C(sI − A)⁻¹B + D_M that Δ sees, and M under fixed scalings:
//! N(s) = D_L M(s) D_R⁻¹ = (D_L C)(sI − A)⁻¹(B D_R⁻¹) + D_L D_M D_R⁻¹, with the check of
//! the mixed bound at one frequency, λ_max(NᴴN + j(G̃N − NᴴG̃ᴴ)) < β², carrying its
//! round-off bound ([`super::rounding`]).

#![allow(non_snake_case)]

use faer::linalg::solvers::{DenseSolveCore, Solve};
use faer::{c64, MatRef};

use crate::linalg::{kernels, to_complex, CMat, RMat};
use crate::model::{Pole, Stability, StateSpace};
use crate::mu::BlockStructure;

use super::rounding::{abs, dg_error, gamma};
use super::scalings::FixedScalings;
use super::AxisError;

/// M(s) as complex matrices, with its block structure; A is Hurwitz.
#[derive(Debug, Clone)]
pub struct AxisSystem {
    pub(super) A: CMat,
    pub(super) B: CMat,
    pub(super) C: CMat,
    pub(super) D: CMat,
    structure: BlockStructure,
}

impl AxisSystem {
    /// M of `sys` (outputs = M's rows, inputs = its columns) seen by the structure `s`.
    /// An error unless every pole of `sys` lies in the open left half-plane.
    pub fn new(sys: &StateSpace, s: &BlockStructure) -> Result<Self, AxisError> {
        let (p, m) = s.q_shape();
        if sys.n_outputs() != p || sys.n_inputs() != m {
            return Err(AxisError::Shape {
                outputs: sys.n_outputs(),
                inputs: sys.n_inputs(),
                expected_outputs: p,
                expected_inputs: m,
            });
        }
        for z in sys.pole_values()? {
            if Pole::new(z).stability != Stability::Stable {
                return Err(AxisError::NotHurwitz {
                    re: z.re,
                    sign: if z.im < 0.0 { '−' } else { '+' },
                    im_abs: z.im.abs(),
                });
            }
        }
        Ok(Self {
            A: to_complex(sys.a().as_ref()),
            B: to_complex(sys.b().as_ref()),
            C: to_complex(sys.c().as_ref()),
            D: to_complex(sys.d().as_ref()),
            structure: s.clone(),
        })
    }

    pub fn structure(&self) -> &BlockStructure {
        &self.structure
    }

    pub fn n_states(&self) -> usize {
        self.A.nrows()
    }

    /// M(jω) by a dense LU of jωI − A.
    pub fn response(&self, omega_rad_s: f64) -> CMat {
        let x = shifted(&self.A, omega_rad_s)
            .partial_piv_lu()
            .solve(&self.B);
        &self.C * &x + &self.D
    }

    /// M(∞) = D_M.
    pub fn feedthrough(&self) -> &CMat {
        &self.D
    }
}

/// jωI − A.
fn shifted(a: &CMat, omega_rad_s: f64) -> CMat {
    let n = a.nrows();
    CMat::from_fn(n, n, |i, j| {
        let diag = if i == j {
            c64::new(0.0, omega_rad_s)
        } else {
            c64::new(0.0, 0.0)
        };
        diag - a[(i, j)]
    })
}

/// M under fixed scalings: the realization of N(s) = D_L M(s) D_R⁻¹ and G̃.
#[derive(Debug, Clone)]
pub struct ScaledLoop<'a> {
    pub(super) system: &'a AxisSystem,
    pub(super) scalings: &'a FixedScalings,
    /// B D_R⁻¹
    pub(super) B: CMat,
    /// D_L C
    pub(super) C: CMat,
    /// D_L D_M D_R⁻¹
    pub(super) D: CMat,
}

/// The mixed bound of fixed scalings at one frequency, with its round-off bounds in the
/// scaled and the unscaled coordinates ([`super::rounding`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PointCheck {
    /// λ̂_max(L̂), L = NᴴN + j(G̃N − NᴴG̃ᴴ): β² at which these scalings stop proving.
    pub lambda_max: f64,
    /// The bound τ on the error of `lambda_max`.
    pub tau_scaled: f64,
    /// The relative error of the β² I term (congruence with the computed D_R⁻¹).
    pub beta_rel: f64,
    /// P = Mᴴ X_L M + j(GM − MᴴGᴴ) of the unscaled check.
    p: CMat,
    /// X_R.
    xr: CMat,
    /// τ_β = tau_fixed + tau_per_beta2·β² of the unscaled check.
    tau_fixed: f64,
    tau_per_beta2: f64,
}

/// Bisection steps of [`PointCheck::proved_bound`]: 2⁻⁴⁰ of the bracket, far below any
/// level tolerance.
const PROVED_BOUND_STEPS: usize = 40;

impl PointCheck {
    /// √max(0, λ̂_max): the bound these scalings give here, round-off ignored.
    pub fn bound(&self) -> f64 {
        self.lambda_max.max(0.0).sqrt()
    }

    /// Whether the scaled check proves β beyond round-off.
    pub fn proves_scaled(&self, beta: f64) -> bool {
        self.lambda_max + self.tau_scaled < beta * beta * (1.0 - self.beta_rel)
    }

    /// Whether the unscaled check proves β beyond round-off.
    pub fn proves_unscaled(&self, beta: f64) -> Result<bool, AxisError> {
        let b2 = beta * beta;
        let k = self.p.nrows();
        let phi = CMat::from_fn(k, k, |a, b| self.p[(a, b)] - self.xr[(a, b)] * b2);
        let (vals, _) = kernels::herm_eig(phi.as_ref())?;
        let top = vals.last().copied().unwrap_or(f64::NEG_INFINITY);
        Ok(top + self.tau_fixed + self.tau_per_beta2 * b2 < 0.0)
    }

    /// Whether the scalings prove β here beyond round-off, in either coordinates.
    pub fn proves(&self, beta: f64) -> Result<bool, AxisError> {
        Ok(self.proves_scaled(beta) || self.proves_unscaled(beta)?)
    }

    /// About the least β that [`Self::proves`] accepts: that of the scaled check, lowered
    /// by bisection towards [`Self::bound`] where the unscaled check proves more.
    pub fn proved_bound(&self) -> Result<f64, AxisError> {
        let scaled = ((self.lambda_max + self.tau_scaled).max(0.0)
            / (1.0 - self.beta_rel).max(f64::EPSILON))
        .sqrt();
        let (mut lo, mut hi) = (self.bound(), scaled);
        if hi <= lo || hi.is_nan() || !self.proves_unscaled(hi)? {
            return Ok(hi);
        }
        for _ in 0..PROVED_BOUND_STEPS {
            let mid = 0.5 * (lo + hi);
            if self.proves_unscaled(mid)? {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Ok(hi)
    }
}

impl<'a> ScaledLoop<'a> {
    pub fn new(system: &'a AxisSystem, scalings: &'a FixedScalings) -> Self {
        let B = &system.B * &scalings.dr_inv;
        let C = &scalings.dl * &system.C;
        let D = scalings.scale(system.D.as_ref());
        Self {
            system,
            scalings,
            B,
            C,
            D,
        }
    }

    /// The check at ω (None: at ω = ∞, where M = D_M).
    pub fn point(&self, omega_rad_s: Option<f64>) -> Result<PointCheck, AxisError> {
        let sys = self.system;
        let sc = self.scalings;
        let k = self.D.ncols();
        let p_rows = self.D.nrows();
        let kappa_d = sc.kappa_d;
        let g_form = gamma(k.max(p_rows));
        // the scaled realization's forming errors
        let (adl, adr_inv) = (abs(&sc.dl), abs(&sc.dr_inv));
        let form_c = &adl * abs(&sys.C) * faer::Scale(g_form);
        let form_b = abs(&sys.B) * &adr_inv * faer::Scale(g_form);
        let form_d = &adl * abs(&sys.D) * &adr_inv * faer::Scale(g_form);
        let t = omega_rad_s.map(|w| shifted(&sys.A, w));
        let (N, dN) = response(
            t.as_ref(),
            &self.C,
            &self.B,
            &self.D,
            Some((&form_c, &form_b, &form_d)),
        );
        let (M, dM) = response(t.as_ref(), &sys.C, &sys.B, &sys.D, None);
        // scaled
        let l = dg_matrix(N.as_ref(), &sc.g_tilde);
        let (vals, _) = kernels::herm_eig(l.as_ref())?;
        let lambda_max = vals.last().copied().unwrap_or(0.0);
        let l_norm = vals.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        let ag = abs(&sc.g_full);
        let dg_tilde = abs(&sc.dr_inv.adjoint().to_owned())
            * &ag
            * abs(&sc.dl_inv)
            * faer::Scale(g_form * kappa_d);
        let eye = RMat::identity(p_rows, p_rows);
        let e_scaled = dg_error(
            &abs(&N),
            &dN,
            &eye,
            None,
            &abs(&sc.g_tilde),
            Some(&dg_tilde),
        );
        let tau_scaled = e_scaled.norm_l2() + gamma(k) * l_norm;
        // unscaled
        let xm = &sc.xl * &M;
        let gm = &sc.g_full * &M;
        let j = c64::new(0.0, 1.0);
        let raw =
            M.adjoint() * &xm + CMat::from_fn(k, k, |a, b| j * (gm[(a, b)] - gm[(b, a)].conj()));
        let p = CMat::from_fn(k, k, |a, b| (raw[(a, b)] + raw[(b, a)].conj()) * 0.5);
        let adl_t = abs(&sc.dl.adjoint().to_owned());
        let dxl = &adl_t * &adl * faer::Scale(g_form);
        let e_unscaled = dg_error(&abs(&M), &dM, &abs(&sc.xl), Some(&dxl), &ag, None);
        let adr = abs(&sc.dr);
        let dxr = abs(&sc.dr.adjoint().to_owned()) * &adr * faer::Scale(g_form);
        Ok(PointCheck {
            lambda_max,
            tau_scaled,
            beta_rel: gamma(k) * kappa_d,
            tau_fixed: e_unscaled.norm_l2() + gamma(k) * p.norm_l2(),
            tau_per_beta2: dxr.norm_l2() + gamma(k) * sc.xr.norm_l2(),
            p,
            xr: sc.xr.clone(),
        })
    }
}

/// C T⁻¹ B + D (D alone without T: at ω = ∞) with the entrywise bound of
/// [`super::rounding`] on its error; `forming` bounds the errors of C, B, D themselves.
fn response(
    t: Option<&CMat>,
    c: &CMat,
    b: &CMat,
    d: &CMat,
    forming: Option<(&RMat, &RMat, &RMat)>,
) -> (CMat, RMat) {
    let (p, m) = (d.nrows(), d.ncols());
    let n = c.ncols();
    let form_d = forming.map(|f| f.2.clone());
    let Some(t) = t.filter(|_| n > 0) else {
        let v = d.clone();
        let mut e = abs(&v) * faer::Scale(gamma(1));
        if let Some(fd) = form_d {
            e += fd;
        }
        return (v, e);
    };
    let lu = t.partial_piv_lu();
    let x = lu.solve(b);
    let ct = c * lu.inverse();
    let value = c * &x + d;
    // P⁻¹|L||U|, P T = L U
    let lu_abs = lu.P().inverse() * (abs(&lu.L().to_owned()) * abs(&lu.U().to_owned()));
    let act = abs(&ct);
    let ax = abs(&x);
    let g = gamma(n.max(p).max(m));
    let mut e = (&act * &lu_abs * &ax + abs(c) * &ax + abs(&value)) * faer::Scale(g);
    if let Some((fc, fb, fd)) = forming {
        e += fc * &ax + &act * fb + fd;
    }
    (value, e)
}

/// NᴴN + j(G̃N − NᴴG̃ᴴ), Hermitian by construction (each entry from its mirror).
pub(super) fn dg_matrix(n: MatRef<'_, c64>, g_tilde: &CMat) -> CMat {
    let nn = n.adjoint() * n;
    let gn = g_tilde * n;
    let j = c64::new(0.0, 1.0);
    let k = nn.nrows();
    let raw = CMat::from_fn(k, k, |a, b| {
        nn[(a, b)] + j * (gn[(a, b)] - gn[(b, a)].conj())
    });
    CMat::from_fn(k, k, |a, b| (raw[(a, b)] + raw[(b, a)].conj()) * 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lu_factors_rebuild_t_through_the_inverse_permutation() {
        // the componentwise backward error is placed as P⁻¹|L||U|: check faer's convention
        let n = 6;
        let a = CMat::from_fn(n, n, |i, j| {
            c64::new(((i * 7 + j * 3) % 5) as f64 - 2.0, ((i + 2 * j) % 3) as f64)
        });
        let t = shifted(&a, 1.3);
        let lu = t.partial_piv_lu();
        let rebuilt = lu.P().inverse() * (lu.L() * lu.U());
        assert!((&rebuilt - &t).norm_l2() <= 1e-12 * t.norm_l2());
    }
}
