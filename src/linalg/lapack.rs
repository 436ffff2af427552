//! Fortran-ABI BLAS/LAPACK shim served by faer.
//!
//! clarabel's SDP cone (`PSDTriangleConeT`) calls a handful of dense BLAS and
//! LAPACK routines through the `blas`/`lapack` crates, i.e. through `extern "C"`
//! declarations of the Fortran symbols (`dgemm_`, `dsyevr_`, ...). This crate
//! enables clarabel's `sdp` feature with *no* BLAS/LAPACK backend, and this
//! module defines those symbols itself, doing the numerical work with
//! [faer](https://docs.rs/faer). The crate therefore builds and links with no
//! system BLAS/LAPACK library and no download.
//!
//! The whole module is compiled only without the `system-lapack` feature.
//!
//! # Routines
//!
//! All arguments are passed by pointer (Fortran ABI, no hidden string-length
//! arguments, exactly as declared by `blas-sys` 0.7 / `lapack-sys` 0.14);
//! matrices are column-major with arbitrary leading dimensions, character
//! flags are case-insensitive.
//!
//! | symbol    | operation                                             | flags / notes |
//! |-----------|-------------------------------------------------------|---------------|
//! | `dgemm_`  | `C = alpha*op(A)*op(B) + beta*C`                      | `transa`, `transb` ∈ N/T/C |
//! | `dgemv_`  | `y = alpha*op(A)*x + beta*y`                          | `trans` ∈ N/T/C; `incx`, `incy` ≠ 0, negative allowed |
//! | `dsymv_`  | `y = alpha*A*x + beta*y`, `A` symmetric               | `uplo` ∈ U/L; negative increments allowed |
//! | `dsyrk_`  | `C = alpha*op(A)*op(A)ᵀ + beta*C` (one triangle)      | `uplo` ∈ U/L, `trans` ∈ N/T/C |
//! | `dsyr2k_` | `C = alpha*(op(A)op(B)ᵀ + op(B)op(A)ᵀ) + beta*C`      | `uplo` ∈ U/L, `trans` ∈ N/T/C |
//! | `dpotrf_` | Cholesky `A = LLᵀ` / `UᵀU`                            | `uplo` ∈ U/L; `info = k > 0` if the leading minor of order `k` is not positive definite |
//! | `dpotrs_` | solve `AX = B` with a `dpotrf_` factor                | `uplo` ∈ U/L |
//! | `dgesv_`  | LU with partial pivoting + solve                      | LAPACK `ipiv` (1-based row interchanges); `info = i > 0` if `U(i,i)` is exactly zero |
//! | `dsyevr_` | symmetric eigenvalues (ascending) and eigenvectors    | `jobz` ∈ N/V, `range` ∈ A/V/I, `uplo` ∈ U/L; `abstol` is ignored |
//! | `dgesdd_` | SVD                                                   | `jobz` ∈ A/S/O/N |
//! | `dgesvd_` | SVD                                                   | `jobu`, `jobvt` ∈ A/S/O/N (not both O) |
//!
//! BLAS semantics follow the reference implementation: `beta = 0` means the
//! output is not read (NaN/Inf in it do not propagate), `alpha = 0` means the
//! input matrices are not read, `dsyrk_`/`dsyr2k_`/`dsymv_` only touch the
//! `uplo` triangle, and the quick returns are the reference ones.
//!
//! LAPACK semantics: argument errors give `info = -i` (i = 1-based position of
//! the offending argument) and, like the reference `xerbla`, print a line to
//! stderr (BLAS routines have no `info`, so the message is their only error
//! report). Workspace queries (`lwork = -1`, `liwork = -1`) write the size into
//! `work[0]` / `iwork[0]` and return. The sizes reported and checked are the
//! documented LAPACK minima (`dsyevr`: `26n` / `10n`; `dgesdd`: the per-`jobz`
//! formulas; `dgesvd`: `max(3·min(m,n)+max(m,n), 5·min(m,n))`), so a caller
//! that sizes its workspace from these queries also works against a real
//! LAPACK. The workspace itself is not used: faer allocates its own scratch.
//!
//! # Not supported / differences from reference LAPACK
//!
//! - Single precision (`sgemm_`, `ssyevr_`, ...) is not served: clarabel
//!   references the `s*` symbols only from its `f32` instantiations, which the
//!   linker's section garbage collection drops unless an `f32` solver is
//!   actually built (a `DefaultSolver::<f32>` would fail to link with
//!   undefined `sgemm_`, `ssyevr_`, `spotrf_`, ...). Complex routines are not
//!   served either.
//!
//! Of the routines above, clarabel 0.11's `f64` solver reaches `dgemm_`,
//! `dsyrk_`, `dsyr2k_` (every PSD cone), `dpotrf_`, `dsyevr_` (`jobz = 'N'`,
//! `range = 'A'`, `uplo = 'U'`), `dgesdd_` (`jobz = 'S'`, square) for cones
//! of order ≥ 4, and `dpotrs_` (chordal dual completion). `dgesvd_` is linked
//! but only used by an SVD algorithm no setting selects; `dgemv_`, `dsymv_`
//! and `dgesv_` are declared by clarabel but not referenced by its solver.
//! - `dsyevr_` ignores `abstol` (faer always computes to full precision) and
//!   reports `isuppz` as the actual first/last nonzero row of each computed
//!   eigenvector (LAPACK typically reports `1..n` after back-transformation).
//! - Non-finite input (NaN or ±Inf in the referenced part of `A`) is not
//!   handed to faer's iterations: `dsyevr_` returns NaN for every selected
//!   eigenvalue and eigenvector (`m` = number selected, none for
//!   `range = 'V'`) with `info = 0`, i.e. the NaN propagates as it would
//!   through the reference code; `dgesdd_` returns `info = -4` (as LAPACK
//!   ≥ 3.7 does) and `dgesvd_` `info = 1` ("no convergence"), leaving the
//!   outputs untouched.
//! - `A` is never destroyed: on exit it holds its input, except where LAPACK
//!   defines its contents (factors for `dpotrf_`/`dgesv_`, the `'O'` singular
//!   vectors for `dgesdd_`/`dgesvd_`). When `dpotrf_` fails (`info > 0`) `A`
//!   is left unchanged rather than partially factored. When `dgesv_` finds an
//!   exactly singular `U`, the part of the factor beyond the zero pivot may
//!   hold Inf/NaN (LAPACK keeps it finite); `B` is not touched then, as in
//!   LAPACK.
//! - A panic inside faer (which would be a bug) is caught at the FFI
//!   boundary: LAPACK routines then return
//!   [`INFO_INTERNAL_ERROR`](crate::linalg::lapack::INFO_INTERNAL_ERROR), BLAS
//!   routines fill their output with NaN. Nothing unwinds into the caller.
//! - Large problems use faer's global parallelism (rayon); small ones run
//!   sequentially. If faer's global parallelism has been disabled, large
//!   problems hit faer's documented panic and take the path above.

