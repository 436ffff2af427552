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
    n: usize,
    m: usize,
    H: Vec<f64>,  // row-major upper Hessenberg, n×n
    h_scale: f64, // max |H_ij|, for the singular-pivot test
    Bt: Vec<f64>, // Qᵀ B, row-major n×m
    Ct: RMat,     // C Q, p×n
    D: RMat,
    poles: Vec<c64>,
    /// relative distance to a pole below which G(jω) is declared undefined
    pole_tolerance: f64,
}

/// The scratch of [`FrequencyResponder::eval_into`]: the shifted Hessenberg matrix and
/// the right-hand side of its elimination, kept from one frequency to the next.
#[derive(Debug, Clone, Default)]
pub struct ResolventWork {
    m: Vec<c64>,
    x: Vec<c64>,
}

/// Relative distance |jω − λ| / max(1, |λ|) below which a frequency is taken to lie on a pole.
pub const DEFAULT_POLE_TOLERANCE: f64 = 1e-10;

impl FrequencyResponder {
    pub fn new(sys: &StateSpace) -> Result<Self, ModelError> {
        let n = sys.n_states();
        let a = nalgebra::DMatrix::from_fn(n, n, |i, j| sys.a()[(i, j)]);
        let (q, h) = nalgebra::linalg::Hessenberg::new(a).unpack();
        let H: Vec<f64> = (0..n * n)
            .map(|ij| {
                let (i, j) = (ij / n, ij % n);
                if i > j + 1 {
                    0.0
                } else {
                    h[(i, j)]
                }
            })
            .collect();
        let h_scale = H
            .iter()
            .fold(0.0f64, |a, x| a.max(x.abs()))
            .max(f64::MIN_POSITIVE);
        let m = sys.n_inputs();
        let Bt: Vec<f64> = (0..n * m)
            .map(|ij| {
                let (i, j) = (ij / m, ij % m);
                (0..n).map(|k| q[(k, i)] * sys.b()[(k, j)]).sum()
            })
            .collect();
        let p = sys.n_outputs();
        let Ct = Mat::from_fn(p, n, |i, j| {
            (0..n).map(|k| sys.c()[(i, k)] * q[(k, j)]).sum()
        });
        Ok(Self {
            n,
            m,
            H,
            h_scale,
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
        // squared moduli throughout: hypot made up about a quarter of the cost of `eval` (the
        // additive bounds call it 200 × 500 times per source)
        for &p in &self.poles {
            let near = self.pole_tolerance * p.norm_sqr().sqrt().max(1.0);
            if (s - p).norm_sqr() <= near * near {
                return Err(on_pole(omega_rad_s, p));
            }
        }
        Ok(())
    }

    /// (jωI − H)⁻¹ (Qᵀ B), row-major n×m, by Hessenberg LU with partial pivoting. Only
    /// adjacent rows are ever swapped, so the elimination costs O(n²) and the solve O(n² m).
    fn resolvent_b<'w>(
        &self,
        omega_rad_s: f64,
        work: &'w mut ResolventWork,
    ) -> Result<&'w [c64], ModelError> {
        let n = self.n;
        let m = self.m;
        let s = c64::new(0.0, omega_rad_s);
        let M = &mut work.m;
        M.clear();
        M.extend(self.H.iter().map(|&h| c64::new(-h, 0.0)));
        for i in 0..n {
            M[i * n + i] += s;
        }
        let X = &mut work.x;
        X.clear();
        X.extend(self.Bt.iter().map(|&x| c64::new(x, 0.0)));
        let tiny = (self.h_scale + omega_rad_s.abs()) * f64::EPSILON * (n as f64);
        for k in 0..n.saturating_sub(1) {
            let (r0, r1) = (k * n, (k + 1) * n);
            if M[r1 + k].norm_sqr() > M[r0 + k].norm_sqr() {
                for j in k..n {
                    M.swap(r0 + j, r1 + j);
                }
                for j in 0..m {
                    X.swap(k * m + j, (k + 1) * m + j);
                }
            }
            let piv = M[r0 + k];
            if piv.norm_sqr() <= tiny * tiny {
                return Err(self.nearest_pole_error(omega_rad_s));
            }
            let l = M[r1 + k] / piv;
            if l != c64::new(0.0, 0.0) {
                for j in k..n {
                    let t = M[r0 + j];
                    M[r1 + j] -= l * t;
                }
                for j in 0..m {
                    let t = X[k * m + j];
                    X[(k + 1) * m + j] -= l * t;
                }
            }
        }
        for i in (0..n).rev() {
            let piv = M[i * n + i];
            if piv.norm_sqr() <= tiny * tiny {
                return Err(self.nearest_pole_error(omega_rad_s));
            }
            for j in 0..m {
                let mut acc = X[i * m + j];
                for k in i + 1..n {
                    acc -= M[i * n + k] * X[k * m + j];
                }
                X[i * m + j] = acc / piv;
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
        let mut g = CMat::zeros(self.Ct.nrows(), self.m);
        self.eval_into(omega_rad_s, &mut ResolventWork::default(), &mut g)?;
        Ok(g)
    }

    /// [`Self::eval`] into `g` (resized to p×m), with the elimination's buffers in `work`:
    /// the same arithmetic without the three allocations per frequency, for the loops
    /// that evaluate thousands of sampled plants at every grid frequency.
    pub fn eval_into(
        &self,
        omega_rad_s: f64,
        work: &mut ResolventWork,
        g: &mut CMat,
    ) -> Result<(), ModelError> {
        self.check_off_pole(omega_rad_s)?;
        let X = self.resolvent_b(omega_rad_s, work)?;
        let (p, n, m) = (self.Ct.nrows(), self.n, self.m);
        g.resize_with(p, m, |_, _| c64::new(0.0, 0.0));
        for j in 0..m {
            for i in 0..p {
                let mut acc = c64::new(self.D[(i, j)], 0.0);
                for k in 0..n {
                    acc += X[k * m + j] * self.Ct[(i, k)];
                }
                g[(i, j)] = acc;
            }
        }
        Ok(())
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
