//! Frequency response G(jω) = C (jωI − A)⁻¹ B + D at many frequencies.
//!
//! A is reduced once to upper Hessenberg form A = Q H Qᵀ (O(n³)); then
//! G(jω) = (C Q) (jωI − H)⁻¹ (Qᵀ B) + D, and each frequency costs one Hessenberg LU
//! (O(n²)) plus the triangular solves (O(n² m)). A frequency on, or numerically on, a
//! pole of A is an error, not inf/NaN.

#![allow(non_snake_case)]

use super::{ModelError, StateSpace};
use crate::linalg::{c64, CMat, RMat};
use faer::Mat;
use rayon::prelude::*;

/// G(jω) on a frequency grid: `values[k]` is the p×m matrix at `omega_rad_s[k]`.
#[derive(Debug, Clone)]
pub struct FrequencyResponse {
    pub omega_rad_s: Vec<f64>,
    pub values: Vec<CMat>,
}

/// A model prepared for repeated frequency-response evaluation.
#[derive(Debug, Clone)]
pub struct FrequencyResponder {
    H: Vec<Vec<f64>>,  // row-major upper Hessenberg
    Bt: Vec<Vec<f64>>, // Qᵀ B, row-major n×m
    Ct: RMat,          // C Q, p×n
    D: RMat,
    poles: Vec<c64>,
    /// relative distance to a pole below which G(jω) is declared undefined
    pole_tolerance: f64,
}

/// Relative distance |jω − λ| / max(1, |λ|) below which a frequency is taken to lie on a pole.
pub const DEFAULT_POLE_TOLERANCE: f64 = 1e-10;