#![allow(non_snake_case)]
#![allow(clippy::too_many_arguments)]
#![allow(clippy::missing_safety_doc)]

use std::os::raw::{c_char, c_int};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr::NonNull;

use faer::diag::Diag;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::triangular::BlockStructure;
use faer::linalg::svd::ComputeSvdVectors;
use faer::{Accum, Mat, MatMut, MatRef, Par};

/// `info` returned by a LAPACK routine of this module when faer panicked
/// internally (a bug); no LAPACK routine uses this value itself.
pub const INFO_INTERNAL_ERROR: c_int = -9999;

// ---------------------------------------------------------------------------
// helpers
// ---------------------------------------------------------------------------

/// Upper-cased character flag.
#[inline]
unsafe fn flag(c: *const c_char) -> u8 {
    (*c as u8).to_ascii_uppercase()
}

/// `max(1, n)` for leading-dimension checks.
#[inline]
fn max1(n: c_int) -> c_int {
    n.max(1)
}

/// Column-major view of an `m × n` matrix at `p` with leading dimension `ld`.
#[inline]
unsafe fn mref<'a>(p: *const f64, m: usize, n: usize, ld: usize) -> MatRef<'a, f64> {
    let p = if m == 0 || n == 0 {
        NonNull::<f64>::dangling().as_ptr()
    } else {
        p as *mut f64
    };
    MatRef::from_raw_parts(p, m, n, 1, ld as isize)
}

/// Mutable column-major view of an `m × n` matrix at `p`, leading dimension `ld`.
#[inline]
unsafe fn mmut<'a>(p: *mut f64, m: usize, n: usize, ld: usize) -> MatMut<'a, f64> {
    let p = if m == 0 || n == 0 {
        NonNull::<f64>::dangling().as_ptr()
    } else {
        p
    };
    MatMut::from_raw_parts_mut(p, m, n, 1, ld as isize)
}

/// Sequential for small problems, faer's global parallelism for large ones.
#[inline]
fn par_for(flops: f64) -> Par {
    if flops < 4.0e6 {
        Par::Seq
    } else {
        faer::get_global_parallelism()
    }
}

/// Reference-BLAS style error line (what `xerbla` prints).
fn xerbla(name: &str, arg: c_int) {
    eprintln!(" ** On entry to {name} parameter number {arg} had an illegal value");
}

/// Run a LAPACK body, catching panics, and store its `info`.
unsafe fn lapack_call(name: &str, info: *mut c_int, body: impl FnOnce() -> c_int) {
    let v = match catch_unwind(AssertUnwindSafe(body)) {
        Ok(v) => v,
        Err(_) => {
            eprintln!(" ** {name}: internal panic in the faer-backed LAPACK shim");
            INFO_INTERNAL_ERROR
        }
    };
    if v < 0 && v != INFO_INTERNAL_ERROR {
        xerbla(name, -v);
    }
    if !info.is_null() {
        *info = v;
    }
}

/// Run a BLAS body (returns `Err(k)` for an illegal argument `k`), catching
/// panics; on panic `poison` fills the output with NaN.
fn blas_call(name: &str, body: impl FnOnce() -> Result<(), c_int>, poison: impl FnOnce()) {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => {}
        Ok(Err(k)) => xerbla(name, k),
        Err(_) => {
            eprintln!(" ** {name}: internal panic in the faer-backed BLAS shim");
            let _ = catch_unwind(AssertUnwindSafe(poison));
        }
    }
}

/// Fill an `m × n` column-major block with NaN (panic fallback).
unsafe fn poison_mat(p: *mut f64, m: c_int, n: c_int, ld: c_int) {
    if m <= 0 || n <= 0 || ld < m || p.is_null() {
        return;
    }
    for j in 0..n as usize {
        for i in 0..m as usize {
            *p.add(i + j * ld as usize) = f64::NAN;
        }
    }
}

/// Fill a strided vector with NaN (panic fallback).
unsafe fn poison_vec(p: *mut f64, len: c_int, inc: c_int) {
    if len <= 0 || inc == 0 || p.is_null() {
        return;
    }
    for i in 0..len as usize {
        *p.offset(vidx(i, len as usize, inc)) = f64::NAN;
    }
}

/// Offset of logical element `i` of a BLAS vector of length `len` with
/// increment `inc` (negative increments start from the far end).
#[inline]
fn vidx(i: usize, len: usize, inc: c_int) -> isize {
    if inc > 0 {
        (i as isize) * inc as isize
    } else {
        ((len - 1 - i) as isize) * (-(inc as isize))
    }
}

