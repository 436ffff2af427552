//! The LMI adapter (`src/lmi`): the formulation checked without solving, then solves
//! with known optima, infeasible and unbounded problems, and bad input.
#![allow(non_snake_case)]

use faer::{c64, Mat, Side};
use hsv_synth::linalg::CMat;
use hsv_synth::lmi::svec::{embed, smat, svec, svec_index, svec_len, unembed, SQRT2};
use hsv_synth::lmi::{
    LdlSolver, Lmi, LmiError, LmiProblem, LmiSettings, LmiStatus, MatrixError, RowKind,
    SparseHermitian,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_hermitian(r: &mut ChaCha8Rng, n: usize) -> CMat {
    let g = CMat::from_fn(n, n, |_, _| {
        c64::new(r.gen_range(-1.0..1.0), r.gen_range(-1.0..1.0))
    });
    CMat::from_fn(n, n, |i, j| (g[(i, j)] + g[(j, i)].conj()) * 0.5)
}

fn random_symmetric(r: &mut ChaCha8Rng, n: usize) -> Mat<f64> {
    let g = Mat::<f64>::from_fn(n, n, |_, _| r.gen_range(-1.0..1.0));
    Mat::from_fn(n, n, |i, j| 0.5 * (g[(i, j)] + g[(j, i)]))
}

fn eig_h(m: &CMat) -> Vec<f64> {
    m.self_adjoint_eigenvalues(Side::Lower).unwrap()
}

fn eig_s(m: &Mat<f64>) -> Vec<f64> {
    m.self_adjoint_eigenvalues(Side::Lower).unwrap()
}

fn max_diff_c(a: &CMat, b: &CMat) -> f64 {
    let mut d = 0.0f64;
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            d = d.max((a[(i, j)] - b[(i, j)]).norm());
        }
    }
    d
}

fn max_diff_r(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    let mut d = 0.0f64;
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            d = d.max((a[(i, j)] - b[(i, j)]).abs());
        }
    }
    d
}

fn scal(m: &CMat, a: f64) -> CMat {
    CMat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)] * a)
}

fn quiet() -> LmiSettings {
    LmiSettings::default()
}

// ---------------------------------------------------------------------------
// Formulation, without solving
// ---------------------------------------------------------------------------

/// svec of a known 3×3 matrix: upper triangle by columns, √2 off the diagonal.
#[test]
fn svec_of_known_matrix() {
    let S = Mat::from_fn(3, 3, |i, j| {
        [[1.0, 2.0, 3.0], [2.0, 4.0, 5.0], [3.0, 5.0, 6.0]][i][j]
    });
    let v = svec(S.as_ref());
    let want = [1.0, 2.0 * SQRT2, 4.0, 3.0 * SQRT2, 5.0 * SQRT2, 6.0];
    assert_eq!(v.len(), svec_len(3));
    for (a, b) in v.iter().zip(want) {
        assert!((a - b).abs() < 1e-15, "{v:?}");
    }
    assert_eq!(svec_index(0, 2), 3);
    assert_eq!(svec_index(2, 1), 4);
    assert!(max_diff_r(&smat(&v, 3), &S) < 1e-15);
    // svec(X)·svec(Y) = tr(XY)
    let mut r = ChaCha8Rng::seed_from_u64(1);
    let (X, Y) = (random_symmetric(&mut r, 5), random_symmetric(&mut r, 5));
    let dot: f64 = svec(X.as_ref())
        .iter()
        .zip(svec(Y.as_ref()))
        .map(|(a, b)| a * b)
        .sum();
    let tr: f64 = (0..5).map(|i| (&X * &Y)[(i, i)]).sum();
    assert!((dot - tr).abs() < 1e-13);
}

/// E(H) = [Re −Im; Im Re] of a known Hermitian, and its spectrum is H's, doubled.
#[test]
fn embedding_of_complex_hermitian() {
    let H = CMat::from_fn(2, 2, |i, j| {
        [
            [c64::new(2.0, 0.0), c64::new(1.0, 1.0)],
            [c64::new(1.0, -1.0), c64::new(3.0, 0.0)],
        ][i][j]
    });
    let E = embed(H.as_ref());
    let want = [
        [2.0, 1.0, 0.0, -1.0],
        [1.0, 3.0, 1.0, 0.0],
        [0.0, 1.0, 2.0, 1.0],
        [-1.0, 0.0, 1.0, 3.0],
    ];
    for i in 0..4 {
        for j in 0..4 {
            assert_eq!(E[(i, j)], want[i][j], "E[{i},{j}]");
        }
    }
    assert!(max_diff_c(&unembed(E.as_ref()), &H) == 0.0);

    let mut r = ChaCha8Rng::seed_from_u64(2);
    let H = random_hermitian(&mut r, 6);
    let eh = eig_h(&H);
    let ee = eig_s(&embed(H.as_ref()));
    for (k, l) in eh.iter().enumerate() {
        assert!((ee[2 * k] - l).abs() < 1e-12 && (ee[2 * k + 1] - l).abs() < 1e-12);
    }
}

