//! The nonsmooth BFGS minimizer against closed-form minima: smooth, polyhedral, nonsmooth
//! Rosenbrock-type and eigenvalue problems, plus the stopping rules, +∞ regions, the
//! minimum-norm QP and settings validation.

use hsv_synth::synthesis::optim::bfgs::NonsmoothBfgsSettings as BfgsSettings;
use hsv_synth::synthesis::optim::bfgs::*;
use nalgebra::{DMatrix, SymmetricEigen};

fn eval(value: f64, gradient: Vec<f64>) -> Evaluation {
    Evaluation { value, gradient }
}

/// The derivative of |v| on the active piece: +1 at v = 0 (the piece +v), never the 0 of
/// `f64::signum`-like conventions, which is a Clarke subgradient but not the gradient of a
/// piece, and need not give a descent direction at a kink.
fn sign(v: f64) -> f64 {
    if v >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// At a kink the stationarity measure certifies a point only to about the sampling radius
/// (gradients from both sides of the kink within the radius combine to ~0), so with the
/// default radius 1e-4 f is known to ~1e-4; these settings ask for ~1e-8.
fn precise() -> BfgsSettings {
    BfgsSettings {
        sampling_radius: 1e-8,
        ..BfgsSettings::default()
    }
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// f = ½ Σ λ_i (x_i − c_i)² with λ_i log-spaced over [1, 1e4], in a rotated basis so
/// that the Hessian is not diagonal: f = ½ (x − c)ᵀ Qᵀ Λ Q (x − c).
#[test]
fn ill_conditioned_quadratic_reaches_the_minimizer() {
    let n = 10;
    let lambda: Vec<f64> = (0..n)
        .map(|i| 10f64.powf(4.0 * i as f64 / (n - 1) as f64))
        .collect();
    let center: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin() + 0.5).collect();
    // An orthogonal Q: product of Householder reflections of fixed vectors.
    let mut q = DMatrix::<f64>::identity(n, n);
    for r in 0..3 {
        let v = DMatrix::from_fn(n, 1, |i, _| ((i + 1) as f64 * (r as f64 + 1.3)).cos());
        let v = &v / v.norm();
        let reflection = DMatrix::identity(n, n) - (&v * v.transpose()) * 2.0;
        q = reflection * q;
    }
    let hessian = q.transpose() * DMatrix::from_diagonal(&lambda.clone().into()) * &q;
    let f = |x: &[f64]| {
        let e = DMatrix::from_fn(n, 1, |i, _| x[i] - center[i]);
        let g = &hessian * &e;
        eval(0.5 * e.dot(&g), g.iter().copied().collect())
    };
    let settings = BfgsSettings {
        stationarity_tolerance: 1e-11,
        ..BfgsSettings::default()
    };
    let result = minimize(f, &vec![0.0; n], &settings).unwrap();
    assert!(
        matches!(
            result.status,
            BfgsStatus::Stationary | BfgsStatus::StepTooSmall
        ),
        "{:?}",
        result.status
    );
    let error = distance(&result.x, &center);
    assert!(error < 1e-8, "‖x − x*‖ = {error:e}");
    assert!(result.value < 1e-14, "f = {:e}", result.value);
    // BFGS is superlinear on a quadratic: far fewer than the budget.
    assert!(result.iterations < 100, "{} iterations", result.iterations);
}

/// f = |x1| + 2|x2| + (x3 − 1)²: minimum 0 at (0, 0, 1), two kinks at the minimizer.
#[test]
fn separable_nonsmooth_convex_function() {
    let f = |x: &[f64]| {
        eval(
            x[0].abs() + 2.0 * x[1].abs() + (x[2] - 1.0).powi(2),
            vec![sign(x[0]), 2.0 * sign(x[1]), 2.0 * (x[2] - 1.0)],
        )
    };
    let result = minimize(f, &[1.3, -0.7, 3.0], &precise()).unwrap();
    println!(
        "|x1| + 2|x2| + (x3 − 1)²: {} iterations, f = {:e}, {:?}",
        result.iterations, result.value, result.status
    );
    assert!(
        result.value < 1e-6,
        "f = {:e} ({:?})",
        result.value,
        result.status
    );
    assert!(distance(&result.x, &[0.0, 0.0, 1.0]) < 1e-3);
}

/// Polyhedral functions max_i (a_iᵀx + b_i) with minima by hand.
#[test]
fn polyhedral_max_of_affine_functions() {
    // max_i |x_i − c_i| as the max of 2n affine pieces: minimum 0 at c.
    let c = [0.5, -1.0, 2.0, 0.25, -0.75];
    let f = |x: &[f64]| {
        let (i, value) = x
            .iter()
            .zip(&c)
            .map(|(xi, ci)| (xi - ci).abs())
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |best, (i, v)| {
                if v > best.1 {
                    (i, v)
                } else {
                    best
                }
            });
        let mut g = vec![0.0; c.len()];
        g[i] = sign(x[i] - c[i]);
        eval(value, g)
    };
    let result = minimize(f, &[0.0; 5], &precise()).unwrap();
    println!(
        "max |x_i − c_i|: {} iterations, f = {:e}, {:?}",
        result.iterations, result.value, result.status
    );
    assert!(
        result.value < 1e-6,
        "f = {:e} ({:?})",
        result.value,
        result.status
    );

    // max(x1 + x2 + 1, x1 − x2, −x1 + 2): the three pieces meet at (3/4, −1/2), where 0 is
    // the convex combination ¼(1, 1) + ¼(1, −1) + ½(−1, 0) of their gradients; min 5/4.
    let pieces = [([1.0, 1.0], 1.0), ([1.0, -1.0], 0.0), ([-1.0, 0.0], 2.0)];
    let f = |x: &[f64]| {
        let (a, b) = pieces
            .iter()
            .max_by(|p, q| {
                let vp = p.0[0] * x[0] + p.0[1] * x[1] + p.1;
                let vq = q.0[0] * x[0] + q.0[1] * x[1] + q.1;
                vp.total_cmp(&vq)
            })
            .unwrap();
        eval(a[0] * x[0] + a[1] * x[1] + b, a.to_vec())
    };
    let result = minimize(f, &[-2.0, 3.0], &precise()).unwrap();
    println!(
        "max of 3 affine: {} iterations, f − 5/4 = {:e}, {:?}",
        result.iterations,
        result.value - 1.25,
        result.status
    );
    assert!(
        (result.value - 1.25).abs() < 1e-6,
        "f = {} ({:?})",
        result.value,
        result.status
    );
    assert!(
        result.value >= 1.25 - 1e-15,
        "below the minimum: {}",
        result.value
    );
    assert!(distance(&result.x, &[0.75, -0.5]) < 1e-5);
}