/// `C = beta*C` on the whole `m × n` block; `beta = 0` writes zeros without
/// reading `C`.
unsafe fn scale_rect(c: *mut f64, m: usize, n: usize, ldc: usize, beta: f64) {
    if beta == 1.0 {
        return;
    }
    for j in 0..n {
        let col = c.add(j * ldc);
        for i in 0..m {
            let p = col.add(i);
            *p = if beta == 0.0 { 0.0 } else { beta * *p };
        }
    }
}

/// `C = beta*C` on one triangle (diagonal included) of an `n × n` block.
unsafe fn scale_tri(c: *mut f64, n: usize, ldc: usize, upper: bool, beta: f64) {
    if beta == 1.0 {
        return;
    }
    for j in 0..n {
        let col = c.add(j * ldc);
        let (lo, hi) = if upper { (0, j + 1) } else { (j, n) };
        for i in lo..hi {
            let p = col.add(i);
            *p = if beta == 0.0 { 0.0 } else { beta * *p };
        }
    }
}

/// `true` if every entry of the `uplo` triangle (or all of `a` if `tri` is
/// `None`) is finite.
fn all_finite(a: MatRef<'_, f64>, tri: Option<bool>) -> bool {
    let (m, n) = (a.nrows(), a.ncols());
    for j in 0..n {
        let (lo, hi) = match tri {
            None => (0, m),
            Some(true) => (0, (j + 1).min(m)),
            Some(false) => (j.min(m), m),
        };
        for i in lo..hi {
            if !a[(i, j)].is_finite() {
                return false;
            }
        }
    }
    true
}

/// Parse a BLAS `trans` flag: `Some(false)` for N, `Some(true)` for T/C.
#[inline]
unsafe fn parse_trans(c: *const c_char) -> Option<bool> {
    match flag(c) {
        b'N' => Some(false),
        b'T' | b'C' => Some(true),
        _ => None,
    }
}

/// Parse an `uplo` flag: `Some(true)` for U, `Some(false)` for L.
#[inline]
unsafe fn parse_uplo(c: *const c_char) -> Option<bool> {
    match flag(c) {
        b'U' => Some(true),
        b'L' => Some(false),
        _ => None,
    }
}

// ---------------------------------------------------------------------------
// BLAS level 3: dgemm, dsyrk, dsyr2k
// ---------------------------------------------------------------------------

/// `C = alpha*op(A)*op(B) + beta*C` (reference BLAS `DGEMM`).
#[no_mangle]
pub unsafe extern "C" fn dgemm_(
    transa: *const c_char,
    transb: *const c_char,
    m: *const c_int,
    n: *const c_int,
    k: *const c_int,
    alpha: *const f64,
    a: *const f64,
    lda: *const c_int,
    b: *const f64,
    ldb: *const c_int,
    beta: *const f64,
    c: *mut f64,
    ldc: *const c_int,
) {
    blas_call(
        "DGEMM ",
        || {
            let ta = parse_trans(transa).ok_or(1)?;
            let tb = parse_trans(transb).ok_or(2)?;
            let (m, n, k) = (*m, *n, *k);
            let (lda, ldb, ldc) = (*lda, *ldb, *ldc);
            let nrowa = if ta { k } else { m };
            let nrowb = if tb { n } else { k };
            if m < 0 {
                return Err(3);
            }
            if n < 0 {
                return Err(4);
            }
            if k < 0 {
                return Err(5);
            }
            if lda < max1(nrowa) {
                return Err(8);
            }
            if ldb < max1(nrowb) {
                return Err(10);
            }
            if ldc < max1(m) {
                return Err(13);
            }
            let (alpha, beta) = (*alpha, *beta);
            if m == 0 || n == 0 || ((alpha == 0.0 || k == 0) && beta == 1.0) {
                return Ok(());
            }
            let (m, n, k) = (m as usize, n as usize, k as usize);
            scale_rect(c, m, n, ldc as usize, beta);
            if alpha == 0.0 || k == 0 {
                return Ok(());
            }
            let A = if ta {
                mref(a, k, m, lda as usize).transpose()
            } else {
                mref(a, m, k, lda as usize)
            };
            let B = if tb {
                mref(b, n, k, ldb as usize).transpose()
            } else {
                mref(b, k, n, ldb as usize)
            };
            let C = mmut(c, m, n, ldc as usize);
            let par = par_for(2.0 * m as f64 * n as f64 * k as f64);
            faer::linalg::matmul::matmul(C, Accum::Add, A, B, alpha, par);
            Ok(())
        },
        || poison_mat(c, *m, *n, *ldc),
    );
}

/// Shared body of `dsyrk_` / `dsyr2k_`: `C_tri = alpha*(L*Rᵀ [+ R*Lᵀ]) + beta*C_tri`.
unsafe fn syrk_like(
    upper: bool,
    trans: bool,
    n: usize,
    k: usize,
    alpha: f64,
    a: *const f64,
    lda: usize,
    b: Option<(*const f64, usize)>,
    beta: f64,
    c: *mut f64,
    ldc: usize,
) {
    scale_tri(c, n, ldc, upper, beta);
    if alpha == 0.0 || k == 0 {
        return;
    }
    // op(X) is n × k: X itself (N) or Xᵀ with X stored k × n (T).
    let op = |p: *const f64, ld: usize| -> MatRef<'_, f64> {
        if trans {
            mref(p, k, n, ld).transpose()
        } else {
            mref(p, n, k, ld)
        }
    };
    let A = op(a, lda);
    let structure = if upper {
        BlockStructure::TriangularUpper
    } else {
        BlockStructure::TriangularLower
    };
    let mut C = mmut(c, n, n, ldc);
    let nterms = if b.is_some() { 2.0 } else { 1.0 };
    let par = par_for(nterms * n as f64 * n as f64 * k as f64);
    use faer::linalg::matmul::triangular::matmul as trmm;
    let rect = BlockStructure::Rectangular;
    match b {
        None => trmm(
            C.as_mut(),
            structure,
            Accum::Add,
            A,
            rect,
            A.transpose(),
            rect,
            alpha,
            par,
        ),
        Some((bp, ldb)) => {
            let B = op(bp, ldb);
            trmm(
                C.as_mut(),
                structure,
                Accum::Add,
                A,
                rect,
                B.transpose(),
                rect,
                alpha,
                par,
            );
            trmm(
                C.as_mut(),
                structure,
                Accum::Add,
                B,
                rect,
                A.transpose(),
                rect,
                alpha,
                par,
            );
        }
    }
}

