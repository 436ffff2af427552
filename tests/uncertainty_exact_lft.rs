//! The exact LFT (src/uncertainty/exact_lft.rs): F_u(M, Δ(δ)) against the parametric plant
//! evaluated from its expressions (an independent path: the compiled tape evaluated in
//! f64, no LFT arithmetic), at 1000 random points and at every vertex of Mach 8's box,
//! where the first-order LFT is off by its linearization error; Mach 8's repetitions
//! against lower bounds from the plant itself (the McMillan degree of the plant as a
//! polynomial in one parameter); and hand-checkable one-entry problems whose minimal
//! repetitions are known by hand.

#![allow(non_snake_case)]

use faer::Mat;
use hsv_synth::linalg::RMat;
use hsv_synth::model::StateSpace;
use hsv_synth::problem::Problem;
use hsv_synth::uncertainty::exact_lft::reconstruction_error;
use hsv_synth::uncertainty::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

fn mach8() -> Problem {
    Problem::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )))
    .unwrap()
}

fn stacked(g: &StateSpace) -> RMat {
    let n = g.n_states();
    let (no, ni) = (n + g.n_outputs(), n + g.n_inputs());
    Mat::from_fn(no, ni, |r, c| match (r < n, c < n) {
        (true, true) => g.a()[(r, c)],
        (true, false) => g.b()[(r, c - n)],
        (false, true) => g.c()[(r - n, c)],
        (false, false) => g.d()[(r - n, c - n)],
    })
}

/// 1000 seeded uniform points of the box and its 2^N vertices, as δ_i (not normalized).
fn box_points(pr: &Problem) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let ranges: Vec<f64> = pr.plant.parameters().iter().map(|p| p.range).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let random = (0..1000)
        .map(|_| ranges.iter().map(|r| rng.gen_range(-r..=*r)).collect())
        .collect();
    let n = ranges.len();
    let vertices = (0..1usize << n)
        .map(|v| {
            (0..n)
                .map(|i| {
                    if v >> i & 1 == 1 {
                        ranges[i]
                    } else {
                        -ranges[i]
                    }
                })
                .collect()
        })
        .collect();
    (random, vertices)
}

fn worst(lft: &LftModel, pr: &Problem, scaling: &SignalScaling, points: &[Vec<f64>]) -> f64 {
    points
        .iter()
        .map(|d| {
            let exact = scaling.apply(&pr.plant.at(d).unwrap()).unwrap();
            reconstruction_error(&stacked(&lft.at(d).unwrap()), &stacked(&exact))
        })
        .fold(0.0, f64::max)
}

#[test]
fn mach8_exact_lft_equals_the_plant_at_1000_random_points_and_all_256_vertices() {
    let pr = mach8();
    for unscaled in [true, false] {
        let scaling = SignalScaling::from_problem(&pr, unscaled);
        let (lft, rep) =
            build_exact_lft(&pr.plant, &scaling, &ExactLftSettings::default()).unwrap();
        let (random, vertices) = box_points(&pr);
        assert_eq!(vertices.len(), 256);
        let e_random = worst(&lft, &pr, &scaling, &random);
        let e_vertices = worst(&lft, &pr, &scaling, &vertices);
        println!("unscaled {unscaled}: exact LFT entrywise error random {e_random:.2e}, vertices {e_vertices:.2e}; report {rep:?}");
        assert!(e_random < 1e-10, "random points: {e_random:e}");
        assert!(e_vertices < 1e-10, "vertices: {e_vertices:e}");
        assert_eq!(lft.total_size(), rep.total_reduced);
        assert!(rep.reconstruction_error < 1e-12);
    }
}

