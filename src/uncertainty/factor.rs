//! Rank-minimal factorization J = L R of one Jacobian (seed Fig. 4): with the SVD
//! J = U Σ Vᵀ restricted to the nonzero singular values, the seed takes L = U and
//! R = Σ Vᵀ, so that δ J = L (δ I_k) R and the parameter enters as a repeated real
//! scalar of size k = rank J.
//!
//! The rank is decided in equilibrated coordinates, as [`crate::linalg::rank_equilibrated`]
//! does: zero rows and columns are dropped, rows and columns are scaled by a Ruiz
//! iteration, W = D_r J D_c = U Σ Vᵀ, and σ_i > RANK_TOLERANCE·σ_1 counts. Then
//! L = D_r⁻¹ U_k and R = Σ_k V_kᵀ D_c⁻¹ factor J itself. A relative threshold in the raw
//! coordinates would drop real directions of a Jacobian whose entries span many decades
//! (feet beside radians; see mach8-model.md), so the reconstruction error is reported both
//! in the raw and in the equilibrated coordinates (the latter weighs small entries like
//! large ones), and must be at round-off.

use crate::linalg::{LinalgError, RMat, RANK_TOLERANCE};
use faer::{Mat, MatRef};

/// J ≈ L R with L r×k, R k×c.
#[derive(Debug, Clone)]
pub struct LowRank {
    pub left: RMat,
    pub right: RMat,
    /// k
    pub rank: usize,
    /// ‖J − L R‖_F / ‖J‖_F (0 for J = 0)
    pub relative_error: f64,
    /// the same in the equilibrated coordinates, ‖D_r (J − L R) D_c‖_F / ‖D_r J D_c‖_F
    pub equilibrated_error: f64,
}

fn frob(m: MatRef<'_, f64>) -> f64 {
    let mut s = 0.0;
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            s += m[(i, j)] * m[(i, j)];
        }
    }
    s.sqrt()
}

/// Factors J = L R with the rank decided after equilibration.
pub fn factor_equilibrated(j: MatRef<'_, f64>) -> Result<LowRank, LinalgError> {
    let (nr, nc) = (j.nrows(), j.ncols());
    let rows: Vec<usize> = (0..nr)
        .filter(|&i| (0..nc).any(|c| j[(i, c)] != 0.0))
        .collect();
    let cols: Vec<usize> = (0..nc)
        .filter(|&c| (0..nr).any(|i| j[(i, c)] != 0.0))
        .collect();
    if rows.is_empty() || cols.is_empty() {
        return Ok(LowRank {
            left: Mat::zeros(nr, 0),
            right: Mat::zeros(0, nc),
            rank: 0,
            relative_error: 0.0,
            equilibrated_error: 0.0,
        });
    }
    let mut dr = vec![1.0; rows.len()];
    let mut dc = vec![1.0; cols.len()];
    let mut w: RMat = Mat::from_fn(rows.len(), cols.len(), |a, b| j[(rows[a], cols[b])]);
    // Ruiz iteration, as in linalg::rank_equilibrated
    for _ in 0..20 {
        for a in 0..w.nrows() {
            let s = (0..w.ncols())
                .map(|b| w[(a, b)].abs())
                .fold(0.0, f64::max)
                .sqrt();
            dr[a] /= s;
            for b in 0..w.ncols() {
                w[(a, b)] /= s;
            }
        }
        for b in 0..w.ncols() {
            let s = (0..w.nrows())
                .map(|a| w[(a, b)].abs())
                .fold(0.0, f64::max)
                .sqrt();
            dc[b] /= s;
            for a in 0..w.nrows() {
                w[(a, b)] /= s;
            }
        }
    }
    let svd = w.svd().map_err(|_| LinalgError::NoConvergence {
        what: "SVD",
        rows: w.nrows(),
        cols: w.ncols(),
    })?;
    let s = svd.S().column_vector();
    let k = (0..s.nrows())
        .filter(|&i| s[i] > RANK_TOLERANCE * s[0])
        .count();
    let mut left: RMat = Mat::zeros(nr, k);
    let mut right: RMat = Mat::zeros(k, nc);
    for l in 0..k {
        for (a, &i) in rows.iter().enumerate() {
            left[(i, l)] = svd.U()[(a, l)] / dr[a];
        }
        for (b, &c) in cols.iter().enumerate() {
            right[(l, c)] = s[l] * svd.V()[(b, l)] / dc[b];
        }
    }
    let recon = &left * &right;
    let diff = Mat::from_fn(nr, nc, |a, b| j[(a, b)] - recon[(a, b)]);
    let relative_error = frob(diff.as_ref()) / frob(j);
    let weq = Mat::from_fn(rows.len(), cols.len(), |a, b| {
        diff[(rows[a], cols[b])] * dr[a] * dc[b]
    });
    let equilibrated_error = frob(weq.as_ref()) / frob(w.as_ref());
    Ok(LowRank {
        left,
        right,
        rank: k,
        relative_error,
        equilibrated_error,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::rank_equilibrated;

    #[test]
    fn graded_rank_two_matrix_keeps_its_small_direction() {
        // column 0 ~ 1e-7 (an altitude column), column 1 ~ 1e4; rank 2
        let j = Mat::from_fn(4, 3, |i, c| match c {
            0 => 1e-7 * (i as f64 + 1.0),
            1 => 1e4 * ((i * i) as f64 - 1.5),
            _ => 0.0,
        });
        let f = factor_equilibrated(j.as_ref()).unwrap();
        assert_eq!(f.rank, 2);
        assert_eq!(f.rank, rank_equilibrated(j.as_ref()));
        assert!(f.relative_error < 1e-14, "{}", f.relative_error);
        assert!(f.equilibrated_error < 1e-14, "{}", f.equilibrated_error);
        // the small column itself is reproduced to its own relative precision
        let r = &f.left * &f.right;
        for i in 0..4 {
            assert!((r[(i, 0)] - j[(i, 0)]).abs() < 1e-14 * j[(i, 0)].abs());
        }
    }

    #[test]
    fn zero_matrix_has_empty_factors() {
        let f = factor_equilibrated(Mat::<f64>::zeros(3, 2).as_ref()).unwrap();
        assert_eq!((f.rank, f.left.ncols(), f.right.nrows()), (0, 0, 0));
    }
}
