//! Osborne balancing as a μ upper bound: μ(Q) ≤ σ̄(D_o Q D_o⁻¹) for the diagonal D_o,
//! constant on each block (d_i I), that equalises the Frobenius norms of the off-diagonal
//! parts of block row i and block column i of D_o Q D_o⁻¹, i.e. minimises ‖D Q D⁻¹‖_F over
//! such D. One cyclic sweep sets d_i⁴ = Σ_{j≠i} d_j² ‖Q_ji‖²_F / Σ_{j≠i} ‖Q_ij‖²_F / d_j²
//! for each i in turn; sweeps repeat until the largest |Δ ln d_i| is below the tolerance.
//! Cheap (O(K²) per sweep on the precomputed block norms) and a good start for the optimal
//! D bound.

use faer::{c64, MatRef};

use crate::linalg::Tolerance;

use super::scaling::Scalings;
use super::structure::BlockStructure;
use super::{MuError, MuSettings, SolveStatus, UpperBound, WarmStart};
use crate::linalg::kernels;

/// Settings of Osborne balancing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OsborneSettings {
    /// Maximum cyclic sweeps (default 100).
    pub max_sweeps: usize,
    /// Converged when every |Δ ln d_i| of a sweep is ≤ `tol.bound(1)` (default abs 1e-8,
    /// rel 0).
    pub tol: Tolerance,
    /// |ln d_i| is clamped to this (default 50): a block with no coupling would otherwise
    /// drift without limit.
    pub max_log_scale: f64,
}

impl Default for OsborneSettings {
    fn default() -> Self {
        Self {
            max_sweeps: 100,
            tol: Tolerance::new(1e-8, 0.0),
            max_log_scale: 50.0,
        }
    }
}

impl OsborneSettings {
    pub fn validate(&self) -> Result<(), MuError> {
        if self.max_sweeps == 0 {
            return Err(MuError::Settings {
                field: "osborne.max_sweeps",
                reason: "must be at least 1".into(),
            });
        }
        if !(self.max_log_scale.is_finite() && self.max_log_scale > 0.0) {
            return Err(MuError::Settings {
                field: "osborne.max_log_scale",
                reason: "must be finite and > 0".into(),
            });
        }
        if !self.tol.is_nonnegative() {
            return Err(MuError::Settings {
                field: "osborne.tol",
                reason: "abs and rel must be ≥ 0".into(),
            });
        }
        Ok(())
    }
}

/// Osborne balancing; returns σ̄(D_o Q D_o⁻¹) and D_o.
pub fn osborne(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &MuSettings,
    _warm: Option<&WarmStart>,
) -> Result<UpperBound, MuError> {
    s.validate_q(q)?;
    let st = &settings.osborne;
    let k = s.len();
    // squared Frobenius norms of the blocks
    let mut n2 = vec![0.0; k * k];
    for i in 0..k {
        for j in 0..k {
            if i == j {
                continue;
            }
            let mut acc = 0.0;
            for c in s.q_cols(j) {
                for r in s.q_rows(i) {
                    acc += q[(r, c)].norm_sqr();
                }
            }
            n2[i * k + j] = acc;
        }
    }
    let mut ld = vec![0.0f64; k];
    let mut converged = false;
    let mut sweeps = 0;
    let step_tol = st.tol.bound(1.0);
    while sweeps < st.max_sweeps {
        sweeps += 1;
        let mut change: f64 = 0.0;
        for i in 0..k {
            let (mut a, mut b) = (0.0, 0.0);
            for j in 0..k {
                if j != i {
                    a += n2[i * k + j] * (-2.0 * ld[j]).exp();
                    b += n2[j * k + i] * (2.0 * ld[j]).exp();
                }
            }
            if a > 0.0 && b > 0.0 {
                let new = (0.25 * (b.ln() - a.ln())).clamp(-st.max_log_scale, st.max_log_scale);
                change = change.max((new - ld[i]).abs());
                ld[i] = new;
            }
        }
        if change <= step_tol {
            converged = true;
            break;
        }
    }
    let last = ld[k - 1];
    let d: Vec<f64> = ld.iter().map(|l| (l - last).exp()).collect();
    let dsc = Scalings::from_diagonal(s, &d);
    let m = dsc.apply(q, s)?;
    Ok(UpperBound {
        center: None,
        bound: kernels::sigma_max(m.as_ref())?,
        d: dsc,
        g: None,
        iterations: sweeps,
        status: if converged {
            SolveStatus::Converged
        } else {
            SolveStatus::IterationLimit
        },
    })
}
