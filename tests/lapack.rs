//! Tests of the faer-backed BLAS/LAPACK shim (`src/linalg/lapack.rs`).
//!
//! Every routine is called through the `blas-sys` / `lapack-sys` extern
//! declarations, i.e. exactly the symbols and ABI clarabel uses, and checked
//! against naive computations (products, reconstructions, residuals) on seeded
//! random matrices. Matrices live in column-major storage with leading
//! dimension larger than the row count; the padding rows are NaN and must stay
//! NaN (and, if read, would poison the result).
#![allow(
    non_snake_case,
    clippy::too_many_arguments,
    clippy::needless_range_loop
)]

use std::os::raw::{c_char, c_int};

use blas_sys as bs;
use lapack_sys as ls;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// Link the crate that defines the symbols.
use hsv_synth as _;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn ch(c: u8) -> c_char {
    c as c_char
}

/// Column-major `m × n` matrix in `ld × n` storage (`ld > m` gives padding
/// rows, which are NaN).
#[derive(Clone, Debug)]
struct M {
    m: usize,
    n: usize,
    ld: usize,
    d: Vec<f64>,
}

impl M {
    fn nan(m: usize, n: usize, pad: usize) -> M {
        let ld = (m + pad).max(1);
        M {
            m,
            n,
            ld,
            d: vec![f64::NAN; ld * n.max(1)],
        }
    }
    fn from_fn(m: usize, n: usize, pad: usize, mut f: impl FnMut(usize, usize) -> f64) -> M {
        let mut a = M::nan(m, n, pad);
        for j in 0..n {
            for i in 0..m {
                a.set(i, j, f(i, j));
            }
        }
        a
    }
    fn rand(r: &mut ChaCha8Rng, m: usize, n: usize, pad: usize) -> M {
        M::from_fn(m, n, pad, |_, _| r.gen_range(-1.0..1.0))
    }
    fn at(&self, i: usize, j: usize) -> f64 {
        self.d[i + j * self.ld]
    }
    fn set(&mut self, i: usize, j: usize, v: f64) {
        self.d[i + j * self.ld] = v;
    }
    fn p(&self) -> *const f64 {
        self.d.as_ptr()
    }
    fn pm(&mut self) -> *mut f64 {
        self.d.as_mut_ptr()
    }
    fn ldi(&self) -> c_int {
        self.ld as c_int
    }
    fn padding_intact(&self) -> bool {
        (0..self.n).all(|j| (self.m..self.ld).all(|i| self.at(i, j).is_nan()))
    }
    fn t(&self) -> M {
        M::from_fn(self.n, self.m, 0, |i, j| self.at(j, i))
    }
    fn mul(&self, b: &M) -> M {
        assert_eq!(self.n, b.m);
        M::from_fn(self.m, b.n, 0, |i, j| {
            (0..self.n).map(|l| self.at(i, l) * b.at(l, j)).sum()
        })
    }
    fn max_abs(&self) -> f64 {
        let mut s = 0.0f64;
        for j in 0..self.n {
            for i in 0..self.m {
                s = s.max(self.at(i, j).abs());
            }
        }
        s
    }
    fn max_diff(&self, b: &M) -> f64 {
        assert_eq!((self.m, self.n), (b.m, b.n));
        let mut s = 0.0f64;
        for j in 0..self.n {
            for i in 0..self.m {
                let d = (self.at(i, j) - b.at(i, j)).abs();
                s = if d.is_nan() { f64::INFINITY } else { s.max(d) };
            }
        }
        s
    }
    /// Same logical block, different leading dimension.
    fn repad(&self, pad: usize) -> M {
        M::from_fn(self.m, self.n, pad, |i, j| self.at(i, j))
    }
    fn sub(&self, rows: usize, cols: usize) -> M {
        M::from_fn(rows, cols, 0, |i, j| self.at(i, j))
    }
    fn bits(&self) -> Vec<u64> {
        self.d.iter().map(|x| x.to_bits()).collect()
    }
}

fn assert_close(got: &M, want: &M, tol: f64, what: &str) {
    let d = got.max_diff(want);
    let scale = 1.0 + want.max_abs();
    assert!(d <= tol * scale, "{what}: max diff {d:e} (scale {scale:e})");
}

fn random_spd(r: &mut ChaCha8Rng, n: usize) -> M {
    let g = M::rand(r, n, n, 0);
    let mut s = g.mul(&g.t());
    for i in 0..n {
        s.set(i, i, s.at(i, i) + n as f64);
    }
    s
}

fn random_sym(r: &mut ChaCha8Rng, n: usize) -> M {
    let g = M::rand(r, n, n, 0);
    M::from_fn(n, n, 0, |i, j| g.at(i, j) + g.at(j, i))
}

/// Copy of `s` where only the `upper` (or lower) triangle is kept and the
/// other strict triangle and the padding are NaN.
fn tri_only(s: &M, upper: bool, pad: usize) -> M {
    M::from_fn(s.m, s.n, pad, |i, j| {
        if (upper && i <= j) || (!upper && i >= j) {
            s.at(i, j)
        } else {
            f64::NAN
        }
    })
}

fn eye(n: usize) -> M {
    M::from_fn(n, n, 0, |i, j| if i == j { 1.0 } else { 0.0 })
}

// ---------------------------------------------------------------------------
// ABI: the shim's definitions have exactly the sys crates' signatures
// ---------------------------------------------------------------------------

#[cfg(not(feature = "system-lapack"))]
#[test]
fn shim_signatures_match_sys_declarations() {
    use hsv_synth::linalg::lapack as shim;
    // Cast the sys declaration to a fn pointer with inferred argument types,
    // then assign the shim's item: compiles only if the types are identical.
    macro_rules! same {
        ($sys:path, $shim:path, ($($u:tt),*)) => {{
            #[allow(unused_assignments)]
            let mut f = $sys as unsafe extern "C" fn($($u),*);
            f = $shim;
            let _ = f;
        }};
    }
    same!(
        bs::dgemm_,
        shim::dgemm_,
        (_, _, _, _, _, _, _, _, _, _, _, _, _)
    );
    same!(bs::dgemv_, shim::dgemv_, (_, _, _, _, _, _, _, _, _, _, _));
    same!(bs::dsymv_, shim::dsymv_, (_, _, _, _, _, _, _, _, _, _));
    same!(bs::dsyrk_, shim::dsyrk_, (_, _, _, _, _, _, _, _, _, _));
    same!(
        bs::dsyr2k_,
        shim::dsyr2k_,
        (_, _, _, _, _, _, _, _, _, _, _, _)
    );
    same!(ls::dpotrf_, shim::dpotrf_, (_, _, _, _, _));
    same!(ls::dpotrs_, shim::dpotrs_, (_, _, _, _, _, _, _, _));
    same!(ls::dgesv_, shim::dgesv_, (_, _, _, _, _, _, _, _));
    #[rustfmt::skip]
    same!(ls::dsyevr_, shim::dsyevr_, (_, _, _, _, _, _, _, _, _, _, _, _, _, _, _, _, _, _, _, _, _));
    same!(
        ls::dgesdd_,
        shim::dgesdd_,
        (_, _, _, _, _, _, _, _, _, _, _, _, _, _)
    );
    same!(
        ls::dgesvd_,
        shim::dgesvd_,
        (_, _, _, _, _, _, _, _, _, _, _, _, _, _)
    );
}

// ---------------------------------------------------------------------------
// dgemm
// ---------------------------------------------------------------------------

unsafe fn gemm(ta: u8, tb: u8, alpha: f64, a: &M, b: &M, beta: f64, c: &mut M, k: usize) {
    let (m, n, k) = (c.m as c_int, c.n as c_int, k as c_int);
    bs::dgemm_(
        &ch(ta),
        &ch(tb),
        &m,
        &n,
        &k,
        &alpha,
        a.p(),
        &a.ldi(),
        b.p(),
        &b.ldi(),
        &beta,
        c.pm(),
        &c.ldi(),
    );
}