#[test]
fn mach8_first_order_lft_is_off_where_the_exact_one_is_not() {
    let pr = mach8();
    let scaling = SignalScaling::from_problem(&pr, false);
    let (exact, _) = build_exact_lft(&pr.plant, &scaling, &ExactLftSettings::default()).unwrap();
    let first = LftModel::build(&pr.plant, &scaling, Factorization::Joint).unwrap();
    let (_, vertices) = box_points(&pr);
    // the measure of report.json's lft.linearization_error, near the elastic mode
    let grid: Vec<f64> = (0..41).map(|k| 14.0 + 0.1 * k as f64).collect();
    let e_first = first
        .linearization_error(&pr.plant, &vertices, &grid)
        .unwrap();
    let e_exact = exact
        .linearization_error(&pr.plant, &vertices, &grid)
        .unwrap();
    println!(
        "frequency-response error over the 256 vertices, 14–18 rad/s: first order {:.4} at {:.2} rad/s, exact {:.1e}",
        e_first.max_relative, e_first.at_omega_rad_s, e_exact.max_relative
    );
    assert!(e_first.max_relative > 0.1, "{}", e_first.max_relative);
    assert!(e_exact.max_relative < 1e-8, "{}", e_exact.max_relative);
    // entrywise, the first-order model is off by far more than round-off too
    let ew = worst(&first, &pr, &scaling, &vertices);
    println!("entrywise: first order {ew:.3}");
    assert!(ew > 1e-3);
}

#[test]
fn mach8_repetitions_shrink_and_are_reported_beside_the_first_order_sizes() {
    let pr = mach8();
    let scaling = SignalScaling::from_problem(&pr, false);
    let (lft, rep) = build_exact_lft(&pr.plant, &scaling, &ExactLftSettings::default()).unwrap();
    let first: Vec<usize> = LftModel::build(&pr.plant, &scaling, Factorization::Joint)
        .unwrap()
        .blocks
        .iter()
        .map(|b| b.size)
        .collect();
    assert_eq!(first, [8, 1, 1, 3, 3, 1, 1, 1]);
    for (r, f) in rep.repetitions.iter().zip(&first) {
        assert_eq!(r.first_order_joint, *f);
        assert!(r.reduced <= r.kalman && r.kalman <= r.built, "{r:?}");
        // an exact LFT cannot be smaller than the rank of the first-order term
        assert!(r.reduced >= *f, "{r:?}");
    }
    let sizes: Vec<usize> = lft.blocks.iter().map(|b| b.size).collect();
    assert_eq!(
        sizes,
        rep.repetitions
            .iter()
            .map(|r| r.reduced)
            .collect::<Vec<_>>()
    );
    assert_eq!(lft.factorization, Factorization::Exact);
    // P = [P11 P12; P21 P22] has P11 = Ḡ, like the first-order LFT
    let w = [0.5, 17.0];
    let r = lft.response(&w).unwrap();
    let g = hsv_synth::model::FrequencyResponder::new(&lft.nominal).unwrap();
    for (k, &wk) in w.iter().enumerate() {
        let gk = g.eval(wk).unwrap();
        for i in 0..gk.nrows() {
            for j in 0..gk.ncols() {
                assert!(
                    (r.P11[k][(i, j)] - gk[(i, j)]).norm() <= 1e-12 * gk[(i, j)].norm().max(1.0)
                );
            }
        }
    }
}

/// [A B; C D] as a polynomial in t = δ_i/range_i with the other parameters held at `at`:
/// its coefficients F_0, …, F_5 from the plant at six Chebyshev nodes of [−1, 1] (exact for
/// degree ≤ 5; Mach 8's entries have degree ≤ 2 in each parameter, which the coefficients
/// above that check).
fn coefficients_in_one_parameter(pr: &Problem, i: usize, at: &[f64]) -> Vec<RMat> {
    const N: usize = 6;
    let range = pr.plant.parameters()[i].range;
    let t: Vec<f64> = (0..N)
        .map(|k| (std::f64::consts::PI * (k as f64 + 0.5) / N as f64).cos())
        .collect();
    let values: Vec<RMat> = t
        .iter()
        .map(|&tk| {
            let mut d = at.to_vec();
            d[i] = range * tk;
            stacked(&pr.plant.at(&d).unwrap())
        })
        .collect();
    let (r, c) = (values[0].nrows(), values[0].ncols());
    let vandermonde = Mat::from_fn(N, N, |k, j| t[k].powi(j as i32));
    let rhs = Mat::from_fn(N, r * c, |k, e| values[k][(e / c, e % c)]);
    let x = hsv_synth::linalg::solve_real(&vandermonde, &rhs).unwrap();
    let mut out: Vec<RMat> = (0..N)
        .map(|j| Mat::from_fn(r, c, |a, b| x[(j, a * c + b)]))
        .collect();
    // interpolation round-off (~1e-15 of the entry) is not a coefficient
    for a in 0..r {
        for b in 0..c {
            let size = out.iter().map(|f| f[(a, b)].abs()).fold(0.0, f64::max);
            for f in out.iter_mut() {
                if f[(a, b)].abs() <= 1e-9 * size {
                    f[(a, b)] = 0.0;
                }
            }
        }
    }
    out
}

