//! clarabel's vectorisation of symmetric matrices and the real embedding of Hermitian
//! ones.
//!
//! `svec(S)` stacks the upper triangle of a real symmetric `m × m` matrix column by
//! column — (0,0), (0,1), (1,1), (0,2), … — with the off-diagonal entries scaled by √2,
//! so that `svec(X)·svec(Y) = ⟨X, Y⟩ = tr(XY)`. This is the slack layout of
//! clarabel's `PSDTriangleConeT(m)`.
//!
//! A complex Hermitian `H = A + jB` (A symmetric, B antisymmetric) is positive
//! semidefinite iff its real embedding
//!
//! E(H) = [A  −B; B  A]   (order 2n)
//!
//! is: for z = u + jv, z^H H z = [u; v]ᵀ E(H) [u; v], and E(H) has the eigenvalues of H,
//! each twice.

#![allow(non_snake_case)]

use faer::{c64, Mat, MatRef};

/// √2, the weight of an off-diagonal entry in `svec`.
pub const SQRT2: f64 = std::f64::consts::SQRT_2;

/// Length of `svec` of an `m × m` matrix: m(m + 1)/2.
pub const fn svec_len(m: usize) -> usize {
    m * (m + 1) / 2
}

/// Position of entry `(i, j)` (either order) in `svec` of a symmetric matrix.
pub const fn svec_index(i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    j * (j + 1) / 2 + i
}

/// `svec(S)` of a real square matrix, read from its upper triangle.
pub fn svec(S: MatRef<'_, f64>) -> Vec<f64> {
    let m = S.nrows();
    let mut v = vec![0.0; svec_len(m)];
    for j in 0..m {
        for i in 0..=j {
            v[svec_index(i, j)] = if i == j { S[(i, i)] } else { SQRT2 * S[(i, j)] };
        }
    }
    v
}

/// The symmetric `m × m` matrix whose `svec` is `v` (`v.len()` must be `svec_len(m)`).
pub fn smat(v: &[f64], m: usize) -> Mat<f64> {
    assert_eq!(
        v.len(),
        svec_len(m),
        "smat: svec of length {} for order {m}",
        v.len()
    );
    Mat::from_fn(m, m, |i, j| {
        let x = v[svec_index(i, j)];
        if i == j {
            x
        } else {
            x / SQRT2
        }
    })
}

/// The real embedding `E(H) = [Re H  −Im H; Im H  Re H]` of a complex square matrix.
pub fn embed(H: MatRef<'_, c64>) -> Mat<f64> {
    let n = H.nrows();
    Mat::from_fn(2 * n, 2 * n, |r, c| {
        let (i, j) = (r % n, c % n);
        let h = H[(i, j)];
        match (r < n, c < n) {
            (true, true) | (false, false) => h.re,
            (true, false) => -h.im,
            (false, true) => h.im,
        }
    })
}

/// The Hermitian `n × n` matrix whose embedding is `E` (reads the first block column).
pub fn unembed(E: MatRef<'_, f64>) -> Mat<c64> {
    let n = E.nrows() / 2;
    Mat::from_fn(n, n, |i, j| c64::new(E[(i, j)], E[(n + i, j)]))
}
