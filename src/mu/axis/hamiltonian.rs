//! The frequencies where fixed scalings stop proving β: the imaginary-axis eigenvalues of
//! a Hamiltonian matrix (see the derivation in [`super`]).
//!
//! In the scaled, normalised loop (N̂ = N/β = Ĉ(sI − A)⁻¹B̂ + D̂, Ĝ = G̃/β) with
//! R = D̂ᴴD̂ + j(ĜD̂ − D̂ᴴĜᴴ) − I, Ŝ = Ĉᴴ(D̂ − jĜᴴ) and Q̂ = ĈᴴĈ,
//!
//! H = [ A − B̂R⁻¹Ŝᴴ      −B̂R⁻¹B̂ᴴ
//!       −Q̂ + ŜR⁻¹Ŝᴴ     −Aᴴ + ŜR⁻¹B̂ᴴ ],
//!
//! and det Φ(jω) = 0 exactly where jω is an eigenvalue of H. Each computed eigenvalue
//! comes with the radius of [`super::rounding`]; those within it of the axis are the
//! crossing candidates.

#![allow(non_snake_case)]

use faer::c64;
use faer::linalg::solvers::DenseSolveCore;

use crate::linalg::{kernels, CMat};

use super::rounding::{
    abs, eigensolver_error, eigenvalue_radius, hamiltonian_forming_error, EigenvalueData, SAFETY,
    UNIT_ROUNDOFF,
};
use super::system::ScaledLoop;
use super::AxisError;

/// A frequency where Φ(ω) may be singular.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Im λ of the eigenvalue (may be negative: the axis test runs over all of ℝ).
    pub omega_rad_s: f64,
    /// The true crossing lies within this of `omega_rad_s`.
    pub radius_rad_s: f64,
    /// Its eigenvalue belongs to a cluster where first-order bounds fail (two crossings
    /// about to merge: the bound is nearly flat at β there).
    pub clustered: bool,
}

/// The crossings of one (scalings, β), with the figures of the round-off bound.
#[derive(Debug, Clone)]
pub struct CrossingSet {
    pub crossings: Vec<Crossing>,
    /// ‖H‖_F of the balanced H.
    pub h_norm: f64,
    /// κ₂(R) after scaling R to unit diagonal.
    pub kappa_r: f64,
    /// ε_F of [`super::rounding`] (the relative error of H's entries).
    pub eps_h: f64,
}

/// R is taken as singular to working precision once κ_s(R)·c·u·m exceeds this: R⁻¹, and
/// with it H, would carry fewer than about three correct digits.
const R_SINGULAR: f64 = 1e-3;

