//! Q22 and nominal closed-loop poles: closed forms on a first-order plant with D ≠ 0,
//! dimension errors, the ill-posed loop, and on Mach 8 the structured Q22 against an
//! independent state-space closure of the interconnection.

#![allow(non_snake_case)]

use faer::Mat;
use hsv_synth::linalg::{c64, sigma_max, CMat, RMat};
use hsv_synth::model::{log_grid, StateSpace};
use hsv_synth::problem::Problem;
use hsv_synth::uncertainty::q22::{closed_loop_poles_dynamic, q22_unstructured};
use hsv_synth::uncertainty::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

fn scalar(x: f64) -> RMat {
    Mat::from_fn(1, 1, |_, _| x)
}

/// G = 3/(s+2) + 0.5
fn first_order() -> StateSpace {
    StateSpace::new(scalar(-2.0), scalar(3.0), scalar(1.0), scalar(0.5)).unwrap()
}

#[test]
fn unstructured_q22_of_a_scalar_loop() {
    let om = log_grid(0.1, 100.0, 7);
    let g: Vec<CMat> = om
        .iter()
        .map(|&w| Mat::from_fn(1, 1, |_, _| c64::new(3.0, 0.0) / c64::new(2.0, w) + 0.5))
        .collect();
    let k = ControllerResponse::constant(&scalar(1.0), &scalar(0.5), &om);
    let q = q22_unstructured(&g, &om, &k).unwrap();
    for (qi, gi) in q.iter().zip(&g) {
        let exact = -c64::new(1.5, 0.0) / (c64::new(1.0, 0.0) + gi[(0, 0)] * 1.5);
        assert!((qi[(0, 0)] - exact).norm() < 1e-15);
    }
    // a frequency-dependent K from a closure: K(jω) = 1/(jω + 1)
    let kf = ControllerResponse::from_fn(&om, |w| {
        (
            Mat::from_fn(1, 1, |_, _| c64::new(1.0, 0.0) / c64::new(1.0, w)),
            CMat::zeros(1, 1),
        )
    });
    let q = q22_unstructured(&g, &om, &kf).unwrap();
    for (i, &w) in om.iter().enumerate() {
        let kk = c64::new(1.0, 0.0) / c64::new(1.0, w);
        let exact = -kk / (c64::new(1.0, 0.0) + g[i][(0, 0)] * kk);
        assert!((q[i][(0, 0)] - exact).norm() < 1e-15);
    }
}

#[test]
fn wrong_size_gain_is_a_clear_error() {
    let om = [1.0, 2.0];
    let g = vec![CMat::zeros(8, 3); 2];
    let bad = ControllerResponse::constant(&RMat::zeros(8, 3), &RMat::zeros(8, 3), &om);
    let e = q22_unstructured(&g, &om, &bad).unwrap_err();
    assert!(matches!(
        e,
        UncertaintyError::GainDimension {
            rows: 8,
            cols: 3,
            expected_rows: 3,
            expected_cols: 8,
            ..
        }
    ));
    assert!(e.to_string().contains("3×8"), "{e}");
    let short = ControllerResponse::constant(&RMat::zeros(3, 8), &RMat::zeros(3, 8), &[1.0]);
    assert!(matches!(
        q22_unstructured(&g, &om, &short),
        Err(UncertaintyError::GainGridLength {
            given: 1,
            expected: 2,
            ..
        })
    ));
    let sys = first_order();
    assert!(matches!(
        closed_loop_poles(&sys, &RMat::zeros(2, 1)),
        Err(UncertaintyError::GainDimension { .. })
    ));
}

#[test]
fn constant_gain_closed_loop_with_feedthrough() {
    let sys = first_order();
    // u = −K(x + 0.5u) → u = −K/(1 + 0.5K) x → λ = −2 − 3K/(1 + 0.5K)
    for K in [1.5, -1.0, 0.3] {
        let cl = closed_loop_poles(&sys, &scalar(K)).unwrap();
        let exact = -2.0 - 3.0 * K / (1.0 + 0.5 * K);
        assert_eq!(cl.poles.len(), 1);
        assert!(
            (cl.poles[0].re - exact).abs() < 1e-13,
            "{K}: {:?}",
            cl.poles
        );
        assert_eq!(cl.stable, exact < 0.0);
    }
    // 1 + K D = 0: no well-posed loop
    assert_eq!(
        closed_loop_poles(&sys, &scalar(-2.0)).unwrap_err(),
        UncertaintyError::IllPosedLoop
    );
    // a dynamic controller with a decoupled state adds its pole and keeps the rest
    let ctrl = StateSpace::new(scalar(-5.0), scalar(0.0), scalar(0.0), scalar(1.5)).unwrap();
    let cl = closed_loop_poles_dynamic(&sys, &ctrl).unwrap();
    let mut re: Vec<f64> = cl.poles.iter().map(|p| p.re).collect();
    re.sort_by(f64::total_cmp);
    assert!((re[0] + 5.0).abs() < 1e-13 && (re[1] + 2.0 + 4.5 / 1.75).abs() < 1e-13);
}