fn nonsmooth_rosenbrock(x: &[f64]) -> Evaluation {
    let r = x[0] * x[0] - x[1];
    let s = sign(r);
    eval(
        8.0 * r.abs() + (1.0 - x[0]).powi(2),
        vec![16.0 * s * x[0] - 2.0 * (1.0 - x[0]), -8.0 * s],
    )
}

/// Lewis & Overton's nonsmooth Rosenbrock 8|x1² − x2| + (1 − x1)²: the iterates must
/// follow the curved kink x2 = x1² to (1, 1).
#[test]
fn nonsmooth_rosenbrock_from_the_classic_start() {
    let result = minimize(nonsmooth_rosenbrock, &[-1.2, 1.0], &BfgsSettings::default()).unwrap();
    println!(
        "nonsmooth Rosenbrock: {} iterations, {} evaluations, f = {:e}, {:?}",
        result.iterations, result.evaluations, result.value, result.status
    );
    assert!(
        result.value < 1e-6,
        "f = {:e} ({:?})",
        result.value,
        result.status
    );
    assert!(distance(&result.x, &[1.0, 1.0]) < 1e-3);
}

/// Nesterov's nonsmooth Chebyshev–Rosenbrock for n = 2: ¼(x1 − 1)² + |x2 − 2x1² + 1|,
/// minimum 0 at (1, 1), from Nesterov's start (−1, 1). That start lies on the kink, where
/// minus the gradient of the piece returned is an ascent direction: the first search fails
/// and only the retry along the bundle of trial gradients gets going.
#[test]
fn nesterov_chebyshev_rosenbrock_n2() {
    let f = |x: &[f64]| {
        let r = x[1] - 2.0 * x[0] * x[0] + 1.0;
        let s = sign(r);
        eval(
            0.25 * (x[0] - 1.0).powi(2) + r.abs(),
            vec![0.5 * (x[0] - 1.0) - 4.0 * s * x[0], s],
        )
    };
    let result = minimize(f, &[-1.0, 1.0], &BfgsSettings::default()).unwrap();
    println!(
        "Chebyshev–Rosenbrock: {} iterations, {} evaluations, f = {:e}, {:?}",
        result.iterations, result.evaluations, result.value, result.status
    );
    assert!(
        result.value < 1e-6,
        "f = {:e} ({:?})",
        result.value,
        result.status
    );
    assert!(distance(&result.x, &[1.0, 1.0]) < 1e-2);
    assert!(result.hessian_resets >= 1);
}

