//! Floating-point error bounds of the interval test, so that an interval true only to
//! round-off is not reported as proved. u is the unit round-off, k the size of Φ (M's
//! columns), n the number of states, c = [`SAFETY`] the constant the first-order bounds
//! leave out, κ_D = max_i κ₂(D_i) over the blocks of D (all matrices here are block
//! diagonal, so the round-off of applying D or D⁻¹ grows with the blocks' conditioning,
//! not with the spread between blocks), T = jωI − A.
//!
//! **Negativity at a point**, checked in two coordinates, either of which proves it:
//!
//! - *Scaled*: N = D_L M D_R⁻¹ from the realization (D_L C, B D_R⁻¹, D_L D_M D_R⁻¹) and
//!   L = NᴴN + j(G̃N − NᴴG̃ᴴ); the scalings prove β iff λ_max(L) < β². A partial-pivoting
//!   LU solve has a backward error c·u·n·‖T‖ (Higham Thm. 9.4), so
//!   ‖N̂ − N‖ ≤ c·u·(n‖ĈT⁻¹‖‖T‖‖X‖ + k·κ_D(‖Ĉ‖‖X‖ + ‖D̂‖)), X = T⁻¹B̂, and the computed
//!   L̂ has ‖L̂ − L‖ ≤ c·u·k·(‖N‖² + 2(1 + κ_D)‖G̃‖‖N‖ + ‖L̂‖) + 2(‖N‖ + ‖G̃‖)‖N̂ − N‖
//!   (products, Higham Thm. 3.5; G̃ formed through D⁻¹; Weyl for the eigenvalues of the
//!   Hermitian L̂). The congruence with the computed D_R⁻¹ moves the β² I term by a
//!   relative c·u·k·κ_D. Proved iff λ̂_max(L̂) + τ < β²(1 − c·u·k·κ_D).
//! - *Unscaled*: Φ_β = P − β²X_R with P = Mᴴ X_L M + j(GM − MᴴGᴴ), M from (A, B, C, D_M),
//!   ‖M̂ − M‖ ≤ c·u·(n‖CT⁻¹‖‖T‖‖X‖ + ‖C‖‖X‖ + ‖D_M‖), X = T⁻¹B, and
//!   ‖Φ̂ − Φ‖ ≤ c·u·k·(‖X_L‖‖M‖² + 2‖G‖‖M‖ + ‖P̂‖ + β²‖X_R‖) + 2(‖X_L‖‖M‖ + ‖G‖)‖M̂ − M‖
//!   (X = DᴴD formed from the reported D within c·u·k·‖X‖). Proved iff
//!   λ̂_max(Φ̂_β) + τ_β < 0.
//!
//! The scaled form is the better one where D balances M; the unscaled one where D is
//! ill conditioned (a real block whose D the optimizer drove towards 0: ‖G̃‖ large,
//! near its cap, while G itself is moderate).
//!
//! **Crossings.** The Hamiltonian H of [`super::hamiltonian`] does not depend on the
//! coordinates (the scaled and unscaled ones are similar through diag(I, β²I)); it is
//! balanced by an exact similarity with powers of two (Parlett & Reinsch) before its
//! eigenvalues are computed, and its entries carry a relative error
//! ε_H = c·u·(2n + κ_s(R) + κ_D) from their forming, κ_s(R) the condition of R after a
//! symmetric diagonal scaling to unit diagonal (van der Sluis: the LU of R is accurate to
//! that). A simple eigenvalue λ of the balanced H with right and left eigenvectors x, y
//! moves by at most about ε_H‖H‖·κ_λ, κ_λ = ‖x‖‖y‖/|yᴴx| (first order; Wilkinson). That
//! bound is used where it is below a quarter of the distance to the nearest other
//! eigenvalue; inside a closer cluster (a crossing pair about to merge, where first order
//! fails) the radius is the distance to its nearest neighbour plus √ε_H·‖H‖, the
//! perturbation of a double (Jordan) eigenvalue (or the first-order bound if larger). An
//! eigenvalue within its radius of the imaginary axis is a crossing candidate, its
//! frequency known to ± the radius, and the interval ends that far before it.
//!
//! These are a-priori first-order bounds with a safety factor, not interval arithmetic;
//! a cluster of three or more eigenvalues merging on the axis (a perturbation of order
//! ε^{1/3}) is outside them.

