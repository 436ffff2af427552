//! Dense linear algebra helpers built on faer: the complex and real matrix types used
//! throughout, σ̄(M) = max_i σ_i(M) — [`sigma_max`] by SVD for the figure itself,
//! [`sigma_max_vectors`] with its singular vectors (M v = σ̄ u) from the smaller Gram
//! matrix's top eigenpair, and [`small::sigma_max_gram`] for the uncertainty sweeps' tiny
//! matrices (the same Gram route, its eigenvalue by closed forms and Jacobi) — the spectral
//! radius ρ(M) = max |λ_i(M)|, and [`Tolerance`], the absolute-plus-relative tolerance of
//! the settings that compare against a scale (most tolerances elsewhere are one `f64`).

use faer::{Mat, MatRef};
use thiserror::Error;

pub(crate) mod kernels;
pub use kernels::{sigma_max, sigma_max_vectors};
/// The BLAS/LAPACK subset clarabel's SDP cone calls, served by faer.
#[cfg(not(feature = "system-lapack"))]
pub mod lapack;
mod rank;
pub mod small;
pub use rank::{rank_equilibrated, RANK_TOLERANCE};

pub use faer::c64;

/// A dense complex matrix (column-major, faer).
pub type CMat = Mat<c64>;
/// A dense real matrix (column-major, faer).
pub type RMat = Mat<f64>;

/// Failure of a dense decomposition. faer reports only non-convergence.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum LinalgError {
    #[error("{what} did not converge on a {rows}×{cols} matrix")]
    NoConvergence {
        what: &'static str,
        rows: usize,
        cols: usize,
    },
    #[error("{what}: the matrix holds a non-finite entry at ({row}, {col})")]
    NonFinite {
        what: &'static str,
        row: usize,
        col: usize,
    },
}

/// Absolute plus relative tolerance: `|a − b| ≤ abs + rel·scale`, for the settings that
/// need both parts (a stopping rule of one kind is a plain `f64`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Tolerance {
    /// absolute part (default 1e-12)
    pub abs: f64,
    /// relative part, multiplied by the problem's scale (default 1e-9)
    pub rel: f64,
}

impl Default for Tolerance {
    fn default() -> Self {
        Self {
            abs: 1e-12,
            rel: 1e-9,
        }
    }
}

impl Tolerance {
    pub const fn new(abs: f64, rel: f64) -> Self {
        Self { abs, rel }
    }
    /// The admissible error for a quantity of magnitude `scale`.
    pub fn bound(&self, scale: f64) -> f64 {
        self.abs + self.rel * scale.abs()
    }
    /// Both parts ≥ 0 (not NaN): what every tolerance setting must be.
    pub fn is_nonnegative(&self) -> bool {
        self.abs >= 0.0 && self.rel >= 0.0
    }
    /// Whether `a` and `b` agree, with the relative part scaled by the larger of |a|, |b|.
    pub fn close(&self, a: f64, b: f64) -> bool {
        (a - b).abs() <= self.bound(a.abs().max(b.abs()))
    }
}

/// The largest singular value with its singular vectors: `M v = sigma u`, ‖u‖ = ‖v‖ = 1.
#[derive(Debug, Clone)]
pub struct SingularTriple {
    pub sigma: f64,
    pub u: Vec<c64>,
    pub v: Vec<c64>,
}

/// The first entry (row, column), column by column, of `m` that is NaN or ±∞.
pub fn first_non_finite(m: MatRef<'_, c64>) -> Option<(usize, usize)> {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            let z = m[(i, j)];
            if !(z.re.is_finite() && z.im.is_finite()) {
                return Some((i, j));
            }
        }
    }
    None
}

fn check_finite_c(m: MatRef<'_, c64>, what: &'static str) -> Result<(), LinalgError> {
    match first_non_finite(m) {
        Some((row, col)) => Err(LinalgError::NonFinite { what, row, col }),
        None => Ok(()),
    }
}

/// All singular values of M, in nonincreasing order.
pub fn singular_values(m: MatRef<'_, c64>) -> Result<Vec<f64>, LinalgError> {
    if m.nrows() == 0 || m.ncols() == 0 {
        return Ok(Vec::new());
    }
    check_finite_c(m, "singular values")?;
    let s = m
        .singular_values()
        .map_err(|_| LinalgError::NoConvergence {
            what: "singular values",
            rows: m.nrows(),
            cols: m.ncols(),
        })?;
    Ok(s)
}

/// Eigenvalues of a square complex matrix.
pub fn eigenvalues(m: MatRef<'_, c64>) -> Result<Vec<c64>, LinalgError> {
    if m.nrows() == 0 {
        return Ok(Vec::new());
    }
    check_finite_c(m, "eigenvalues")?;
    m.eigenvalues().map_err(|_| LinalgError::NoConvergence {
        what: "eigenvalues",
        rows: m.nrows(),
        cols: m.ncols(),
    })
}