/// A problem with a complex LMI, a real LMI, equalities and inequalities: for random x
/// the slack s = b − Ax of each cone is svec(E(F(x))), svec(F(x)), rhs − a·x.
#[test]
fn slack_reproduces_f_of_x() {
    let mut r = ChaCha8Rng::seed_from_u64(3);
    let mut p = LmiProblem::new();
    let a = p.add_variables("a", 3);
    let t = p.add_variable("t");
    assert_eq!(p.n_vars(), 4);
    assert_eq!(p.group("a"), Some(0..3));
    let (Hc, Hs): (CMat, Vec<CMat>) = (
        random_hermitian(&mut r, 4),
        (0..3).map(|_| random_hermitian(&mut r, 4)).collect(),
    );
    let mut terms: Vec<(usize, _)> = a.clone().zip(Hs.iter().map(|m| m.as_ref())).collect();
    let I4 = CMat::identity(4, 4);
    terms.push((t, I4.as_ref()));
    let k0 = p.add_hermitian_lmi(Hc.as_ref(), &terms).unwrap();
    let (S0, S1) = (random_symmetric(&mut r, 3), random_symmetric(&mut r, 3));
    let k1 = p
        .add_symmetric_lmi(S0.as_ref(), &[(1, S1.as_ref())])
        .unwrap();
    p.add_equality(&[(0, 1.0), (2, -2.0)], 0.5).unwrap();
    p.add_inequality(&[(3, 1.0)], 4.0).unwrap();
    p.add_inequality(&[(1, -1.0), (3, 0.25)], -1.0).unwrap();
    p.set_objective(&[0.0, 0.0, 0.0, 1.0]).unwrap();

    let d = p.to_clarabel();
    assert_eq!(d.q, vec![0.0, 0.0, 0.0, 1.0]);
    assert_eq!(d.P.nnz(), 0);
    assert_eq!(d.cones.len(), 4);
    assert_eq!(d.b.len(), 1 + 2 + svec_len(8) + svec_len(3));
    for _ in 0..5 {
        let x: Vec<f64> = (0..4).map(|_| r.gen_range(-2.0..2.0)).collect();
        let s = d.slack(&x);
        for blk in &d.blocks {
            let sb = &s[blk.rows.clone()];
            match blk.kind {
                RowKind::Equalities => {
                    assert!((sb[0] - (0.5 - x[0] + 2.0 * x[2])).abs() < 1e-14);
                }
                RowKind::Inequalities => {
                    assert!((sb[0] - (4.0 - x[3])).abs() < 1e-14);
                    assert!((sb[1] - (-1.0 + x[1] - 0.25 * x[3])).abs() < 1e-14);
                }
                RowKind::Lmi {
                    index,
                    cone_order,
                    embedded,
                } => {
                    let F = p.lmis()[index].evaluate(&x);
                    if index == k0 {
                        assert!(embedded && cone_order == 8);
                        let mut want = Hc.clone();
                        for (k, H) in Hs.iter().enumerate() {
                            want += scal(H, x[k]);
                        }
                        want += scal(&I4, x[t]);
                        assert!(max_diff_c(&F, &want) < 1e-14);
                        let got = smat(sb, 8);
                        assert!(max_diff_r(&got, &embed(F.as_ref())) < 1e-14);
                    } else {
                        assert_eq!(index, k1);
                        assert!(!embedded && cone_order == 3);
                        let want = &S0 + &S1 * x[1];
                        assert!(max_diff_r(&smat(sb, 3), &want) < 1e-14);
                    }
                }
            }
        }
    }
}