use faer::{c64, MatRef};

use super::AxisError;

/// The unit round-off u of f64.
pub const UNIT_ROUNDOFF: f64 = f64::EPSILON / 2.0;

/// c of the module doc: the dimension-independent constants of the LU, the products and
/// the eigensolvers that the first-order bounds leave out, with room to spare.
pub const SAFETY: f64 = 16.0;

/// A first-order eigenvalue radius is trusted only below this share of the distance to the
/// nearest other eigenvalue.
const FIRST_ORDER_SHARE: f64 = 0.25;

/// c·u.
fn cu() -> f64 {
    SAFETY * UNIT_ROUNDOFF
}

/// κ₂(M) = σ_max/σ_min (∞ for a singular M, 1 for an empty one).
pub(super) fn condition_number(m: MatRef<'_, c64>) -> Result<f64, AxisError> {
    let s = crate::linalg::singular_values(m)?;
    let (Some(&hi), Some(&lo)) = (s.first(), s.last()) else {
        return Ok(1.0);
    };
    Ok(if lo > 0.0 { hi / lo } else { f64::INFINITY })
}

/// The Frobenius norms of one solve M = C T⁻¹ B + D (in either coordinates).
pub(super) struct SolveNorms {
    pub n_states: usize,
    /// k
    pub k: usize,
    /// ‖C T⁻¹‖
    pub c_tinv: f64,
    /// ‖T‖
    pub t: f64,
    /// ‖T⁻¹ B‖
    pub x: f64,
    /// ‖C‖
    pub c: f64,
    /// ‖D‖
    pub d: f64,
}

impl SolveNorms {
    /// The bound on the error of the computed response; `kappa_d` multiplies the forming
    /// of the scaled realization (1 for the unscaled one).
    pub(super) fn response_error(&self, kappa_d: f64) -> f64 {
        cu() * (self.n_states as f64 * self.c_tinv * self.t * self.x
            + self.k as f64 * kappa_d * (self.c * self.x + self.d))
    }
}

/// τ of the scaled check: the bound on |λ̂_max(L̂) − λ_max(L)|.
pub(super) fn scaled_tau(
    k: usize,
    n_norm: f64,
    g_norm: f64,
    l_norm: f64,
    n_error: f64,
    kappa_d: f64,
) -> f64 {
    cu() * k as f64 * (n_norm * n_norm + 2.0 * (1.0 + kappa_d) * g_norm * n_norm + l_norm)
        + 2.0 * (n_norm + g_norm) * n_error
}

/// The relative error c·u·k·κ_D of the β² I term after the congruence.
pub(super) fn congruence_error(k: usize, kappa_d: f64) -> f64 {
    cu() * k as f64 * kappa_d
}

/// τ_β of the unscaled check as (part without β, coefficient of β²).
pub(super) fn unscaled_tau(
    k: usize,
    xl_norm: f64,
    m_norm: f64,
    g_norm: f64,
    p_norm: f64,
    m_error: f64,
    xr_norm: f64,
) -> (f64, f64) {
    let kf = k as f64;
    (
        cu() * kf * (2.0 * xl_norm * m_norm * m_norm + 2.0 * g_norm * m_norm + p_norm)
            + 2.0 * (xl_norm * m_norm + g_norm) * m_error,
        2.0 * cu() * kf * xr_norm,
    )
}

/// ε_H of the module doc.
pub(super) fn hamiltonian_error(n_states: usize, kappa_r: f64, kappa_d: f64) -> f64 {
    cu() * (2.0 * n_states as f64 + kappa_r + kappa_d)
}

/// The radius within which the true eigenvalue lies, and whether first order failed (a
/// cluster), for an eigenvalue of condition `kappa` at distance `separation` from the
/// nearest other one.
pub(super) fn eigenvalue_radius(
    eps_h: f64,
    h_norm: f64,
    kappa: f64,
    separation: f64,
) -> (f64, bool) {
    let first = eps_h * h_norm * kappa;
    if first.is_finite() && first <= FIRST_ORDER_SHARE * separation {
        return (first, false);
    }
    let jordan = separation + eps_h.sqrt() * h_norm;
    (
        if first.is_finite() {
            first.max(jordan)
        } else {
            jordan
        },
        true,
    )
}
