//! State-space core: frequency response against a direct complex solve, poles of a
//! closed-form system, residualization preserves DC gain, scaling, pole-hitting grids.

#![allow(non_snake_case, clippy::needless_range_loop)]

use faer::linalg::solvers::Solve;
use faer::Mat;
use hsv_synth::linalg::{c64, CMat, RMat};
use hsv_synth::model::{
    log_grid, FrequencyResponder, ModelError, ResolventWork, Stability, StateSpace,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random(rng: &mut ChaCha8Rng, r: usize, c: usize) -> RMat {
    Mat::from_fn(r, c, |_, _| rng.gen_range(-1.0..1.0))
}

fn random_system(seed: u64, n: usize, m: usize, p: usize) -> StateSpace {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let A = random(&mut rng, n, n);
    StateSpace::new(
        A,
        random(&mut rng, n, m),
        random(&mut rng, p, n),
        random(&mut rng, p, m),
    )
    .unwrap()
}

/// C (jωI − A)⁻¹ B + D by a dense complex LU, independent of the Hessenberg path.
fn direct(sys: &StateSpace, w: f64) -> CMat {
    let n = sys.n_states();
    let M: CMat = Mat::from_fn(n, n, |i, j| {
        c64::new(0.0, if i == j { w } else { 0.0 }) - c64::new(sys.a()[(i, j)], 0.0)
    });
    let B: CMat = Mat::from_fn(n, sys.n_inputs(), |i, j| c64::new(sys.b()[(i, j)], 0.0));
    let X = M.partial_piv_lu().solve(&B);
    let C: CMat = Mat::from_fn(sys.n_outputs(), n, |i, j| c64::new(sys.c()[(i, j)], 0.0));
    let D: CMat = Mat::from_fn(sys.n_outputs(), sys.n_inputs(), |i, j| {
        c64::new(sys.d()[(i, j)], 0.0)
    });
    &C * &X + &D
}

/// max(1, max |d_ij|): the scale of the entrywise error tests.
fn largest_entry_or_one(d: &CMat) -> f64 {
    (0..d.nrows())
        .flat_map(|i| (0..d.ncols()).map(move |j| (i, j)))
        .map(|(i, j)| d[(i, j)].norm())
        .fold(1.0, f64::max)
}

#[test]
fn frequency_response_matches_direct_solve_on_random_systems() {
    for seed in 0..40u64 {
        let n = 1 + (seed as usize % 12);
        let sys = random_system(seed, n, 1 + seed as usize % 3, 1 + seed as usize % 4);
        let grid = log_grid(1e-3, 1e3, 57);
        let fr = sys.freq_response(&grid).unwrap();
        for (k, &w) in grid.iter().enumerate() {
            let g = &fr.values[k];
            let d = direct(&sys, w);
            let scale = largest_entry_or_one(&d);
            for i in 0..d.nrows() {
                for j in 0..d.ncols() {
                    let err = (g[(i, j)] - d[(i, j)]).norm();
                    assert!(
                        err <= 1e-9 * scale,
                        "seed {seed} ω {w}: entry ({i},{j}) differs by {err}"
                    );
                }
            }
        }
    }
}

/// One scratch and one output matrix reused across systems of every size (so the
/// buffers shrink and grow between calls): the same values as the direct solve, and
/// bit for bit those of `eval`.
#[test]
fn eval_into_with_reused_buffers_matches_the_direct_solve_and_eval() {
    let mut work = ResolventWork::default();
    let mut g = CMat::new();
    for seed in [7u64, 0, 11, 3, 1, 10] {
        let n = 1 + (seed as usize % 12);
        let sys = random_system(seed, n, 1 + seed as usize % 3, 1 + seed as usize % 4);
        let r = FrequencyResponder::new(&sys).unwrap();
        for w in log_grid(1e-2, 1e2, 9) {
            r.eval_into(w, &mut work, &mut g).unwrap();
            let fresh = r.eval(w).unwrap();
            let d = direct(&sys, w);
            assert_eq!((g.nrows(), g.ncols()), (d.nrows(), d.ncols()));
            let scale = largest_entry_or_one(&d);
            for i in 0..d.nrows() {
                for j in 0..d.ncols() {
                    assert!((g[(i, j)] - d[(i, j)]).norm() <= 1e-9 * scale);
                    assert_eq!(g[(i, j)], fresh[(i, j)]);
                }
            }
        }
    }
}

#[test]
fn second_order_system_poles_and_gain_are_closed_form() {
    // ẍ + 2ζω ẋ + ω² x = ω² u: poles −ζω ± jω√(1−ζ²), |G(jω)| = 1/(2ζ) at resonance
    let (wn, zeta) = (18.0, 0.02);
    let A = Mat::from_fn(2, 2, |i, j| {
        [[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]][i][j]
    });
    let B = Mat::from_fn(2, 1, |i, _| [0.0, wn * wn][i]);
    let C = Mat::from_fn(1, 2, |_, j| [1.0, 0.0][j]);
    let D = Mat::zeros(1, 1);
    let sys = StateSpace::new(A, B, C, D).unwrap();
    let poles = sys.poles().unwrap();
    assert_eq!(poles.len(), 2);
    for p in &poles {
        assert!((p.omega_rad_s - wn).abs() < 1e-12);
        assert!((p.damping - zeta).abs() < 1e-12);
        assert!((p.re + zeta * wn).abs() < 1e-12);
        assert!((p.im.abs() - wn * (1.0 - zeta * zeta).sqrt()).abs() < 1e-10);
        assert_eq!(p.stability, Stability::Stable);
    }
    assert!(poles[0].im > 0.0, "positive imaginary part listed first");
    let g = sys.freq_response(&[wn]).unwrap().values[0][(0, 0)];
    assert!((g.norm() - 1.0 / (2.0 * zeta)).abs() < 1e-9);
    // at resonance the phase is −90°
    assert!(g.re.abs() < 1e-9 && g.im < 0.0);
}

#[test]
fn frequency_on_an_imaginary_axis_pole_is_a_clear_error() {
    // undamped oscillator: poles ±2j
    let A = Mat::from_fn(2, 2, |i, j| [[0.0, 1.0], [-4.0, 0.0]][i][j]);
    let sys = StateSpace::new(
        A,
        Mat::from_fn(2, 1, |i, _| i as f64),
        Mat::from_fn(1, 2, |_, j| (1 - j) as f64),
        Mat::zeros(1, 1),
    )
    .unwrap();
    match sys.freq_response(&[1.0, 2.0, 3.0]) {
        Err(ModelError::FrequencyOnPole { omega_rad_s, .. }) => assert_eq!(omega_rad_s, 2.0),
        other => panic!("expected FrequencyOnPole, got {other:?}"),
    }
    // numerically on the pole: 2 + 1e-13
    assert!(matches!(
        sys.freq_response(&[2.0 + 1e-13]),
        Err(ModelError::FrequencyOnPole { .. })
    ));
    // an integrator at DC
    let int = StateSpace::new(
        Mat::zeros(1, 1),
        Mat::from_fn(1, 1, |_, _| 1.0),
        Mat::from_fn(1, 1, |_, _| 1.0),
        Mat::zeros(1, 1),
    )
    .unwrap();
    assert!(matches!(
        int.freq_response(&[0.0]),
        Err(ModelError::FrequencyOnPole { .. })
    ));
    assert!(matches!(
        int.freq_response(&[f64::NAN]),
        Err(ModelError::BadFrequency { .. })
    ));
    // and the values next to it are finite
    let g = sys.freq_response(&[1.999]).unwrap();
    assert!(g.values[0][(0, 0)].norm().is_finite());
}

#[test]
fn residualization_preserves_dc_gain() {
    for seed in 100..130u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = 3 + seed as usize % 6;
        // stable A (shifted) so that both A and A_rr are invertible
        let mut A = random(&mut rng, n, n);
        for i in 0..n {
            A[(i, i)] -= 3.0;
        }
        let sys = StateSpace::new(
            A,
            random(&mut rng, n, 2),
            random(&mut rng, 3, n),
            random(&mut rng, 3, 2),
        )
        .unwrap();
        let names: Vec<String> = sys.states()[n - 2..].to_vec();
        let refs: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
        let red = sys.residualize(&refs).unwrap();
        assert_eq!(red.n_states(), n - 2);
        assert_eq!(red.states(), &sys.states()[..n - 2]);
        let g0 = sys.freq_response(&[0.0]).unwrap().values.remove(0);
        let r0 = red.freq_response(&[0.0]).unwrap().values.remove(0);
        for i in 0..3 {
            for j in 0..2 {
                assert!((g0[(i, j)] - r0[(i, j)]).norm() < 1e-10 * (1.0 + g0[(i, j)].norm()));
            }
        }
    }
}