fn op(a: &M, t: bool) -> M {
    if t {
        a.t()
    } else {
        a.clone().repad(0)
    }
}

#[test]
fn dgemm_matches_naive_all_transposes_with_padding() {
    let mut r = rng(1);
    let shapes = [
        (5, 7, 3),
        (1, 1, 1),
        (4, 4, 9),
        (13, 2, 6),
        (0, 3, 2),
        (3, 0, 2),
        (3, 2, 0),
    ];
    let scalars = [
        (1.3, 0.0),
        (-0.7, 0.4),
        (0.0, 2.0),
        (1.0, 1.0),
        (0.0, 0.0),
        (2.0, -1.0),
    ];
    for &(m, n, k) in &shapes {
        for &ta in b"NTCn" {
            for &tb in b"NTCt" {
                for &(alpha, beta) in &scalars {
                    let (tra, trb) = (ta != b'N' && ta != b'n', tb != b'N' && tb != b'n');
                    let (ar, ac) = if tra { (k, m) } else { (m, k) };
                    let (br, bc) = if trb { (n, k) } else { (k, n) };
                    let mut A = M::rand(&mut r, ar, ac, 2);
                    if alpha == 0.0 {
                        // alpha = 0: A and B must not be read
                        A = M::from_fn(ar, ac, 2, |_, _| f64::NAN);
                    }
                    let B = M::rand(&mut r, br, bc, 3);
                    let mut C = if beta == 0.0 {
                        // beta = 0: C must not be read
                        M::from_fn(m, n, 1, |_, _| f64::NAN)
                    } else {
                        M::rand(&mut r, m, n, 1)
                    };
                    let C0 = C.clone();
                    let (Ab, Bb) = (A.bits(), B.bits());
                    unsafe { gemm(ta, tb, alpha, &A, &B, beta, &mut C, k) };
                    let want = M::from_fn(m, n, 0, |i, j| {
                        let ab = if alpha == 0.0 || k == 0 {
                            0.0
                        } else {
                            alpha * op(&A, tra).mul(&op(&B, trb)).at(i, j)
                        };
                        let c = if beta == 0.0 { 0.0 } else { beta * C0.at(i, j) };
                        ab + c
                    });
                    let tag = format!(
                        "dgemm {} {} {m}x{n}x{k} a={alpha} b={beta}",
                        ta as char, tb as char
                    );
                    assert_close(&C.repad(0), &want, 1e-13, &tag);
                    assert!(C.padding_intact(), "{tag}: padding of C written");
                    assert_eq!(A.bits(), Ab, "{tag}: A modified");
                    assert_eq!(B.bits(), Bb, "{tag}: B modified");
                }
            }
        }
    }
}

#[test]
fn dgemm_large_parallel_path() {
    let mut r = rng(2);
    let (m, n, k) = (260, 250, 240);
    let A = M::rand(&mut r, k, m, 5);
    let B = M::rand(&mut r, k, n, 0);
    let mut C = M::rand(&mut r, m, n, 7);
    let C0 = C.clone();
    unsafe { gemm(b'T', b'N', 0.5, &A, &B, -2.0, &mut C, k) };
    let AB = A.t().mul(&B);
    let want = M::from_fn(m, n, 0, |i, j| 0.5 * AB.at(i, j) - 2.0 * C0.at(i, j));
    assert_close(&C.repad(0), &want, 1e-12, "large dgemm");
    assert!(C.padding_intact());
}

#[test]
fn dgemm_illegal_arguments_leave_c_untouched() {
    let mut r = rng(3);
    let A = M::rand(&mut r, 4, 4, 0);
    let B = M::rand(&mut r, 4, 4, 0);
    let mut C = M::rand(&mut r, 4, 4, 0);
    let before = C.bits();
    unsafe { gemm(b'X', b'N', 1.0, &A, &B, 0.0, &mut C, 4) };
    assert_eq!(C.bits(), before);
    // lda too small
    let A3 = M::rand(&mut r, 3, 4, 0);
    unsafe { gemm(b'N', b'N', 1.0, &A3, &B, 0.0, &mut C, 4) };
    assert_eq!(C.bits(), before);
}

// ---------------------------------------------------------------------------
// dgemv / dsymv
// ---------------------------------------------------------------------------

/// Strided vector storage: logical element `i` at BLAS offset, gaps NaN.
struct V {
    len: usize,
    inc: c_int,
    d: Vec<f64>,
}

impl V {
    fn new(len: usize, inc: c_int, mut f: impl FnMut(usize) -> f64) -> V {
        let step = inc.unsigned_abs() as usize;
        let mut d = vec![f64::NAN; 1 + len.saturating_sub(1) * step];
        for i in 0..len {
            d[V::off(i, len, inc)] = f(i);
        }
        V { len, inc, d }
    }
    fn off(i: usize, len: usize, inc: c_int) -> usize {
        let step = inc.unsigned_abs() as usize;
        if inc > 0 {
            i * step
        } else {
            (len - 1 - i) * step
        }
    }
    fn get(&self, i: usize) -> f64 {
        self.d[V::off(i, self.len, self.inc)]
    }
    fn gaps_intact(&self) -> bool {
        let step = self.inc.unsigned_abs() as usize;
        self.d
            .iter()
            .enumerate()
            .all(|(p, x)| p % step == 0 || x.is_nan())
    }
}

#[test]
fn dgemv_matches_naive_with_increments_and_padding() {
    let mut r = rng(4);
    for &(m, n) in &[(6, 4), (1, 5), (7, 1), (3, 3), (0, 2)] {
        for &tr in b"NTc" {
            for &incx in &[1, 2, -1, -3] {
                for &incy in &[1, 3, -2] {
                    for &(alpha, beta) in &[(1.5, 0.0), (-0.3, 0.7), (0.0, 0.5), (1.0, 1.0)] {
                        let t = tr != b'N';
                        let (lx, ly) = if t { (m, n) } else { (n, m) };
                        let A = M::rand(&mut r, m, n, 2);
                        let x = V::new(lx, incx, |_| r.gen_range(-1.0..1.0));
                        let mut y = V::new(ly, incy, |_| {
                            if beta == 0.0 {
                                f64::NAN
                            } else {
                                r.gen_range(-1.0..1.0)
                            }
                        });
                        let y0: Vec<f64> = (0..ly).map(|i| y.get(i)).collect();
                        unsafe {
                            bs::dgemv_(
                                &ch(tr),
                                &(m as c_int),
                                &(n as c_int),
                                &alpha,
                                A.p(),
                                &A.ldi(),
                                x.d.as_ptr(),
                                &incx,
                                &beta,
                                y.d.as_mut_ptr(),
                                &incy,
                            )
                        };
                        let tag = format!(
                            "dgemv {} {m}x{n} incx={incx} incy={incy} a={alpha} b={beta}",
                            tr as char
                        );
                        for i in 0..ly {
                            let ax: f64 = (0..lx)
                                .map(|l| if t { A.at(l, i) } else { A.at(i, l) } * x.get(l))
                                .sum();
                            let yb = if beta == 0.0 { 0.0 } else { beta * y0[i] };
                            let want = alpha * ax + yb;
                            let got = y.get(i);
                            if m == 0 || n == 0 {
                                // reference quick return: y is not even scaled
                                assert_eq!(got.to_bits(), y0[i].to_bits(), "{tag}: y[{i}] touched");
                                continue;
                            }
                            assert!(
                                (got - want).abs() <= 1e-13 * (1.0 + want.abs()),
                                "{tag}: y[{i}] {got} vs {want}"
                            );
                        }
                        assert!(y.gaps_intact(), "{tag}: gap in y written");
                    }
                }
            }
        }
    }
}