/// Only the nonzero coefficients reach A: a real diagonal unit entry is one nonzero,
/// the same entry of a complex LMI two (both diagonal blocks of the embedding), a
/// complex off-diagonal entry four.
#[test]
fn sparse_coefficients_stay_sparse() {
    let mut p = LmiProblem::with_variables(3);
    let one = c64::new(1.0, 0.0);
    let mut lmi = Lmi::new(5).unwrap();
    lmi.add_constant(&SparseHermitian::from_entries(5, [(0, 1, c64::new(0.0, 1.0))]).unwrap())
        .unwrap();
    lmi.add_term(0, &SparseHermitian::from_entries(5, [(2, 2, one)]).unwrap())
        .unwrap();
    lmi.add_term(
        1,
        &SparseHermitian::from_entries(5, [(3, 1, c64::new(1.0, -2.0))]).unwrap(),
    )
    .unwrap();
    // adding to an existing term sums, and a term that cancels leaves nothing
    lmi.add_term(2, &SparseHermitian::from_entries(5, [(4, 4, one)]).unwrap())
        .unwrap();
    lmi.add_term(
        2,
        &SparseHermitian::from_entries(5, [(4, 4, -one)]).unwrap(),
    )
    .unwrap();
    assert!(!lmi.is_real());
    p.add_lmi(lmi).unwrap();
    let mut real = Lmi::new(4).unwrap();
    real.add_term(0, &SparseHermitian::from_entries(4, [(1, 1, one)]).unwrap())
        .unwrap();
    assert!(real.is_real());
    p.add_lmi(real).unwrap();
    let d = p.to_clarabel();
    let col_nnz = |j: usize| d.A.colptr[j + 1] - d.A.colptr[j];
    assert_eq!(col_nnz(0), 2 + 1);
    assert_eq!(col_nnz(1), 4);
    assert_eq!(col_nnz(2), 0);
    // constant: Im part only, in the off-diagonal blocks of the embedding
    assert_eq!(d.b.iter().filter(|v| **v != 0.0).count(), 2);
}

#[test]
fn bad_input_is_an_error() {
    let mut p = LmiProblem::with_variables(2);
    let mut nh = CMat::identity(3, 3);
    nh[(0, 2)] = c64::new(0.5, 0.0);
    let I = CMat::identity(3, 3);
    let e = p
        .add_hermitian_lmi(I.as_ref(), &[(1, nh.as_ref())])
        .unwrap_err();
    assert!(
        matches!(
            e,
            LmiError::Matrix {
                lmi: Some(0),
                variable: Some(1),
                source: MatrixError::NotHermitian { row: 0, col: 2, .. }
            }
        ),
        "{e}"
    );
    let mut cd = CMat::identity(3, 3);
    cd[(1, 1)] = c64::new(1.0, 0.1);
    assert!(matches!(
        p.add_hermitian_lmi(cd.as_ref(), &[]).unwrap_err(),
        LmiError::Matrix {
            variable: None,
            source: MatrixError::ComplexDiagonal { index: 1, .. },
            ..
        }
    ));
    let mut nan = Mat::<f64>::identity(2, 2);
    nan[(1, 0)] = f64::NAN;
    assert!(matches!(
        p.add_symmetric_lmi(nan.as_ref(), &[]).unwrap_err(),
        LmiError::Matrix {
            source: MatrixError::NonFinite { row: 1, col: 0 },
            ..
        }
    ));
    let I2 = Mat::<f64>::identity(2, 2);
    let I3 = Mat::<f64>::identity(3, 3);
    assert!(matches!(
        p.add_symmetric_lmi(I2.as_ref(), &[(0, I3.as_ref())])
            .unwrap_err(),
        LmiError::SizeMismatch {
            lmi: Some(0),
            variable: Some(0),
            expected: 2,
            got: 3
        }
    ));
    let rect = Mat::<f64>::zeros(2, 3);
    assert!(matches!(
        p.add_symmetric_lmi(rect.as_ref(), &[]).unwrap_err(),
        LmiError::Matrix {
            source: MatrixError::NotSquare { rows: 2, cols: 3 },
            ..
        }
    ));
    assert!(matches!(
        p.add_symmetric_lmi(I2.as_ref(), &[(2, I2.as_ref())])
            .unwrap_err(),
        LmiError::VariableOutOfRange {
            index: 2,
            n_vars: 2
        }
    ));
    assert!(matches!(
        p.set_objective(&[1.0]).unwrap_err(),
        LmiError::ObjectiveLength {
            expected: 2,
            got: 1
        }
    ));
    assert!(matches!(
        p.add_equality(&[(0, f64::INFINITY)], 0.0).unwrap_err(),
        LmiError::NonFiniteCoefficient { index: 0, .. }
    ));
    assert!(matches!(
        p.add_inequality(&[(0, 1.0)], f64::NAN).unwrap_err(),
        LmiError::NonFiniteRhs { .. }
    ));
    assert!(matches!(Lmi::new(0).unwrap_err(), MatrixError::Empty));
    assert!(matches!(
        SparseHermitian::from_entries(2, [(2, 0, c64::new(1.0, 0.0))]).unwrap_err(),
        MatrixError::EntryOutOfRange {
            row: 2,
            col: 0,
            order: 2
        }
    ));
    let bad = LmiSettings {
        tol_feas: 0.0,
        ..LmiSettings::default()
    };
    assert!(matches!(
        p.solve(&bad).unwrap_err(),
        LmiError::Settings {
            field: "tol_feas",
            ..
        }
    ));
    // nothing was added by the failed calls
    assert!(p.lmis().is_empty() && p.equalities().is_empty() && p.inequalities().is_empty());
}