#[test]
fn residualization_errors_name_the_problem() {
    let sys = random_system(7, 4, 1, 1);
    assert!(matches!(
        sys.residualize(&["x9"]),
        Err(ModelError::UnknownName { .. })
    ));
    assert!(matches!(
        sys.residualize(&["x1", "x1"]),
        Err(ModelError::DuplicateName { .. })
    ));
    // an integrator state cannot be residualized
    let mut A = Mat::zeros(2, 2);
    A[(1, 1)] = -1.0;
    let int = StateSpace::new(
        A,
        Mat::from_fn(2, 1, |_, _| 1.0),
        Mat::from_fn(1, 2, |_, _| 1.0),
        Mat::zeros(1, 1),
    )
    .unwrap();
    assert!(matches!(
        int.residualize(&["x1"]),
        Err(ModelError::SingularResidualization { .. })
    ));
}

#[test]
fn scaling_is_s_out_inverse_g_s_in() {
    let sys = random_system(3, 5, 2, 3);
    let (si, so) = ([0.5, 4.0], [2.0, 0.1, 10.0]);
    let s = sys.scaled(&si, &so).unwrap();
    let w = [0.3, 7.0];
    let g = sys.freq_response(&w).unwrap();
    let gs = s.freq_response(&w).unwrap();
    for k in 0..2 {
        for i in 0..3 {
            for j in 0..2 {
                let want = g.values[k][(i, j)] * (si[j] / so[i]);
                assert!((gs.values[k][(i, j)] - want).norm() < 1e-12 * (1.0 + want.norm()));
            }
        }
    }
    assert!(matches!(
        sys.scaled(&[1.0, 0.0], &so),
        Err(ModelError::BadScale { .. })
    ));
    assert!(matches!(
        sys.scaled(&[1.0], &so),
        Err(ModelError::NameCount { .. })
    ));
}

#[test]
fn construction_validates_dimensions_and_finiteness() {
    let A: RMat = Mat::zeros(2, 3);
    assert!(matches!(
        StateSpace::new(A, Mat::zeros(2, 1), Mat::zeros(1, 2), Mat::zeros(1, 1)),
        Err(ModelError::Dimension { matrix: "A", .. })
    ));
    let mut B: RMat = Mat::zeros(2, 1);
    B[(1, 0)] = f64::INFINITY;
    assert!(matches!(
        StateSpace::new(Mat::zeros(2, 2), B, Mat::zeros(1, 2), Mat::zeros(1, 1)),
        Err(ModelError::NonFinite {
            matrix: "B",
            row: 2,
            col: 1
        })
    ));
    assert!(matches!(
        StateSpace::new(
            Mat::zeros(2, 2),
            Mat::zeros(2, 1),
            Mat::zeros(1, 2),
            Mat::zeros(2, 1)
        ),
        Err(ModelError::Dimension { matrix: "D", .. })
    ));
}