/// `C = alpha*op(A)*op(A)ᵀ + beta*C` on the `uplo` triangle (reference `DSYRK`).
#[no_mangle]
pub unsafe extern "C" fn dsyrk_(
    uplo: *const c_char,
    trans: *const c_char,
    n: *const c_int,
    k: *const c_int,
    alpha: *const f64,
    a: *const f64,
    lda: *const c_int,
    beta: *const f64,
    c: *mut f64,
    ldc: *const c_int,
) {
    blas_call(
        "DSYRK ",
        || {
            let upper = parse_uplo(uplo).ok_or(1)?;
            let tr = parse_trans(trans).ok_or(2)?;
            let (n, k, lda, ldc) = (*n, *k, *lda, *ldc);
            let nrowa = if tr { k } else { n };
            if n < 0 {
                return Err(3);
            }
            if k < 0 {
                return Err(4);
            }
            if lda < max1(nrowa) {
                return Err(7);
            }
            if ldc < max1(n) {
                return Err(10);
            }
            let (alpha, beta) = (*alpha, *beta);
            if n == 0 || ((alpha == 0.0 || k == 0) && beta == 1.0) {
                return Ok(());
            }
            #[rustfmt::skip]
            syrk_like(upper, tr, n as usize, k as usize, alpha, a, lda as usize, None, beta, c, ldc as usize);
            Ok(())
        },
        || poison_mat(c, *n, *n, *ldc),
    );
}

/// `C = alpha*(op(A)op(B)ᵀ + op(B)op(A)ᵀ) + beta*C` on the `uplo` triangle
/// (reference `DSYR2K`).
#[no_mangle]
pub unsafe extern "C" fn dsyr2k_(
    uplo: *const c_char,
    trans: *const c_char,
    n: *const c_int,
    k: *const c_int,
    alpha: *const f64,
    a: *const f64,
    lda: *const c_int,
    b: *const f64,
    ldb: *const c_int,
    beta: *const f64,
    c: *mut f64,
    ldc: *const c_int,
) {
    blas_call(
        "DSYR2K",
        || {
            let upper = parse_uplo(uplo).ok_or(1)?;
            let tr = parse_trans(trans).ok_or(2)?;
            let (n, k, lda, ldb, ldc) = (*n, *k, *lda, *ldb, *ldc);
            let nrowa = if tr { k } else { n };
            if n < 0 {
                return Err(3);
            }
            if k < 0 {
                return Err(4);
            }
            if lda < max1(nrowa) {
                return Err(7);
            }
            if ldb < max1(nrowa) {
                return Err(9);
            }
            if ldc < max1(n) {
                return Err(12);
            }
            let (alpha, beta) = (*alpha, *beta);
            if n == 0 || ((alpha == 0.0 || k == 0) && beta == 1.0) {
                return Ok(());
            }
            #[rustfmt::skip]
            syrk_like(upper, tr, n as usize, k as usize, alpha, a, lda as usize, Some((b, ldb as usize)), beta, c, ldc as usize);
            Ok(())
        },
        || poison_mat(c, *n, *n, *ldc),
    );
}

// ---------------------------------------------------------------------------
// BLAS level 2: dgemv, dsymv
// ---------------------------------------------------------------------------

/// `y = beta*y` on a strided vector; `beta = 0` writes zeros without reading.
unsafe fn scale_vec(y: *mut f64, len: usize, inc: c_int, beta: f64) {
    if beta == 1.0 {
        return;
    }
    for i in 0..len {
        let p = y.offset(vidx(i, len, inc));
        *p = if beta == 0.0 { 0.0 } else { beta * *p };
    }
}

/// `y = alpha*op(A)*x + beta*y` (reference `DGEMV`).
#[no_mangle]
pub unsafe extern "C" fn dgemv_(
    trans: *const c_char,
    m: *const c_int,
    n: *const c_int,
    alpha: *const f64,
    a: *const f64,
    lda: *const c_int,
    x: *const f64,
    incx: *const c_int,
    beta: *const f64,
    y: *mut f64,
    incy: *const c_int,
) {
    blas_call(
        "DGEMV ",
        || {
            let tr = parse_trans(trans).ok_or(1)?;
            let (m, n, lda, incx, incy) = (*m, *n, *lda, *incx, *incy);
            if m < 0 {
                return Err(2);
            }
            if n < 0 {
                return Err(3);
            }
            if lda < max1(m) {
                return Err(6);
            }
            if incx == 0 {
                return Err(8);
            }
            if incy == 0 {
                return Err(11);
            }
            let (alpha, beta) = (*alpha, *beta);
            if m == 0 || n == 0 || (alpha == 0.0 && beta == 1.0) {
                return Ok(());
            }
            let (m, n, lda) = (m as usize, n as usize, lda as usize);
            let (lenx, leny) = if tr { (m, n) } else { (n, m) };
            scale_vec(y, leny, incy, beta);
            if alpha == 0.0 {
                return Ok(());
            }
            let xi = |i: usize| *x.offset(vidx(i, lenx, incx));
            let yp = |i: usize| y.offset(vidx(i, leny, incy));
            if !tr {
                for j in 0..n {
                    let t = alpha * xi(j);
                    let col = a.add(j * lda);
                    for i in 0..m {
                        *yp(i) += t * *col.add(i);
                    }
                }
            } else {
                for j in 0..n {
                    let col = a.add(j * lda);
                    let mut s = 0.0;
                    for i in 0..m {
                        s += *col.add(i) * xi(i);
                    }
                    *yp(j) += alpha * s;
                }
            }
            Ok(())
        },
        || {
            let len = if parse_trans(trans) == Some(true) {
                *n
            } else {
                *m
            };
            poison_vec(y, len, *incy)
        },
    );
}