/// λmax(A0 + Σ x_i A_i) and its gradient (vᵀA_i v)_i for a top unit eigenvector v.
fn lambda_max(a0: &DMatrix<f64>, basis: &[DMatrix<f64>], x: &[f64]) -> Evaluation {
    let mut a = a0.clone();
    for (xi, ai) in x.iter().zip(basis) {
        a += ai * *xi;
    }
    let eigen = SymmetricEigen::new(a);
    let top = eigen.eigenvalues.imax();
    let v = eigen.eigenvectors.column(top);
    let gradient = basis
        .iter()
        .map(|ai| (v.transpose() * ai * v)[(0, 0)])
        .collect();
    eval(eigen.eigenvalues[top], gradient)
}

/// λmax(diag(1 + x, 1 − x) + c offdiag) = 1 + √(x² + c²): minimum 1 + |c| at x = 0.
#[test]
fn max_eigenvalue_of_a_2x2_family() {
    let c = 0.5;
    let a0 = DMatrix::from_row_slice(2, 2, &[1.0, c, c, 1.0]);
    let basis = [DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0])];
    let result = minimize(
        |x: &[f64]| lambda_max(&a0, &basis, x),
        &[2.0],
        &BfgsSettings::default(),
    )
    .unwrap();
    println!(
        "λmax, 2 × 2: {} iterations, {} evaluations, λmax − min = {:e}, {:?}",
        result.iterations,
        result.evaluations,
        result.value - 1.5,
        result.status
    );
    assert!(
        (result.value - 1.5).abs() < 1e-9,
        "λmax = {} ({:?})",
        result.value,
        result.status
    );
    assert!(result.x[0].abs() < 1e-4, "x = {}", result.x[0]);
}

