//! SDPs with known optima solved by clarabel, whose PSD cone runs on the
//! faer-backed BLAS/LAPACK shim (`src/linalg/lapack.rs`).
//!
//! clarabel solves `min ½xᵀPx + cᵀx  s.t.  Ax + s = b, s ∈ K`. For
//! `PSDTriangleConeT(n)` the slack is `s = svec(S)` with `S ⪰ 0`, where `svec`
//! stacks the upper triangle column by column — (0,0), (0,1), (1,1), (0,2), … —
//! and scales off-diagonal entries by √2, so that `svec(X)·svec(Y) = ⟨X, Y⟩`.
//!
//! clarabel calls `dgemm_`/`dsyrk_`/`dsyr2k_` for every PSD cone and
//! `dpotrf_`/`dpotrs_`/`dsyevr_`/`dgesdd_` for cones of order ≥ 4, so all
//! problems except the 2×2 one go through the whole dense path.
#![allow(non_snake_case, clippy::needless_range_loop)]

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolution, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use faer::{Mat, Side};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// Link the crate that defines the BLAS/LAPACK symbols.
use hsv_synth as _;

const SQRT2: f64 = std::f64::consts::SQRT_2;

/// Position of entry `(i, j)`, `i ≤ j`, in `svec` of an `n × n` matrix.
fn sidx(i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    j * (j + 1) / 2 + i
}

fn tri(n: usize) -> usize {
    n * (n + 1) / 2
}

fn svec(m: &Mat<f64>) -> Vec<f64> {
    let n = m.nrows();
    let mut v = vec![0.0; tri(n)];
    for j in 0..n {
        for i in 0..=j {
            v[sidx(i, j)] = if i == j { m[(i, i)] } else { SQRT2 * m[(i, j)] };
        }
    }
    v
}

fn smat(v: &[f64], n: usize) -> Mat<f64> {
    Mat::from_fn(n, n, |i, j| {
        let x = v[sidx(i, j)];
        if i == j {
            x
        } else {
            x / SQRT2
        }
    })
}

fn inner(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    let mut s = 0.0;
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            s += a[(i, j)] * b[(i, j)];
        }
    }
    s
}

fn eigvals(m: &Mat<f64>) -> Vec<f64> {
    m.self_adjoint_eigenvalues(Side::Lower).unwrap()
}

fn lambda_max(m: &Mat<f64>) -> f64 {
    *eigvals(m).last().unwrap()
}

fn random_sym(r: &mut ChaCha8Rng, n: usize) -> Mat<f64> {
    let g = Mat::<f64>::from_fn(n, n, |_, _| r.gen_range(-1.0..1.0));
    Mat::from_fn(n, n, |i, j| 0.5 * (g[(i, j)] + g[(j, i)]))
}

/// Sparse `rows × cols` matrix from dense column vectors.
fn csc_from_cols(rows: usize, cols: &[Vec<f64>]) -> CscMatrix<f64> {
    let (mut I, mut J, mut V) = (vec![], vec![], vec![]);
    for (j, col) in cols.iter().enumerate() {
        assert_eq!(col.len(), rows);
        for (i, &v) in col.iter().enumerate() {
            if v != 0.0 {
                I.push(i);
                J.push(j);
                V.push(v);
            }
        }
    }
    CscMatrix::new_from_triplets(rows, cols.len(), I, J, V)
}

/// Solve `min cᵀx s.t. b − Ax ∈ cones` (A given by columns) and report time.
fn solve(
    tag: &str,
    c: &[f64],
    a_cols: &[Vec<f64>],
    b: &[f64],
    cones: &[SupportedConeT<f64>],
) -> DefaultSolution<f64> {
    let nvar = c.len();
    let P = CscMatrix::<f64>::zeros((nvar, nvar));
    let A = csc_from_cols(b.len(), a_cols);
    let settings = DefaultSettings::<f64> {
        verbose: false,
        ..Default::default()
    };
    let t0 = Instant::now();
    let mut solver = DefaultSolver::new(&P, c, &A, b, cones, settings).unwrap();
    solver.solve();
    let sol = solver.solution;
    eprintln!(
        "{tag}: {:?} obj {:.10} in {} iterations, {:.1} ms",
        sol.status,
        sol.obj_val,
        sol.iterations,
        t0.elapsed().as_secs_f64() * 1e3
    );
    assert_eq!(sol.status, SolverStatus::Solved, "{tag}");
    sol
}

