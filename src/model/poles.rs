//! Poles λ_i of A with natural frequency ω_n = |λ| (rad/s) and damping ζ = −Re λ / |λ|.
//! A pole with Re λ > 0 is unstable; one on the imaginary axis (within a tolerance) is
//! marginal. A pole at the origin is given ζ = 0 (it is marginal, like any pole on the axis).

use super::{ModelError, StateSpace};
use crate::linalg::{c64, eigenvalues_real};
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stability {
    Stable,
    Marginal,
    Unstable,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pole {
    pub re: f64,
    pub im: f64,
    pub omega_rad_s: f64,
    pub damping: f64,
    pub stability: Stability,
}

/// |Re λ| ≤ this × max(1, |λ|) counts as on the imaginary axis.
pub const MARGINAL_TOLERANCE: f64 = 1e-12;

impl Pole {
    pub fn new(value: c64) -> Self {
        let omega = value.norm();
        let damping = if omega > 0.0 { -value.re / omega } else { 0.0 };
        let stability = if value.re.abs() <= MARGINAL_TOLERANCE * omega.max(1.0) {
            Stability::Marginal
        } else if value.re > 0.0 {
            Stability::Unstable
        } else {
            Stability::Stable
        };
        Self {
            re: value.re,
            im: value.im,
            omega_rad_s: omega,
            damping,
            stability,
        }
    }
    pub fn value(&self) -> c64 {
        c64::new(self.re, self.im)
    }
}

impl StateSpace {
    /// Eigenvalues of A, in the order of increasing natural frequency (conjugate pairs
    /// with the positive imaginary part first).
    pub fn pole_values(&self) -> Result<Vec<c64>, ModelError> {
        let mut p = eigenvalues_real(self.a().as_ref())?;
        // exact conjugate symmetry and real poles exactly real, as they are for a real A
        for z in p.iter_mut() {
            if z.im.abs() <= 1e-14 * z.norm() {
                z.im = 0.0;
            }
        }
        p.sort_by(|a, b| {
            a.norm()
                .total_cmp(&b.norm())
                .then(b.im.total_cmp(&a.im))
                .then(a.re.total_cmp(&b.re))
        });
        Ok(p)
    }

    /// Poles with frequency, damping and stability.
    pub fn poles(&self) -> Result<Vec<Pole>, ModelError> {
        Ok(self.pole_values()?.into_iter().map(Pole::new).collect())
    }

    /// Number of poles with Re λ > 0 (marginal ones not counted).
    pub fn unstable_pole_count(&self) -> Result<usize, ModelError> {
        Ok(self
            .poles()?
            .iter()
            .filter(|p| p.stability == Stability::Unstable)
            .count())
    }
}
