//! The axis certificate (`mu::axis`): the H∞ special case against closed forms and an
//! independent textbook Hamiltonian, crossings where Φ is singular, proved intervals
//! checked by dense sampling through a separate code path, the whole cover on a real-μ
//! peak that a grid steps over (against the exact plant), and the state-space Q22 against
//! the frequency responses of `uncertainty::q22`.

#![allow(non_snake_case)]

mod common;

use common::axis::*;

use faer::linalg::solvers::Solve;
use faer::Mat;
use hsv_synth::linalg::{c64, eigenvalues_real, sigma_max, CMat, RMat};
use hsv_synth::model::{log_grid, StateSpace};
use hsv_synth::mu::axis::*;
use hsv_synth::mu::{Block, BlockStructure, GScalings, MuSettings, Scalings};
use rand::Rng;

fn rmat(rows: &[&[f64]]) -> RMat {
    Mat::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

fn full_block(sys: &StateSpace) -> BlockStructure {
    BlockStructure::new(vec![Block::FullComplex {
        rows: sys.n_inputs(),
        cols: sys.n_outputs(),
    }])
    .unwrap()
}

/// ‖sys‖_∞ by bisection on the textbook real Hamiltonian (Boyd, Balakrishnan & Kabamba
/// 1989): with R = γ²I − DᵀD ≻ 0,
/// H_γ = [A + BR⁻¹DᵀC, BR⁻¹Bᵀ; −Cᵀ(I + DR⁻¹Dᵀ)C, −(A + BR⁻¹DᵀC)ᵀ] has an eigenvalue on
/// the imaginary axis iff σ̄(G(jω)) = γ for some ω.
fn hinf_bisection(sys: &StateSpace, rel_tol: f64) -> f64 {
    let (A, B, C, D) = (sys.a(), sys.b(), sys.c(), sys.d());
    let n = A.nrows();
    let sd = sigma_max(hsv_synth::linalg::to_complex(D.as_ref()).as_ref()).unwrap();
    let on_axis = |g: f64| -> bool {
        let m = D.ncols();
        let R: RMat =
            Mat::from_fn(m, m, |i, j| if i == j { g * g } else { 0.0 }) - D.transpose() * D;
        let Ri = R.partial_piv_lu().solve(Mat::<f64>::identity(m, m));
        let A1 = A + B * &Ri * D.transpose() * C;
        let p = D.nrows();
        let E = Mat::<f64>::identity(p, p) + D * &Ri * D.transpose();
        let H12 = B * &Ri * B.transpose();
        let H21 = -(C.transpose() * &E * C);
        let H = Mat::from_fn(2 * n, 2 * n, |i, j| match (i < n, j < n) {
            (true, true) => A1[(i, j)],
            (true, false) => H12[(i, j - n)],
            (false, true) => H21[(i - n, j)],
            (false, false) => -A1[(j - n, i - n)],
        });
        let scale = H.norm_l2();
        eigenvalues_real(H.as_ref())
            .unwrap()
            .iter()
            .any(|z| z.re.abs() < 1e-9 * scale)
    };
    // a bracket: lo below the norm (σ̄ at ω = 0), hi above it
    let mut lo = sd.max(sigma_max(response(sys, 0.0).as_ref()).unwrap());
    let mut hi = 2.0 * lo.max(1e-300);
    while on_axis(hi) {
        hi *= 2.0;
    }
    while hi - lo > rel_tol * hi {
        let mid = 0.5 * (lo + hi);
        if on_axis(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// σ̄(M(jω)) maximised on a dense log grid, then refined by golden section around the
/// best point.
fn sampled_peak(sys: &StateSpace, lo: f64, hi: f64, n: usize) -> (f64, f64) {
    let sig = |w: f64| sigma_max(response(sys, w).as_ref()).unwrap();
    let grid = log_grid(lo, hi, n);
    let (k, _) = grid
        .iter()
        .map(|&w| sig(w))
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    let (mut a, mut b) = (
        grid[k.saturating_sub(1)].ln(),
        grid[(k + 1).min(n - 1)].ln(),
    );
    let r = 0.5 * (5.0_f64.sqrt() - 1.0);
    for _ in 0..100 {
        let (x1, x2) = (b - r * (b - a), a + r * (b - a));
        if sig(x1.exp()) < sig(x2.exp()) {
            a = x1;
        } else {
            b = x2;
        }
    }
    let w = (0.5 * (a + b)).exp();
    (sig(w), w)
}

fn second_order(k: f64, zeta: f64, wn: f64) -> StateSpace {
    StateSpace::new(
        rmat(&[&[0.0, 1.0], &[-wn * wn, -2.0 * zeta * wn]]),
        rmat(&[&[0.0], &[k]]),
        rmat(&[&[1.0, 0.0]]),
        rmat(&[&[0.0]]),
    )
    .unwrap()
}

const HINF_TOL: f64 = 1e-8;

#[test]
fn hinf_of_a_first_order_lag_is_one_at_dc() {
    let sys = StateSpace::new(
        rmat(&[&[-1.0]]),
        rmat(&[&[1.0]]),
        rmat(&[&[1.0]]),
        rmat(&[&[0.0]]),
    )
    .unwrap();
    let h = hinf_norm(&sys, HINF_TOL).unwrap();
    assert!(h.lower <= 1.0 + 1e-15 && h.upper >= 1.0, "{h:?}");
    assert!(
        (h.lower - 1.0).abs() < 1e-6 && (h.upper - 1.0).abs() < 1e-6,
        "{h:?}"
    );
    assert!((hinf_bisection(&sys, 1e-10) - 1.0).abs() < 1e-6);
}

#[test]
fn hinf_of_a_resonance_is_the_closed_form_peak() {
    for (k, zeta, wn) in [(1.0, 0.05, 1.0), (3.0, 0.01, 20.0), (0.5, 0.3, 0.2)] {
        let sys = second_order(k, zeta, wn);
        let peak = k / (wn * wn * 2.0 * zeta * (1.0 - zeta * zeta).sqrt());
        let w_peak = wn * (1.0 - 2.0 * zeta * zeta).sqrt();
        let h = hinf_norm(&sys, HINF_TOL).unwrap();
        assert!(h.upper >= peak * (1.0 - 1e-12), "{h:?} vs {peak}");
        assert!((h.lower - peak).abs() <= 1e-6 * peak, "{h:?} vs {peak}");
        assert!((h.upper - peak).abs() <= 1e-6 * peak, "{h:?} vs {peak}");
        let w = h.omega_rad_s.unwrap();
        assert!((w - w_peak).abs() <= 1e-2 * w_peak, "{w} vs {w_peak}");
        let b = hinf_bisection(&sys, 1e-10);
        assert!((b - peak).abs() <= 1e-6 * peak, "bisection {b} vs {peak}");
    }
}

/// A stable 2×2 random system with a lightly damped mode.
fn mimo(seed: u64) -> StateSpace {
    let mut rng = common::rng(seed);
    let n = 5;
    // a modal A: a pair −0.02 ± 3j, a pair −0.5 ± 0.7j and a real pole, then rotated
    let mut A = RMat::zeros(n, n);
    A[(0, 0)] = -0.02;
    A[(0, 1)] = 3.0;
    A[(1, 0)] = -3.0;
    A[(1, 1)] = -0.02;
    A[(2, 2)] = -0.5;
    A[(2, 3)] = 0.7;
    A[(3, 2)] = -0.7;
    A[(3, 3)] = -0.5;
    A[(4, 4)] = -2.0;
    let T: RMat = Mat::from_fn(n, n, |i, j| {
        (if i == j { 2.0 } else { 0.0 }) + rng.gen_range(-0.5..0.5)
    });
    let Ti = T.partial_piv_lu().solve(Mat::<f64>::identity(n, n));
    let A = &T * &A * &Ti;
    let B: RMat = Mat::from_fn(n, 2, |_, _| rng.gen_range(-1.0..1.0));
    let C: RMat = Mat::from_fn(2, n, |_, _| rng.gen_range(-1.0..1.0));
    let D: RMat = Mat::from_fn(2, 2, |_, _| rng.gen_range(-0.2..0.2));
    StateSpace::new(A, B, C, D).unwrap()
}

#[test]
fn hinf_of_a_mimo_system_agrees_with_dense_sampling_and_the_textbook_bisection() {
    for seed in [1, 2, 3] {
        let sys = mimo(seed);
        let h = hinf_norm(&sys, HINF_TOL).unwrap();
        let (sampled, _) = sampled_peak(&sys, 1e-2, 1e2, 4000);
        // sampled ≤ norm ≤ sampled·(1 + small), the sampled peak refined
        assert!(
            sampled <= h.upper * (1.0 + 1e-12),
            "{seed}: {sampled} vs {h:?}"
        );
        assert!(
            h.upper <= sampled * (1.0 + 1e-6),
            "{seed}: {sampled} vs {h:?}"
        );
        let b = hinf_bisection(&sys, 1e-10);
        assert!(
            (b - h.upper).abs() <= 1e-6 * b,
            "{seed}: bisection {b} vs {h:?}"
        );
    }
}

/// A structure of one real scalar and one complex scalar, and scalings with G ≠ 0.
fn mixed_two() -> (BlockStructure, Scalings, GScalings) {
    let s = BlockStructure::new(vec![
        Block::RealScalar { repeat: 1 },
        Block::ComplexScalar { repeat: 1 },
    ])
    .unwrap();
    let one = |x: f64| Mat::from_fn(1, 1, |_, _| c64::new(x, 0.0));
    let d = Scalings {
        blocks: vec![one(1.7), one(1.0)],
    };
    let g = GScalings {
        blocks: vec![one(0.4)],
    };
    (s, d, g)
}

#[test]
fn crossings_are_where_phi_is_singular() {
    let (s, d, g) = mixed_two();
    for seed in [4, 5, 6] {
        let sys = mimo(seed);
        let system = AxisSystem::new(&sys, &s).unwrap();
        let sc = FixedScalings::new(&s, &d, Some(&g)).unwrap();
        let lp = ScaledLoop::new(&system, &sc);
        // a level inside the range of the bound so that crossings exist
        let (peak, _) = sampled_peak(&sys, 1e-2, 1e2, 2000);
        let beta = 0.5 * peak;
        let set = crossings(&lp, beta).unwrap().unwrap();
        let finite: Vec<&Crossing> = set
            .crossings
            .iter()
            .filter(|c| c.omega_rad_s > 0.0 && !c.clustered)
            .collect();
        assert!(!finite.is_empty(), "{seed}: no crossing at β = {beta}");
        for c in finite {
            let ev = phi_eigenvalues(&sys, &s, &d, Some(&g), beta, Some(c.omega_rad_s));
            let scale = ev.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            let nearest = ev.iter().fold(f64::INFINITY, |a, v| a.min(v.abs()));
            assert!(
                nearest <= 1e-8 * scale,
                "{seed}: ω = {}: eigenvalues {ev:?}",
                c.omega_rad_s
            );
            assert!(c.radius_rad_s < 1e-6 * c.omega_rad_s.max(1.0), "{c:?}");
        }
    }
}

/// The roots ω ≥ 0 of |k/(ω_n² − ω² + 2jζω_nω)| = β: (ω_n² − x)² + 4ζ²ω_n² x = k²/β²
/// with x = ω².
fn resonance_crossings(k: f64, zeta: f64, wn: f64, beta: f64) -> Vec<f64> {
    let (b, c) = (
        4.0 * zeta * zeta * wn * wn - 2.0 * wn * wn,
        wn.powi(4) - (k / beta).powi(2),
    );
    let disc = b * b - 4.0 * c;
    let mut out: Vec<f64> = [-1.0, 1.0]
        .iter()
        .map(|sg| 0.5 * (-b + sg * disc.sqrt()))
        .filter(|x| *x >= 0.0)
        .map(f64::sqrt)
        .collect();
    out.sort_by(f64::total_cmp);
    out
}

#[test]
fn h_infinity_intervals_end_where_the_gain_meets_the_level() {
    let (k, zeta, wn) = (2.0, 0.02, 5.0);
    let sys = second_order(k, zeta, wn);
    let s = full_block(&sys);
    let system = AxisSystem::new(&sys, &s).unwrap();
    let unit = FixedScalings::identity(&s).unwrap();
    let lp = ScaledLoop::new(&system, &unit);
    let peak = k / (wn * wn * 2.0 * zeta * (1.0 - zeta * zeta).sqrt());
    let beta = 0.3 * peak;
    let w = resonance_crossings(k, zeta, wn, beta);
    assert_eq!(w.len(), 2);
    // from ω = 0 up to the first crossing; from beyond the second to ∞ (ω = ∞ included)
    let t0 = interval_around(&lp, beta, Centre::Finite(0.0)).unwrap();
    let Verdict::Proved(i0) = t0.verdict else {
        panic!("{t0:?}")
    };
    assert_eq!(i0.lo_rad_s, 0.0);
    let hi = i0.hi_rad_s.unwrap();
    assert!(hi < w[0] && hi > w[0] * (1.0 - 1e-8), "{hi} vs {}", w[0]);
    let t1 = interval_around(&lp, beta, Centre::Infinity).unwrap();
    let Verdict::Proved(i1) = t1.verdict else {
        panic!("{t1:?}")
    };
    assert!(i1.hi_rad_s.is_none());
    assert!(
        i1.lo_rad_s > w[1] && i1.lo_rad_s < w[1] * (1.0 + 1e-8),
        "{i1:?} vs {w:?}"
    );
    // a centre between the crossings: σ̄ > β there, no interval
    let t2 = interval_around(&lp, beta, Centre::Finite(wn)).unwrap();
    assert_eq!(t2.verdict, Verdict::NotNegative);
}

#[test]
fn a_proved_interval_holds_at_ten_thousand_samples() {
    let (s, _, _) = mixed_two();
    for seed in [7, 8] {
        let sys = mimo(seed);
        let system = AxisSystem::new(&sys, &s).unwrap();
        for w_c in [0.3, 3.0, 10.0] {
            let q = system.response(w_c);
            let b = hsv_synth::mu::mu_bounds(q.as_ref(), &s, &MuSettings::default(), None).unwrap();
            let sc = FixedScalings::new(&s, &b.d, b.g.as_ref()).unwrap();
            let beta = 1.01 * b.upper;
            let t =
                interval_around(&ScaledLoop::new(&system, &sc), beta, Centre::Finite(w_c)).unwrap();
            let Verdict::Proved(iv) = t.verdict else {
                panic!("{seed} at {w_c}: {t:?} {b:?}")
            };
            assert!(iv.contains(w_c));
            // 10⁴ samples, log-spaced, over the interval (up to 10⁴·ω_c for an open end)
            let lo = iv.lo_rad_s.max(1e-4 * w_c);
            let hi = iv.hi_rad_s.unwrap_or(1e4 * w_c);
            for w in log_grid(lo, hi, 10_000) {
                let ev = phi_eigenvalues(&sys, &s, &sc.d, sc.g.as_ref(), beta, Some(w));
                assert!(
                    *ev.last().unwrap() < 0.0,
                    "{seed}, {w_c}: at ω = {w}: {ev:?}"
                );
            }
            if iv.hi_rad_s.is_none() {
                let ev = phi_eigenvalues(&sys, &s, &sc.d, sc.g.as_ref(), beta, None);
                assert!(*ev.last().unwrap() < 0.0);
            }
        }
    }
}

/// ẍ + 2ζω_n(1 + δ)ẋ + ω_n² x = 0 with |δ| ≤ range: M(s) = −2ζω_n·range·s/(s² +
/// 2ζω_n s + ω_n²) is seen by one real scalar δ̃ = δ/range. M(jω_n) = −range exactly, and M is
/// real nowhere else but at 0 and ∞, where it vanishes: real μ is `range` at ω_n and 0 at
/// every other frequency. The exact plant loses its damping at δ = −1.
fn damping_loop(zeta: f64, wn: f64, range: f64) -> StateSpace {
    StateSpace::new(
        rmat(&[&[0.0, 1.0], &[-wn * wn, -2.0 * zeta * wn]]),
        rmat(&[&[0.0], &[-2.0 * zeta * wn * range]]),
        rmat(&[&[0.0, 1.0]]),
        rmat(&[&[0.0]]),
    )
    .unwrap()
}

fn damping_plant_max_real_pole(zeta: f64, wn: f64, delta: f64) -> f64 {
    let a = rmat(&[&[0.0, 1.0], &[-wn * wn, -2.0 * zeta * wn * (1.0 + delta)]]);
    eigenvalues_real(a.as_ref())
        .unwrap()
        .iter()
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn the_cover_finds_a_real_mu_peak_that_a_grid_steps_over() {
    let (zeta, wn, range) = (0.02, 3.3, 1.5);
    let sys = damping_loop(zeta, wn, range);
    let s = BlockStructure::new(vec![Block::RealScalar { repeat: 1 }]).unwrap();
    let grid = log_grid(0.1, 100.0, 40);
    let system = AxisSystem::new(&sys, &s).unwrap();
    let q: Vec<CMat> = grid.iter().map(|&w| system.response(w)).collect();
    let mu = MuSettings::default();
    let sw = hsv_synth::mu::sweep(&grid, &q, &s, &mu, None).unwrap();
    // the grid's peak is far below the true one: its margin 1/peak is visibly wrong
    let grid_peak = sw.peak.bounds.upper;
    assert!(grid_peak < 0.5 * range, "grid peak {grid_peak}");
    let cert = axis_certificate(&system, &sw, &AxisSettings::default()).unwrap();
    eprintln!(
        "grid peak {grid_peak:.4}, axis upper {:.6}, lower {:.6} at {:?}; {} intervals, {} fallbacks {:?}, {} μ solves, {} tests, {:.3} s; raises {:?}",
        cert.upper,
        cert.lower.value,
        cert.lower.omega_rad_s,
        cert.intervals.len(),
        cert.fallbacks.count,
        cert.fallbacks.at,
        cert.mu_solves,
        cert.interval_tests,
        cert.solve_time_s,
        cert.level_raises
    );
    assert!(cert.upper >= range, "{} < {range}", cert.upper);
    assert!(cert.upper <= range * 1.01, "{} ≫ {range}", cert.upper);
    assert!(cert.lower.value <= cert.upper);
    // the level rose where the grid missed: at ω_n
    assert!(cert
        .level_raises
        .iter()
        .any(|r| r.omega_rad_s.is_some_and(|w| (w - wn).abs() < 1e-2 * wn)));
    check_by_sampling(&sys, &s, &cert, 10_000 / cert.intervals.len().max(1));
    // the exact plant: stable for every |δ̃| ≤ 1/upper (δ = range·δ̃), destabilized just
    // beyond the true margin 1/range
    let margin = 1.0 / cert.upper;
    for k in 0..=200 {
        let dt = -margin + 2.0 * margin * k as f64 / 200.0;
        assert!(
            damping_plant_max_real_pole(zeta, wn, range * dt) < 0.0,
            "δ̃ = {dt}"
        );
    }
    assert!(damping_plant_max_real_pole(zeta, wn, -range * (1.0 + 1e-3) / range) > 0.0);
}

#[test]
fn the_cover_of_a_mixed_structure_holds_and_brackets_dense_sampling() {
    let (s, _, _) = mixed_two();
    let mu = MuSettings::default();
    for seed in [7, 8, 9] {
        let sys = mimo(seed);
        let system = AxisSystem::new(&sys, &s).unwrap();
        let grid = log_grid(0.05, 50.0, 40);
        let q: Vec<CMat> = grid.iter().map(|&w| system.response(w)).collect();
        let sw = hsv_synth::mu::sweep(&grid, &q, &s, &mu, None).unwrap();
        let cert = axis_certificate(&system, &sw, &AxisSettings::default()).unwrap();
        // a dense sweep: its lower bounds are μ at points, below the certificate
        let dense = log_grid(0.01, 100.0, 2000);
        let qd: Vec<CMat> = dense.iter().map(|&w| system.response(w)).collect();
        let swd = hsv_synth::mu::sweep(&dense, &qd, &s, &mu, None).unwrap();
        let dense_lower = swd.bounds.iter().map(|b| b.lower).fold(0.0, f64::max);
        let dense_upper = swd.peak.bounds.upper;
        eprintln!(
            "seed {seed}: grid peak {:.6}, dense upper {dense_upper:.6} lower {dense_lower:.6}, axis upper {:.6} lower {:.6}; {} intervals, {} fallbacks, {} μ solves, {} tests, {:.3} s",
            sw.peak.bounds.upper,
            cert.upper,
            cert.lower.value,
            cert.intervals.len(),
            cert.fallbacks.count,
            cert.mu_solves,
            cert.interval_tests,
            cert.solve_time_s
        );
        assert!(cert.upper >= dense_lower, "{seed}");
        assert!(cert.upper >= sw.peak.bounds.upper, "{seed}");
        assert!(cert.lower.value <= cert.upper, "{seed}");
        check_by_sampling(&sys, &s, &cert, 10_000 / cert.intervals.len().max(1));
    }
}

#[test]
fn a_dg_bound_below_mu_by_round_off_is_not_proved() {
    // the generated-input case of tests/mu_range.rs: triangular Q with σ̄ = 1e8 and a
    // repeated real block; warm-started from the first Q, the D–G search at the second
    // returns G̃ ≈ 1e7 whose λ_max reads a bound below μ = 0.6983 (the largest real
    // diagonal entry). The certificate's check must not accept any β below μ.
    let s = BlockStructure::new(vec![Block::RealScalar { repeat: 2 }]).unwrap();
    let tri = |a: f64, b: f64| rmat(&[&[a, 1e8], &[0.0, b]]);
    let st = MuSettings::default();
    let q0 = hsv_synth::linalg::to_complex(tri(-0.6673515805065955, -0.9920615366839068).as_ref());
    let b0 = hsv_synth::mu::mu_bounds(q0.as_ref(), &s, &st, None).unwrap();
    let mu = 0.6983070611552309;
    let d1 = tri(mu, -0.11226870707058358);
    let q1 = hsv_synth::linalg::to_complex(d1.as_ref());
    let warm = hsv_synth::mu::WarmStart::from(&b0);
    let dg = hsv_synth::mu::mixed::upper_mixed(q1.as_ref(), &s, &st, Some(&warm)).unwrap();
    // a static M(s) = Q (no states): the point check alone decides
    let sys = StateSpace::new(RMat::zeros(0, 0), RMat::zeros(0, 2), RMat::zeros(2, 0), d1).unwrap();
    let system = AxisSystem::new(&sys, &s).unwrap();
    let sc = FixedScalings::new(&s, &dg.d, dg.g.as_ref()).unwrap();
    let point = ScaledLoop::new(&system, &sc).point(Some(10.0)).unwrap();
    eprintln!(
        "D–G bound {:.10} (μ = {mu}), computed λ_max bound {:.10}, proved bound {:.10}",
        dg.bound,
        point.bound(),
        point.proved_bound().unwrap()
    );
    assert!(point.proved_bound().unwrap() >= mu * (1.0 - 1e-12));
    assert!(!point.proves(mu * (1.0 - 1e-9)).unwrap());
}

#[test]
fn a_level_within_round_off_of_the_peak_gives_a_clustered_crossing_and_a_split() {
    // |M| meets the level tangentially at the resonance: the crossing pair merges, first
    // order fails, and the interval test treats the cluster as a crossing
    let (k, zeta, wn) = (1.0, 0.05, 2.0);
    let sys = second_order(k, zeta, wn);
    let s = full_block(&sys);
    let system = AxisSystem::new(&sys, &s).unwrap();
    let unit = FixedScalings::identity(&s).unwrap();
    let lp = ScaledLoop::new(&system, &unit);
    let peak = k / (wn * wn * 2.0 * zeta * (1.0 - zeta * zeta).sqrt());
    let w_peak = wn * (1.0 - 2.0 * zeta * zeta).sqrt();
    let beta = peak * (1.0 + 1e-14);
    let set = crossings(&lp, beta).unwrap().unwrap();
    let c = set
        .crossings
        .iter()
        .find(|c| (c.omega_rad_s - w_peak).abs() < 1e-3 * w_peak)
        .unwrap_or_else(|| panic!("no crossing near the peak: {set:?}"));
    assert!(c.clustered, "{c:?}");
    let t = interval_around(&lp, beta, Centre::Finite(0.0)).unwrap();
    let Verdict::Proved(iv) = t.verdict else {
        panic!("{t:?}")
    };
    assert!(
        iv.ill_conditioned_end && iv.hi_rad_s.unwrap() < w_peak,
        "{iv:?}"
    );
    // the cover at that tolerance meets the cluster, leaves its plain path there (counted
    // as a fallback), ends within 1e-7 of the peak and still holds
    let grid = log_grid(0.1, 20.0, 40);
    let q: Vec<CMat> = grid.iter().map(|&w| system.response(w)).collect();
    let mu = MuSettings::default();
    let mut sw = hsv_synth::mu::sweep(&grid, &q, &s, &mu, None).unwrap();
    hsv_synth::mu::refine_peak(&mut sw, |w| system.response(w), &s, &mu).unwrap();
    let settings = AxisSettings {
        level_tol: 1e-14,
        ..AxisSettings::default()
    };
    let cert = axis_certificate(&system, &sw, &settings).unwrap();
    eprintln!(
        "tol 1e-14: upper {:.15} (peak {peak:.15}), {} intervals, fallbacks {:?}",
        cert.upper,
        cert.intervals.len(),
        cert.fallbacks.at
    );
    assert!(cert.upper >= peak && cert.upper <= peak * (1.0 + 1e-7));
    assert!(cert.fallbacks.count >= 1);
    check_by_sampling(&sys, &s, &cert, 2000);
}

/// A stable random feedback law u = K_u(s) y for Mach 8 (8 outputs, 3 inputs), with a
/// feedthrough and two states.
fn random_feedback(seed: u64) -> StateSpace {
    let mut rng = common::rng(seed);
    let mut r = |rows: usize, cols: usize, s: f64| -> RMat {
        Mat::from_fn(rows, cols, |_, _| rng.gen_range(-s..s))
    };
    let Ak = rmat(&[&[-5.0, 1.0], &[-1.0, -20.0]]);
    StateSpace::new(Ak, r(2, 8, 0.5), r(3, 2, 0.2), r(3, 8, 0.05)).unwrap()
}

#[test]
fn the_state_space_q22_matches_the_frequency_response_q22() {
    use hsv_synth::uncertainty::q22_realization::q22_realization;
    use hsv_synth::uncertainty::{
        ControllerResponse, Factorization, LftModel, Q22Structured, SignalScaling,
    };
    let pr = mach8();
    let sc = SignalScaling::scaled(&pr);
    let om = log_grid(0.05, 500.0, 60);
    for how in [Factorization::Joint, Factorization::Exact] {
        let t0 = std::time::Instant::now();
        let lft = LftModel::build(&pr.plant, &sc, how).unwrap();
        let built = t0.elapsed().as_secs_f64();
        // the exact LFT carries a feedthrough D22 from d to z, the first-order one none
        assert_eq!(lft.D22.norm_max() > 0.0, how == Factorization::Exact);
        for seed in [1, 2] {
            let k = random_feedback(seed);
            let kr = k.freq_response(&om).unwrap();
            // u = K_u y is u = −K y with K1 = −K_u, K2 = 0
            let kresp = ControllerResponse::from_fn(&om, |w| {
                let i = om.iter().position(|&x| x == w).unwrap();
                let neg = CMat::from_fn(3, 8, |a, b| -kr.values[i][(a, b)]);
                (neg, CMat::zeros(3, 8))
            });
            let q = Q22Structured::new(lft.response(&om).unwrap())
                .q22(&kresp)
                .unwrap();
            let ss = q22_realization(&lft, &k).unwrap();
            assert_eq!(ss.n_states(), lft.nominal.n_states() + 2);
            let direct = ss.freq_response(&om).unwrap();
            let mut worst: f64 = 0.0;
            for (a, b) in q.iter().zip(&direct.values) {
                let diff = CMat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)] - b[(i, j)]);
                let e = sigma_max(diff.as_ref()).unwrap() / sigma_max(a.as_ref()).unwrap();
                worst = worst.max(e);
            }
            eprintln!("{how:?} (built in {built:.2} s), seed {seed}: worst relative difference {worst:.2e}");
            assert!(worst <= 1e-10, "{how:?}, seed {seed}: {worst:e}");
        }
    }
}

#[test]
fn the_state_space_q22_rejects_a_wrong_size_or_ill_posed_controller() {
    use hsv_synth::uncertainty::q22_realization::q22_realization;
    use hsv_synth::uncertainty::{Factorization, LftModel, SignalScaling, UncertaintyError};
    let pr = mach8();
    let lft =
        LftModel::build(&pr.plant, &SignalScaling::scaled(&pr), Factorization::Joint).unwrap();
    let wrong = StateSpace::new(
        RMat::zeros(0, 0),
        RMat::zeros(0, 3),
        RMat::zeros(8, 0),
        RMat::zeros(8, 3),
    )
    .unwrap();
    assert!(matches!(
        q22_realization(&lft, &wrong),
        Err(UncertaintyError::GainDimension { .. })
    ));
    // a static law with I − D D_k singular: D_k = D⁺-like on one direction
    let d = lft.nominal.d();
    assert!(d.norm_max() > 0.0, "Mach 8 has a feedthrough");
    {
        // pick (i, l) with D[i, l] ≠ 0 and set D_k[l, i] = 1/D[i, l]: (D D_k)[i, i] = 1
        let (i, l) = (0..8)
            .flat_map(|i| (0..3).map(move |l| (i, l)))
            .max_by(|a, b| d[*a].abs().total_cmp(&d[*b].abs()))
            .unwrap();
        let mut dk = RMat::zeros(3, 8);
        dk[(l, i)] = 1.0 / d[(i, l)];
        let k =
            StateSpace::new(RMat::zeros(0, 0), RMat::zeros(0, 8), RMat::zeros(3, 0), dk).unwrap();
        assert_eq!(
            q22_realization(&lft, &k).unwrap_err(),
            UncertaintyError::IllPosedLoop
        );
    }
}

/// The closed loop `analyze` certifies for Mach 8's `[controller]` (exact LFT, Q = Q22·R),
/// as a state space, with its structure and the analyze sweep (grid and refined peaks).
fn mach8_controller_loop() -> (StateSpace, BlockStructure, hsv_synth::mu::SweepResult, f64) {
    use hsv_synth::uncertainty::q22_realization::{q22_scaled_realization, static_law};
    use hsv_synth::uncertainty::{lft_for_problem, SignalScaling};
    let pr = mach8();
    let sc = SignalScaling::scaled(&pr);
    let lft = lft_for_problem(&pr, &sc).unwrap();
    let ks = pr
        .controller
        .as_ref()
        .unwrap()
        .scaled(&sc.input, &sc.output);
    let law = static_law(&ks.feedback()).unwrap();
    let (q, s) = q22_scaled_realization(&lft, pr.plant.parameters(), &law).unwrap();
    let a = &pr.analysis;
    let grid = log_grid(a.omega_min_rad_s, a.omega_max_rad_s, a.mu_points);
    let system = AxisSystem::new(&q, &s).unwrap();
    let settings = MuSettings {
        sweep_chunk: a.mu_points.div_ceil(6),
        ..MuSettings::default()
    };
    let t0 = std::time::Instant::now();
    let qs: Vec<CMat> = grid.iter().map(|&w| system.response(w)).collect();
    let mut sw = hsv_synth::mu::sweep(&grid, &qs, &s, &settings, None).unwrap();
    hsv_synth::mu::refine_peaks(
        &mut sw,
        |w| system.response(w),
        &s,
        &settings,
        hsv_synth::mu::LOCAL_PEAK_SHARE,
        hsv_synth::mu::MAX_LOCAL_PEAKS,
    )
    .unwrap();
    (q, s, sw, t0.elapsed().as_secs_f64())
}

/// Figures for docs/axis-certificate.md (about a minute on two cores):
/// `cargo test --release --test mu_axis mach8 -- --ignored --nocapture`.
#[test]
#[ignore]
fn mach8_controller_axis_certificate() {
    let (q, s, sw, t_grid) = mach8_controller_loop();
    let system = AxisSystem::new(&q, &s).unwrap();
    let cert = axis_certificate(&system, &sw, &AxisSettings::default()).unwrap();
    eprintln!(
        "Mach 8 [controller]: {} states, structure {:?}; grid ({} points + refined) peak {:.6} at {:.4} rad/s in {t_grid:.2} s",
        q.n_states(),
        s.blocks(),
        sw.omega_rad_s.len(),
        sw.peak.bounds.upper,
        sw.peak.omega_rad_s
    );
    eprintln!(
        "axis: upper {:.6}, lower {:.6} at {:?}; {} intervals, {} fallbacks {:?}; {} μ solves, {} interval tests, {} joint LMIs, {:.2} s; raises {:?}",
        cert.upper,
        cert.lower.value,
        cert.lower.omega_rad_s,
        cert.intervals.len(),
        cert.fallbacks.count,
        cert.fallbacks.at,
        cert.mu_solves,
        cert.interval_tests,
        cert.joint_solves,
        cert.solve_time_s,
        cert.level_raises
    );
    for i in &cert.intervals {
        eprintln!(
            "  [{:.6}, {:?}] β {:.6} centre {:?} g {}",
            i.omega_lo_rad_s,
            i.omega_hi_rad_s,
            i.beta,
            i.centre_rad_s,
            i.g.is_some()
        );
    }
    assert!(cert.upper >= sw.peak.bounds.upper);
    assert!(cert.lower.value <= cert.upper);
    check_by_sampling(&q, &s, &cert, 10_000 / cert.intervals.len().max(1));
}

#[test]
fn a_certificate_rebuilt_from_its_json_holds() {
    // the JSON report.json will carry: upper, intervals [{omega_lo_rad_s, omega_hi_rad_s
    // (null = ∞), beta, d, g}], fallbacks; each interval rebuilt from it and checked by
    // the test's own Φ at 2000 points
    let (s, _, _) = mixed_two();
    let sys = mimo(8);
    let system = AxisSystem::new(&sys, &s).unwrap();
    let grid = log_grid(0.05, 50.0, 40);
    let q: Vec<CMat> = grid.iter().map(|&w| system.response(w)).collect();
    let sw = hsv_synth::mu::sweep(&grid, &q, &s, &MuSettings::default(), None).unwrap();
    let cert = axis_certificate(&system, &sw, &AxisSettings::default()).unwrap();
    let json = serde_json::to_value(&cert).unwrap();
    for key in ["upper", "intervals", "fallbacks", "lower"] {
        assert!(json.get(key).is_some(), "no `{key}` in {json}");
    }
    assert!(json["fallbacks"]["count"].as_u64().is_some());
    let pieces = json["intervals"].as_array().unwrap();
    assert!(pieces.last().unwrap()["omega_hi_rad_s"].is_null());
    let from_json = certificate_from_json(&s, &json);
    assert!(from_json
        .intervals
        .iter()
        .all(|p| p.beta <= from_json.upper));
    check_by_sampling(&sys, &s, &from_json, 2000);
}

/// μ bounds of a design's loop below and inside the design grid, read from a report.json
/// (`HSV_REPORT=path cargo test --release --test mu_axis design_loop_low -- --ignored
/// --nocapture`): where the axis certificate raised its level.
#[test]
#[ignore]
fn design_loop_low_frequency_bounds() {
    let path = std::env::var("HSV_REPORT").expect("HSV_REPORT=path/to/report.json");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let (q, s) = mach8_design_loop(&report["design"]["flexible"]);
    let system = AxisSystem::new(&q, &s).unwrap();
    let mut poles: Vec<c64> = hsv_synth::linalg::eigenvalues_real(q.a().as_ref()).unwrap();
    poles.sort_by(|a, b| a.norm().total_cmp(&b.norm()));
    eprintln!("slowest closed-loop poles: {:?}", &poles[..4]);
    for w in [
        0.0, 1e-5, 1e-4, 3e-4, 1e-3, 3e-3, 0.01, 0.03, 0.1035, 0.1168, 0.3, 1.0, 2.797,
    ] {
        let b = hsv_synth::mu::mu_bounds(
            system.response(w).as_ref(),
            &s,
            &MuSettings::default(),
            None,
        )
        .unwrap();
        eprintln!(
            "ω {w:>8.5}: upper {:.5} complex {:.5} lower {:.5}",
            b.upper, b.upper_complex, b.lower
        );
    }
}

/// The cover of a design's loop from report.json (`HSV_REPORT=… HSV_POINTS=400 cargo test
/// --release --test mu_axis design_loop_cover -- --ignored --nocapture`).
#[test]
#[ignore]
fn design_loop_cover() {
    let path = std::env::var("HSV_REPORT").expect("HSV_REPORT=path/to/report.json");
    let points: usize = std::env::var("HSV_POINTS").map_or(41, |v| v.parse().unwrap());
    let which = std::env::var("HSV_DESIGN").unwrap_or_else(|_| "flexible".into());
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let (q, s) = mach8_design_loop(&report["design"][which.as_str()]);
    let system = AxisSystem::new(&q, &s).unwrap();
    let grid = log_grid(0.01, 1000.0, points);
    let settings = MuSettings {
        sweep_chunk: points.div_ceil(4),
        ..MuSettings::default()
    };
    let t0 = std::time::Instant::now();
    let qs: Vec<CMat> = grid.iter().map(|&w| system.response(w)).collect();
    let mut sw = hsv_synth::mu::sweep(&grid, &qs, &s, &settings, None).unwrap();
    hsv_synth::mu::refine_peaks(
        &mut sw,
        |w| system.response(w),
        &s,
        &settings,
        hsv_synth::mu::LOCAL_PEAK_SHARE,
        hsv_synth::mu::MAX_LOCAL_PEAKS,
    )
    .unwrap();
    let t_grid = t0.elapsed().as_secs_f64();
    let cert = axis_certificate(&system, &sw, &AxisSettings::default()).unwrap();
    eprintln!(
        "{which}: {} states; grid {points} peak {:.5} at {:.4} in {t_grid:.2} s; axis upper {:.5}, lower {:.5} at {:?}; {} intervals, {} fallbacks, {} μ solves, {} tests, {} joint, {:.2} s\nraises {:?}\nfallbacks {:?}",
        q.n_states(),
        sw.peak.bounds.upper,
        sw.peak.omega_rad_s,
        cert.upper,
        cert.lower.value,
        cert.lower.omega_rad_s,
        cert.intervals.len(),
        cert.fallbacks.count,
        cert.mu_solves,
        cert.interval_tests,
        cert.joint_solves,
        cert.solve_time_s,
        cert.level_raises,
        cert.fallbacks.at,
    );
    for i in cert.intervals.iter().take(12) {
        eprintln!(
            "  [{:.6}, {:?}] β {:.5} centre {:?}",
            i.omega_lo_rad_s, i.omega_hi_rad_s, i.beta, i.centre_rad_s
        );
    }
}

/// The interval test at ω = 0 of a design's loop (`HSV_REPORT=… cargo test --release
/// --test mu_axis design_loop_dc -- --ignored --nocapture`).
#[test]
#[ignore]
fn design_loop_dc() {
    let path = std::env::var("HSV_REPORT").expect("HSV_REPORT=path/to/report.json");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let (q, s) = mach8_design_loop(&report["design"]["flexible"]);
    let system = AxisSystem::new(&q, &s).unwrap();
    for w in [0.0, 1e-4, 1e-3] {
        let b = hsv_synth::mu::mu_bounds(
            system.response(w).as_ref(),
            &s,
            &MuSettings::default(),
            None,
        )
        .unwrap();
        for (name, g) in [("D–G", b.g.as_ref()), ("D", None)] {
            let fs = FixedScalings::new(&s, &b.d, g).unwrap();
            let lp = ScaledLoop::new(&system, &fs);
            let pc = lp.point(Some(w)).unwrap();
            eprintln!(
                "ω {w}: {name} bound read {:.5}, proved {:?}",
                pc.bound(),
                pc.proved_bound()
            );
            for beta in [0.45, 0.6, 0.77] {
                let t = interval_around(&lp, beta, Centre::Finite(w)).unwrap();
                let near: Vec<_> = t
                    .crossings
                    .iter()
                    .filter(|c| c.omega_rad_s.abs() < 0.05)
                    .collect();
                eprintln!(
                    "   β {beta}: {:?}; crossings below 0.05: {near:?}",
                    t.verdict
                );
            }
        }
    }
}
