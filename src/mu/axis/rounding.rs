//! Floating-point error bounds of the interval test, so that an interval true only to
//! round-off is not reported as proved. u is the unit round-off, c = [`SAFETY`] the
//! constant the first-order bounds leave out, γ = c·u·d for dimension d, |·| taken entry by
//! entry, κ_D = max_i κ₂(D_i) over the blocks of D. The bounds are componentwise: D is
//! block diagonal and often spans many orders of magnitude between blocks (a real block
//! whose D the optimizer drove towards 0), and a norm-wise bound would mix the scales of
//! different blocks and read errors far above the true ones.
//!
//! **The response.** For N = C T⁻¹ B + D, T = jωI − A, solved by a partial-pivoting LU
//! (PT = LU, componentwise backward error |ΔT| ≤ γ P⁻¹|L||U|, Higham Thm. 9.3), with C, B,
//! D formed within |ΔC|, |ΔB|, |ΔD| (the scaled realization D_L C, B D_R⁻¹, D_L D_M D_R⁻¹
//! within γ|D_L||C|, γ|B||D_R⁻¹|, γ|D_L||D_M||D_R⁻¹|; the unscaled one exactly),
//!
//! |N̂ − N| ≤ γ·|CT⁻¹|·P⁻¹|L||U|·|X| + γ|C||X| + |ΔC||X| + |CT⁻¹||ΔB| + |ΔD| + γ|N|,
//!
//! X = T⁻¹B (first order: the computed CT⁻¹ and X in place of the exact ones).
//!
//! **Negativity at a point**, checked in two coordinates, either of which proves it:
//!
//! - *Scaled*: L = NᴴN + j(G̃N − NᴴG̃ᴴ) with N = D_L M D_R⁻¹, G̃ = D_R⁻ᴴ G D_L⁻¹ (formed
//!   within γ·κ_D·|D_R⁻¹|ᴴ|G||D_L⁻¹|); the scalings prove β iff λ_max(L) < β². The
//!   congruence with the computed D_R⁻¹ moves the β² I term by a relative γ·κ_D.
//! - *Unscaled*: Φ_β = P − β² X_R with P = Mᴴ X_L M + j(GM − MᴴGᴴ) and X = DᴴD formed from
//!   the reported D within γ|D|ᴴ|D|.
//!
//! For Nᴴ W N + j(G N − Nᴴ Gᴴ) (W = I or X_L) the entrywise error is at most
//! E = γ(|N|ᴴ|W||N| + |G||N| + (|G||N|)ᵀ) + |ΔN|ᴴ|W||N| + |N|ᴴ|W||ΔN| + |G||ΔN| +
//! (|G||ΔN|)ᵀ + |ΔG||N| + (|ΔG||N|)ᵀ + |N|ᴴ|ΔW||N| (products, Higham Thm. 3.5), and by Weyl's
//! inequality the computed eigenvalues of the Hermitian matrix lie within ‖E‖_F plus the
//! eigensolver's backward error γ‖·‖₂ of the true ones. A point is proved only when the
//! computed λ_max plus this bound is below the level.
//!
//! **Crossings.** The Hamiltonian H of [`super::hamiltonian`] does not depend on the
//! coordinates (the scaled and unscaled ones are similar through diag(I, β²I)); it is
//! balanced by an exact similarity with powers of two (Parlett & Reinsch) before its
//! eigenvalues are computed. Its entries carry a relative error ε_F = c·u·(2n + κ_s(R) +
//! κ_D) from their forming (κ_s(R) the condition of R scaled to unit diagonal: van der
//! Sluis, the LU of R is accurate to that), and the QR algorithm adds a norm-wise backward
//! error ε_Q‖H‖, ε_Q = c·u·2n. A simple eigenvalue λ with right and left eigenvectors x, y
//! then moves by at most about
//!
//! r = ε_Q‖H‖·κ_λ + ε_F·|y|ᴴ|H||x| / |yᴴx|,  κ_λ = ‖x‖‖y‖/|yᴴx|
//!
//! (first order; Wilkinson, and its componentwise form). That is used where it is below a
//! quarter of the distance s to the nearest other eigenvalue; inside a closer cluster (a
//! crossing pair about to merge, where first order fails) the pair behaves as a 2×2 block
//! [λ ν; 0 λ+s] with ν ≈ κ_λ·s, whose eigenvalues a perturbation of norm e moves by at most
//! about s + 2√(e(ν + e)), e = (ε_Q + ε_F)‖H‖. An eigenvalue within its radius of the
//! imaginary axis is a crossing candidate, its frequency known to ± the radius, and the
//! interval ends that far before it.
//!
//! These are a-priori first-order bounds with a safety factor, not interval arithmetic;
//! a cluster of three or more eigenvalues merging on the axis (a perturbation of order
//! e^{1/3}) is outside them.