/// A lower bound on the repetitions of parameter i in ANY exact LFT: with the other
/// parameters held fixed, F_u(M, Δ) is an LFT in δ_i alone with r_i channels, so r_i is at
/// least the McMillan degree of the polynomial Σ_k F_k t^k, the rank of the block Hankel
/// matrix [F_{j+k+1}] (j, k = 0 … deg − 1).
fn one_parameter_lower_bound(pr: &Problem, i: usize, at: &[f64]) -> usize {
    let f = coefficients_in_one_parameter(pr, i, at);
    let degree = (1..f.len())
        .rev()
        .find(|&k| (0..f[k].nrows()).any(|a| (0..f[k].ncols()).any(|b| f[k][(a, b)] != 0.0)))
        .unwrap_or(0);
    assert!(degree <= 2, "parameter {i}: degree {degree} > 2");
    let (r, c) = (f[0].nrows(), f[0].ncols());
    let hankel = Mat::from_fn(degree * r, degree * c, |a, b| {
        let k = a / r + b / c + 1;
        if k <= degree {
            f[k][(a % r, b % c)]
        } else {
            0.0
        }
    });
    hsv_synth::linalg::rank_equilibrated(hankel.as_ref())
}

#[test]
fn mach8_repetitions_are_the_smallest_any_exact_lft_can_have() {
    let pr = mach8();
    let ranges: Vec<f64> = pr.plant.parameters().iter().map(|p| p.range).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut lower = vec![0; ranges.len()];
    for _ in 0..3 {
        let at: Vec<f64> = ranges.iter().map(|r| rng.gen_range(-r..=*r)).collect();
        for (i, l) in lower.iter_mut().enumerate() {
            *l = (*l).max(one_parameter_lower_bound(&pr, i, &at));
        }
    }
    let scaling = SignalScaling::from_problem(&pr, false);
    let (lft, rep) = build_exact_lft(&pr.plant, &scaling, &ExactLftSettings::default()).unwrap();
    let sizes: Vec<usize> = lft.blocks.iter().map(|b| b.size).collect();
    println!("repetitions {sizes:?}, one-parameter lower bounds {lower:?}, report {rep:?}");
    // by hand (docs/exact-lft.md): P_inf scales 8 rows; ω enters as w² beside z·w in one
    // row (degree 2, one row); each mode-shape slope as two elastic columns plus the
    // η̇ row; each control power as one input column
    assert_eq!(lower, [8, 2, 1, 3, 3, 1, 1, 1]);
    assert_eq!(sizes, lower);
    assert!(rep.word_order.is_some(), "{rep:?}");
}

// ---------------------------------------------------------------------------------------
// Hand-checkable one-entry problems
// ---------------------------------------------------------------------------------------