/// Round-off asymmetry (as in Q^H E Q computed in floating point) is accepted and
/// averaged away.
#[test]
fn roundoff_asymmetry_is_symmetrised() {
    let mut r = ChaCha8Rng::seed_from_u64(4);
    let mut H = random_hermitian(&mut r, 4);
    H[(0, 3)] += c64::new(1e-14, -1e-14);
    let s = SparseHermitian::from_dense(H.as_ref()).unwrap();
    let D = s.to_dense();
    for i in 0..4 {
        for j in 0..4 {
            assert_eq!(D[(i, j)], D[(j, i)].conj());
        }
    }
    assert!(max_diff_c(&D, &H) < 1e-14);
}

// ---------------------------------------------------------------------------
// Solves with known optima
// ---------------------------------------------------------------------------

/// Householder reflection: a dense symmetric orthogonal matrix.
fn reflector(r: &mut ChaCha8Rng, n: usize) -> Mat<f64> {
    let v: Vec<f64> = (0..n).map(|_| r.gen_range(-1.0..1.0)).collect();
    let vv: f64 = v.iter().map(|x| x * x).sum();
    Mat::from_fn(n, n, |i, j| {
        (if i == j { 1.0 } else { 0.0 }) - 2.0 * v[i] * v[j] / vv
    })
}

/// min t s.t. tI − A(x) ⪰ 0 for A(x) = Q diag(1 + x₁, 2 − x₁ + x₂, 3 − x₂, 1.5,
/// −1 + x₁/2 − x₂/2) Qᵀ: the first three entries sum to 6, so λmax ≥ 2, with equality
/// only at x = (1, 1).
#[test]
fn min_lambda_max_of_affine_family() {
    let mut r = ChaCha8Rng::seed_from_u64(5);
    let n = 5;
    let Q = reflector(&mut r, n);
    let rot = |d: [f64; 5]| {
        let D = Mat::from_fn(n, n, |i, j| if i == j { d[i] } else { 0.0 });
        &Q * &D * Q.transpose()
    };
    let A0 = rot([1.0, 2.0, 3.0, 1.5, -1.0]);
    let A1 = rot([1.0, -1.0, 0.0, 0.0, 0.5]);
    let A2 = rot([0.0, 1.0, -1.0, 0.0, -0.5]);
    let mut p = LmiProblem::new();
    let t = p.add_variable("t");
    let x = p.add_variables("x", 2);
    p.set_objective_coefficient(t, 1.0).unwrap();
    let (mA0, mA1, mA2) = (-&A0, -&A1, -&A2);
    let I = Mat::<f64>::identity(n, n);
    p.add_symmetric_lmi(
        mA0.as_ref(),
        &[
            (t, I.as_ref()),
            (x.start, mA1.as_ref()),
            (x.start + 1, mA2.as_ref()),
        ],
    )
    .unwrap();
    let sol = p.solve(&quiet()).unwrap();
    eprintln!(
        "lambda_max affine: {:?} t = {} x = {:?} in {} it, {:.2} ms",
        sol.status,
        sol.x[t],
        &sol.x[x.clone()],
        sol.iterations,
        sol.solve_time_s * 1e3
    );
    assert_eq!(sol.status, LmiStatus::Solved);
    assert!((sol.objective - 2.0).abs() < 1e-6, "{}", sol.objective);
    assert!((sol.x[1] - 1.0).abs() < 1e-5 && (sol.x[2] - 1.0).abs() < 1e-5);
    let Ax = &A0 + &A1 * sol.x[1] + &A2 * sol.x[2];
    assert!((eig_s(&Ax)[n - 1] - sol.x[t]).abs() < 1e-6);
}

