//! Small dense kernels for the inner loops of the uncertainty sweeps:
//! σ̄(M) = √λ_max(MᴴM) (or of MMᴴ, whichever is smaller) with the Gram matrix's
//! eigenvalues found by cyclic Jacobi rotations, and a partial-pivoting LU solve of small
//! complex systems. For the 8×3 plant σ̄ is the root of the largest eigenvalue of a 3×3
//! Hermitian matrix: much cheaper than an SVD, and as accurate for the largest singular
//! value (λ_max is computed to relative round-off, σ̄ = √λ_max to half of it). Checked
//! against the SVD in the tests.

use crate::linalg::{c64, CMat};
use faer::Mat;

/// Sweeps of the cyclic Jacobi method; 3×3 Hermitian matrices converge in 3–5.
const MAX_SWEEPS: usize = 30;

/// σ̄(M) via the eigenvalues of the smaller Gram matrix. An empty matrix has σ̄ = 0.
pub fn sigma_max_gram(m: &CMat) -> f64 {
    let (r, c) = (m.nrows(), m.ncols());
    if r == 0 || c == 0 {
        return 0.0;
    }
    let k = r.min(c);
    // the Gram matrices of the sampled sweeps are at most 4×4: on the stack
    let mut stack = [c64::new(0.0, 0.0); 16];
    let mut heap = Vec::new();
    let g: &mut [c64] = if k * k <= stack.len() {
        &mut stack[..k * k]
    } else {
        heap.resize(k * k, c64::new(0.0, 0.0));
        &mut heap
    };
    if c <= r {
        // MᴴM, c×c
        for i in 0..c {
            for j in i..c {
                let mut acc = c64::new(0.0, 0.0);
                for l in 0..r {
                    acc += m[(l, i)].conj() * m[(l, j)];
                }
                g[i * k + j] = acc;
                g[j * k + i] = acc.conj();
            }
        }
    } else {
        // MMᴴ, r×r
        for i in 0..r {
            for j in i..r {
                let mut acc = c64::new(0.0, 0.0);
                for l in 0..c {
                    acc += m[(i, l)] * m[(j, l)].conj();
                }
                g[i * k + j] = acc;
                g[j * k + i] = acc.conj();
            }
        }
    }
    hermitian_lambda_max(g, k).max(0.0).sqrt()
}

/// Largest eigenvalue of a k×k Hermitian matrix (row-major, overwritten).
pub fn hermitian_lambda_max(h: &mut [c64], k: usize) -> f64 {
    match k {
        0 => 0.0,
        1 => h[0].re,
        2 => {
            let (a, b, g) = (h[0].re, h[3].re, h[1].norm());
            let mid = 0.5 * (a + b);
            let half = 0.5 * (a - b);
            mid + half.hypot(g)
        }
        _ => jacobi(h, k, None),
    }
}

/// Largest eigenvalue of a k×k Hermitian matrix (row-major, overwritten) and a unit
/// eigenvector for it, written to `v` (length k): closed forms up to 3×3, else the Jacobi
/// rotations of [`hermitian_lambda_max`] accumulated into the eigenvector matrix. A
/// repeated largest eigenvalue gives one vector of its eigenspace. Needs k² scratch in
/// `work`.
pub fn hermitian_top_eigenpair(h: &mut [c64], k: usize, v: &mut [c64], work: &mut [c64]) -> f64 {
    let zero = c64::new(0.0, 0.0);
    match k {
        0 => return 0.0,
        1 => {
            v[0] = c64::new(1.0, 0.0);
            return h[0].re;
        }
        2 => {
            let (a, b, g) = (h[0].re, h[3].re, h[1]);
            let lam = 0.5 * (a + b) + (0.5 * (a - b)).hypot(g.norm());
            // rows of H − λI: [a − λ, g] and [ḡ, b − λ]; null vectors [g, λ − a], [λ − b, ḡ]
            let (x, y) = (
                [g, c64::new(lam - a, 0.0)],
                [c64::new(lam - b, 0.0), g.conj()],
            );
            let (nx, ny) = (
                x[0].norm_sqr() + x[1].norm_sqr(),
                y[0].norm_sqr() + y[1].norm_sqr(),
            );
            let (w, n) = if nx >= ny { (x, nx) } else { (y, ny) };
            if n > 0.0 {
                let s = 1.0 / n.sqrt();
                v[0] = w[0] * s;
                v[1] = w[1] * s;
            } else {
                // H = a I: every vector is an eigenvector
                v[0] = c64::new(1.0, 0.0);
                v[1] = zero;
            }
            return lam;
        }
        3 => {
            if let Some(lam) = top_eigenpair_3(h, v) {
                return lam;
            }
        }
        _ => {}
    }
    let w = &mut work[..k * k];
    jacobi(h, k, Some(&mut *w));
    let top = (0..k)
        .max_by(|&a, &b| h[a * k + a].re.total_cmp(&h[b * k + b].re))
        .unwrap_or(0);
    for (i, x) in v.iter_mut().enumerate().take(k) {
        *x = w[i * k + top];
    }
    h[top * k + top].re
}