/// `y = alpha*A*x + beta*y` with `A` symmetric, stored in the `uplo` triangle
/// (reference `DSYMV`).
#[no_mangle]
pub unsafe extern "C" fn dsymv_(
    uplo: *const c_char,
    n: *const c_int,
    alpha: *const f64,
    a: *const f64,
    lda: *const c_int,
    x: *const f64,
    incx: *const c_int,
    beta: *const f64,
    y: *mut f64,
    incy: *const c_int,
) {
    blas_call(
        "DSYMV ",
        || {
            let upper = parse_uplo(uplo).ok_or(1)?;
            let (n, lda, incx, incy) = (*n, *lda, *incx, *incy);
            if n < 0 {
                return Err(2);
            }
            if lda < max1(n) {
                return Err(5);
            }
            if incx == 0 {
                return Err(7);
            }
            if incy == 0 {
                return Err(10);
            }
            let (alpha, beta) = (*alpha, *beta);
            if n == 0 || (alpha == 0.0 && beta == 1.0) {
                return Ok(());
            }
            let (n, lda) = (n as usize, lda as usize);
            scale_vec(y, n, incy, beta);
            if alpha == 0.0 {
                return Ok(());
            }
            let xi = |i: usize| *x.offset(vidx(i, n, incx));
            let yp = |i: usize| y.offset(vidx(i, n, incy));
            let aij = |i: usize, j: usize| *a.add(i + j * lda);
            for j in 0..n {
                let t1 = alpha * xi(j);
                let mut t2 = 0.0;
                let range = if upper { 0..j } else { j + 1..n };
                for i in range {
                    let v = aij(i, j);
                    *yp(i) += t1 * v;
                    t2 += v * xi(i);
                }
                *yp(j) += t1 * aij(j, j) + alpha * t2;
            }
            Ok(())
        },
        || poison_vec(y, *n, *incy),
    );
}

// ---------------------------------------------------------------------------
// LAPACK: dpotrf, dpotrs, dgesv
// ---------------------------------------------------------------------------

/// Cholesky factorisation (LAPACK `DPOTRF`): `A = UᵀU` (`uplo = 'U'`) or
/// `A = LLᵀ` (`'L'`); only the `uplo` triangle is read and written.
#[no_mangle]
pub unsafe extern "C" fn dpotrf_(
    uplo: *const c_char,
    n: *const c_int,
    a: *mut f64,
    lda: *const c_int,
    info: *mut c_int,
) {
    lapack_call("DPOTRF", info, || {
        let Some(upper) = parse_uplo(uplo) else {
            return -1;
        };
        let (n, lda) = (*n, *lda);
        if n < 0 {
            return -2;
        }
        if lda < max1(n) {
            return -4;
        }
        if n == 0 {
            return 0;
        }
        let (n, lda) = (n as usize, lda as usize);
        let mut A = mmut(a, n, n, lda);
        // Work on a private lower-triangular copy so the other triangle of
        // the caller's matrix is never touched.
        let mut L = Mat::<f64>::zeros(n, n);
        for j in 0..n {
            for i in j..n {
                L[(i, j)] = if upper { A[(j, i)] } else { A[(i, j)] };
            }
        }
        let par = par_for(n as f64 * n as f64 * n as f64 / 3.0);
        use faer::linalg::cholesky::llt::factor as llt;
        let mut buf = MemBuffer::new(llt::cholesky_in_place_scratch::<f64>(
            n,
            par,
            Default::default(),
        ));
        let res = llt::cholesky_in_place(
            L.as_mut(),
            Default::default(),
            par,
            MemStack::new(&mut buf),
            Default::default(),
        );
        if let Err(llt::LltError::NonPositivePivot { index }) = res {
            return index as c_int + 1;
        }
        if let Some(j) = (0..n).find(|&j| !(L[(j, j)] > 0.0 && L[(j, j)].is_finite())) {
            return j as c_int + 1;
        }
        for j in 0..n {
            for i in j..n {
                if upper {
                    A[(j, i)] = L[(i, j)];
                } else {
                    A[(i, j)] = L[(i, j)];
                }
            }
        }
        0
    });
}

/// Solve `A X = B` with a Cholesky factor from `dpotrf_` (LAPACK `DPOTRS`).
#[no_mangle]
pub unsafe extern "C" fn dpotrs_(
    uplo: *const c_char,
    n: *const c_int,
    nrhs: *const c_int,
    a: *const f64,
    lda: *const c_int,
    b: *mut f64,
    ldb: *const c_int,
    info: *mut c_int,
) {
    lapack_call("DPOTRS", info, || {
        let Some(upper) = parse_uplo(uplo) else {
            return -1;
        };
        let (n, nrhs, lda, ldb) = (*n, *nrhs, *lda, *ldb);
        if n < 0 {
            return -2;
        }
        if nrhs < 0 {
            return -3;
        }
        if lda < max1(n) {
            return -5;
        }
        if ldb < max1(n) {
            return -7;
        }
        if n == 0 || nrhs == 0 {
            return 0;
        }
        let (n, nrhs) = (n as usize, nrhs as usize);
        let F = mref(a, n, n, lda as usize);
        let mut B = mmut(b, n, nrhs, ldb as usize);
        // lower factor L with A = L Lᵀ (for 'U', L = Uᵀ)
        let L = if upper { F.transpose() } else { F };
        let par = par_for(2.0 * n as f64 * n as f64 * nrhs as f64);
        use faer::linalg::triangular_solve as ts;
        ts::solve_lower_triangular_in_place(L, B.as_mut(), par);
        ts::solve_upper_triangular_in_place(L.transpose(), B.as_mut(), par);
        0
    });
}