use faer::{c64, MatRef};

use crate::linalg::{CMat, RMat};

use super::AxisError;

/// The unit round-off u of f64.
pub const UNIT_ROUNDOFF: f64 = f64::EPSILON / 2.0;

/// c of the module doc: the constants of the LU, the products and the eigensolvers that
/// the first-order bounds leave out, with room to spare.
pub const SAFETY: f64 = 16.0;

/// A first-order eigenvalue radius is trusted only below this share of the distance to the
/// nearest other eigenvalue.
const FIRST_ORDER_SHARE: f64 = 0.25;

/// γ = c·u·d for dimension d.
pub(super) fn gamma(d: usize) -> f64 {
    SAFETY * UNIT_ROUNDOFF * d.max(1) as f64
}

/// κ₂(M) = σ_max/σ_min (∞ for a singular M, 1 for an empty one).
pub(super) fn condition_number(m: MatRef<'_, c64>) -> Result<f64, AxisError> {
    let s = crate::linalg::singular_values(m)?;
    let (Some(&hi), Some(&lo)) = (s.first(), s.last()) else {
        return Ok(1.0);
    };
    Ok(if lo > 0.0 { hi / lo } else { f64::INFINITY })
}

/// |M| entry by entry.
pub(super) fn abs(m: &CMat) -> RMat {
    RMat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)].norm())
}

/// The entrywise bound of the module doc on the error of W-weighted
/// NᴴWN + j(GN − NᴴGᴴ): `n`, `dn` = |ΔN| bound, `w` = |W|, `dw` = |ΔW| bound (None: W
/// exact), `g` = |G|, `dg` = |ΔG| bound (None: G exact).
pub(super) fn dg_error(
    n: &RMat,
    dn: &RMat,
    w: &RMat,
    dw: Option<&RMat>,
    g: &RMat,
    dg: Option<&RMat>,
) -> RMat {
    let k = n.ncols();
    let wn = w * n;
    let gn = g * n;
    let mut e = (n.transpose() * &wn + &gn + gn.transpose()) * faer::Scale(gamma(n.nrows().max(k)));
    let wdn = w * dn;
    let cross = n.transpose() * &wdn;
    let gdn = g * dn;
    e += &cross + cross.transpose() + &gdn + gdn.transpose();
    if let Some(dg) = dg {
        let dgn = dg * n;
        e += &dgn + dgn.transpose();
    }
    if let Some(dw) = dw {
        e += n.transpose() * (dw * n);
    }
    e
}

/// ε_F of the module doc.
pub(super) fn hamiltonian_forming_error(n_states: usize, kappa_r: f64, kappa_d: f64) -> f64 {
    SAFETY * UNIT_ROUNDOFF * (2.0 * n_states as f64 + kappa_r + kappa_d)
}

/// ε_Q of the module doc.
pub(super) fn eigensolver_error(n_states: usize) -> f64 {
    gamma(2 * n_states)
}

/// One computed eigenvalue of H with what its radius needs.
pub(super) struct EigenvalueData {
    /// κ_λ = ‖x‖‖y‖/|yᴴx|.
    pub kappa: f64,
    /// |y|ᴴ|H||x| / |yᴴx|.
    pub componentwise: f64,
    /// Distance to the nearest other eigenvalue.
    pub separation: f64,
}

/// The radius within which the true eigenvalue lies, and whether first order failed (a
/// cluster), for forming error `eps_f` and eigensolver error `eps_q` on H of norm `h_norm`.
pub(super) fn eigenvalue_radius(
    eps_f: f64,
    eps_q: f64,
    h_norm: f64,
    e: &EigenvalueData,
) -> (f64, bool) {
    let first = eps_q * h_norm * e.kappa + eps_f * e.componentwise;
    if first.is_finite() && first <= FIRST_ORDER_SHARE * e.separation {
        return (first, false);
    }
    let pert = (eps_f + eps_q) * h_norm;
    let nu = e.kappa * e.separation;
    let jordan = if nu.is_finite() {
        e.separation + 2.0 * (pert * (nu + pert)).sqrt()
    } else {
        e.separation + (eps_f + eps_q).sqrt() * h_norm
    };
    (jordan, true)
}
