//! Numerical rank decided in equilibrated coordinates (see [`rank_equilibrated`]).

use super::RMat;
use faer::{Mat, MatRef};

/// Relative singular-value threshold of [`rank_equilibrated`] (after equilibration).
pub const RANK_TOLERANCE: f64 = 1e-10;

/// Numerical rank of a real matrix decided in equilibrated coordinates: zero rows and
/// columns are dropped, then rows and columns are scaled (Ruiz iteration) to unit
/// ∞-norm before the SVD, so that entries many decades apart (feet beside radians) are
/// weighed alike. Rank is invariant under such diagonal scaling in exact arithmetic;
/// σ_i > RANK_TOLERANCE·σ_1 counts.
pub fn rank_equilibrated(m: MatRef<'_, f64>) -> usize {
    let rows: Vec<usize> = (0..m.nrows())
        .filter(|&i| (0..m.ncols()).any(|j| m[(i, j)] != 0.0))
        .collect();
    let cols: Vec<usize> = (0..m.ncols())
        .filter(|&j| (0..m.nrows()).any(|i| m[(i, j)] != 0.0))
        .collect();
    if rows.is_empty() || cols.is_empty() {
        return 0;
    }
    let mut w: RMat = Mat::from_fn(rows.len(), cols.len(), |i, j| m[(rows[i], cols[j])]);
    for _ in 0..20 {
        for i in 0..w.nrows() {
            let s = (0..w.ncols())
                .map(|j| w[(i, j)].abs())
                .fold(0.0, f64::max)
                .sqrt();
            for j in 0..w.ncols() {
                w[(i, j)] /= s;
            }
        }
        for j in 0..w.ncols() {
            let s = (0..w.nrows())
                .map(|i| w[(i, j)].abs())
                .fold(0.0, f64::max)
                .sqrt();
            for i in 0..w.nrows() {
                w[(i, j)] /= s;
            }
        }
    }
    match w.singular_values() {
        Ok(s) => s.iter().filter(|&&x| x > RANK_TOLERANCE * s[0]).count(),
        Err(_) => rows.len().min(cols.len()),
    }
}