impl FrequencyResponder {
    pub fn new(sys: &StateSpace) -> Result<Self, ModelError> {
        let n = sys.n_states();
        let a = nalgebra::DMatrix::from_fn(n, n, |i, j| sys.a()[(i, j)]);
        let (q, h) = nalgebra::linalg::Hessenberg::new(a).unpack();
        let H = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| if i > j + 1 { 0.0 } else { h[(i, j)] })
                    .collect()
            })
            .collect();
        let m = sys.n_inputs();
        let Bt = (0..n)
            .map(|i| {
                (0..m)
                    .map(|j| (0..n).map(|k| q[(k, i)] * sys.b()[(k, j)]).sum())
                    .collect()
            })
            .collect();
        let p = sys.n_outputs();
        let Ct = Mat::from_fn(p, n, |i, j| {
            (0..n).map(|k| sys.c()[(i, k)] * q[(k, j)]).sum()
        });
        Ok(Self {
            H,
            Bt,
            Ct,
            D: sys.d().clone(),
            poles: sys.pole_values()?,
            pole_tolerance: DEFAULT_POLE_TOLERANCE,
        })
    }

    /// Sets the relative pole-distance tolerance (default [`DEFAULT_POLE_TOLERANCE`]).
    pub fn with_pole_tolerance(mut self, tol: f64) -> Self {
        self.pole_tolerance = tol;
        self
    }

    fn check_off_pole(&self, omega_rad_s: f64) -> Result<(), ModelError> {
        if !omega_rad_s.is_finite() {
            return Err(ModelError::BadFrequency { omega_rad_s });
        }
        let s = c64::new(0.0, omega_rad_s);
        for &p in &self.poles {
            if (s - p).norm() <= self.pole_tolerance * p.norm().max(1.0) {
                return Err(on_pole(omega_rad_s, p));
            }
        }
        Ok(())
    }

    /// (jωI − H)⁻¹ (Qᵀ B), n×m, by Hessenberg LU with partial pivoting.
    fn resolvent_b(&self, omega_rad_s: f64) -> Result<Vec<Vec<c64>>, ModelError> {
        let n = self.H.len();
        let s = c64::new(0.0, omega_rad_s);
        let mut M: Vec<Vec<c64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        let d = if i == j { s } else { c64::new(0.0, 0.0) };
                        d - self.H[i][j]
                    })
                    .collect()
            })
            .collect();
        let mut X: Vec<Vec<c64>> = self
            .Bt
            .iter()
            .map(|r| r.iter().map(|&x| c64::new(x, 0.0)).collect())
            .collect();
        let scale = M
            .iter()
            .flat_map(|r| r.iter())
            .map(|z| z.norm())
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        let tiny = scale * f64::EPSILON * (n as f64);
        for k in 0..n.saturating_sub(1) {
            if M[k + 1][k].norm() > M[k][k].norm() {
                M.swap(k, k + 1);
                X.swap(k, k + 1);
            }
            if M[k][k].norm() <= tiny {
                return Err(self.nearest_pole_error(omega_rad_s));
            }
            let l = M[k + 1][k] / M[k][k];
            if l != c64::new(0.0, 0.0) {
                let (top, bottom) = M.split_at_mut(k + 1);
                for j in k..n {
                    bottom[0][j] -= l * top[k][j];
                }
                let (xt, xb) = X.split_at_mut(k + 1);
                for (b, t) in xb[0].iter_mut().zip(xt[k].iter()) {
                    *b -= l * t;
                }
            }
        }
        for i in (0..n).rev() {
            let piv = M[i][i];
            if piv.norm() <= tiny {
                return Err(self.nearest_pole_error(omega_rad_s));
            }
            for j in 0..X[i].len() {
                let mut acc = X[i][j];
                for k in i + 1..n {
                    acc -= M[i][k] * X[k][j];
                }
                X[i][j] = acc / piv;
            }
        }
        Ok(X)
    }

    fn nearest_pole_error(&self, omega_rad_s: f64) -> ModelError {
        let s = c64::new(0.0, omega_rad_s);
        let p = self
            .poles
            .iter()
            .copied()
            .min_by(|a, b| (s - a).norm().total_cmp(&(s - b).norm()))
            .unwrap_or(s);
        on_pole(omega_rad_s, p)
    }

    /// G(jω) at one frequency.
    pub fn eval(&self, omega_rad_s: f64) -> Result<CMat, ModelError> {
        self.check_off_pole(omega_rad_s)?;
        let X = self.resolvent_b(omega_rad_s)?;
        let (p, n, m) = (self.Ct.nrows(), self.Ct.ncols(), self.D.ncols());
        Ok(Mat::from_fn(p, m, |i, j| {
            let mut acc = c64::new(self.D[(i, j)], 0.0);
            for (k, xk) in X.iter().enumerate().take(n) {
                acc += xk[j] * self.Ct[(i, k)];
            }
            acc
        }))
    }

    /// G(jω) on a grid, frequencies evaluated in parallel (results do not depend on threads).
    pub fn response(&self, omega_rad_s: &[f64]) -> Result<FrequencyResponse, ModelError> {
        let values = omega_rad_s
            .par_iter()
            .map(|&w| self.eval(w))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(FrequencyResponse {
            omega_rad_s: omega_rad_s.to_vec(),
            values,
        })
    }
}

fn on_pole(omega_rad_s: f64, p: c64) -> ModelError {
    ModelError::FrequencyOnPole {
        omega_rad_s,
        pole_re: p.re,
        pole_sign: if p.im < 0.0 { '-' } else { '+' },
        pole_im_abs: p.im.abs(),
    }
}

impl StateSpace {
    /// G(jω) on a frequency grid (one Hessenberg reduction, then O(n²) per frequency).
    pub fn freq_response(&self, omega_rad_s: &[f64]) -> Result<FrequencyResponse, ModelError> {
        FrequencyResponder::new(self)?.response(omega_rad_s)
    }
}

/// A logarithmically spaced grid of `points` frequencies from `lo` to `hi` rad/s.
pub fn log_grid(lo_rad_s: f64, hi_rad_s: f64, points: usize) -> Vec<f64> {
    match points {
        0 => Vec::new(),
        1 => vec![lo_rad_s],
        _ => {
            let (a, b) = (lo_rad_s.log10(), hi_rad_s.log10());
            (0..points)
                .map(|k| 10f64.powf(a + (b - a) * k as f64 / (points - 1) as f64))
                .collect()
        }
    }
}