/// `min t s.t. tI − (A0 + Σ xᵢAᵢ) ⪰ 0`: variables `(t, x₁, …)`.
fn lambda_max_sdp(tag: &str, A0: &Mat<f64>, As: &[Mat<f64>]) -> (f64, Vec<f64>, Mat<f64>) {
    let n = A0.nrows();
    let I = Mat::<f64>::identity(n, n);
    let mut c = vec![0.0; 1 + As.len()];
    c[0] = 1.0;
    // s = b − A[t; x] = svec(tI − A0 − Σ xᵢAᵢ)
    let b: Vec<f64> = svec(A0).iter().map(|v| -v).collect();
    let mut cols = vec![svec(&I).iter().map(|v| -v).collect::<Vec<_>>()];
    cols.extend(As.iter().map(svec));
    let sol = solve(tag, &c, &cols, &b, &[SupportedConeT::PSDTriangleConeT(n)]);
    let Z = smat(&sol.z, n);
    (sol.x[0], sol.x[1..].to_vec(), Z)
}

fn affine(A0: &Mat<f64>, As: &[Mat<f64>], x: &[f64]) -> Mat<f64> {
    let mut M = A0.clone();
    for (Ai, &xi) in As.iter().zip(x) {
        M += Ai * xi;
    }
    M
}

/// Check that `Z` (clarabel's dual) certifies `t` as the optimum of
/// `min_x λmax(A0 + Σ xᵢAᵢ)`: Z ⪰ 0, tr Z = 1, ⟨Aᵢ, Z⟩ = 0, ⟨A0, Z⟩ = t. Then
/// λmax(A(x)) ≥ ⟨A(x), Z⟩ = ⟨A0, Z⟩ for every x.
fn check_dual_certificate(A0: &Mat<f64>, As: &[Mat<f64>], Z: &Mat<f64>, t: f64, tol: f64) {
    let n = A0.nrows();
    let ev = eigvals(Z);
    assert!(ev[0] >= -tol, "Z not PSD: {}", ev[0]);
    let trace: f64 = (0..n).map(|i| Z[(i, i)]).sum();
    assert!((trace - 1.0).abs() < tol, "tr Z = {trace}");
    for Ai in As {
        assert!(inner(Ai, Z).abs() < tol, "<Ai, Z> = {}", inner(Ai, Z));
    }
    assert!(
        (inner(A0, Z) - t).abs() < tol,
        "dual {} vs primal {t}",
        inner(A0, Z)
    );
}

// ---------------------------------------------------------------------------
// (a) 2×2 by hand
// ---------------------------------------------------------------------------

/// `min t s.t. tI − [[a, b], [b, c]] ⪰ 0` has optimum
/// `λmax = (a + c)/2 + √(((a − c)/2)² + b²)`.
#[test]
fn sdp_2x2_largest_eigenvalue_closed_form() {
    for &(a, b, c) in &[
        (1.0, 0.0, 2.0),
        (3.0, -2.0, 1.0),
        (-0.5, 0.7, -1.5),
        (2.0, 1.0, 2.0),
    ] {
        let M = Mat::from_fn(2, 2, |i, j| [[a, b], [b, c]][i][j]);
        let (t, _, Z) = lambda_max_sdp(&format!("2x2 ({a},{b},{c})"), &M, &[]);
        let want = 0.5 * (a + c) + (0.25 * (a - c) * (a - c) + b * b).sqrt();
        assert!((t - want).abs() < 1e-6, "t = {t}, want {want}");
        check_dual_certificate(&M, &[], &Z, t, 1e-6);
    }
}

// ---------------------------------------------------------------------------
// (b) minimise the largest eigenvalue of an affine family
// ---------------------------------------------------------------------------

/// Householder reflection `I − 2vvᵀ/vᵀv`: a dense symmetric orthogonal matrix.
fn reflector(r: &mut ChaCha8Rng, n: usize) -> Mat<f64> {
    let v: Vec<f64> = (0..n).map(|_| r.gen_range(-1.0..1.0)).collect();
    let vv: f64 = v.iter().map(|x| x * x).sum();
    Mat::from_fn(n, n, |i, j| {
        (if i == j { 1.0 } else { 0.0 }) - 2.0 * v[i] * v[j] / vv
    })
}