/// λmax(A0 + Σ x_i A_i) with the A_i a (non-orthogonal) basis of the 5-dimensional space of
/// trace-free symmetric 3 × 3 matrices: λmax(A) ≥ tr(A)/3 = tr(A0)/3 with equality only at
/// A = (tr(A0)/3) I, so the minimum is tr(A0)/3, attained with a triple eigenvalue (a
/// genuinely nonsmooth minimizer), at the x* solving Σ x_i A_i = (tr A0/3) I − A0.
#[test]
fn max_eigenvalue_with_a_triple_eigenvalue_at_the_minimum() {
    let sym = |d: [f64; 3], o: [f64; 3]| {
        DMatrix::from_row_slice(
            3,
            3,
            &[d[0], o[0], o[1], o[0], d[1], o[2], o[1], o[2], d[2]],
        )
    };
    let basis = [
        sym([1.0, -1.0, 0.0], [0.3, 0.0, 0.0]),
        sym([0.0, 1.0, -1.0], [0.0, 0.2, 0.0]),
        sym([0.0, 0.0, 0.0], [1.0, 0.5, 0.0]),
        sym([0.5, 0.0, -0.5], [0.0, 1.0, 0.4]),
        sym([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
    ];
    let a0 = sym([3.0, 1.0, -1.0], [0.7, -0.4, 1.1]);
    let minimum = a0.trace() / 3.0;

    // x*: the 6 independent entries of Σ x_i A_i = (tr A0/3) I − A0 (one is redundant
    // as everything is trace free), solved by least squares.
    let entries = |m: &DMatrix<f64>| {
        vec![
            m[(0, 0)],
            m[(1, 1)],
            m[(2, 2)],
            m[(0, 1)],
            m[(0, 2)],
            m[(1, 2)],
        ]
    };
    let columns: Vec<f64> = basis.iter().flat_map(entries).collect();
    let system = DMatrix::from_column_slice(6, 5, &columns);
    let rhs =
        DMatrix::from_column_slice(6, 1, &entries(&(DMatrix::identity(3, 3) * minimum - &a0)));
    let x_star = system.clone().svd(true, true).solve(&rhs, 1e-12).unwrap();
    assert!((&system * &x_star - &rhs).norm() < 1e-12);

    let result = minimize(
        |x: &[f64]| lambda_max(&a0, &basis, x),
        &[0.0; 5],
        &precise(),
    )
    .unwrap();
    println!(
        "λmax, triple eigenvalue: {} iterations, {} evaluations, λmax − min = {:e}, {:?}",
        result.iterations,
        result.evaluations,
        result.value - minimum,
        result.status
    );
    assert!(result.value >= minimum - 1e-12);
    assert!(
        result.value - minimum < 1e-6,
        "λmax − min = {:e} ({:?})",
        result.value - minimum,
        result.status
    );
    let x_star: Vec<f64> = x_star.iter().copied().collect();
    assert!(distance(&result.x, &x_star) < 1e-4);
}

/// With a target, the run stops at the first evaluation with f ≤ target.
#[test]
fn target_stops_at_the_first_point_below_it() {
    let target = 0.05;
    let mut values = Vec::new();
    let f = |x: &[f64]| {
        let e = nonsmooth_rosenbrock(x);
        values.push(e.value);
        e
    };
    let settings = BfgsSettings {
        target: Some(target),
        ..BfgsSettings::default()
    };
    let result = minimize(f, &[-1.2, 1.0], &settings).unwrap();
    assert_eq!(result.status, BfgsStatus::TargetReached);
    assert!(result.value <= target);
    assert_eq!(result.evaluations, values.len());
    let first = values.iter().position(|&v| v <= target).unwrap();
    assert_eq!(
        first,
        values.len() - 1,
        "evaluated past the first point below"
    );
    assert_eq!(result.value, values[first]);
    assert_eq!(result.history.last().unwrap().value, result.value);

    // A start already below the target takes no step.
    let result = minimize(nonsmooth_rosenbrock, &[1.0, 1.0], &settings).unwrap();
    assert_eq!(result.status, BfgsStatus::TargetReached);
    assert_eq!((result.iterations, result.evaluations), (0, 1));
}

/// f = (x − 2)² on x < 3 and +∞ beyond: a huge first step lands in the +∞ region and must
/// be cut back, never accepted.
#[test]
fn infinite_region_is_backtracked_from() {
    let mut evaluated_infinite = false;
    let f = |x: &[f64]| {
        if x[0] < 3.0 {
            eval((x[0] - 2.0).powi(2), vec![2.0 * (x[0] - 2.0)])
        } else {
            evaluated_infinite = true;
            eval(f64::INFINITY, vec![f64::NAN])
        }
    };
    let settings = BfgsSettings {
        initial_inverse_hessian_scale: Some(1e6),
        ..BfgsSettings::default()
    };
    let result = minimize(f, &[0.0], &settings).unwrap();
    assert!(evaluated_infinite, "the first step should overshoot");
    assert!((result.x[0] - 2.0).abs() < 1e-8, "x = {}", result.x[0]);
    assert!(result.history.iter().all(|log| log.value.is_finite()));

    // NaN is treated as +∞ is.
    let f = |x: &[f64]| {
        if x[0] < 3.0 {
            eval((x[0] - 2.0).powi(2), vec![2.0 * (x[0] - 2.0)])
        } else {
            eval(f64::NAN, vec![0.0])
        }
    };
    let result = minimize(f, &[0.0], &settings).unwrap();
    assert!((result.x[0] - 2.0).abs() < 1e-8, "x = {}", result.x[0]);
}

#[test]
fn non_finite_start_is_an_error() {
    let settings = BfgsSettings::default();
    let inf = minimize(|_| eval(f64::INFINITY, vec![0.0]), &[4.0], &settings);
    assert_eq!(
        inf.unwrap_err(),
        NonsmoothError::NonFiniteStart {
            value: f64::INFINITY
        }
    );
    let nan = minimize(|_| eval(f64::NAN, vec![0.0]), &[4.0], &settings);
    assert!(matches!(
        nan.unwrap_err(),
        NonsmoothError::NonFiniteStart { value } if value.is_nan()
    ));
    let gradient = minimize(|_| eval(1.0, vec![0.0, f64::NAN]), &[4.0, 1.0], &settings);
    assert_eq!(
        gradient.unwrap_err(),
        NonsmoothError::NonFiniteStartGradient { index: 1 }
    );
    let length = minimize(|_| eval(1.0, vec![0.0]), &[4.0, 1.0], &settings);
    assert_eq!(
        length.unwrap_err(),
        NonsmoothError::GradientLength {
            given: 1,
            expected: 2
        }
    );
}

#[test]
fn min_norm_in_hull_closed_forms() {
    let close = |a: &[f64], b: &[f64]| distance(a, b) < 1e-14;

    let (w, v, norm) = min_norm_in_hull(&[vec![1.0, 2.0], vec![-1.0, -2.0]]);
    assert!(norm < 1e-15, "{norm}");
    assert!(close(&w, &[0.5, 0.5]), "{w:?}");
    assert!(close(&v, &[0.0, 0.0]));

    let (w, v, norm) = min_norm_in_hull(&[vec![1.0, 0.0], vec![0.0, 1.0]]);
    assert!(close(&w, &[0.5, 0.5]), "{w:?}");
    assert!(close(&v, &[0.5, 0.5]));
    assert!((norm - 0.5f64.sqrt()).abs() < 1e-15);

    let (w, v, norm) = min_norm_in_hull(&[vec![3.0, -4.0]]);
    assert_eq!((w, v, norm), (vec![1.0], vec![3.0, -4.0], 5.0));

    // The standard simplex in ℝ³: its centroid, norm 1/√3.
    let (w, _, norm) = min_norm_in_hull(&[
        vec![1.0, 0.0, 0.0],
        vec![0.0, 1.0, 0.0],
        vec![0.0, 0.0, 1.0],
    ]);
    assert!(close(&w, &[1.0 / 3.0; 3]), "{w:?}");
    assert!((norm - (1.0f64 / 3.0).sqrt()).abs() < 1e-15);

    // A vertex (1, 0) nearest, with a redundant vertex and a duplicate.
    let (w, v, _) = min_norm_in_hull(&[
        vec![2.0, 1.0],
        vec![1.0, 0.0],
        vec![3.0, -1.0],
        vec![1.0, 0.0],
    ]);
    assert!(close(&v, &[1.0, 0.0]), "{v:?}");
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);

    // A point on an edge: (1, 1), (1, −1), (2, 0) → (1, 0).
    let (_, v, _) = min_norm_in_hull(&[vec![1.0, 1.0], vec![1.0, -1.0], vec![2.0, 0.0]]);
    assert!(close(&v, &[1.0, 0.0]), "{v:?}");

    assert_eq!(min_norm_in_hull(&[]), (vec![], vec![], 0.0));
}

/// The optimality conditions of the QP on pseudo-random instances: weights on the simplex,
/// and xᵀv_j ≥ ‖x‖² for every j (no vertex points to a shorter element of the hull).
#[test]
fn min_norm_in_hull_satisfies_the_optimality_conditions() {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for trial in 0..200 {
        let m = 1 + trial % 12;
        let n = 1 + (trial / 12) % 8;
        let shift: Vec<f64> = (0..n).map(|_| 0.6 * next()).collect();
        let vectors: Vec<Vec<f64>> = (0..m)
            .map(|_| (0..n).map(|i| next() + shift[i]).collect())
            .collect();
        let (w, x, norm) = min_norm_in_hull(&vectors);
        assert!(w.iter().all(|&wi| wi >= 0.0));
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let xx = norm * norm;
        for v in &vectors {
            let xv: f64 = x.iter().zip(v).map(|(a, b)| a * b).sum();
            assert!(
                xv >= xx - 1e-10,
                "trial {trial} (m = {m}, n = {n}): xᵀv = {xv} < ‖x‖² = {xx}"
            );
        }
    }
}

#[test]
fn settings_validation_names_the_field() {
    assert_eq!(BfgsSettings::default().validate(), Ok(()));
    let settings = BfgsSettings {
        c1: 0.6,
        c2: 0.5,
        ..BfgsSettings::default()
    };
    match settings.validate() {
        Err(NonsmoothError::InvalidSetting { field, value, .. }) => {
            assert_eq!((field, value), ("c2", 0.5));
        }
        other => panic!("{other:?}"),
    }
    // minimize refuses it before evaluating anything.
    let result = minimize(|_| panic!("evaluated"), &[1.0], &settings);
    assert!(matches!(
        result,
        Err(NonsmoothError::InvalidSetting { field: "c2", .. })
    ));
    for (settings, name) in [
        (
            BfgsSettings {
                c1: 0.0,
                ..BfgsSettings::default()
            },
            "c1",
        ),
        (
            BfgsSettings {
                c2: 1.0,
                ..BfgsSettings::default()
            },
            "c2",
        ),
        (
            BfgsSettings {
                gradient_memory: 0,
                ..BfgsSettings::default()
            },
            "gradient_memory",
        ),
        (
            BfgsSettings {
                sampling_radius: -1.0,
                ..BfgsSettings::default()
            },
            "sampling_radius",
        ),
        (
            BfgsSettings {
                initial_inverse_hessian_scale: Some(0.0),
                ..BfgsSettings::default()
            },
            "initial_inverse_hessian_scale",
        ),
        (
            BfgsSettings {
                target: Some(f64::NAN),
                ..BfgsSettings::default()
            },
            "target",
        ),
    ] {
        match settings.validate() {
            Err(NonsmoothError::InvalidSetting { field, .. }) => assert_eq!(field, name),
            other => panic!("{name}: {other:?}"),
        }
    }
}

#[test]
fn runs_are_bit_identical() {
    let run = || {
        let mut log = Vec::new();
        let result = minimize_with(
            nonsmooth_rosenbrock,
            &[-1.2, 1.0],
            &BfgsSettings::default(),
            |entry| log.push(entry.clone()),
        )
        .unwrap();
        (result, log)
    };
    let (a, log_a) = run();
    let (b, log_b) = run();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.x), bits(&b.x));
    assert_eq!(a.value.to_bits(), b.value.to_bits());
    assert_eq!(bits(&a.gradient), bits(&b.gradient));
    assert_eq!(
        (a.status, a.iterations, a.evaluations),
        (b.status, b.iterations, b.evaluations)
    );
    assert_eq!(a.history, b.history);
    // The callback sees exactly the history.
    assert_eq!(log_a, a.history);
    assert_eq!(log_b, b.history);
    let k: Vec<usize> = a.history.iter().map(|entry| entry.k).collect();
    assert_eq!(k, (1..=a.iterations).collect::<Vec<_>>());
}