/// Solve `A X = B` by LU with partial pivoting (LAPACK `DGESV`). On exit `A`
/// holds `L` (unit, strictly below the diagonal) and `U`, `ipiv` the 1-based
/// row interchanges, `B` the solution.
#[no_mangle]
pub unsafe extern "C" fn dgesv_(
    n: *const c_int,
    nrhs: *const c_int,
    a: *mut f64,
    lda: *const c_int,
    ipiv: *mut c_int,
    b: *mut f64,
    ldb: *const c_int,
    info: *mut c_int,
) {
    lapack_call("DGESV ", info, || {
        let (n, nrhs, lda, ldb) = (*n, *nrhs, *lda, *ldb);
        if n < 0 {
            return -1;
        }
        if nrhs < 0 {
            return -2;
        }
        if lda < max1(n) {
            return -4;
        }
        if ldb < max1(n) {
            return -7;
        }
        if n == 0 {
            return 0;
        }
        let (n, nrhs) = (n as usize, nrhs as usize);
        let mut A = mmut(a, n, n, lda as usize);
        let par = par_for(2.0 / 3.0 * n as f64 * n as f64 * n as f64);
        use faer::linalg::lu::partial_pivoting::factor as plu;
        let mut perm = vec![0usize; n];
        let mut perm_inv = vec![0usize; n];
        let mut buf = MemBuffer::new(plu::lu_in_place_scratch::<usize, f64>(
            n,
            n,
            par,
            Default::default(),
        ));
        let _ = plu::lu_in_place(
            A.as_mut(),
            &mut perm,
            &mut perm_inv,
            par,
            MemStack::new(&mut buf),
            Default::default(),
        );
        // faer returns the final permutation (row i of PA is row perm[i] of
        // A); recover LAPACK's sequence of interchanges from it.
        let mut cur: Vec<usize> = (0..n).collect(); // cur[pos] = original row
        let mut pos: Vec<usize> = (0..n).collect(); // pos[row] = position
        for i in 0..n {
            let j = pos[perm[i]];
            *ipiv.add(i) = j as c_int + 1;
            let (ri, rj) = (cur[i], cur[j]);
            cur.swap(i, j);
            pos[ri] = j;
            pos[rj] = i;
        }
        if let Some(i) = (0..n).find(|&i| A[(i, i)] == 0.0) {
            return i as c_int + 1;
        }
        if nrhs == 0 {
            return 0;
        }
        let mut B = mmut(b, n, nrhs, ldb as usize);
        for i in 0..n {
            let p = *ipiv.add(i) as usize - 1;
            if p != i {
                for c in 0..nrhs {
                    let t = B[(i, c)];
                    B[(i, c)] = B[(p, c)];
                    B[(p, c)] = t;
                }
            }
        }
        let A = A.as_ref();
        use faer::linalg::triangular_solve as ts;
        ts::solve_unit_lower_triangular_in_place(A, B.as_mut(), par);
        ts::solve_upper_triangular_in_place(A, B.as_mut(), par);
        0
    });
}

// ---------------------------------------------------------------------------
// LAPACK: dsyevr
// ---------------------------------------------------------------------------