/// min t s.t. tI − H ⪰ 0 for a complex Hermitian H (not real): t = λmax(H) (faer).
#[test]
fn complex_hermitian_lambda_max() {
    let mut r = ChaCha8Rng::seed_from_u64(6);
    for n in [2, 5, 9] {
        let H = random_hermitian(&mut r, n);
        let mut p = LmiProblem::new();
        let t = p.add_variable("t");
        p.set_objective_coefficient(t, 1.0).unwrap();
        let (mH, I) = (-&H, CMat::identity(n, n));
        p.add_hermitian_lmi(mH.as_ref(), &[(t, I.as_ref())])
            .unwrap();
        assert!(!p.lmis()[0].is_real());
        let sol = p.solve(&quiet()).unwrap();
        let want = eig_h(&H)[n - 1];
        eprintln!(
            "complex lambda_max n={n}: {:?} t = {} (faer {want}) in {} it",
            sol.status, sol.x[t], sol.iterations
        );
        assert_eq!(sol.status, LmiStatus::Solved);
        assert!(
            (sol.x[t] - want).abs() < 1e-7 * (1.0 + want.abs()),
            "{} vs {want}",
            sol.x[t]
        );
    }
}

/// min over x of λmax(H0 + x₁H1 + x₂H2) for complex Hermitian H's: the result must
/// equal λmax at the returned x, and no nearby grid point may do better. This needs
/// the imaginary parts to enter correctly (a wrong sign in the embedding would give a
/// different family).
#[test]
fn complex_affine_family_min_lambda_max() {
    let mut r = ChaCha8Rng::seed_from_u64(7);
    let n = 4;
    let Hs: Vec<CMat> = (0..3).map(|_| random_hermitian(&mut r, n)).collect();
    let mut p = LmiProblem::with_variables(3); // t, x1, x2
    p.set_objective(&[1.0, 0.0, 0.0]).unwrap();
    let (m0, m1, m2, I) = (-&Hs[0], -&Hs[1], -&Hs[2], CMat::identity(n, n));
    p.add_hermitian_lmi(
        m0.as_ref(),
        &[(0, I.as_ref()), (1, m1.as_ref()), (2, m2.as_ref())],
    )
    .unwrap();
    let sol = p.solve(&quiet()).unwrap();
    assert_eq!(sol.status, LmiStatus::Solved);
    let lam = |y: [f64; 2]| {
        let M = &Hs[0] + scal(&Hs[1], y[0]) + scal(&Hs[2], y[1]);
        eig_h(&M)[n - 1]
    };
    let xs = [sol.x[1], sol.x[2]];
    assert!(
        (lam(xs) - sol.x[0]).abs() < 1e-6,
        "{} vs {}",
        lam(xs),
        sol.x[0]
    );
    let mut best = f64::INFINITY;
    for i in -15..=15 {
        for j in -15..=15 {
            best = best.min(lam([xs[0] + 0.02 * i as f64, xs[1] + 0.02 * j as f64]));
        }
    }
    assert!(
        best >= sol.x[0] - 1e-7,
        "grid beats the LMI: {best} < {}",
        sol.x[0]
    );
}

/// Equalities and inequalities: min x₁ + x₂ s.t. [x₁ 1; 1 x₂] ⪰ 0 is 2 at (1, 1);
/// adding x₁ = x₂ keeps it, adding x₁ ≤ 1/2 moves it to (1/2, 2), value 5/2.
#[test]
fn linear_constraints_with_an_lmi() {
    let build = || {
        let mut p = LmiProblem::with_variables(2);
        p.set_objective(&[1.0, 1.0]).unwrap();
        let one = c64::new(1.0, 0.0);
        let mut l = Lmi::new(2).unwrap();
        l.add_constant(&SparseHermitian::from_entries(2, [(0, 1, one)]).unwrap())
            .unwrap();
        l.add_term(0, &SparseHermitian::from_entries(2, [(0, 0, one)]).unwrap())
            .unwrap();
        l.add_term(1, &SparseHermitian::from_entries(2, [(1, 1, one)]).unwrap())
            .unwrap();
        p.add_lmi(l).unwrap();
        p
    };
    let mut p = build();
    p.add_equality(&[(0, 1.0), (1, -1.0)], 0.0).unwrap();
    let sol = p.solve(&quiet()).unwrap();
    assert_eq!(sol.status, LmiStatus::Solved);
    assert!((sol.objective - 2.0).abs() < 1e-7 && (sol.x[0] - 1.0).abs() < 1e-6);
    let mut p = build();
    p.add_inequality(&[(0, 1.0)], 0.5).unwrap();
    let sol = p.solve(&quiet()).unwrap();
    assert_eq!(sol.status, LmiStatus::Solved);
    assert!((sol.objective - 2.5).abs() < 1e-7, "{}", sol.objective);
    assert!((sol.x[0] - 0.5).abs() < 1e-6 && (sol.x[1] - 2.0).abs() < 1e-6);
}