/// `A(x) = Q diag(1 + x₁, 2 − x₁ + x₂, 3 − x₂, 1.5, −1 + x₁/2 − x₂/2) Qᵀ` with
/// a dense orthogonal `Q`. `λmax(A(x))` is the max of the diagonal's affine
/// entries; the first three sum to 6, so the max is ≥ 2, with equality only at
/// `x = (1, 1)` (where the other two are 1.5 and −1).
#[test]
fn sdp_min_lambda_max_known_optimum() {
    let mut r = ChaCha8Rng::seed_from_u64(21);
    let n = 5;
    let Q = reflector(&mut r, n);
    let rot = |d: [f64; 5]| {
        let D = Mat::from_fn(n, n, |i, j| if i == j { d[i] } else { 0.0 });
        &Q * &D * Q.transpose()
    };
    let A0 = rot([1.0, 2.0, 3.0, 1.5, -1.0]);
    let A1 = rot([1.0, -1.0, 0.0, 0.0, 0.5]);
    let A2 = rot([0.0, 1.0, -1.0, 0.0, -0.5]);
    let As = [A1, A2];
    let (t, x, Z) = lambda_max_sdp("lambda_max 5x5 known", &A0, &As);
    assert!((t - 2.0).abs() < 1e-6, "t = {t}");
    assert!(
        (x[0] - 1.0).abs() < 1e-5 && (x[1] - 1.0).abs() < 1e-5,
        "x = {x:?}"
    );
    assert!((lambda_max(&affine(&A0, &As, &x)) - 2.0).abs() < 1e-6);
    check_dual_certificate(&A0, &As, &Z, t, 1e-6);
}

/// Random dense 6×6 family: the returned `t` must equal `λmax(A(x*))` (faer),
/// be certified by the dual `Z`, and no point of a grid around `x*` may do
/// better.
#[test]
fn sdp_min_lambda_max_random_family() {
    let mut r = ChaCha8Rng::seed_from_u64(22);
    let n = 6;
    let A0 = random_sym(&mut r, n);
    let As = [random_sym(&mut r, n), random_sym(&mut r, n)];
    let (t, x, Z) = lambda_max_sdp("lambda_max 6x6 random", &A0, &As);
    let lm = lambda_max(&affine(&A0, &As, &x));
    assert!((lm - t).abs() < 1e-6, "t = {t}, λmax(A(x*)) = {lm}");
    check_dual_certificate(&A0, &As, &Z, t, 1e-6);
    let mut best = f64::INFINITY;
    for i in -20..=20 {
        for j in -20..=20 {
            let y = [x[0] + 0.025 * i as f64, x[1] + 0.025 * j as f64];
            best = best.min(lambda_max(&affine(&A0, &As, &y)));
        }
    }
    assert!(best >= t - 1e-7, "grid point beats the SDP: {best} < {t}");
    assert!(best <= t + 1e-6, "grid should contain x* itself");
}

// ---------------------------------------------------------------------------
// (c) larger PSD cones with known optima
// ---------------------------------------------------------------------------

/// `max ⟨J, X⟩ s.t. tr X = 1, X_ij = 0 (ij ∈ E), X ⪰ 0` — the Lovász theta
/// function, as `min cᵀx` over `x = svec(X)`.
fn lovasz_theta(tag: &str, n: usize, edges: &[(usize, usize)]) -> (f64, Mat<f64>) {
    let d = tri(n);
    let J = Mat::<f64>::from_fn(n, n, |_, _| 1.0);
    let c: Vec<f64> = svec(&J).iter().map(|v| -v).collect();
    // rows: d PSD rows (s = x), then 1 + |E| equality rows
    let m = d + 1 + edges.len();
    let mut cols = vec![vec![0.0; m]; d];
    let mut b = vec![0.0; m];
    for k in 0..d {
        cols[k][k] = -1.0;
    }
    for i in 0..n {
        cols[sidx(i, i)][d] = 1.0;
    }
    b[d] = 1.0;
    for (e, &(i, j)) in edges.iter().enumerate() {
        cols[sidx(i, j)][d + 1 + e] = 1.0;
    }
    let cones = [
        SupportedConeT::PSDTriangleConeT(n),
        SupportedConeT::ZeroConeT(1 + edges.len()),
    ];
    let sol = solve(tag, &c, &cols, &b, &cones);
    (-sol.obj_val, smat(&sol.x, n))
}

/// θ(Petersen) = 4, a 10×10 PSD cone.
#[test]
fn sdp_lovasz_theta_petersen_is_4() {
    let mut edges = vec![];
    for i in 0..5 {
        edges.push((i, (i + 1) % 5)); // outer cycle
        edges.push((5 + i, 5 + (i + 2) % 5)); // inner pentagram
        edges.push((i, 5 + i)); // spokes
    }
    let (theta, X) = lovasz_theta("theta(Petersen) 10x10", 10, &edges);
    assert!((theta - 4.0).abs() < 1e-6, "theta = {theta}");
    assert!(eigvals(&X)[0] > -1e-7);
    for &(i, j) in &edges {
        assert!(X[(i, j)].abs() < 1e-7);
    }
}

/// θ(C₅) = √5 (Lovász 1979), a 5×5 PSD cone.
#[test]
fn sdp_lovasz_theta_pentagon_is_sqrt5() {
    let edges: Vec<_> = (0..5).map(|i| (i, (i + 1) % 5)).collect();
    let (theta, _) = lovasz_theta("theta(C5) 5x5", 5, &edges);
    assert!((theta - 5f64.sqrt()).abs() < 1e-6, "theta = {theta}");
}