/// Symmetric eigen-decomposition (LAPACK `DSYEVR`): eigenvalues ascending in
/// `w[0..m]`, eigenvectors (if `jobz = 'V'`) in the first `m` columns of `z`.
#[no_mangle]
pub unsafe extern "C" fn dsyevr_(
    jobz: *const c_char,
    range: *const c_char,
    uplo: *const c_char,
    n: *const c_int,
    a: *mut f64,
    lda: *const c_int,
    vl: *const f64,
    vu: *const f64,
    il: *const c_int,
    iu: *const c_int,
    abstol: *const f64,
    m: *mut c_int,
    w: *mut f64,
    z: *mut f64,
    ldz: *const c_int,
    isuppz: *mut c_int,
    work: *mut f64,
    lwork: *const c_int,
    iwork: *mut c_int,
    liwork: *const c_int,
    info: *mut c_int,
) {
    let _ = abstol;
    lapack_call("DSYEVR", info, || {
        let wantz = match flag(jobz) {
            b'V' => true,
            b'N' => false,
            _ => return -1,
        };
        let rng = flag(range);
        if !matches!(rng, b'A' | b'V' | b'I') {
            return -2;
        }
        let Some(upper) = parse_uplo(uplo) else {
            return -3;
        };
        let (n, lda, ldz) = (*n, *lda, *ldz);
        if n < 0 {
            return -4;
        }
        if lda < max1(n) {
            return -6;
        }
        let (mut ilo, mut ihi) = (0i64, n as i64); // selected index range [ilo, ihi)
        let mut vbounds = None;
        match rng {
            b'V' => {
                let (l, u) = (*vl, *vu);
                if n > 0 && u <= l {
                    return -8;
                }
                vbounds = Some((l, u));
            }
            b'I' => {
                let (l, u) = (*il, *iu);
                if l < 1 || l > max1(n) {
                    return -9;
                }
                if u < n.min(l) || u > n {
                    return -10;
                }
                ilo = l as i64 - 1;
                ihi = u as i64;
            }
            _ => {}
        }
        if ldz < 1 || (wantz && ldz < n) {
            return -15;
        }
        let lwmin = 26i64.saturating_mul(n as i64).max(1);
        let liwmin = 10i64.saturating_mul(n as i64).max(1);
        let (lwork, liwork) = (*lwork, *liwork);
        let lquery = lwork == -1 || liwork == -1;
        *work = lwmin as f64;
        *iwork = liwmin.min(c_int::MAX as i64) as c_int;
        if (lwork as i64) < lwmin && !lquery {
            return -18;
        }
        if (liwork as i64) < liwmin && !lquery {
            return -20;
        }
        if lquery {
            return 0;
        }
        *m = 0;
        if n == 0 {
            return 0;
        }
        let nu = n as usize;
        let A = mref(a, nu, nu, lda as usize);
        // faer reads the lower triangle; the upper one is the lower of Aᵀ.
        let A = if upper { A.transpose() } else { A };
        if !all_finite(A, Some(false)) {
            // Propagate instead of iterating on garbage: every selected
            // eigenvalue (and vector) is NaN. 'V' selects none, since no NaN
            // lies in (vl, vu].
            let found = if vbounds.is_some() {
                0
            } else {
                (ihi - ilo) as usize
            };
            for j in 0..found {
                *w.add(j) = f64::NAN;
            }
            if wantz {
                mmut(z, nu, found, ldz as usize).fill(f64::NAN);
                for j in 0..found {
                    *isuppz.add(2 * j) = 1;
                    *isuppz.add(2 * j + 1) = n;
                }
            }
            *m = found as c_int;
            return 0;
        }
        let mut s = Diag::<f64>::zeros(nu);
        let mut u = if wantz {
            Some(Mat::<f64>::zeros(nu, nu))
        } else {
            None
        };
        let par = par_for(9.0 * nu as f64 * nu as f64 * nu as f64);
        use faer::linalg::evd;
        let cv = if wantz {
            evd::ComputeEigenvectors::Yes
        } else {
            evd::ComputeEigenvectors::No
        };
        let mut buf = MemBuffer::new(evd::self_adjoint_evd_scratch::<f64>(
            nu,
            cv,
            par,
            Default::default(),
        ));
        if evd::self_adjoint_evd(
            A,
            s.as_mut(),
            u.as_mut().map(|u| u.as_mut()),
            par,
            MemStack::new(&mut buf),
            Default::default(),
        )
        .is_err()
        {
            return 1;
        }
        let s = s.column_vector();
        if let Some((l, u)) = vbounds {
            // half-open interval (vl, vu]; eigenvalues are sorted
            ilo = (0..nu).find(|&i| s[i] > l).unwrap_or(nu) as i64;
            ihi = (0..nu).rfind(|&i| s[i] <= u).map_or(0, |i| i + 1) as i64;
            if ihi < ilo {
                ihi = ilo;
            }
        }
        let (ilo, ihi) = (ilo as usize, ihi as usize);
        let found = ihi - ilo;
        for (j, i) in (ilo..ihi).enumerate() {
            *w.add(j) = s[i];
        }
        if let Some(u) = u.as_ref() {
            let mut Z = mmut(z, nu, found, ldz as usize);
            for (j, src) in (ilo..ihi).enumerate() {
                let mut first = None;
                let mut last = 0;
                for r in 0..nu {
                    let v = u[(r, src)];
                    Z[(r, j)] = v;
                    if v != 0.0 {
                        first.get_or_insert(r);
                        last = r;
                    }
                }
                let (f, l) = match first {
                    Some(f) => (f + 1, last + 1),
                    None => (1, nu),
                };
                *isuppz.add(2 * j) = f as c_int;
                *isuppz.add(2 * j + 1) = l as c_int;
            }
        }
        *m = found as c_int;
        0
    });
}

// ---------------------------------------------------------------------------
// LAPACK: dgesdd, dgesvd
// ---------------------------------------------------------------------------

/// What to do with one side's singular vectors.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Job {
    /// all of them, into `u` / `vt`
    All,
    /// the first `min(m, n)`, into `u` / `vt`
    Thin,
    /// the first `min(m, n)`, overwriting `A`
    Over,
    /// none
    None,
}

fn parse_job(c: u8) -> Option<Job> {
    match c {
        b'A' => Some(Job::All),
        b'S' => Some(Job::Thin),
        b'O' => Some(Job::Over),
        b'N' => Some(Job::None),
        _ => None,
    }
}

/// Shared SVD body after argument checking. Returns `Err(())` on non-finite
/// input and `Ok(info)` otherwise.
unsafe fn svd_core(
    ju: Job,
    jv: Job,
    m: usize,
    n: usize,
    a: *mut f64,
    lda: usize,
    s: *mut f64,
    u: *mut f64,
    ldu: usize,
    vt: *mut f64,
    ldvt: usize,
) -> Result<c_int, ()> {
    let mn = m.min(n);
    if mn == 0 {
        return Ok(0);
    }
    let A = mref(a, m, n, lda);
    if !all_finite(A, None) {
        return Err(());
    }
    let cu = match ju {
        Job::All => ComputeSvdVectors::Full,
        Job::Thin | Job::Over => ComputeSvdVectors::Thin,
        Job::None => ComputeSvdVectors::No,
    };
    let cv = match jv {
        Job::All => ComputeSvdVectors::Full,
        Job::Thin | Job::Over => ComputeSvdVectors::Thin,
        Job::None => ComputeSvdVectors::No,
    };
    let ucols = if ju == Job::All { m } else { mn };
    let vcols = if jv == Job::All { n } else { mn };
    let mut U = (ju != Job::None).then(|| Mat::<f64>::zeros(m, ucols));
    let mut V = (jv != Job::None).then(|| Mat::<f64>::zeros(n, vcols));
    let mut sv = Diag::<f64>::zeros(mn);
    let par = par_for(12.0 * m as f64 * n as f64 * mn as f64);
    use faer::linalg::svd;
    let mut buf = MemBuffer::new(svd::svd_scratch::<f64>(
        m,
        n,
        cu,
        cv,
        par,
        Default::default(),
    ));
    if svd::svd(
        A,
        sv.as_mut(),
        U.as_mut().map(|x| x.as_mut()),
        V.as_mut().map(|x| x.as_mut()),
        par,
        MemStack::new(&mut buf),
        Default::default(),
    )
    .is_err()
    {
        return Ok(1);
    }
    let sv = sv.column_vector();
    for i in 0..mn {
        *s.add(i) = sv[i];
    }
    if let Some(U) = U.as_ref() {
        let (dst, ld) = if ju == Job::Over { (a, lda) } else { (u, ldu) };
        let mut D = mmut(dst, m, ucols, ld);
        D.copy_from(U);
    }
    if let Some(V) = V.as_ref() {
        let (dst, ld) = if jv == Job::Over {
            (a, lda)
        } else {
            (vt, ldvt)
        };
        let mut D = mmut(dst, vcols, n, ld);
        D.copy_from(V.transpose());
    }
    Ok(0)
}