/// [x 1; 1 −x] has determinant −x² − 1 < 0, and its complex cousin [x j; −j −x] too:
/// no x makes either PSD. That is a status, not an error.
#[test]
fn infeasible_is_a_status() {
    for im in [false, true] {
        let mut p = LmiProblem::with_variables(1);
        let off = if im {
            c64::new(0.0, 1.0)
        } else {
            c64::new(1.0, 0.0)
        };
        let mut l = Lmi::new(2).unwrap();
        l.add_constant(&SparseHermitian::from_entries(2, [(0, 1, off)]).unwrap())
            .unwrap();
        let d = SparseHermitian::from_entries(
            2,
            [(0, 0, c64::new(1.0, 0.0)), (1, 1, c64::new(-1.0, 0.0))],
        )
        .unwrap();
        l.add_term(0, &d).unwrap();
        assert_eq!(l.is_real(), !im);
        p.add_lmi(l).unwrap();
        let sol = p.solve(&quiet()).unwrap();
        eprintln!(
            "infeasible (complex: {im}): {:?} in {} it",
            sol.status, sol.iterations
        );
        assert_eq!(sol.status, LmiStatus::Infeasible);
    }
}

/// min −x s.t. [x] ⪰ 0 is unbounded; a one-iteration limit is a status too.
#[test]
fn unbounded_and_iteration_limit_are_statuses() {
    let mut p = LmiProblem::with_variables(1);
    p.set_objective(&[-1.0]).unwrap();
    let one = Mat::<f64>::identity(1, 1);
    let zero = Mat::<f64>::zeros(1, 1);
    p.add_symmetric_lmi(zero.as_ref(), &[(0, one.as_ref())])
        .unwrap();
    assert_eq!(p.solve(&quiet()).unwrap().status, LmiStatus::Unbounded);

    let mut r = ChaCha8Rng::seed_from_u64(8);
    let H = random_hermitian(&mut r, 6);
    let mut p = LmiProblem::with_variables(1);
    p.set_objective(&[1.0]).unwrap();
    let (mH, I) = (-&H, CMat::identity(6, 6));
    p.add_hermitian_lmi(mH.as_ref(), &[(0, I.as_ref())])
        .unwrap();
    let s = LmiSettings {
        max_iter: 1,
        ..LmiSettings::default()
    };
    let sol = p.solve(&s).unwrap();
    assert_eq!(sol.status, LmiStatus::IterationLimit);
    assert_eq!(sol.iterations, 1);
}

/// QDLDL and faer's supernodal LDLᵀ solve the same dense complex LMI to the same optimum.
#[test]
fn every_ldl_solver_gives_the_same_optimum() {
    let mut r = ChaCha8Rng::seed_from_u64(9);
    let n = 8;
    let H = random_hermitian(&mut r, n);
    let mut p = LmiProblem::with_variables(1);
    p.set_objective(&[1.0]).unwrap();
    let (mH, I) = (-&H, CMat::identity(n, n));
    p.add_hermitian_lmi(mH.as_ref(), &[(0, I.as_ref())])
        .unwrap();
    let want = eig_h(&H)[n - 1];
    for ldl in [LdlSolver::Auto, LdlSolver::Qdldl, LdlSolver::Faer] {
        let s = LmiSettings {
            ldl,
            ..LmiSettings::default()
        };
        let sol = p.solve(&s).unwrap();
        eprintln!(
            "{ldl:?}: {:?} t = {} (faer eigenvalue {want})",
            sol.status, sol.x[0]
        );
        // QDLDL ends this one at clarabel's reduced tolerances (AlmostSolved)
        assert!(sol.status.is_solved(), "{ldl:?}: {:?}", sol.status);
        assert!(
            (sol.x[0] - want).abs() < 1e-7,
            "{ldl:?}: {} vs {want}",
            sol.x[0]
        );
    }
}
