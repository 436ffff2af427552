//! The balanced disk of a loop as one more μ block beside the parameters' (MATLAB's
//! `wcdiskmargin`): the worst-case disk margin over the box is a μ problem.
//!
//! The disk of size α at a loop is the gain f = (1 + a e)/(1 − a e), a = α/2, |e| ≤ 1,
//! inserted where the loop is broken. With v the signal leaving the controller (a plant
//! input u_i, or a plant output y_j on its way to the controller) and v_f = f v the one
//! arriving, v_f (1 − a e) = (1 + a e) v, i.e.
//!
//!   v_f = v + w,  w = a e z,  z = v + v_f = 2 v + w.
//!
//! With the rest of the loop closed, v = −L v_f gives v_f = S w, v = −T w and
//! z = (S − T) w: the channel w → z is S − T, and a‖S − T‖∞ < 1 is the disk margin
//! α < 2/‖S − T‖∞ ([`crate::synthesis::requirement::disk_margin`]).
//!
//! On the LFT ẋ = A x + B u + U1 d, y = C x + D u + U2 d, z_Δ = V1ᵀ x + V2ᵀ u + D22 d the
//! channel is one more column of d and row of z:
//!
//! - at plant input i (u_i leaves the controller, u_i + w enters the plant):
//!   U1 ← [U1, B e_i], U2 ← [U2, D e_i], z_Δ gains V2ᵀ e_i w, and z = 2 u_i + w;
//! - at plant output j (y_j leaves the plant, y_j + w enters the controller):
//!   U2 ← [U2, e_j], and z = 2 y_j + w = 2 (C_j x + D_j u + U2_j d) + w.
//!
//! Closed by the controller ([`crate::uncertainty::q22_realization`]), with the columns
//! scaled by the parameters' ranges and a on the disk's, μ < 1 at every frequency (the
//! parameters' repeated real blocks and a complex scalar e) proves every exact plant of
//! the box stable with every gain and phase of the disk at that loop. With sup_ω μ ≤ m < 1
//! it proves more: the box scaled by 1/m ⊇ the box, with the disk of size α/m.

#![allow(non_snake_case)]

use crate::linalg::RMat;
use crate::problem::requirements::LoopPoint;
use crate::uncertainty::LftModel;
use faer::Mat;

/// `lft` with one disk channel per loop of `signals` (indices of the plant's inputs or
/// outputs, by `at`), after the parameters' channels.
pub fn with_disk_channels(lft: &LftModel, at: LoopPoint, signals: &[usize]) -> LftModel {
    let g = &lft.nominal;
    let (B, C, D) = (g.b(), g.c(), g.d());
    let (n, p) = (g.n_states(), g.n_outputs());
    let m = g.n_inputs();
    let k = lft.U1.ncols();
    let e = signals.len();
    let V2t = lft.V2.transpose();
    let mut out = lft.clone();
    let (U1, U2, V1, V2, D22): (RMat, RMat, RMat, RMat, RMat) = match at {
        LoopPoint::Inputs => (
            Mat::from_fn(n, k + e, |r, c| {
                if c < k {
                    lft.U1[(r, c)]
                } else {
                    B[(r, signals[c - k])]
                }
            }),
            Mat::from_fn(p, k + e, |r, c| {
                if c < k {
                    lft.U2[(r, c)]
                } else {
                    D[(r, signals[c - k])]
                }
            }),
            Mat::from_fn(n, k + e, |r, c| if c < k { lft.V1[(r, c)] } else { 0.0 }),
            Mat::from_fn(m, k + e, |r, c| {
                if c < k {
                    lft.V2[(r, c)]
                } else {
                    2.0 * f64::from(r == signals[c - k])
                }
            }),
            Mat::from_fn(k + e, k + e, |r, c| match (r < k, c < k) {
                (true, true) => lft.D22[(r, c)],
                (true, false) => V2t[(r, signals[c - k])],
                (false, true) => 0.0,
                (false, false) => f64::from(r == c),
            }),
        ),
        LoopPoint::Outputs => (
            Mat::from_fn(n, k + e, |r, c| if c < k { lft.U1[(r, c)] } else { 0.0 }),
            Mat::from_fn(p, k + e, |r, c| {
                if c < k {
                    lft.U2[(r, c)]
                } else {
                    f64::from(r == signals[c - k])
                }
            }),
            Mat::from_fn(n, k + e, |r, c| {
                if c < k {
                    lft.V1[(r, c)]
                } else {
                    2.0 * C[(signals[c - k], r)]
                }
            }),
            Mat::from_fn(m, k + e, |r, c| {
                if c < k {
                    lft.V2[(r, c)]
                } else {
                    2.0 * D[(signals[c - k], r)]
                }
            }),
            Mat::from_fn(k + e, k + e, |r, c| match (r < k, c < k) {
                (true, true) => lft.D22[(r, c)],
                (true, false) => 0.0,
                // z = 2 y_j + w = 2 (y_j + w) − w, and the LFT's y_j is y_j + w
                (false, true) => 2.0 * lft.U2[(signals[r - k], c)],
                (false, false) => {
                    2.0 * f64::from(signals[r - k] == signals[c - k]) - f64::from(r == c)
                }
            }),
        ),
    };
    out.U1 = U1;
    out.U2 = U2;
    out.V1 = V1;
    out.V2 = V2;
    out.D22 = D22;
    out
}