/// Cyclic Jacobi rotations on the k×k Hermitian `h` (row-major), diagonalised in place,
/// accumulated into `vectors` (k×k, set to the identity first) if given; the largest
/// eigenvalue.
fn jacobi(h: &mut [c64], k: usize, mut vectors: Option<&mut [c64]>) -> f64 {
    let zero = c64::new(0.0, 0.0);
    if let Some(w) = vectors.as_deref_mut() {
        for (i, x) in w.iter_mut().enumerate() {
            *x = if i / k == i % k {
                c64::new(1.0, 0.0)
            } else {
                zero
            };
        }
    }
    let scale: f64 = (0..k).map(|i| h[i * k + i].re.abs()).sum::<f64>();
    if scale == 0.0 {
        return 0.0;
    }
    for _ in 0..MAX_SWEEPS {
        let off: f64 = (0..k)
            .flat_map(|i| (i + 1..k).map(move |j| (i, j)))
            .map(|(i, j)| h[i * k + j].norm_sqr())
            .sum();
        if off.sqrt() <= f64::EPSILON * scale * 1e-2 {
            break;
        }
        for p in 0..k {
            for q in p + 1..k {
                let g = h[p * k + q];
                // norm_sqr().sqrt(): hypot is several times slower and the entries of these
                // Gram matrices are far from overflow
                let ga = g.norm_sqr().sqrt();
                if ga == 0.0 {
                    continue;
                }
                // unitary diagonal similarity making h_pq real: column q × φ̄, row q × φ
                let phi = g / ga;
                for i in 0..k {
                    h[i * k + q] *= phi.conj();
                }
                if let Some(w) = vectors.as_deref_mut() {
                    for i in 0..k {
                        w[i * k + q] *= phi.conj();
                    }
                }
                for j in 0..k {
                    h[q * k + j] *= phi;
                }
                // real Jacobi rotation (Numerical Recipes convention) on the Hermitian matrix
                let (a, b) = (h[p * k + p].re, h[q * k + q].re);
                let theta = (b - a) / (2.0 * ga);
                let t = if theta == 0.0 {
                    1.0
                } else {
                    theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
                };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                if let Some(w) = vectors.as_deref_mut() {
                    for r in 0..k {
                        let (wrp, wrq) = (w[r * k + p], w[r * k + q]);
                        w[r * k + p] = wrp * c - wrq * s;
                        w[r * k + q] = wrp * s + wrq * c;
                    }
                }
                for r in 0..k {
                    if r == p || r == q {
                        continue;
                    }
                    let hrp = h[r * k + p];
                    let hrq = h[r * k + q];
                    let nrp = hrp * c - hrq * s;
                    let nrq = hrp * s + hrq * c;
                    h[r * k + p] = nrp;
                    h[p * k + r] = nrp.conj();
                    h[r * k + q] = nrq;
                    h[q * k + r] = nrq.conj();
                }
                h[p * k + p] = c64::new(a - t * ga, 0.0);
                h[q * k + q] = c64::new(b + t * ga, 0.0);
                h[p * k + q] = zero;
                h[q * k + p] = zero;
            }
        }
    }
    (0..k)
        .map(|i| h[i * k + i].re)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// 1 + r below this sends [`top_eigenpair_3`] to Jacobi: λ_max keeps ~100 ε relative.
const NEAR_DOUBLE: f64 = 1e-4;

/// Closed form for 3×3 Hermitian H (the common case: 3 plant inputs): λ_max by the
/// trigonometric solution of the characteristic cubic of B = (H − qI)/p, q = tr H / 3,
/// p² = ‖H − qI‖²_F / 6 (Smith 1961), accurate to round-off relative to ‖H‖; the
/// eigenvector as the largest cross product of two rows of H − λI (for a Hermitian H the
/// bilinear cross product of two rows is orthogonal to all three). `None` when λ_max is
/// (nearly) repeated: the caller falls back to Jacobi.
fn top_eigenpair_3(h: &[c64], v: &mut [c64]) -> Option<f64> {
    let (a, b, c) = (h[0].re, h[4].re, h[8].re);
    let (x, y, z) = (h[1], h[2], h[5]); // h01, h02, h12
    let q = (a + b + c) / 3.0;
    let (ba, bb, bc) = (a - q, b - q, c - q);
    let off = x.norm_sqr() + y.norm_sqr() + z.norm_sqr();
    let p2 = (ba * ba + bb * bb + bc * bc + 2.0 * off) / 6.0;
    if p2 == 0.0 {
        return None;
    }
    let p = p2.sqrt();
    // det(B) for Hermitian B: real
    let det = ba * bb * bc + 2.0 * (x * z * y.conj()).re
        - ba * z.norm_sqr()
        - bb * y.norm_sqr()
        - bc * x.norm_sqr();
    let r = (det / (2.0 * p2 * p)).clamp(-1.0, 1.0);
    // r → −1 is a double λ_max, where λ = q + 2p cos(acos(r)/3) has an infinite slope in
    // r and loses half the digits (the error is ~ε|q|/√(1 + r))
    if 1.0 + r < NEAR_DOUBLE {
        return None;
    }
    let phi = r.acos() / 3.0;
    let lam = q + 2.0 * p * phi.cos();
    let r0 = [c64::new(a - lam, 0.0), x, y];
    let r1 = [x.conj(), c64::new(b - lam, 0.0), z];
    let r2 = [y.conj(), z.conj(), c64::new(c - lam, 0.0)];
    let cross = |u: &[c64; 3], w: &[c64; 3]| {
        [
            u[1] * w[2] - u[2] * w[1],
            u[2] * w[0] - u[0] * w[2],
            u[0] * w[1] - u[1] * w[0],
        ]
    };
    let cands = [cross(&r0, &r1), cross(&r0, &r2), cross(&r1, &r2)];
    let norms: Vec<f64> = cands
        .iter()
        .map(|c| c.iter().map(|z| z.norm_sqr()).sum())
        .collect();
    let best = (0..3).max_by(|&i, &j| norms[i].total_cmp(&norms[j]))?;
    // the cross products scale as (gap · ‖H‖)²; below this λ_max is (nearly) double and
    // the direction is unreliable
    let scale = (lam.abs() + p).powi(2);
    if norms[best] <= 1e-20 * scale * scale || norms[best].is_nan() {
        return None;
    }
    let s = 1.0 / norms[best].sqrt();
    for (vi, ci) in v.iter_mut().zip(cands[best]) {
        *vi = ci * s;
    }
    Some(lam)
}

/// Solves A X = B for square A by LU with partial pivoting; `None` if a pivot is at or
/// below `rel_singular`·max|A| (A numerically singular).
pub fn solve_small(a: &CMat, b: &CMat, rel_singular: f64) -> Option<CMat> {
    let n = a.nrows();
    debug_assert_eq!(a.ncols(), n);
    debug_assert_eq!(b.nrows(), n);
    let nr = b.ncols();
    let mut m: Vec<c64> = (0..n * n).map(|idx| a[(idx / n, idx % n)]).collect();
    let mut x: Vec<c64> = (0..n * nr).map(|idx| b[(idx / nr, idx % nr)]).collect();
    let amax = m.iter().map(|z| z.norm()).fold(0.0, f64::max);
    let tiny = rel_singular * amax.max(f64::MIN_POSITIVE);
    for k in 0..n {
        let piv = (k..n)
            .max_by(|&i, &j| m[i * n + k].norm().total_cmp(&m[j * n + k].norm()))
            .unwrap_or(k);
        if m[piv * n + k].norm() <= tiny {
            return None;
        }
        if piv != k {
            for j in 0..n {
                m.swap(k * n + j, piv * n + j);
            }
            for j in 0..nr {
                x.swap(k * nr + j, piv * nr + j);
            }
        }
        let d = m[k * n + k];
        for i in k + 1..n {
            let l = m[i * n + k] / d;
            if l == c64::new(0.0, 0.0) {
                continue;
            }
            for j in k..n {
                let t = m[k * n + j];
                m[i * n + j] -= l * t;
            }
            for j in 0..nr {
                let t = x[k * nr + j];
                x[i * nr + j] -= l * t;
            }
        }
    }
    for i in (0..n).rev() {
        let d = m[i * n + i];
        for j in 0..nr {
            let mut acc = x[i * nr + j];
            for l in i + 1..n {
                acc -= m[i * n + l] * x[l * nr + j];
            }
            x[i * nr + j] = acc / d;
        }
    }
    Some(Mat::from_fn(n, nr, |i, j| x[i * nr + j]))
}

/// A B for complex matrices (small sizes; plain loops beat a general GEMM here).
pub fn matmul(a: &CMat, b: &CMat) -> CMat {
    debug_assert_eq!(a.ncols(), b.nrows());
    let (r, k, c) = (a.nrows(), a.ncols(), b.ncols());
    let mut out = Mat::zeros(r, c);
    for j in 0..c {
        for l in 0..k {
            let blj = b[(l, j)];
            if blj == c64::new(0.0, 0.0) {
                continue;
            }
            for i in 0..r {
                out[(i, j)] += a[(i, l)] * blj;
            }
        }
    }
    out
}

/// A − B (same shape).
pub fn sub(a: &CMat, b: &CMat) -> CMat {
    let mut out = CMat::new();
    sub_into(a, b, &mut out);
    out
}

/// [`sub`] into `out` (resized), for loops that would otherwise allocate per call.
pub fn sub_into(a: &CMat, b: &CMat, out: &mut CMat) {
    out.resize_with(a.nrows(), a.ncols(), |_, _| c64::new(0.0, 0.0));
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            out[(i, j)] = a[(i, j)] - b[(i, j)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::sigma_max;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random(rng: &mut ChaCha8Rng, r: usize, c: usize) -> CMat {
        Mat::from_fn(r, c, |_, _| {
            c64::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0))
        })
    }

    #[test]
    fn gram_sigma_max_matches_svd_on_random_and_graded_matrices() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for &(r, c) in &[
            (8, 3),
            (3, 8),
            (1, 1),
            (2, 5),
            (5, 2),
            (4, 4),
            (36, 3),
            (6, 6),
        ] {
            for trial in 0..50 {
                let mut m = random(&mut rng, r, c);
                if trial % 3 == 0 {
                    // graded rows, as unscaled plant rows are
                    for i in 0..r {
                        let s = 10f64.powi((i as i32 % 5) * 2 - 4);
                        for j in 0..c {
                            m[(i, j)] *= s;
                        }
                    }
                }
                if trial % 5 == 1 && c >= 2 {
                    // rank one: repeated zero eigenvalues of the Gram matrix
                    for i in 0..r {
                        let v = m[(i, 0)];
                        for j in 0..c {
                            m[(i, j)] = v * (j as f64 + 1.0);
                        }
                    }
                }
                let svd = sigma_max(m.as_ref()).unwrap();
                let gram = sigma_max_gram(&m);
                assert!(
                    (svd - gram).abs() <= 1e-13 * svd,
                    "{r}×{c} trial {trial}: svd {svd} gram {gram}"
                );
            }
        }
    }

    #[test]
    fn sub_into_reuses_its_output_and_equals_sub() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut out = CMat::new();
        for &(r, c) in &[(8, 3), (2, 2), (5, 7)] {
            let (a, b) = (random(&mut rng, r, c), random(&mut rng, r, c));
            sub_into(&a, &b, &mut out);
            assert_eq!(out, sub(&a, &b));
        }
    }

    #[test]
    fn gram_sigma_max_of_equal_singular_values() {
        // unitary × 2: all singular values equal (a degenerate Jacobi case)
        let mut m = CMat::zeros(3, 3);
        m[(0, 1)] = c64::new(0.0, 2.0);
        m[(1, 2)] = c64::new(-2.0, 0.0);
        m[(2, 0)] = c64::new(2.0_f64.sqrt(), 2.0_f64.sqrt());
        assert!((sigma_max_gram(&m) - 2.0).abs() < 1e-15);
        assert_eq!(sigma_max_gram(&CMat::zeros(4, 3)), 0.0);
    }

    #[test]
    fn top_eigenpair_satisfies_h_v_equals_lambda_v() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for k in 1..=8 {
            for trial in 0..30 {
                let a = random(&mut rng, k, if trial % 4 == 0 { 1 } else { k });
                let h = matmul(&a, &Mat::from_fn(a.ncols(), k, |i, j| a[(j, i)].conj()));
                let mut flat: Vec<c64> = (0..k * k).map(|x| h[(x / k, x % k)]).collect();
                let mut v = vec![c64::new(0.0, 0.0); k];
                let mut work = vec![c64::new(0.0, 0.0); k * k];
                let lam = hermitian_top_eigenpair(&mut flat, k, &mut v, &mut work);
                let want = sigma_max(a.as_ref()).unwrap().powi(2);
                assert!((lam - want).abs() <= 1e-13 * want, "k {k}: {lam} vs {want}");
                let nv: f64 = v.iter().map(|z| z.norm_sqr()).sum();
                assert!((nv - 1.0).abs() < 1e-13);
                for i in 0..k {
                    let hv: c64 = (0..k).map(|j| h[(i, j)] * v[j]).sum();
                    assert!((hv - v[i] * lam).norm() <= 1e-12 * want, "k {k} row {i}");
                }
            }
        }
    }

    #[test]
    fn top_eigenpair_of_a_repeated_largest_eigenvalue_falls_back_to_jacobi() {
        let z = c64::new(0.0, 0.0);
        for diag in [[2.0, 2.0, 1.0], [3.0, 3.0, 3.0], [1.0, 4.0, 4.0]] {
            // U diag U^H with a fixed complex unitary U (a rotation and phases)
            let (c, s) = (0.6, 0.8);
            let u = [
                [c64::new(c, 0.0), c64::new(0.0, s), z],
                [c64::new(0.0, s), c64::new(c, 0.0), z],
                [z, z, c64::new(0.0, 1.0)],
            ];
            let h: Vec<c64> = (0..9)
                .map(|x| {
                    let (i, j) = (x / 3, x % 3);
                    (0..3).map(|l| u[i][l] * diag[l] * u[j][l].conj()).sum()
                })
                .collect();
            let (mut hh, mut v, mut w) = (h.clone(), vec![z; 3], vec![z; 9]);
            let lam = hermitian_top_eigenpair(&mut hh, 3, &mut v, &mut w);
            let want = diag.iter().cloned().fold(0.0, f64::max);
            assert!((lam - want).abs() < 1e-14 * want, "{diag:?}: {lam}");
            for i in 0..3 {
                let hv: c64 = (0..3).map(|j| h[i * 3 + j] * v[j]).sum();
                assert!((hv - v[i] * lam).norm() < 1e-13, "{diag:?}");
            }
        }
    }

    #[test]
    fn small_solve_reproduces_right_hand_side_and_flags_singular() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let a = random(&mut rng, 5, 5);
        let b = random(&mut rng, 5, 2);
        let x = solve_small(&a, &b, 1e-14).unwrap();
        let r = sub(&matmul(&a, &x), &b);
        assert!(sigma_max(r.as_ref()).unwrap() < 1e-13);
        let mut s = a.clone();
        for j in 0..5 {
            s[(4, j)] = s[(3, j)] * 2.0;
        }
        assert!(solve_small(&s, &b, 1e-12).is_none());
    }
}