/// Goemans–Williamson max-cut relaxation `max ¼⟨L, X⟩ s.t. diag X = 1, X ⪰ 0`
/// of the 8-cycle: bipartite, so the relaxation is tight at 8 (upper bound
/// ¼ λmax(L) tr X = ¼·4·8).
#[test]
fn sdp_maxcut_even_cycle_is_tight() {
    let n = 8;
    let d = tri(n);
    let L = Mat::<f64>::from_fn(n, n, |i, j| {
        if i == j {
            2.0
        } else if (i + 1) % n == j || (j + 1) % n == i {
            -1.0
        } else {
            0.0
        }
    });
    let c: Vec<f64> = svec(&L).iter().map(|v| -0.25 * v).collect();
    let m = d + n;
    let mut cols = vec![vec![0.0; m]; d];
    let mut b = vec![0.0; m];
    for k in 0..d {
        cols[k][k] = -1.0;
    }
    for i in 0..n {
        cols[sidx(i, i)][d + i] = 1.0;
        b[d + i] = 1.0;
    }
    let cones = [
        SupportedConeT::PSDTriangleConeT(n),
        SupportedConeT::ZeroConeT(n),
    ];
    let sol = solve("maxcut C8 8x8", &c, &cols, &b, &cones);
    assert!((-sol.obj_val - 8.0).abs() < 1e-6, "cut = {}", -sol.obj_val);
}

/// `min ⟨C, X⟩ s.t. tr X = 1, X ⪰ 0` equals `λmin(C)`; 20×20 random `C`.
#[test]
fn sdp_min_eigenvalue_20x20() {
    let mut r = ChaCha8Rng::seed_from_u64(23);
    let n = 20;
    let d = tri(n);
    let C = random_sym(&mut r, n);
    let c = svec(&C);
    let m = d + 1;
    let mut cols = vec![vec![0.0; m]; d];
    let mut b = vec![0.0; m];
    for k in 0..d {
        cols[k][k] = -1.0;
    }
    for i in 0..n {
        cols[sidx(i, i)][d] = 1.0;
    }
    b[d] = 1.0;
    let cones = [
        SupportedConeT::PSDTriangleConeT(n),
        SupportedConeT::ZeroConeT(1),
    ];
    let sol = solve("lambda_min 20x20", &c, &cols, &b, &cones);
    let want = eigvals(&C)[0];
    assert!(
        (sol.obj_val - want).abs() < 1e-6,
        "{} vs {want}",
        sol.obj_val
    );
}

/// Sparse (tridiagonal) pattern, so clarabel's chordal decomposition splits the
/// cone and later completes the PSD slack: `min t s.t. tI − T ⪰ 0` for the
/// Toeplitz tridiagonal `T = tridiag(b, a, b)` of order 12, whose largest
/// eigenvalue is `a + 2|b| cos(π/13)`.
#[test]
fn sdp_chordal_tridiagonal_lambda_max() {
    let (n, a, bb) = (12, 1.0, -0.5);
    let T = Mat::<f64>::from_fn(n, n, |i, j| {
        if i == j {
            a
        } else if i.abs_diff(j) == 1 {
            bb
        } else {
            0.0
        }
    });
    let (t, _, Z) = lambda_max_sdp("chordal tridiag 12x12", &T, &[]);
    let want = a + 2.0 * f64::abs(bb) * (std::f64::consts::PI / (n as f64 + 1.0)).cos();
    assert!((t - want).abs() < 1e-6, "t = {t}, want {want}");
    check_dual_certificate(&T, &[], &Z, t, 1e-6);
}

/// Banded pattern (bandwidth 4, order 24): chordal decomposition into
/// overlapping cliques with separators of order 4, so completing the dual
/// afterwards runs clarabel's dense Cholesky factor + solve (`dpotrf_`,
/// `dpotrs_`) on the separators. Optimum `λmax(T)` (faer); the completed dual
/// must be a valid certificate.
#[test]
fn sdp_chordal_banded_lambda_max_with_dual_completion() {
    let mut r = ChaCha8Rng::seed_from_u64(24);
    let (n, bw) = (24, 4);
    let G = random_sym(&mut r, n);
    let T = Mat::<f64>::from_fn(
        n,
        n,
        |i, j| if i.abs_diff(j) <= bw { G[(i, j)] } else { 0.0 },
    );
    let (t, _, Z) = lambda_max_sdp("chordal banded 24x24", &T, &[]);
    let want = lambda_max(&T);
    assert!((t - want).abs() < 1e-6, "t = {t}, want {want}");
    check_dual_certificate(&T, &[], &Z, t, 1e-6);
}
