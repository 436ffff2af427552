//! What the right-half-plane (RHP) zeros and poles of a square tracked channel
//! G(s) (references r → tracked outputs y, scaled signals) imply for EVERY controller
//! that stabilizes the loop (Skogestad & Postlethwaite, Multivariable Feedback Control,
//! 2nd ed., ch. 5–6):
//!
//! - Interpolation: with y_zᴴ G(z) = 0 at an RHP zero z, every stable closed loop
//!   T(s) = G(s)·(…) from r to y has y_zᴴ T(z) = 0, so the response to a reference step
//!   obeys ∫₀^∞ e^{−zt} y_zᴴ y(t) dt = y_zᴴ T(z) r / z = 0.
//! - From it, for a step of output i alone (rᵢ = 1, the rest 0; real z and y_z):
//!   - if y_i rose at once to 1 and stayed there (∫ e^{−zt} y_i = 1/z), the other outputs
//!     must make up y_{z,i}/z, so their largest excursion m obeys
//!     m · Σ_{j≠i} |y_{z,j}| ≥ |y_{z,i}|: [`ZeroLimit::excursion_for_ideal_step`];
//!   - if instead the other outputs stayed at 0, y_i must undershoot: settled within
//!     ±ε of 1 from t_s on, its undershoot is at least (1 − ε)/(e^{z t_s} − 1)
//!     (Middleton 1991): [`ZeroLimit::undershoot_for_settling`].
//! - Peak sensitivity: with one RHP zero z and one RHP pole p whose output directions
//!   make the angle φ = arccos |y_zᴴ y_p|, every stabilizing controller has
//!   ‖S‖∞ ≥ √(sin²φ + (|z + p̄| / |z − p|)² cos²φ) (S&P Theorem 6.5; SISO: φ = 0).
//! - Bandwidth: a real RHP zero z keeps the sensitivity bandwidth below about z/2
//!   (S&P §5.6.4, for |S| ≤ 2 at all frequencies).
//!
//! These hold for the loop the channel stands for: where the controller also drives
//! inputs outside the channel, the zero of the square channel is not a zero of the whole
//! loop, and the bounds describe controllers that leave those inputs out of the tracking
//! path. [`outside_coupling`] measures how much the other inputs reach along y_z.

use super::{ModelError, PoleDirection, StateSpace, Zero};
use crate::linalg::c64;

/// The limits one RHP zero sets.
#[derive(Debug, Clone)]
pub struct ZeroLimit {
    pub zero: Zero,
    /// z/2 (rad/s) for a real zero: the sensitivity bandwidth a controller can reach
    pub bandwidth_limit_rad_s: f64,
    /// for each RHP pole of the channel: (pole, φ in degrees, the ‖S‖∞ bound)
    pub sensitivity: Vec<(c64, f64, f64)>,
}

impl ZeroLimit {
    /// The largest ‖S‖∞ bound over the channel's RHP poles (1 when it has none: the
    /// bound then says nothing).
    pub fn peak_sensitivity_bound(&self) -> f64 {
        self.sensitivity.iter().map(|s| s.2).fold(1.0, f64::max)
    }

    /// For an ideal step of output `i` (y_i = 1 from t = 0 on), the smallest largest
    /// excursion of the other outputs, in their scale units: |y_{z,i}| / Σ_{j≠i} |y_{z,j}|
    /// (∞ when no other output lies along y_z).
    pub fn excursion_for_ideal_step(&self, i: usize) -> f64 {
        let y = &self.zero.output_direction;
        let others: f64 = (0..y.len()).filter(|&j| j != i).map(|j| y[j].norm()).sum();
        y[i].norm() / others
    }

    /// For a step of output `i` with the other outputs held at 0, the smallest
    /// undershoot (fraction of the step) if y_i settles within ±`band` of 1 from
    /// `settling_time_s` on: (1 − band) / (e^{z t_s} − 1). Meaningful for a real zero.
    pub fn undershoot_for_settling(&self, settling_time_s: f64, band: f64) -> f64 {
        (1.0 - band) / (self.zero.re * settling_time_s).exp_m1()
    }
}

/// ‖S‖∞ ≥ √(sin²φ + (|z + p̄| / |z − p|)² cos²φ), φ the angle of the output directions:
/// returns (φ in degrees, the bound).
pub fn sensitivity_bound(z: &Zero, p: &PoleDirection) -> (f64, f64) {
    let (zv, pv) = (z.value(), p.value());
    let ratio = (zv + pv.conj()).norm() / (zv - pv).norm();
    let cos = match &p.output_direction {
        Some(yp) => z
            .output_direction
            .iter()
            .zip(yp)
            .map(|(a, b)| a.conj() * b)
            .sum::<c64>()
            .norm()
            .min(1.0),
        // a pole the tracked outputs do not see sets no limit through them
        None => 0.0,
    };
    let sin2 = 1.0 - cos * cos;
    (
        cos.acos().to_degrees(),
        (sin2 + ratio * ratio * cos * cos).sqrt(),
    )
}

/// The limits of every RHP zero of the square channel `g`.
pub fn rhp_limits(g: &StateSpace) -> Result<Vec<ZeroLimit>, ModelError> {
    // directions only for the RHP zeros: one on the axis may sit on a pole there (an
    // integrator cancelled by a zero at s = 0), where G has no value
    let zeros = g
        .transmission_zero_values()?
        .into_iter()
        .filter(|z| z.re > super::AXIS_TOLERANCE * z.norm().max(1.0))
        .map(|z| g.zero_at(z))
        .collect::<Result<Vec<_>, _>>()?;
    let poles: Vec<PoleDirection> = g
        .pole_directions()?
        .into_iter()
        .filter(|p| p.re > super::AXIS_TOLERANCE * p.value().norm().max(1.0))
        .collect();
    Ok(zeros
        .into_iter()
        .filter(|z| z.is_rhp())
        .map(|zero| {
            let sensitivity = poles
                .iter()
                .map(|p| {
                    let (phi, bound) = sensitivity_bound(&zero, p);
                    (p.value(), phi, bound)
                })
                .collect();
            ZeroLimit {
                bandwidth_limit_rad_s: zero.value().norm() / 2.0,
                sensitivity,
                zero,
            }
        })
        .collect())
}

/// |y_zᴴ G(z) e_j| / ‖G(z) e_j‖ for each input j of `whole` (the plant from every input
/// to the channel's outputs): 0 for the channel's own inputs (to round-off), and for an
/// input outside the channel how much of its effect lies along y_z, where it can break
/// the interpolation constraint if the controller drives it from the references.
pub fn outside_coupling(whole: &StateSpace, zero: &Zero) -> Result<Vec<f64>, ModelError> {
    let gz = whole.response_at(zero.value())?;
    Ok((0..gz.ncols())
        .map(|j| {
            let along: c64 = (0..gz.nrows())
                .map(|i| zero.output_direction[i].conj() * gz[(i, j)])
                .sum();
            let norm = (0..gz.nrows())
                .map(|i| gz[(i, j)].norm_sqr())
                .sum::<f64>()
                .sqrt();
            if norm > 0.0 {
                along.norm() / norm
            } else {
                0.0
            }
        })
        .collect())
}