/// C (sI − A)⁻¹ B + D at a complex s by a dense solve.
fn eval_at(sys: &StateSpace, s: c64) -> CMat {
    use faer::linalg::solvers::Solve;
    let n = sys.n_states();
    let m = Mat::from_fn(n, n, |i, j| {
        (if i == j { s } else { c64::new(0.0, 0.0) }) - c64::new(sys.a()[(i, j)], 0.0)
    });
    let b = Mat::from_fn(n, sys.n_inputs(), |i, j| c64::new(sys.b()[(i, j)], 0.0));
    let x = m.partial_piv_lu().solve(b);
    Mat::from_fn(sys.n_outputs(), sys.n_inputs(), |i, j| {
        c64::new(sys.d()[(i, j)], 0.0) + (0..n).map(|k| x[(k, j)] * sys.c()[(i, k)]).sum::<c64>()
    })
}

fn mach8() -> Problem {
    Problem::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )))
    .unwrap()
}

#[test]
fn mach8_closed_loop_poles_are_zeros_of_the_return_difference() {
    // independent of the A_cl formula: at a closed-loop pole λ, det(I + K G(λ)) = 0
    let pr = mach8();
    let g = pr.nominal_scaled().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let K: RMat = Mat::from_fn(3, 8, |_, _| rng.gen_range(-0.05..0.05));
    let cl = closed_loop_poles(&g, &K).unwrap();
    assert_eq!(cl.poles.len(), 7);
    for p in &cl.poles {
        let gl = eval_at(&g, p.value());
        let rd = Mat::from_fn(3, 3, |i, j| {
            (if i == j {
                c64::new(1.0, 0.0)
            } else {
                c64::new(0.0, 0.0)
            }) + (0..8).map(|l| gl[(l, j)] * K[(i, l)]).sum::<c64>()
        });
        let s = rd.singular_values().unwrap();
        assert!(
            s[2] < 1e-8 * s[0],
            "λ = {:?}: σ_min/σ_max = {}",
            p.value(),
            s[2] / s[0]
        );
    }
}

#[test]
fn mach8_structured_q22_equals_the_state_space_closure() {
    let pr = mach8();
    let sc = SignalScaling::scaled(&pr);
    let lft = LftModel::build(&pr.plant, &sc, Factorization::Joint).unwrap();
    let om = log_grid(0.05, 200.0, 25);
    let q = Q22Structured::new(lft.response(&om).unwrap());
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let K1: RMat = Mat::from_fn(3, 8, |_, _| rng.gen_range(-0.05..0.05));
    let K2: RMat = Mat::from_fn(3, 8, |_, _| rng.gen_range(-0.05..0.05));
    let kresp = ControllerResponse::constant(&K1, &K2, &om);
    let q22 = q.q22(&kresp).unwrap();
    // close u = −K y on [u, d] → [y, z] by hand: u = −(I + K D̄)⁻¹ K (C̄ x + U2 d)
    let K = &K1 + &K2;
    let g = &lft.nominal;
    let ikd = Mat::<f64>::identity(3, 3) + &K * g.d();
    use faer::linalg::solvers::Solve;
    let lu = ikd.partial_piv_lu();
    let Fx = lu.solve(&K * g.c()); // u = −Fx x − Fd d
    let Fd = lu.solve(&K * &lft.U2);
    let V1t = lft.V1.transpose().to_owned();
    let V2t = lft.V2.transpose().to_owned();
    let A = g.a() - g.b() * &Fx;
    let B = &lft.U1 - g.b() * &Fd;
    let C = &V1t - &V2t * &Fx;
    let D = -(&V2t * &Fd);
    let closed = StateSpace::new(A, B, C, D).unwrap();
    let direct = closed.freq_response(&om).unwrap();
    for (a, b) in q22.iter().zip(&direct.values) {
        let diff = Mat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)] - b[(i, j)]);
        let e = sigma_max(diff.as_ref()).unwrap();
        let s = sigma_max(b.as_ref()).unwrap();
        assert!(e <= 1e-9 * s, "{e} vs {s}");
    }
    assert_eq!(q22[0].nrows(), lft.total_size());
    // the unstructured Q22 from the same P has the plant's transposed shape
    let qu = q.q22_unstructured(&kresp).unwrap();
    assert_eq!((qu[0].nrows(), qu[0].ncols()), (3, 8));
}

/// A μ failure of the structured Q22 keeps its kind up to the exit code: a structure or a
/// setting the engine cannot take exits with 2, a solve that failed on valid input with 1,
/// and the message and the source are the engine's own.
#[test]
fn structured_mu_errors_reach_the_exit_code_by_kind() {
    use hsv_synth::mu::MuError;
    use hsv_synth::Error;
    let empty = UncertaintyError::from(MuError::EmptyStructure);
    assert_eq!(empty.exit_code(), 2);
    let bad_setting = UncertaintyError::from(MuError::Settings {
        field: "sweep_chunk",
        reason: "must be at least 1".into(),
    });
    assert_eq!(Error::from(bad_setting).exit_code(), 2);
    let no_convergence = MuError::NoConvergence {
        what: "SVD",
        size: 3,
    };
    let failed = UncertaintyError::from(no_convergence.clone());
    assert_eq!(Error::from(failed.clone()).exit_code(), 1);
    assert_eq!(
        failed.to_string(),
        "μ of the structured Q22 failed: SVD did not converge on a problem of size 3"
    );
    let source = std::error::Error::source(&failed).and_then(|s| s.downcast_ref::<MuError>());
    assert_eq!(source, Some(&no_convergence));
}