#[test]
fn dsymv_reads_only_its_triangle() {
    let mut r = rng(5);
    for &n in &[1usize, 5, 8] {
        for &ul in b"ULl" {
            for &incx in &[1, -2] {
                for &incy in &[1, 2, -1] {
                    for &(alpha, beta) in &[(0.9, 0.0), (-1.2, 0.3), (0.0, 2.0)] {
                        let S = random_sym(&mut r, n);
                        let A = tri_only(&S, ul == b'U', 3);
                        let x = V::new(n, incx, |_| r.gen_range(-1.0..1.0));
                        let mut y = V::new(n, incy, |_| {
                            if beta == 0.0 {
                                f64::NAN
                            } else {
                                r.gen_range(-1.0..1.0)
                            }
                        });
                        let y0: Vec<f64> = (0..n).map(|i| y.get(i)).collect();
                        unsafe {
                            bs::dsymv_(
                                &ch(ul),
                                &(n as c_int),
                                &alpha,
                                A.p(),
                                &A.ldi(),
                                x.d.as_ptr(),
                                &incx,
                                &beta,
                                y.d.as_mut_ptr(),
                                &incy,
                            )
                        };
                        for i in 0..n {
                            let sx: f64 = (0..n).map(|l| S.at(i, l) * x.get(l)).sum();
                            let yb = if beta == 0.0 { 0.0 } else { beta * y0[i] };
                            let want = alpha * sx + yb;
                            let got = y.get(i);
                            assert!(
                                (got - want).abs() <= 1e-13 * (1.0 + want.abs()),
                                "dsymv {} n={n}: y[{i}] {got} vs {want}",
                                ul as char
                            );
                        }
                        assert!(y.gaps_intact());
                    }
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------
// dsyrk / dsyr2k
// ---------------------------------------------------------------------------

/// Check `C` against `want` on the `upper`/lower triangle and that the other
/// strict triangle is bit-identical to `before`.
fn check_tri(C: &M, want: &M, before: &M, upper: bool, tag: &str) {
    let n = C.m;
    for j in 0..n {
        for i in 0..n {
            let in_tri = (upper && i <= j) || (!upper && i >= j);
            if in_tri {
                let (g, w) = (C.at(i, j), want.at(i, j));
                assert!(
                    (g - w).abs() <= 1e-13 * (1.0 + w.abs()),
                    "{tag}: C[{i},{j}] {g} vs {w}"
                );
            } else {
                assert_eq!(
                    C.at(i, j).to_bits(),
                    before.at(i, j).to_bits(),
                    "{tag}: other triangle written at [{i},{j}]"
                );
            }
        }
    }
    assert!(C.padding_intact(), "{tag}: padding written");
}

#[test]
fn dsyrk_upper_lower_trans_beta_zero() {
    let mut r = rng(6);
    for &(n, k) in &[(5, 3), (1, 4), (6, 1), (4, 0), (9, 9)] {
        for &ul in b"ULu" {
            for &tr in b"NTC" {
                for &(alpha, beta) in &[(1.0, 0.0), (-0.5, 1.5), (0.0, 0.25), (2.0, 1.0)] {
                    let upper = ul != b'L';
                    let t = tr != b'N';
                    let A = if t {
                        M::rand(&mut r, k, n, 2)
                    } else {
                        M::rand(&mut r, n, k, 2)
                    };
                    // triangle: random or NaN (beta = 0); other triangle: random sentinel
                    let mut C = M::from_fn(n, n, 1, |i, j| {
                        let in_tri = (upper && i <= j) || (!upper && i >= j);
                        if in_tri && beta == 0.0 {
                            f64::NAN
                        } else {
                            r.gen_range(-1.0..1.0)
                        }
                    });
                    let C0 = C.clone();
                    unsafe {
                        bs::dsyrk_(
                            &ch(ul),
                            &ch(tr),
                            &(n as c_int),
                            &(k as c_int),
                            &alpha,
                            A.p(),
                            &A.ldi(),
                            &beta,
                            C.pm(),
                            &C.ldi(),
                        )
                    };
                    let oA = op(&A, t); // n × k
                    let AAt = oA.mul(&oA.t());
                    let want = M::from_fn(n, n, 0, |i, j| {
                        alpha * AAt.at(i, j) + if beta == 0.0 { 0.0 } else { beta * C0.at(i, j) }
                    });
                    let tag = format!(
                        "dsyrk {} {} n={n} k={k} a={alpha} b={beta}",
                        ul as char, tr as char
                    );
                    check_tri(&C, &want, &C0, upper, &tag);
                }
            }
        }
    }
}

#[test]
fn dsyr2k_upper_lower_trans_beta_zero() {
    let mut r = rng(7);
    for &(n, k) in &[(5, 3), (1, 4), (6, 1), (4, 0), (8, 8)] {
        for &ul in b"ULl" {
            for &tr in b"NTt" {
                for &(alpha, beta) in &[(0.5, 0.0), (-1.5, 0.5), (0.0, 3.0), (1.0, 1.0)] {
                    let upper = ul == b'U';
                    let t = tr != b'N';
                    let (ar, ac) = if t { (k, n) } else { (n, k) };
                    let A = M::rand(&mut r, ar, ac, 1);
                    let B = M::rand(&mut r, ar, ac, 4);
                    let mut C = M::from_fn(n, n, 2, |i, j| {
                        let in_tri = (upper && i <= j) || (!upper && i >= j);
                        if in_tri && beta == 0.0 {
                            f64::NAN
                        } else {
                            r.gen_range(-1.0..1.0)
                        }
                    });
                    let C0 = C.clone();
                    unsafe {
                        bs::dsyr2k_(
                            &ch(ul),
                            &ch(tr),
                            &(n as c_int),
                            &(k as c_int),
                            &alpha,
                            A.p(),
                            &A.ldi(),
                            B.p(),
                            &B.ldi(),
                            &beta,
                            C.pm(),
                            &C.ldi(),
                        )
                    };
                    let (oA, oB) = (op(&A, t), op(&B, t));
                    let S1 = oA.mul(&oB.t());
                    let S2 = oB.mul(&oA.t());
                    let want = M::from_fn(n, n, 0, |i, j| {
                        alpha * (S1.at(i, j) + S2.at(i, j))
                            + if beta == 0.0 { 0.0 } else { beta * C0.at(i, j) }
                    });
                    let tag = format!("dsyr2k {} {} n={n} k={k}", ul as char, tr as char);
                    check_tri(&C, &want, &C0, upper, &tag);
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------
// dpotrf / dpotrs
// ---------------------------------------------------------------------------

unsafe fn potrf(ul: u8, a: &mut M) -> c_int {
    let mut info = 12345;
    ls::dpotrf_(&ch(ul), &(a.m as c_int), a.pm(), &a.ldi(), &mut info);
    info
}

#[test]
fn dpotrf_factors_upper_and_lower_in_their_triangle() {
    let mut r = rng(8);
    for &n in &[1usize, 2, 4, 7, 40] {
        for &ul in b"ULl" {
            let upper = ul == b'U';
            let S = random_spd(&mut r, n);
            let mut A = tri_only(&S, upper, 3);
            let info = unsafe { potrf(ul, &mut A) };
            assert_eq!(info, 0);
            // factor F: upper U (S = UᵀU) or lower L (S = LLᵀ); other triangle still NaN
            let F = M::from_fn(n, n, 0, |i, j| {
                let in_tri = (upper && i <= j) || (!upper && i >= j);
                if in_tri {
                    A.at(i, j)
                } else {
                    assert!(A.at(i, j).is_nan(), "other triangle written");
                    0.0
                }
            });
            let R = if upper { F.t().mul(&F) } else { F.mul(&F.t()) };
            assert_close(&R, &S, 1e-13, &format!("dpotrf {} n={n}", ul as char));
            assert!((0..n).all(|i| F.at(i, i) > 0.0));
            assert!(A.padding_intact());
        }
    }
}

#[test]
fn dpotrf_reports_first_non_positive_leading_minor() {
    let mut r = rng(9);
    let n = 6;
    for &ul in b"UL" {
        // leading minors of order 1..3 positive definite, order 4 not
        let mut S = random_spd(&mut r, n);
        S.set(3, 3, -100.0);
        let mut A = S.repad(2);
        let before = A.bits();
        assert_eq!(unsafe { potrf(ul, &mut A) }, 4);
        assert_eq!(A.bits(), before, "A changed on failure");

        // indefinite from the start
        let mut B = M::from_fn(3, 3, 0, |i, j| if i == j { -1.0 } else { 0.0 });
        assert_eq!(unsafe { potrf(ul, &mut B) }, 1);

        // singular PSD: [[1,1],[1,1]] fails at order 2
        let mut P = M::from_fn(2, 2, 0, |_, _| 1.0);
        assert_eq!(unsafe { potrf(ul, &mut P) }, 2);

        // NaN on the diagonal
        let mut Q = random_spd(&mut r, 5);
        Q.set(2, 2, f64::NAN);
        assert_eq!(unsafe { potrf(ul, &mut Q) }, 3);
    }
}

#[test]
fn dpotrf_argument_errors() {
    let mut A = M::from_fn(3, 3, 0, |i, j| if i == j { 1.0 } else { 0.0 });
    assert_eq!(unsafe { potrf(b'X', &mut A) }, -1);
    let mut info = 0;
    unsafe { ls::dpotrf_(&ch(b'L'), &-1, A.pm(), &3, &mut info) };
    assert_eq!(info, -2);
    unsafe { ls::dpotrf_(&ch(b'L'), &3, A.pm(), &2, &mut info) };
    assert_eq!(info, -4);
    unsafe { ls::dpotrf_(&ch(b'L'), &0, A.pm(), &1, &mut info) };
    assert_eq!(info, 0);
}

#[test]
fn dpotrs_solves_with_both_factors() {
    let mut r = rng(10);
    for &n in &[1usize, 3, 6, 30] {
        for &ul in b"UL" {
            for &nrhs in &[1usize, 4] {
                let S = random_spd(&mut r, n);
                let mut A = tri_only(&S, ul == b'U', 1);
                assert_eq!(unsafe { potrf(ul, &mut A) }, 0);
                let B0 = M::rand(&mut r, n, nrhs, 3);
                let mut X = B0.clone();
                let mut info = 777;
                unsafe {
                    ls::dpotrs_(
                        &ch(ul),
                        &(n as c_int),
                        &(nrhs as c_int),
                        A.p(),
                        &A.ldi(),
                        X.pm(),
                        &X.ldi(),
                        &mut info,
                    )
                };
                assert_eq!(info, 0);
                assert_close(
                    &S.mul(&X.repad(0)),
                    &B0.repad(0),
                    1e-12,
                    &format!("dpotrs {} n={n}", ul as char),
                );
                assert!(X.padding_intact());
            }
        }
    }
    // argument errors
    let A = eye(2);
    let mut B = M::nan(2, 1, 0);
    let mut info = 0;
    unsafe { ls::dpotrs_(&ch(b'Q'), &2, &1, A.p(), &2, B.pm(), &2, &mut info) };
    assert_eq!(info, -1);
    unsafe { ls::dpotrs_(&ch(b'L'), &2, &-1, A.p(), &2, B.pm(), &2, &mut info) };
    assert_eq!(info, -3);
    unsafe { ls::dpotrs_(&ch(b'L'), &2, &1, A.p(), &2, B.pm(), &1, &mut info) };
    assert_eq!(info, -7);
}

// ---------------------------------------------------------------------------
// dgesv
// ---------------------------------------------------------------------------

unsafe fn gesv(a: &mut M, b: &mut M, ipiv: &mut [c_int]) -> c_int {
    let mut info = 4242;
    ls::dgesv_(
        &(a.m as c_int),
        &(b.n as c_int),
        a.pm(),
        &a.ldi(),
        ipiv.as_mut_ptr(),
        b.pm(),
        &b.ldi(),
        &mut info,
    );
    info
}

#[test]
fn dgesv_solves_and_returns_lapack_pivots() {
    let mut r = rng(11);
    for &n in &[1usize, 3, 8, 50] {
        let S = M::rand(&mut r, n, n, 0);
        let mut A = S.repad(2);
        let B0 = M::rand(&mut r, n, 3, 1);
        let mut X = B0.clone();
        let mut ipiv = vec![0; n];
        assert_eq!(unsafe { gesv(&mut A, &mut X, &mut ipiv) }, 0);
        assert_close(
            &S.mul(&X.repad(0)),
            &B0.repad(0),
            1e-11,
            &format!("dgesv n={n}"),
        );
        assert!(A.padding_intact() && X.padding_intact());
        // P·S = L·U with LAPACK's sequential interchanges
        let mut PS = S.clone();
        for (i, &p) in ipiv.iter().enumerate() {
            let p = p as usize - 1;
            assert!(p >= i && p < n, "ipiv[{i}] = {}", p + 1);
            for c in 0..n {
                let t = PS.at(i, c);
                PS.set(i, c, PS.at(p, c));
                PS.set(p, c, t);
            }
        }
        let L = M::from_fn(n, n, 0, |i, j| match i.cmp(&j) {
            std::cmp::Ordering::Greater => A.at(i, j),
            std::cmp::Ordering::Equal => 1.0,
            _ => 0.0,
        });
        let U = M::from_fn(n, n, 0, |i, j| if i <= j { A.at(i, j) } else { 0.0 });
        assert_close(&L.mul(&U), &PS, 1e-12, "dgesv P A = L U");
        // partial pivoting: |L| <= 1
        assert!((0..n).all(|j| (j + 1..n).all(|i| L.at(i, j).abs() <= 1.0)));
    }
}

#[test]
fn dgesv_reports_exact_singularity() {
    // [[1,2],[2,4]]: pivot on row 2, then U(2,2) = 2 - 0.5*4 = 0 exactly
    let mut A = M::from_fn(2, 2, 1, |i, j| [[1.0, 2.0], [2.0, 4.0]][i][j]);
    let mut B = M::from_fn(2, 1, 0, |i, _| i as f64 + 1.0);
    let b0 = B.bits();
    let mut ipiv = vec![0; 2];
    assert_eq!(unsafe { gesv(&mut A, &mut B, &mut ipiv) }, 2);
    assert_eq!(B.bits(), b0, "B must not be touched when singular");
    assert_eq!(ipiv, vec![2, 2]);

    // zero first column: U(1,1) = 0
    let mut A = M::from_fn(3, 3, 0, |i, j| if j == 0 { 0.0 } else { (i + j) as f64 });
    let mut B = M::from_fn(3, 2, 0, |_, _| 1.0);
    let mut ipiv = vec![0; 3];
    assert_eq!(unsafe { gesv(&mut A, &mut B, &mut ipiv) }, 1);

    // argument errors
    let mut info = 0;
    unsafe {
        ls::dgesv_(
            &-1,
            &1,
            A.pm(),
            &3,
            ipiv.as_mut_ptr(),
            B.pm(),
            &3,
            &mut info,
        )
    };
    assert_eq!(info, -1);
    unsafe { ls::dgesv_(&3, &1, A.pm(), &2, ipiv.as_mut_ptr(), B.pm(), &3, &mut info) };
    assert_eq!(info, -4);
    unsafe { ls::dgesv_(&3, &1, A.pm(), &3, ipiv.as_mut_ptr(), B.pm(), &2, &mut info) };
    assert_eq!(info, -7);
}

// ---------------------------------------------------------------------------
// dsyevr
// ---------------------------------------------------------------------------

struct Eig {
    info: c_int,
    m: usize,
    w: Vec<f64>,
    z: M,
    isuppz: Vec<c_int>,
}

#[allow(clippy::too_many_arguments)]
unsafe fn syevr(
    jobz: u8,
    range: u8,
    ul: u8,
    a: &mut M,
    vl: f64,
    vu: f64,
    il: c_int,
    iu: c_int,
    zpad: usize,
) -> Eig {
    let n = a.m;
    let mut m: c_int = -1;
    let mut w = vec![f64::NAN; n.max(1)];
    let mut z = M::nan(n, n, zpad);
    let mut isuppz = vec![0; 2 * n.max(1)];
    // workspace query, then the call, the way clarabel does it
    let mut work = vec![0.0];
    let mut iwork = vec![0];
    let mut info = 99;
    let q = |work: &mut Vec<f64>,
             iwork: &mut Vec<c_int>,
             lwork: c_int,
             liwork: c_int,
             m: &mut c_int,
             w: &mut Vec<f64>,
             z: &mut M,
             isuppz: &mut Vec<c_int>,
             info: &mut c_int,
             a: &mut M| {
        ls::dsyevr_(
            &ch(jobz),
            &ch(range),
            &ch(ul),
            &(n as c_int),
            a.pm(),
            &a.ldi(),
            &vl,
            &vu,
            &il,
            &iu,
            &-1.0,
            m,
            w.as_mut_ptr(),
            z.pm(),
            &z.ldi(),
            isuppz.as_mut_ptr(),
            work.as_mut_ptr(),
            &lwork,
            iwork.as_mut_ptr(),
            &liwork,
            info,
        )
    };
    q(
        &mut work,
        &mut iwork,
        -1,
        -1,
        &mut m,
        &mut w,
        &mut z,
        &mut isuppz,
        &mut info,
        a,
    );
    assert_eq!(info, 0, "workspace query failed");
    let (lw, liw) = (work[0] as usize, iwork[0] as usize);
    assert!(lw >= (26 * n).max(1) && liw >= (10 * n).max(1));
    work.resize(lw, 0.0);
    iwork.resize(liw, 0);
    q(
        &mut work,
        &mut iwork,
        lw as c_int,
        liw as c_int,
        &mut m,
        &mut w,
        &mut z,
        &mut isuppz,
        &mut info,
        a,
    );
    Eig {
        info,
        m: m.max(0) as usize,
        w,
        z,
        isuppz,
    }
}

fn faer_eigvals(s: &M) -> Vec<f64> {
    let n = s.m;
    let f = faer::Mat::<f64>::from_fn(n, n, |i, j| s.at(i, j));
    f.self_adjoint_eigenvalues(faer::Side::Lower).unwrap()
}

#[test]
fn dsyevr_all_eigenpairs_upper_lower() {
    let mut r = rng(12);
    for &n in &[1usize, 2, 4, 9, 30] {
        for &ul in b"ULu" {
            for &jobz in b"NVv" {
                let S = random_sym(&mut r, n);
                let mut A = tri_only(&S, ul != b'L', 2);
                let e = unsafe { syevr(jobz, b'A', ul, &mut A, 0.0, 0.0, 0, 0, 3) };
                let tag = format!("dsyevr {} {} n={n}", jobz as char, ul as char);
                assert_eq!(e.info, 0, "{tag}");
                assert_eq!(e.m, n, "{tag}");
                let want = faer_eigvals(&S);
                for i in 0..n {
                    assert!(
                        (e.w[i] - want[i]).abs() <= 1e-12 * (1.0 + want[i].abs()),
                        "{tag}: w[{i}]"
                    );
                    if i > 0 {
                        assert!(e.w[i] >= e.w[i - 1], "{tag}: not ascending");
                    }
                }
                if jobz != b'N' {
                    let Z = e.z.repad(0);
                    // S Z = Z diag(w), ZᵀZ = I
                    let SZ = S.mul(&Z);
                    let ZW = M::from_fn(n, n, 0, |i, j| Z.at(i, j) * e.w[j]);
                    assert_close(&SZ, &ZW, 1e-12, &format!("{tag}: residual"));
                    assert_close(
                        &Z.t().mul(&Z),
                        &eye(n),
                        1e-12,
                        &format!("{tag}: orthogonality"),
                    );
                    assert!(e.z.padding_intact(), "{tag}: z padding");
                    for j in 0..n {
                        let (a, b) = (e.isuppz[2 * j], e.isuppz[2 * j + 1]);
                        assert!(1 <= a && a <= b && b as usize <= n, "{tag}: isuppz");
                    }
                } else {
                    assert!(
                        e.z.d.iter().all(|x| x.is_nan()),
                        "{tag}: z written with jobz=N"
                    );
                }
                // A's triangle still holds the input, other triangle still NaN
                assert_eq!(
                    A.bits(),
                    tri_only(&S, ul != b'L', 2).bits(),
                    "{tag}: A changed"
                );
            }
        }
    }
}

#[test]
fn dsyevr_index_and_value_ranges() {
    let mut r = rng(13);
    let n = 10;
    let S = random_sym(&mut r, n);
    let all = faer_eigvals(&S);
    for &ul in b"UL" {
        // RANGE = 'I': il..=iu (1-based)
        for &(il, iu) in &[(1, n), (3, 7), (5, 5), (n, n)] {
            let mut A = tri_only(&S, ul == b'U', 1);
            let e = unsafe {
                syevr(
                    b'V',
                    b'I',
                    ul,
                    &mut A,
                    0.0,
                    0.0,
                    il as c_int,
                    iu as c_int,
                    0,
                )
            };
            assert_eq!(e.info, 0);
            assert_eq!(e.m, iu - il + 1);
            for j in 0..e.m {
                assert!((e.w[j] - all[il - 1 + j]).abs() < 1e-12);
                // column j is an eigenvector for w[j]
                let zj = M::from_fn(n, 1, 0, |i, _| e.z.at(i, j));
                let Sz = S.mul(&zj);
                let wz = M::from_fn(n, 1, 0, |i, _| e.w[j] * zj.at(i, 0));
                assert_close(&Sz, &wz, 1e-12, "dsyevr I residual");
            }
        }
        // RANGE = 'V': half-open (vl, vu]
        let vl = 0.5 * (all[1] + all[2]);
        let vu = all[6]; // included
        let mut A = tri_only(&S, ul == b'U', 0);
        let e = unsafe { syevr(b'N', b'V', ul, &mut A, vl, vu, 0, 0, 0) };
        assert_eq!(e.info, 0);
        assert_eq!(e.m, 5, "eigenvalues 3..=7");
        for j in 0..e.m {
            assert!((e.w[j] - all[2 + j]).abs() < 1e-12);
        }
        // empty interval
        let mut A = tri_only(&S, ul == b'U', 0);
        let e = unsafe {
            syevr(
                b'V',
                b'V',
                ul,
                &mut A,
                all[n - 1] + 1.0,
                all[n - 1] + 2.0,
                0,
                0,
                0,
            )
        };
        assert_eq!((e.info, e.m), (0, 0));
    }
}

#[test]
fn dsyevr_argument_errors_and_small_workspace() {
    let mut r = rng(14);
    let n = 5;
    let S = random_sym(&mut r, n);
    let call = |jobz: u8,
                range: u8,
                ul: u8,
                lda: c_int,
                vl: f64,
                vu: f64,
                il: c_int,
                iu: c_int,
                ldz: c_int,
                lwork: c_int,
                liwork: c_int|
     -> c_int {
        let mut A = S.clone();
        let mut w = vec![0.0; n];
        let mut z = vec![0.0; n * n];
        let mut isuppz = vec![0; 2 * n];
        let mut work = vec![0.0; 26 * n];
        let mut iwork = vec![0; 10 * n];
        let (mut m, mut info) = (0, 0);
        unsafe {
            ls::dsyevr_(
                &ch(jobz),
                &ch(range),
                &ch(ul),
                &(n as c_int),
                A.pm(),
                &lda,
                &vl,
                &vu,
                &il,
                &iu,
                &0.0,
                &mut m,
                w.as_mut_ptr(),
                z.as_mut_ptr(),
                &ldz,
                isuppz.as_mut_ptr(),
                work.as_mut_ptr(),
                &lwork,
                iwork.as_mut_ptr(),
                &liwork,
                &mut info,
            )
        };
        info
    };
    let (lw, liw) = (26 * n as c_int, 10 * n as c_int);
    let nn = n as c_int;
    assert_eq!(call(b'V', b'A', b'U', nn, 0.0, 0.0, 0, 0, nn, lw, liw), 0);
    assert_eq!(call(b'X', b'A', b'U', nn, 0.0, 0.0, 0, 0, nn, lw, liw), -1);
    assert_eq!(call(b'V', b'X', b'U', nn, 0.0, 0.0, 0, 0, nn, lw, liw), -2);
    assert_eq!(call(b'V', b'A', b'X', nn, 0.0, 0.0, 0, 0, nn, lw, liw), -3);
    assert_eq!(
        call(b'V', b'A', b'U', nn - 1, 0.0, 0.0, 0, 0, nn, lw, liw),
        -6
    );
    assert_eq!(call(b'V', b'V', b'U', nn, 1.0, 1.0, 0, 0, nn, lw, liw), -8);
    assert_eq!(call(b'V', b'I', b'U', nn, 0.0, 0.0, 0, 2, nn, lw, liw), -9);
    assert_eq!(call(b'V', b'I', b'U', nn, 0.0, 0.0, 3, 2, nn, lw, liw), -10);
    assert_eq!(
        call(b'V', b'I', b'U', nn, 0.0, 0.0, 3, nn + 1, nn, lw, liw),
        -10
    );
    assert_eq!(
        call(b'V', b'A', b'U', nn, 0.0, 0.0, 0, 0, nn - 1, lw, liw),
        -15
    );
    assert_eq!(
        call(b'N', b'A', b'U', nn, 0.0, 0.0, 0, 0, 1, lw, liw),
        0,
        "ldz = 1 is fine without vectors"
    );
    assert_eq!(
        call(b'V', b'A', b'U', nn, 0.0, 0.0, 0, 0, nn, lw - 1, liw),
        -18
    );
    assert_eq!(
        call(b'V', b'A', b'U', nn, 0.0, 0.0, 0, 0, nn, lw, liw - 1),
        -20
    );
    // non-finite input propagates as NaN eigenpairs (no iteration on it)
    for &(jobz, range, il, iu, m) in &[
        (b'N', b'A', 0, 0, n),
        (b'V', b'I', 2, 4, 3),
        (b'V', b'V', 0, 0, 0),
    ] {
        let mut A = S.clone();
        A.set(1, 3, f64::NAN);
        let e = unsafe { syevr(jobz, range, b'U', &mut A, -10.0, 10.0, il, iu, 1) };
        assert_eq!((e.info, e.m), (0, m));
        assert!(e.w[..m].iter().all(|x| x.is_nan()));
        if jobz == b'V' {
            assert!((0..m).all(|j| (0..n).all(|i| e.z.at(i, j).is_nan())));
            assert!(e.z.padding_intact());
        }
    }
    let mut A = S.clone();
    A.set(0, 0, f64::INFINITY);
    let e = unsafe { syevr(b'N', b'A', b'L', &mut A, 0.0, 0.0, 0, 0, 0) };
    assert_eq!(e.info, 0);
    assert!(e.w.iter().all(|x| x.is_nan()));
    // ... but NaN in the unreferenced triangle is fine
    let mut A = S.clone();
    A.set(3, 1, f64::NAN);
    let e = unsafe { syevr(b'N', b'A', b'U', &mut A, 0.0, 0.0, 0, 0, 0) };
    assert_eq!(e.info, 0);
}

/// The exact call sequence of clarabel's `EigEngine::syevr` for eigenvalues
/// only: 1-element `work`/`iwork`/`z` placeholders, `ldz = n`, query first.
#[test]
fn dsyevr_clarabel_call_pattern() {
    let mut r = rng(15);
    let n = 7;
    let S = random_sym(&mut r, n);
    let mut a = S.d.clone();
    let mut w = vec![0.0; n];
    let mut z = [0.0f64];
    let mut isuppz = vec![0; 2 * n];
    let mut work = vec![1.0];
    let mut iwork = vec![1];
    let (mut lwork, mut liwork) = (-1, -1);
    let (mut m, mut info) = (0, 0);
    let nn = n as c_int;
    for i in 0..2 {
        unsafe {
            ls::dsyevr_(
                &ch(b'N'),
                &ch(b'A'),
                &ch(b'U'),
                &nn,
                a.as_mut_ptr(),
                &nn,
                &0.0,
                &0.0,
                &0,
                &0,
                &-1.0,
                &mut m,
                w.as_mut_ptr(),
                z.as_mut_ptr(),
                &nn,
                isuppz.as_mut_ptr(),
                work.as_mut_ptr(),
                &lwork,
                iwork.as_mut_ptr(),
                &liwork,
                &mut info,
            )
        };
        assert_eq!(info, 0);
        if i == 0 {
            lwork = work[0] as c_int;
            liwork = iwork[0];
            work.resize(lwork as usize, 0.0);
            iwork.resize(liwork as usize, 0);
        }
    }
    assert_eq!(m, nn);
    assert_eq!(z[0], 0.0, "placeholder z must not be written");
    let want = faer_eigvals(&S);
    for i in 0..n {
        assert!((w[i] - want[i]).abs() < 1e-12);
    }
}

// ---------------------------------------------------------------------------
// dgesdd / dgesvd
// ---------------------------------------------------------------------------

struct Svd {
    info: c_int,
    s: Vec<f64>,
    a: M,
    u: M,
    vt: M,
}

fn svd_dims(job: u8, m: usize, n: usize, is_u: bool) -> (usize, usize) {
    let mn = m.min(n);
    match (job, is_u) {
        (b'A', true) => (m, m),
        (b'A', false) => (n, n),
        (_, true) => (m, mn),
        (_, false) => (mn, n),
    }
}

/// Run dgesdd (`jobvt = None`) or dgesvd with a workspace query first.
unsafe fn run_svd(sdd: bool, jobu: u8, jobvt: u8, A0: &M, pad: usize) -> Svd {
    let (m, n) = (A0.m, A0.n);
    let mut a = A0.repad(pad);
    let mut s = vec![f64::NAN; m.min(n).max(1)];
    let (ur, uc) = svd_dims(b'A', m, n, true);
    let (vr, vc) = svd_dims(b'A', m, n, false);
    let mut u = M::nan(ur, uc, pad + 1);
    let mut vt = M::nan(vr, vc, pad + 2);
    let mut iwork = vec![0; 8 * m.min(n).max(1)];
    let mut work = vec![0.0];
    let mut info = 5;
    let mm = m as c_int;
    let nn = n as c_int;
    for pass in 0..2 {
        let lwork = if pass == 0 { -1 } else { work.len() as c_int };
        if sdd {
            ls::dgesdd_(
                &ch(jobu),
                &mm,
                &nn,
                a.pm(),
                &a.ldi(),
                s.as_mut_ptr(),
                u.pm(),
                &u.ldi(),
                vt.pm(),
                &vt.ldi(),
                work.as_mut_ptr(),
                &lwork,
                iwork.as_mut_ptr(),
                &mut info,
            );
        } else {
            ls::dgesvd_(
                &ch(jobu),
                &ch(jobvt),
                &mm,
                &nn,
                a.pm(),
                &a.ldi(),
                s.as_mut_ptr(),
                u.pm(),
                &u.ldi(),
                vt.pm(),
                &vt.ldi(),
                work.as_mut_ptr(),
                &lwork,
                &mut info,
            );
        }
        if pass == 0 {
            assert_eq!(info, 0, "workspace query");
            let lw = work[0] as usize;
            assert!(lw >= 1);
            work.resize(lw, 0.0);
        }
    }
    Svd { info, s, a, u, vt }
}

fn check_orthonormal_cols(Q: &M, tag: &str) {
    assert_close(&Q.t().mul(Q), &eye(Q.n), 1e-12, tag);
}

/// Check singular values and (if given) the vectors: `A ≈ U_k diag(s) Vt_k`
/// with `k = min(m, n)` and orthonormality of everything returned.
fn check_svd(A0: &M, s: &[f64], U: Option<M>, Vt: Option<M>, tag: &str) {
    let (m, n) = (A0.m, A0.n);
    let k = m.min(n);
    let fa = faer::Mat::<f64>::from_fn(m, n, |i, j| A0.at(i, j));
    let want = fa.singular_values().unwrap();
    for i in 0..k {
        assert!(
            (s[i] - want[i]).abs() <= 1e-12 * (1.0 + want[0]),
            "{tag}: s[{i}] {} vs {}",
            s[i],
            want[i]
        );
        if i > 0 {
            assert!(s[i] <= s[i - 1], "{tag}: not descending");
        }
    }
    if let Some(U) = &U {
        check_orthonormal_cols(U, &format!("{tag}: UᵀU"));
    }
    if let Some(Vt) = &Vt {
        check_orthonormal_cols(&Vt.t(), &format!("{tag}: VtVtᵀ"));
    }
    if let (Some(U), Some(Vt)) = (U, Vt) {
        let Uk = U.sub(m, k);
        let Vk = Vt.sub(k, n);
        let US = M::from_fn(m, k, 0, |i, j| Uk.at(i, j) * s[j]);
        assert_close(&US.mul(&Vk), A0, 1e-12, &format!("{tag}: reconstruction"));
    }
}

#[test]
fn dgesdd_all_jobz_and_shapes() {
    let mut r = rng(16);
    for &(m, n) in &[(6, 4), (4, 6), (5, 5), (1, 3), (3, 1), (30, 12), (12, 30)] {
        for &jobz in b"ASONs" {
            let A0 = M::rand(&mut r, m, n, 0);
            let e = unsafe { run_svd(true, jobz, 0, &A0, 2) };
            let tag = format!("dgesdd {} {m}x{n}", jobz as char);
            assert_eq!(e.info, 0, "{tag}");
            let k = m.min(n);
            let job = jobz.to_ascii_uppercase();
            let (U, Vt) = match job {
                b'A' => (Some(e.u.sub(m, m)), Some(e.vt.sub(n, n))),
                b'S' => (Some(e.u.sub(m, k)), Some(e.vt.sub(k, n))),
                b'O' if m >= n => (Some(e.a.sub(m, n)), Some(e.vt.sub(n, n))),
                b'O' => (Some(e.u.sub(m, m)), Some(e.a.sub(m, n))),
                _ => (None, None),
            };
            check_svd(&A0, &e.s, U, Vt, &tag);
            assert!(
                e.a.padding_intact() && e.u.padding_intact() && e.vt.padding_intact(),
                "{tag}: padding"
            );
            // outside the documented output blocks, u / vt are untouched
            let (ur, uc) = match job {
                b'A' => (m, m),
                b'S' => (m, k),
                b'O' if m < n => (m, m),
                _ => (0, 0),
            };
            let (vr, vc) = match job {
                b'A' => (n, n),
                b'S' => (k, n),
                b'O' if m >= n => (n, n),
                _ => (0, 0),
            };
            for j in 0..e.u.n {
                for i in 0..e.u.m {
                    if !(i < ur && j < uc) {
                        assert!(e.u.at(i, j).is_nan(), "{tag}: u written outside its block");
                    }
                }
            }
            for j in 0..e.vt.n {
                for i in 0..e.vt.m {
                    if !(i < vr && j < vc) {
                        assert!(
                            e.vt.at(i, j).is_nan(),
                            "{tag}: vt written outside its block"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn dgesvd_all_job_combinations() {
    let mut r = rng(17);
    for &(m, n) in &[(6, 4), (4, 6), (5, 5), (2, 7)] {
        for &ju in b"ASON" {
            for &jv in b"ASON" {
                if ju == b'O' && jv == b'O' {
                    continue;
                }
                let A0 = M::rand(&mut r, m, n, 0);
                let e = unsafe { run_svd(false, ju, jv, &A0, 1) };
                let tag = format!("dgesvd {} {} {m}x{n}", ju as char, jv as char);
                assert_eq!(e.info, 0, "{tag}");
                let k = m.min(n);
                let U = match ju {
                    b'A' => Some(e.u.sub(m, m)),
                    b'S' => Some(e.u.sub(m, k)),
                    b'O' => Some(e.a.sub(m, k)),
                    _ => None,
                };
                let Vt = match jv {
                    b'A' => Some(e.vt.sub(n, n)),
                    b'S' => Some(e.vt.sub(k, n)),
                    b'O' => Some(e.a.sub(k, n)),
                    _ => None,
                };
                check_svd(&A0, &e.s, U, Vt, &tag);
                assert!(
                    e.a.padding_intact() && e.u.padding_intact() && e.vt.padding_intact(),
                    "{tag}: padding"
                );
            }
        }
    }
}

#[test]
fn svd_argument_errors_and_workspace() {
    let mut r = rng(18);
    let (m, n) = (5, 3);
    let A0 = M::rand(&mut r, m, n, 0);
    let mut s = vec![0.0; 3];
    let mut u = vec![0.0; 25];
    let mut vt = vec![0.0; 9];
    let mut iwork = vec![0; 24];
    let mut work = vec![0.0; 1000];
    let sdd = |jobz: u8,
               lda: c_int,
               ldu: c_int,
               ldvt: c_int,
               lwork: c_int,
               a: &mut M,
               s: &mut [f64],
               u: &mut [f64],
               vt: &mut [f64],
               work: &mut [f64],
               iwork: &mut [c_int]|
     -> c_int {
        let mut info = 0;
        unsafe {
            ls::dgesdd_(
                &ch(jobz),
                &(m as c_int),
                &(n as c_int),
                a.pm(),
                &lda,
                s.as_mut_ptr(),
                u.as_mut_ptr(),
                &ldu,
                vt.as_mut_ptr(),
                &ldvt,
                work.as_mut_ptr(),
                &lwork,
                iwork.as_mut_ptr(),
                &mut info,
            )
        };
        info
    };
    let mut a = A0.clone();
    assert_eq!(
        sdd(b'X', 5, 5, 3, 1000, &mut a, &mut s, &mut u, &mut vt, &mut work, &mut iwork),
        -1
    );
    assert_eq!(
        sdd(b'S', 4, 5, 3, 1000, &mut a, &mut s, &mut u, &mut vt, &mut work, &mut iwork),
        -5
    );
    assert_eq!(
        sdd(b'S', 5, 4, 3, 1000, &mut a, &mut s, &mut u, &mut vt, &mut work, &mut iwork),
        -8
    );
    assert_eq!(
        sdd(b'A', 5, 5, 2, 1000, &mut a, &mut s, &mut u, &mut vt, &mut work, &mut iwork),
        -10
    );
    assert_eq!(
        sdd(b'N', 5, 1, 1, 1000, &mut a, &mut s, &mut u, &mut vt, &mut work, &mut iwork),
        0,
        "N needs no ldu/ldvt"
    );
    // documented minimum for JOBZ = 'S': 4 mn^2 + 7 mn = 57
    assert_eq!(
        sdd(b'S', 5, 5, 3, -1, &mut a, &mut s, &mut u, &mut vt, &mut work, &mut iwork),
        0
    );
    assert_eq!(work[0], 57.0);
    assert_eq!(
        sdd(b'S', 5, 5, 3, 56, &mut a, &mut s, &mut u, &mut vt, &mut work, &mut iwork),
        -12
    );
    let mut a = A0.clone();
    a.set(2, 1, f64::INFINITY);
    assert_eq!(
        sdd(b'S', 5, 5, 3, 57, &mut a, &mut s, &mut u, &mut vt, &mut work, &mut iwork),
        -4
    );

    let svd = |ju: u8, jv: u8, ldu: c_int, ldvt: c_int, lwork: c_int, work: &mut [f64]| -> c_int {
        let mut a = A0.clone();
        let (mut s, mut u, mut vt) = (vec![0.0; 3], vec![0.0; 25], vec![0.0; 9]);
        let mut info = 0;
        unsafe {
            ls::dgesvd_(
                &ch(ju),
                &ch(jv),
                &(m as c_int),
                &(n as c_int),
                a.pm(),
                &5,
                s.as_mut_ptr(),
                u.as_mut_ptr(),
                &ldu,
                vt.as_mut_ptr(),
                &ldvt,
                work.as_mut_ptr(),
                &lwork,
                &mut info,
            )
        };
        info
    };
    assert_eq!(svd(b'O', b'O', 5, 3, 100, &mut work), -2);
    assert_eq!(svd(b'Z', b'N', 5, 3, 100, &mut work), -1);
    assert_eq!(svd(b'N', b'Z', 5, 3, 100, &mut work), -2);
    assert_eq!(svd(b'S', b'N', 4, 3, 100, &mut work), -9);
    assert_eq!(svd(b'N', b'A', 1, 2, 100, &mut work), -11);
    assert_eq!(svd(b'A', b'A', 5, 3, -1, &mut work), 0);
    // max(3 mn + mx, 5 mn) = 15
    assert_eq!(work[0], 15.0);
    assert_eq!(svd(b'A', b'A', 5, 3, 14, &mut work), -13);
}

/// The exact call sequence of clarabel's `SVDEngine::factorblas`: economy
/// (`'S'`) SVD of a square matrix, `ldvt = min(m, n)`, `work = [1.0]` for the
/// query, `iwork` of length `8 min(m, n)`, both algorithms.
#[test]
fn svd_clarabel_call_pattern() {
    let mut r = rng(19);
    let n = 6;
    let A0 = M::rand(&mut r, n, n, 0);
    for sdd in [true, false] {
        let mut a = A0.d.clone();
        let mut s = vec![0.0; n];
        let mut u = vec![0.0; n * n];
        let mut vt = vec![0.0; n * n];
        let mut work = vec![1.0];
        let mut iwork = vec![1];
        let mut lwork = -1;
        let mut info = 0;
        let nn = n as c_int;
        for i in 0..2 {
            if sdd {
                iwork.resize(8 * n, 0);
            }
            unsafe {
                if sdd {
                    ls::dgesdd_(
                        &ch(b'S'),
                        &nn,
                        &nn,
                        a.as_mut_ptr(),
                        &nn,
                        s.as_mut_ptr(),
                        u.as_mut_ptr(),
                        &nn,
                        vt.as_mut_ptr(),
                        &nn,
                        work.as_mut_ptr(),
                        &lwork,
                        iwork.as_mut_ptr(),
                        &mut info,
                    );
                } else {
                    ls::dgesvd_(
                        &ch(b'S'),
                        &ch(b'S'),
                        &nn,
                        &nn,
                        a.as_mut_ptr(),
                        &nn,
                        s.as_mut_ptr(),
                        u.as_mut_ptr(),
                        &nn,
                        vt.as_mut_ptr(),
                        &nn,
                        work.as_mut_ptr(),
                        &lwork,
                        &mut info,
                    );
                }
            }
            assert_eq!(info, 0);
            if i == 0 {
                lwork = work[0] as c_int;
                work.resize(lwork as usize, 0.0);
            }
        }
        let U = M::from_fn(n, n, 0, |i, j| u[i + j * n]);
        let Vt = M::from_fn(n, n, 0, |i, j| vt[i + j * n]);
        check_svd(
            &A0,
            &s,
            Some(U),
            Some(Vt),
            if sdd {
                "clarabel dgesdd"
            } else {
                "clarabel dgesvd"
            },
        );
    }
}

/// Sizes above the shim's sequential threshold, so faer runs in parallel.
#[test]
fn large_problems_take_the_parallel_path() {
    let mut r = rng(20);
    let n = 200;
    // dsyrk / dsyr2k: lower triangle only, strict upper untouched
    let A = M::rand(&mut r, n, 150, 1);
    let B = M::rand(&mut r, n, 150, 1);
    let mut C = M::rand(&mut r, n, n, 2);
    let C0 = C.clone();
    unsafe {
        bs::dsyr2k_(
            &ch(b'L'),
            &ch(b'N'),
            &200,
            &150,
            &0.5,
            A.p(),
            &A.ldi(),
            B.p(),
            &B.ldi(),
            &0.0,
            C.pm(),
            &C.ldi(),
        )
    };
    let S = A.repad(0).mul(&B.t());
    let want = M::from_fn(n, n, 0, |i, j| 0.5 * (S.at(i, j) + S.at(j, i)));
    check_tri(&C, &want, &C0, false, "large dsyr2k");
    let mut C = C0.clone();
    unsafe {
        bs::dsyrk_(
            &ch(b'U'),
            &ch(b'N'),
            &200,
            &150,
            &1.0,
            A.p(),
            &A.ldi(),
            &1.0,
            C.pm(),
            &C.ldi(),
        )
    };
    let AAt = A.repad(0).mul(&A.t());
    let want = M::from_fn(n, n, 0, |i, j| AAt.at(i, j) + C0.at(i, j));
    check_tri(&C, &want, &C0, true, "large dsyrk");

    // dpotrf + dpotrs
    let S = random_spd(&mut r, n);
    let mut F = tri_only(&S, true, 3);
    assert_eq!(unsafe { potrf(b'U', &mut F) }, 0);
    let B0 = M::rand(&mut r, n, 150, 0);
    let mut X = B0.clone();
    let mut info = -1;
    unsafe {
        ls::dpotrs_(
            &ch(b'U'),
            &200,
            &150,
            F.p(),
            &F.ldi(),
            X.pm(),
            &X.ldi(),
            &mut info,
        )
    };
    assert_eq!(info, 0);
    assert_close(&S.mul(&X), &B0, 1e-11, "large dpotrs");

    // dgesv
    let G = M::rand(&mut r, n, n, 0);
    let mut LU = G.repad(1);
    let mut X = B0.clone();
    let mut ipiv = vec![0; n];
    assert_eq!(unsafe { gesv(&mut LU, &mut X, &mut ipiv) }, 0);
    assert_close(&G.mul(&X), &B0, 1e-10, "large dgesv");

    // dsyevr
    let Sym = random_sym(&mut r, n);
    let mut A = tri_only(&Sym, false, 0);
    let e = unsafe { syevr(b'V', b'A', b'L', &mut A, 0.0, 0.0, 0, 0, 1) };
    assert_eq!((e.info, e.m), (0, n));
    let Z = e.z.repad(0);
    let ZW = M::from_fn(n, n, 0, |i, j| Z.at(i, j) * e.w[j]);
    assert_close(&Sym.mul(&Z), &ZW, 1e-11, "large dsyevr residual");

    // dgesdd
    let A0 = M::rand(&mut r, n, 120, 0);
    let e = unsafe { run_svd(true, b'S', 0, &A0, 1) };
    assert_eq!(e.info, 0);
    check_svd(
        &A0,
        &e.s,
        Some(e.u.sub(n, 120)),
        Some(e.vt.sub(120, 120)),
        "large dgesdd",
    );
}