/// Eigenvalues of a square real matrix (complex pairs included).
pub fn eigenvalues_real(m: MatRef<'_, f64>) -> Result<Vec<c64>, LinalgError> {
    if m.nrows() == 0 {
        return Ok(Vec::new());
    }
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            if !m[(i, j)].is_finite() {
                return Err(LinalgError::NonFinite {
                    what: "eigenvalues",
                    row: i,
                    col: j,
                });
            }
        }
    }
    m.eigenvalues().map_err(|_| LinalgError::NoConvergence {
        what: "eigenvalues",
        rows: m.nrows(),
        cols: m.ncols(),
    })
}

/// ρ(M) = max |λ_i(M)|.
pub fn spectral_radius(m: MatRef<'_, c64>) -> Result<f64, LinalgError> {
    Ok(eigenvalues(m)?
        .into_iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max))
}

/// A real matrix as a complex one.
pub fn to_complex(m: MatRef<'_, f64>) -> CMat {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| c64::new(m[(i, j)], 0.0))
}

/// A row-major nested Vec as a real matrix (caller guarantees rectangular rows).
pub fn from_rows(rows: &[Vec<f64>], ncols: usize) -> RMat {
    Mat::from_fn(rows.len(), ncols, |i, j| rows[i][j])
}

/// A real matrix as row-major nested Vecs (the JSON/report convention).
pub fn to_rows(m: MatRef<'_, f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

/// X = A⁻¹ B for a small real square A by Gaussian elimination with partial pivoting;
/// None if a pivot is zero or below 1e-14 of the largest entry of A (singular to working
/// precision), or if A is not square or B has the wrong number of rows.
pub fn solve_real(a: &RMat, b: &RMat) -> Option<RMat> {
    let n = a.nrows();
    if a.ncols() != n || b.nrows() != n {
        return None;
    }
    let nb = b.ncols();
    let mut lu = a.clone();
    let mut x = b.clone();
    let scale = (0..n)
        .flat_map(|j| (0..n).map(move |i| (i, j)))
        .map(|(i, j)| lu[(i, j)].abs())
        .fold(0.0, f64::max);
    for k in 0..n {
        let (p, pv) = (k..n)
            .map(|i| (i, lu[(i, k)].abs()))
            .fold((k, -1.0), |best, c| if c.1 > best.1 { c } else { best });
        if pv.is_nan() || pv <= 1e-14 * scale {
            return None;
        }
        if p != k {
            for j in 0..n {
                let t = lu[(k, j)];
                lu[(k, j)] = lu[(p, j)];
                lu[(p, j)] = t;
            }
            for j in 0..nb {
                let t = x[(k, j)];
                x[(k, j)] = x[(p, j)];
                x[(p, j)] = t;
            }
        }
        let piv = lu[(k, k)];
        for i in k + 1..n {
            let l = lu[(i, k)] / piv;
            if l != 0.0 {
                for j in k + 1..n {
                    lu[(i, j)] -= l * lu[(k, j)];
                }
                for j in 0..nb {
                    x[(i, j)] -= l * x[(k, j)];
                }
            }
        }
    }
    for k in (0..n).rev() {
        for j in 0..nb {
            let mut s = x[(k, j)];
            for i in k + 1..n {
                s -= lu[(k, i)] * x[(i, j)];
            }
            x[(k, j)] = s / lu[(k, k)];
        }
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigma_max_of_diagonal_is_largest_entry_with_unit_vectors() {
        let m = Mat::from_fn(3, 2, |i, j| {
            if i == j {
                c64::new([2.0, -5.0][i], 0.0)
            } else {
                c64::new(0.0, 0.0)
            }
        });
        assert!((sigma_max(m.as_ref()).unwrap() - 5.0).abs() < 1e-14);
        let t = sigma_max_vectors(m.as_ref()).unwrap();
        assert!((t.sigma - 5.0).abs() < 1e-14);
        // M v = σ u
        for i in 0..3 {
            let mv: c64 = (0..2).map(|j| m[(i, j)] * t.v[j]).sum();
            assert!((mv - t.u[i] * t.sigma).norm() < 1e-13);
        }
    }

    #[test]
    fn non_finite_is_an_error_not_nan() {
        let mut m = CMat::zeros(2, 2);
        m[(1, 0)] = c64::new(f64::NAN, 0.0);
        assert!(matches!(
            sigma_max(m.as_ref()),
            Err(LinalgError::NonFinite { row: 1, col: 0, .. })
        ));
        assert!(matches!(
            sigma_max_vectors(m.as_ref()),
            Err(LinalgError::NonFinite { row: 1, col: 0, .. })
        ));
    }

    #[test]
    fn spectral_radius_of_rotation_is_one() {
        let m = Mat::from_fn(2, 2, |i, j| c64::new([[0.0, -1.0], [1.0, 0.0]][i][j], 0.0));
        assert!((spectral_radius(m.as_ref()).unwrap() - 1.0).abs() < 1e-14);
    }
}
