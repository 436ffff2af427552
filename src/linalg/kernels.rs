//! Sequential dense kernels: σ̄(M) = max_i σ_i(M) alone, by SVD ([`sigma_max`], the figure
//! that is reported), or with unit singular vectors ([`sigma_max_vectors`], M v = σ̄ u,
//! through the top eigenpair of the smaller Gram matrix, where the vectors steer a search),
//! the eigen-decomposition of a Hermitian matrix and of a general complex one with
//! left and right eigenvectors (A x = λ x, yᴴ A = λ yᴴ), and eigenvalues alone.
//!
//! [`widest_simd!`] compiles a hot loop for the vector instructions of the CPU it runs on.
//!
//! Every call runs with `Par::Seq`: the sweep parallelises over frequencies with rayon, and
//! faer's own parallel paths could change round-off with the thread count, which would break
//! the promise that a sweep is identical whatever the pool size.

use faer::diag::Diag;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self, ComputeEigenvectors};
use faer::{c64, Mat, MatRef, Par, Spec};

use crate::linalg::CMat;

use super::{first_non_finite, LinalgError, SingularTriple};

fn no_convergence(what: &'static str, n: usize) -> LinalgError {
    LinalgError::NoConvergence {
        what,
        rows: n,
        cols: n,
    }
}

/// The error of a non-finite entry of `m`, if it holds one.
fn finite(m: MatRef<'_, c64>, what: &'static str) -> Result<(), LinalgError> {
    match first_non_finite(m) {
        Some((row, col)) => Err(LinalgError::NonFinite { what, row, col }),
        None => Ok(()),
    }
}

/// Eigen-decomposition of a Hermitian matrix (lower triangle read), ascending eigenvalues.
pub(crate) fn herm_eig(h: MatRef<'_, c64>) -> Result<(Vec<f64>, CMat), LinalgError> {
    let n = h.nrows();
    finite(h, "Hermitian eigen-decomposition")?;
    let mut s = Diag::<c64>::zeros(n);
    let mut u = Mat::<c64>::zeros(n, n);
    let par = Par::Seq;
    let mut mem = MemBuffer::new(evd::self_adjoint_evd_scratch::<c64>(
        n,
        ComputeEigenvectors::Yes,
        par,
        Spec::default(),
    ));
    evd::self_adjoint_evd(
        h,
        s.as_mut(),
        Some(u.as_mut()),
        par,
        MemStack::new(&mut mem),
        Spec::default(),
    )
    .map_err(|_| no_convergence("Hermitian eigen-decomposition", n))?;
    let vals = (0..n).map(|i| s.column_vector()[i].re).collect();
    Ok((vals, u))
}

/// The largest eigenvalue of a Hermitian matrix with a unit eigenvector.
pub(crate) fn herm_max(h: MatRef<'_, c64>) -> Result<(f64, Vec<c64>), LinalgError> {
    let n = h.nrows();
    let (vals, u) = herm_eig(h)?;
    Ok((vals[n - 1], (0..n).map(|i| u[(i, n - 1)]).collect()))
}

/// σ̄(M) with unit singular vectors, `M v = σ̄ u`. Computed from the top eigenpair of MᴴM
/// (or MMᴴ, whichever is smaller): σ̄² is then accurate to machine precision relative to
/// σ̄², which is all the bounds need, at a fraction of the cost of a full SVD. An empty M
/// has σ̄ = 0.
pub fn sigma_max_vectors(m: MatRef<'_, c64>) -> Result<SingularTriple, LinalgError> {
    let (r, c) = (m.nrows(), m.ncols());
    if r == 0 || c == 0 {
        return Ok(SingularTriple {
            sigma: 0.0,
            u: vec![c64::new(0.0, 0.0); r],
            v: vec![c64::new(0.0, 0.0); c],
        });
    }
    finite(m, "σ̄")?;
    if c <= r {
        let g = m.adjoint() * m;
        let (lam, v) = herm_max(g.as_ref())?;
        let mut u: Vec<c64> = (0..r)
            .map(|i| (0..c).map(|j| m[(i, j)] * v[j]).sum())
            .collect();
        let s = norm(&u);
        if s > 0.0 {
            u.iter_mut().for_each(|z| *z /= s);
        } else {
            u = unit(r);
        }
        let _ = lam;
        Ok(SingularTriple { sigma: s, u, v })
    } else {
        let g = m * m.adjoint();
        let (_, u) = herm_max(g.as_ref())?;
        let mut v: Vec<c64> = (0..c)
            .map(|j| (0..r).map(|i| m[(i, j)].conj() * u[i]).sum())
            .collect();
        let s = norm(&v);
        if s > 0.0 {
            v.iter_mut().for_each(|z| *z /= s);
        } else {
            v = unit(c);
        }
        Ok(SingularTriple { sigma: s, u, v })
    }
}