#[test]
fn budgets_and_stall_rule() {
    let settings = BfgsSettings {
        max_iterations: 5,
        ..BfgsSettings::default()
    };
    let result = minimize(nonsmooth_rosenbrock, &[-1.2, 1.0], &settings).unwrap();
    assert_eq!(result.status, BfgsStatus::MaxIterations);
    assert_eq!(result.iterations, 5);

    let settings = BfgsSettings {
        max_evaluations: 7,
        ..BfgsSettings::default()
    };
    let result = minimize(nonsmooth_rosenbrock, &[-1.2, 1.0], &settings).unwrap();
    assert_eq!(result.status, BfgsStatus::MaxEvaluations);
    assert_eq!(result.evaluations, 7);

    // The returned point is the best, and the values of accepted steps never rise.
    let result = minimize(nonsmooth_rosenbrock, &[-1.2, 1.0], &BfgsSettings::default()).unwrap();
    assert!(result.history.windows(2).all(|w| w[1].value <= w[0].value));
    assert!(result.history.iter().all(|log| log.value >= result.value));

    // f = √(1 + x²)·1e-9 + 1: the decrease per iteration is far below 1e-3·|f|.
    let f = |x: &[f64]| {
        let r = (1.0 + x[0] * x[0]).sqrt();
        eval(1.0 + 1e-9 * r, vec![1e-9 * x[0] / r])
    };
    let settings = BfgsSettings {
        relative_decrease_tolerance: 1e-3,
        stall_iterations: 3,
        stationarity_tolerance: 0.0,
        ..BfgsSettings::default()
    };
    let result = minimize(f, &[1e3], &settings).unwrap();
    assert_eq!(result.status, BfgsStatus::Stalled);
    assert_eq!(result.iterations, 3);
}

/// A gradient of the wrong sign: no trial satisfies Armijo, H is fresh so a reset would
/// repeat the search, and the run gives up at x0.
#[test]
fn wrong_gradient_fails_the_line_search_at_the_start() {
    let f = |x: &[f64]| eval(x[0] * x[0], vec![-2.0 * x[0]]);
    let result = minimize(f, &[1.0], &BfgsSettings::default()).unwrap();
    assert_eq!(result.status, BfgsStatus::LineSearchFailed);
    assert_eq!(result.x, vec![1.0]);
    assert_eq!(result.iterations, 0);
    assert_eq!(
        result.evaluations,
        1 + BfgsSettings::default().max_line_search_steps
    );
}

#[test]
fn no_variables() {
    let result = minimize(|_| eval(3.0, vec![]), &[], &BfgsSettings::default()).unwrap();
    assert_eq!(result.status, BfgsStatus::Stationary);
    assert_eq!((result.value, result.iterations), (3.0, 0));
}