/// Singular value decomposition, divide-and-conquer interface (LAPACK
/// `DGESDD`): `A = U diag(s) Vᵀ`, singular values descending.
#[no_mangle]
pub unsafe extern "C" fn dgesdd_(
    jobz: *const c_char,
    m: *const c_int,
    n: *const c_int,
    a: *mut f64,
    lda: *const c_int,
    s: *mut f64,
    u: *mut f64,
    ldu: *const c_int,
    vt: *mut f64,
    ldvt: *const c_int,
    work: *mut f64,
    lwork: *const c_int,
    iwork: *mut c_int,
    info: *mut c_int,
) {
    let _ = iwork;
    lapack_call("DGESDD", info, || {
        let jz = flag(jobz);
        let Some(job) = parse_job(jz) else {
            return -1;
        };
        let (m, n, lda, ldu, ldvt) = (*m, *n, *lda, *ldu, *ldvt);
        if m < 0 {
            return -2;
        }
        if n < 0 {
            return -3;
        }
        if lda < max1(m) {
            return -5;
        }
        let mn = m.min(n);
        let mx = m.max(n);
        let (aas, o) = (matches!(job, Job::All | Job::Thin), job == Job::Over);
        if ldu < 1 || (aas && ldu < m) || (o && m < n && ldu < m) {
            return -8;
        }
        if ldvt < 1
            || (job == Job::All && ldvt < n)
            || (job == Job::Thin && ldvt < mn)
            || (o && m >= n && ldvt < n)
        {
            return -10;
        }
        // documented LAPACK minimum workspace
        let (mn64, mx64) = (mn as i64, mx as i64);
        let minwrk = if mn == 0 {
            1
        } else {
            match job {
                Job::None => 3 * mn64 + mx64.max(7 * mn64),
                Job::Over => 3 * mn64 + mx64.max(5 * mn64 * mn64 + 4 * mn64),
                Job::Thin => 4 * mn64 * mn64 + 7 * mn64,
                Job::All => 4 * mn64 * mn64 + 6 * mn64 + mx64,
            }
        };
        let lwork = *lwork;
        let lquery = lwork == -1;
        *work = minwrk as f64;
        if (lwork as i64) < minwrk && !lquery {
            return -12;
        }
        if lquery {
            return 0;
        }
        let (ju, jv) = match job {
            Job::Over if m >= n => (Job::Over, Job::All),
            Job::Over => (Job::All, Job::Over),
            j => (j, j),
        };
        #[rustfmt::skip]
        let r = svd_core(ju, jv, m as usize, n as usize, a, lda as usize, s, u, ldu as usize, vt, ldvt as usize);
        r.unwrap_or(-4)
    });
}

/// Singular value decomposition, QR-iteration interface (LAPACK `DGESVD`):
/// `A = U diag(s) Vᵀ`, singular values descending.
#[no_mangle]
pub unsafe extern "C" fn dgesvd_(
    jobu: *const c_char,
    jobvt: *const c_char,
    m: *const c_int,
    n: *const c_int,
    a: *mut f64,
    lda: *const c_int,
    s: *mut f64,
    u: *mut f64,
    ldu: *const c_int,
    vt: *mut f64,
    ldvt: *const c_int,
    work: *mut f64,
    lwork: *const c_int,
    info: *mut c_int,
) {
    lapack_call("DGESVD", info, || {
        let Some(ju) = parse_job(flag(jobu)) else {
            return -1;
        };
        let Some(jv) = parse_job(flag(jobvt)) else {
            return -2;
        };
        if ju == Job::Over && jv == Job::Over {
            return -2;
        }
        let (m, n, lda, ldu, ldvt) = (*m, *n, *lda, *ldu, *ldvt);
        if m < 0 {
            return -3;
        }
        if n < 0 {
            return -4;
        }
        if lda < max1(m) {
            return -6;
        }
        let mn = m.min(n);
        if ldu < 1 || (matches!(ju, Job::All | Job::Thin) && ldu < m) {
            return -9;
        }
        if ldvt < 1 || (jv == Job::All && ldvt < n) || (jv == Job::Thin && ldvt < mn) {
            return -11;
        }
        let (mn64, mx64) = (mn as i64, m.max(n) as i64);
        let minwrk = if mn == 0 {
            1
        } else {
            (3 * mn64 + mx64).max(5 * mn64)
        };
        let lwork = *lwork;
        let lquery = lwork == -1;
        *work = minwrk as f64;
        if (lwork as i64) < minwrk && !lquery {
            return -13;
        }
        if lquery {
            return 0;
        }
        #[rustfmt::skip]
        let r = svd_core(ju, jv, m as usize, n as usize, a, lda as usize, s, u, ldu as usize, vt, ldvt as usize);
        r.unwrap_or(1)
    });
}
