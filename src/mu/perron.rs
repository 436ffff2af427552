//! The Perron upper bound (seed, after Eq. (8)): μ(Q) ≤ inf_D σ̄(DQD⁻¹) ≤ λ̄(|Q|), where
//! for a block structure |Q| is the K×K matrix A of block norms A_ij = σ̄(Q_ij) (entrywise
//! |Q| for 1×1 blocks) and λ̄ its Perron root. With right and left Perron vectors x, y of A
//! the scaling d_i = √(y_i / x_i) (constant on each block) gives
//! σ̄(DQD⁻¹) ≤ ‖DAD⁻¹‖₂ = λ̄(A) (Safonov).
//!
//! The Perron vectors come from shifted power iteration on A_ε = A + ε·max(A)·𝟙𝟙ᵀ, which is
//! positive, hence primitive even when A is reducible (zero blocks): no division by zero, and
//! since A_ε ≥ A entrywise the bound stays valid. The reported bound is the Schur-test value
//! √(α β) with α = maxᵢ (A_ε x)_i / x_i, β = maxᵢ (A_εᵀ y)_i / y_i: it bounds σ̄(DQD⁻¹) for
//! the x, y actually computed, converged or not, and tends to λ̄(A_ε) from above.

use faer::{c64, MatRef};

use crate::linalg::Tolerance;

use super::scaling::Scalings;
use super::structure::BlockStructure;
use super::{MuError, MuSettings, SolveStatus, UpperBound, WarmStart};
use crate::linalg::kernels;

/// Settings of the Perron bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerronSettings {
    /// Maximum power iterations (default 2000).
    pub max_iter: usize,
    /// Stop when the Collatz–Wielandt bracket max − min of (A_ε x)_i / x_i is within
    /// `tol.bound(max)` (default abs 0, rel 1e-10).
    pub tol: Tolerance,
    /// ε of A_ε = A + ε·max(A)·𝟙𝟙ᵀ (default 1e-12): the price of primitivity.
    pub fill: f64,
}

impl Default for PerronSettings {
    fn default() -> Self {
        Self {
            max_iter: 2000,
            tol: Tolerance::new(0.0, 1e-10),
            fill: 1e-12,
        }
    }
}

impl PerronSettings {
    pub fn validate(&self) -> Result<(), MuError> {
        if self.max_iter == 0 {
            return Err(MuError::Settings {
                field: "perron.max_iter",
                reason: "must be at least 1".into(),
            });
        }
        if !(self.fill.is_finite() && self.fill > 0.0 && self.fill < 1.0) {
            return Err(MuError::Settings {
                field: "perron.fill",
                reason: "must lie in (0, 1) so that A_ε is positive".into(),
            });
        }
        if !self.tol.is_nonnegative() {
            return Err(MuError::Settings {
                field: "perron.tol",
                reason: "abs and rel must be ≥ 0".into(),
            });
        }
        Ok(())
    }
}

/// The K×K matrix of block norms σ̄(Q_ij).
pub fn block_norms(q: MatRef<'_, c64>, s: &BlockStructure) -> Result<Vec<f64>, MuError> {
    let k = s.len();
    let mut a = vec![0.0; k * k];
    for i in 0..k {
        let rows = s.q_rows(i);
        for j in 0..k {
            let cols = s.q_cols(j);
            a[i * k + j] = if rows.len() == 1 && cols.len() == 1 {
                q[(rows.start, cols.start)].norm()
            } else {
                let sub = q
                    .subrows(rows.start, rows.len())
                    .subcols(cols.start, cols.len());
                kernels::sigma_max(sub)?
            };
        }
    }
    Ok(a)
}

struct PerronVectors {
    x: Vec<f64>,
    y: Vec<f64>,
    alpha: f64,
    beta: f64,
    iterations: usize,
    converged: bool,
}

/// Power iteration on A_ε (row-major k×k) and its transpose.
fn perron_vectors(a: &[f64], k: usize, st: &PerronSettings) -> PerronVectors {
    let amax = a.iter().fold(0.0f64, |m, v| m.max(*v));
    let fill = st.fill * amax;
    let ae = |i: usize, j: usize| a[i * k + j] + fill;
    // the shift makes a periodic pattern (e.g. [[0, a], [b, 0]]) converge
    let shift = amax;
    let mut x = vec![1.0; k];
    let mut y = vec![1.0; k];
    let (mut alpha, mut beta) = (f64::INFINITY, f64::INFINITY);
    let mut converged = false;
    let mut it = 0;
    let mut ax = vec![0.0; k];
    let mut ay = vec![0.0; k];
    while it < st.max_iter {
        it += 1;
        for i in 0..k {
            ax[i] = (0..k).map(|j| ae(i, j) * x[j]).sum();
            ay[i] = (0..k).map(|j| ae(j, i) * y[j]).sum();
        }
        let (mut lo_x, mut hi_x, mut lo_y, mut hi_y) =
            (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
        for i in 0..k {
            let rx = ax[i] / x[i];
            let ry = ay[i] / y[i];
            lo_x = lo_x.min(rx);
            hi_x = hi_x.max(rx);
            lo_y = lo_y.min(ry);
            hi_y = hi_y.max(ry);
        }
        alpha = hi_x;
        beta = hi_y;
        if hi_x - lo_x <= st.tol.bound(hi_x) && hi_y - lo_y <= st.tol.bound(hi_y) {
            converged = true;
            break;
        }
        let nx: f64 = (0..k).map(|i| ax[i] + shift * x[i]).fold(0.0, f64::max);
        let ny: f64 = (0..k).map(|i| ay[i] + shift * y[i]).fold(0.0, f64::max);
        for i in 0..k {
            x[i] = (ax[i] + shift * x[i]) / nx;
            y[i] = (ay[i] + shift * y[i]) / ny;
        }
    }
    PerronVectors {
        x,
        y,
        alpha,
        beta,
        iterations: it,
        converged,
    }
}

/// λ̄(|Q|) for the structure and the D with σ̄(DQD⁻¹) ≤ λ̄ (see the module doc).
pub fn perron(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &MuSettings,
    _warm: Option<&WarmStart>,
) -> Result<UpperBound, MuError> {
    s.validate_q(q)?;
    let st = &settings.perron;
    let k = s.len();
    let a = block_norms(q, s)?;
    if a.iter().all(|v| *v == 0.0) {
        return Ok(UpperBound {
            center: None,
            bound: 0.0,
            d: Scalings::identity(s),
            g: None,
            iterations: 0,
            status: SolveStatus::Converged,
        });
    }
    let pv = perron_vectors(&a, k, st);
    let d: Vec<f64> = (0..k).map(|i| (pv.y[i] / pv.x[i]).sqrt()).collect();
    Ok(UpperBound {
        center: None,
        bound: (pv.alpha * pv.beta).sqrt(),
        d: Scalings::from_diagonal(s, &d),
        g: None,
        iterations: pv.iterations,
        status: if pv.converged {
            SolveStatus::Converged
        } else {
            SolveStatus::IterationLimit
        },
    })
}