/// σ̄(M) alone, from the SVD (where the value itself is the reported figure). An empty M has
/// σ̄ = 0.
pub fn sigma_max(m: MatRef<'_, c64>) -> Result<f64, LinalgError> {
    let (r, c) = (m.nrows(), m.ncols());
    if r == 0 || c == 0 {
        return Ok(0.0);
    }
    finite(m, "σ̄")?;
    let k = r.min(c);
    let mut s = Diag::<c64>::zeros(k);
    let par = Par::Seq;
    let mut mem = MemBuffer::new(faer::linalg::svd::svd_scratch::<c64>(
        r,
        c,
        faer::linalg::svd::ComputeSvdVectors::No,
        faer::linalg::svd::ComputeSvdVectors::No,
        par,
        Spec::default(),
    ));
    faer::linalg::svd::svd(
        m,
        s.as_mut(),
        None,
        None,
        par,
        MemStack::new(&mut mem),
        Spec::default(),
    )
    .map_err(|_| no_convergence("SVD", r.max(c)))?;
    Ok((0..k).map(|i| s.column_vector()[i].re).fold(0.0, f64::max))
}

/// Eigenvalues with left and right eigenvectors: `A x_k = λ_k x_k`, `y_kᴴ A = λ_k y_kᴴ`.
pub(crate) struct EigLr {
    pub values: Vec<c64>,
    pub left: CMat,
    pub right: CMat,
}

pub(crate) fn eig_lr(a: MatRef<'_, c64>) -> Result<EigLr, LinalgError> {
    let n = a.nrows();
    finite(a, "eigen-decomposition")?;
    let mut s = Diag::<c64>::zeros(n);
    let mut ul = Mat::<c64>::zeros(n, n);
    let mut ur = Mat::<c64>::zeros(n, n);
    let par = Par::Seq;
    let mut mem = MemBuffer::new(evd::evd_scratch::<c64>(
        n,
        ComputeEigenvectors::Yes,
        ComputeEigenvectors::Yes,
        par,
        Spec::default(),
    ));
    evd::evd_cplx(
        a,
        s.as_mut(),
        Some(ul.as_mut()),
        Some(ur.as_mut()),
        par,
        MemStack::new(&mut mem),
        Spec::default(),
    )
    .map_err(|_| no_convergence("eigen-decomposition", n))?;
    Ok(EigLr {
        values: (0..n).map(|i| s.column_vector()[i]).collect(),
        left: ul,
        right: ur,
    })
}

/// Eigenvalues of a general complex matrix.
pub(crate) fn eigvals(a: MatRef<'_, c64>) -> Result<Vec<c64>, LinalgError> {
    let n = a.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    finite(a, "eigenvalues")?;
    let mut s = Diag::<c64>::zeros(n);
    let par = Par::Seq;
    let mut mem = MemBuffer::new(evd::evd_scratch::<c64>(
        n,
        ComputeEigenvectors::No,
        ComputeEigenvectors::No,
        par,
        Spec::default(),
    ));
    evd::evd_cplx(
        a,
        s.as_mut(),
        None,
        None,
        par,
        MemStack::new(&mut mem),
        Spec::default(),
    )
    .map_err(|_| no_convergence("eigenvalues", n))?;
    Ok((0..n).map(|i| s.column_vector()[i]).collect())
}

/// aᵀb of real vectors.
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub(crate) fn norm(v: &[c64]) -> f64 {
    v.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt()
}

pub(crate) fn unit(n: usize) -> Vec<c64> {
    let mut u = vec![c64::new(0.0, 0.0); n];
    if n > 0 {
        u[0] = c64::new(1.0, 0.0);
    }
    u
}

/// `y = M x`.
pub(crate) fn matvec(m: MatRef<'_, c64>, x: &[c64]) -> Vec<c64> {
    let mut y = vec![c64::new(0.0, 0.0); m.nrows()];
    for (j, &xj) in x.iter().enumerate() {
        if xj == c64::new(0.0, 0.0) {
            continue;
        }
        let col = m.col(j);
        for (i, yi) in y.iter_mut().enumerate() {
            *yi += col[i] * xj;
        }
    }
    y
}

/// `y = Mᴴ x`.
pub(crate) fn matvec_adj(m: MatRef<'_, c64>, x: &[c64]) -> Vec<c64> {
    (0..m.ncols())
        .map(|j| {
            let col = m.col(j);
            (0..m.nrows()).map(|i| col[i].conj() * x[i]).sum()
        })
        .collect()
}

/// `widest_simd!(fn name(args) -> R => imp)` defines `name`, which calls `imp` (a function
/// marked `#[inline(always)]`) compiled for AVX-512F or AVX2 where this CPU has them,
/// chosen at run time: the build targets baseline x86-64 (SSE2, two doubles per
/// instruction). Every version runs the same code, and Rust never fuses a product and a
/// sum into one rounding on its own, so results are bit-identical on every CPU.
macro_rules! widest_simd {
    ($(#[$attr:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? => $imp:path) => {
        $(#[$attr])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f")]
                unsafe fn avx512($($arg: $ty),*) $(-> $ret)? {
                    $imp($($arg),*)
                }
                #[target_feature(enable = "avx2")]
                unsafe fn avx2($($arg: $ty),*) $(-> $ret)? {
                    $imp($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: this CPU has AVX-512F (checked just above).
                    return unsafe { avx512($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: this CPU has AVX2 (checked just above).
                    return unsafe { avx2($($arg),*) };
                }
            }
            $imp($($arg),*)
        }
    };
}
pub(crate) use widest_simd;