fn one_entry(name: &str, expr: &str, x0: f64) -> Problem {
    let text = format!(
        r#"
[problem]
name = "{name}"

[[states]]
name = "x"
[[inputs]]
name = "u"
[[outputs]]
name = "y"

[plant]
A = [[{x0:?}]]
B = [[1.0]]
C = [[1.0]]
D = [[0.0]]

[[parameters]]
name = "a"
multiplier = "f"
range = 0.5

[[parameters]]
name = "b"
multiplier = "g"
range = 0.25

[[dependence]]
matrix = "A"
rows = ["x"]
cols = ["x"]
expr = "{expr}"
"#
    );
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("exact_lft");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    Problem::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

/// A(δ) by hand, the exact LFT's A at δ, and the repetitions.
fn check_one(pr: &Problem, by_hand: impl Fn(f64, f64) -> f64) -> Vec<usize> {
    let scaling = SignalScaling::from_problem(pr, true);
    let (lft, rep) = build_exact_lft(&pr.plant, &scaling, &ExactLftSettings::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..200 {
        let d = [rng.gen_range(-0.5..=0.5), rng.gen_range(-0.25..=0.25)];
        let a = lft.at(&d).unwrap().a()[(0, 0)];
        let h = by_hand(d[0], d[1]);
        assert!(
            (a - h).abs() <= 1e-13 * h.abs().max(1e-3),
            "δ = {d:?}: {a} vs {h}"
        );
    }
    assert!(rep.reconstruction_error < 1e-12);
    lft.blocks.iter().map(|b| b.size).collect()
}

#[test]
fn delta_squared_needs_two_repetitions() {
    let pr = one_entry("square", "(f - 1)^2", 0.0);
    assert_eq!(check_one(&pr, |a, _| a * a), [2, 0]);
}

#[test]
fn multiplier_squared_needs_two_repetitions() {
    // (1 + δ)² = 1 + 2δ + δ²: still degree 2 in δ
    let pr = one_entry("mult_square", "X0*f^2", 3.0);
    assert_eq!(check_one(&pr, |a, _| 3.0 * (1.0 + a) * (1.0 + a)), [2, 0]);
}

#[test]
fn product_of_two_parameters_needs_one_of_each() {
    let pr = one_entry("product", "(f - 1)*(g - 1)", 0.0);
    assert_eq!(check_one(&pr, |a, b| a * b), [1, 1]);
}

#[test]
fn quotient_needs_one_repetition() {
    // 1/(1 + 0.5 δ): δ ∈ [−0.5, 0.5] keeps the denominator in [0.75, 1.25]
    let pr = one_entry("quotient", "1/(1 + 0.5*(f - 1))", 1.0);
    assert_eq!(check_one(&pr, |a, _| 1.0 / (1.0 + 0.5 * a)), [1, 0]);
}

#[test]
fn sums_of_shared_factors_reduce_to_the_minimal_count() {
    // f·g + f·g² + f: f once on the output side of f·(g + g² + 1); g twice
    let pr = one_entry("shared", "X0*(f*g + f*g^2 + f)/3", 3.0);
    let sizes = check_one(&pr, |a, b| {
        (1.0 + a) * ((1.0 + b) + (1.0 + b).powi(2) + 1.0)
    });
    assert_eq!(sizes, [1, 2]);
}

#[test]
fn a_rational_entry_with_a_negative_power() {
    let pr = one_entry("negpow", "X0*(1 + 0.5*(g - 1))^-2*f", 2.0);
    let sizes = check_one(&pr, |a, b| 2.0 * (1.0 + a) / (1.0 + 0.5 * b).powi(2));
    assert_eq!(sizes, [1, 2]);
}

#[test]
fn lft_for_problem_follows_the_analysis_setting() {
    let mut pr = mach8();
    let s = SignalScaling::scaled(&pr);
    assert_eq!(pr.analysis.lft, hsv_synth::problem::LftChoice::Exact);
    let exact = lft_for_problem(&pr, &s).unwrap();
    assert_eq!(exact.factorization, Factorization::Exact);
    assert_eq!(exact.total_size(), 20);
    pr.analysis.lft = hsv_synth::problem::LftChoice::FirstOrder;
    let first = lft_for_problem(&pr, &s).unwrap();
    assert_eq!(first.factorization, Factorization::Joint);
    assert_eq!(first.total_size(), 19);
}