/// The crossing candidates of the scaled loop at level β, or None when R is singular to
/// working precision (Φ(∞) singular: β equals a bound of D_M with these scalings).
pub fn crossings(lp: &ScaledLoop<'_>, beta: f64) -> Result<Option<CrossingSet>, AxisError> {
    if !(beta.is_finite() && beta > 0.0) {
        return Err(AxisError::Level { beta });
    }
    let n = lp.system.n_states();
    let m = lp.D.ncols();
    let ib = c64::new(1.0 / beta, 0.0);
    let j = c64::new(0.0, 1.0);
    let Cn = &lp.C * faer::Scale(ib);
    let Dn = &lp.D * faer::Scale(ib);
    let Gn = &lp.scalings.g_tilde * faer::Scale(ib);
    // R = D̂ᴴD̂ + j(ĜD̂ − D̂ᴴĜᴴ) − I
    let mut R = super::system::dg_matrix(Dn.as_ref(), &Gn);
    for i in 0..m {
        R[(i, i)] -= c64::new(1.0, 0.0);
    }
    let kappa_r = scaled_condition(&R)?;
    let lost = kappa_r * SAFETY * UNIT_ROUNDOFF * (m as f64);
    if m > 0 && (lost.is_nan() || lost >= R_SINGULAR) {
        return Ok(None);
    }
    let eps_h = hamiltonian_forming_error(n, kappa_r, lp.scalings.kappa_d);
    let eps_q = eigensolver_error(n);
    if n == 0 {
        return Ok(Some(CrossingSet {
            crossings: Vec::new(),
            h_norm: 0.0,
            kappa_r,
            eps_h,
        }));
    }
    let Rinv = R.partial_piv_lu().inverse();
    // Ŝ = Ĉᴴ(D̂ − jĜᴴ)
    let DjG = CMat::from_fn(Dn.nrows(), m, |a, b| Dn[(a, b)] - j * Gn[(b, a)].conj());
    let S = Cn.adjoint() * &DjG;
    let RiS = &Rinv * S.adjoint();
    let RiB = &Rinv * lp.B.adjoint();
    let H11 = &lp.system.A - &lp.B * &RiS;
    let H12 = -(&lp.B * &RiB);
    let H21 = &S * &RiS - Cn.adjoint() * &Cn;
    let H22 = &S * &RiB - lp.system.A.adjoint();
    let H = CMat::from_fn(2 * n, 2 * n, |a, b| match (a < n, b < n) {
        (true, true) => H11[(a, b)],
        (true, false) => H12[(a, b - n)],
        (false, true) => H21[(a - n, b)],
        (false, false) => H22[(a - n, b - n)],
    });
    let H = balanced(H);
    let h_norm = H.norm_l2();
    if !h_norm.is_finite() {
        // β so small against M that H overflows: no test at this level
        return Ok(None);
    }
    let eig = kernels::eig_lr(H.as_ref())?;
    let vals = &eig.values;
    let h_abs = abs(&H);
    let mut out = Vec::new();
    for (k, &lam) in vals.iter().enumerate() {
        let x = eig.right.col(k);
        let y = eig.left.col(k);
        let yx: c64 = (0..2 * n).map(|i| y[i].conj() * x[i]).sum();
        let kappa = x.norm_l2() * y.norm_l2() / yx.norm();
        let xa: Vec<f64> = (0..2 * n).map(|i| x[i].norm()).collect();
        let hx: Vec<f64> = (0..2 * n)
            .map(|i| (0..2 * n).map(|l| h_abs[(i, l)] * xa[l]).sum())
            .collect();
        let componentwise = (0..2 * n).map(|i| y[i].norm() * hx[i]).sum::<f64>() / yx.norm();
        let separation = vals
            .iter()
            .enumerate()
            .filter(|&(l, _)| l != k)
            .map(|(_, &mu)| (mu - lam).norm())
            .fold(f64::INFINITY, f64::min);
        let data = EigenvalueData {
            kappa,
            componentwise,
            separation,
        };
        let (radius, clustered) = eigenvalue_radius(eps_h, eps_q, h_norm, &data);
        if lam.re.abs() <= radius {
            out.push(Crossing {
                omega_rad_s: lam.im,
                radius_rad_s: radius,
                clustered,
            });
        }
    }
    out.sort_by(|a, b| a.omega_rad_s.total_cmp(&b.omega_rad_s));
    Ok(Some(CrossingSet {
        crossings: out,
        h_norm,
        kappa_r,
        eps_h,
    }))
}

/// κ₂ of the Hermitian R after the symmetric scaling S R S, S = diag(|R_ii|^(−1/2)) (of R
/// itself where a diagonal entry is 0).
fn scaled_condition(r: &CMat) -> Result<f64, AxisError> {
    let m = r.nrows();
    let diag_ok = (0..m).all(|i| r[(i, i)].norm() > 0.0);
    let s: Vec<f64> = (0..m)
        .map(|i| {
            if diag_ok {
                r[(i, i)].norm().sqrt().recip()
            } else {
                1.0
            }
        })
        .collect();
    let rs = CMat::from_fn(m, m, |a, b| r[(a, b)] * (s[a] * s[b]));
    let (vals, _) = kernels::herm_eig(rs.as_ref())?;
    let hi = vals.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    let lo = vals.iter().fold(f64::INFINITY, |a, v| a.min(v.abs()));
    Ok(if m == 0 {
        1.0
    } else if lo > 0.0 {
        hi / lo
    } else {
        f64::INFINITY
    })
}

/// The radix of the balancing similarity: powers of two scale exactly.
const BALANCE_RADIX: f64 = 2.0;

/// A row and column pair is rescaled only if that shrinks their norms below this share.
const BALANCE_GAIN: f64 = 0.95;

/// S⁻¹ H S with S diagonal, of powers of two, making each row and column of the result
/// about equal in 1-norm off the diagonal (Parlett & Reinsch 1969, LAPACK's xGEBAL
/// without permutations). The eigenvalues are those of H exactly.
fn balanced(mut h: CMat) -> CMat {
    let n = h.nrows();
    let b2 = BALANCE_RADIX * BALANCE_RADIX;
    let mut changed = true;
    while changed {
        changed = false;
        for i in 0..n {
            let (mut c, mut r) = (0.0, 0.0);
            for j in (0..n).filter(|&j| j != i) {
                c += h[(j, i)].norm();
                r += h[(i, j)].norm();
            }
            if c == 0.0 || r == 0.0 || !(c + r).is_finite() {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut g = r / BALANCE_RADIX;
            while c < g {
                f *= BALANCE_RADIX;
                c *= b2;
            }
            g = r * BALANCE_RADIX;
            while c >= g {
                f /= BALANCE_RADIX;
                c /= b2;
            }
            if (c + r) / f < BALANCE_GAIN * s {
                changed = true;
                for j in 0..n {
                    h[(i, j)] *= 1.0 / f;
                    h[(j, i)] *= f;
                }
            }
        }
    }
    h
}
