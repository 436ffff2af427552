//! The structured LFT (seed Eqs. (6)–(8)) on the Mach 8 problem: F_u(P, δ) equals the
//! first-order model (Ā + Σ δ_i A_i, …) to round-off, for both factorizations and in scaled
//! and raw signals; its error against the exact plant G(δ) is second order (halving δ
//! divides it by about 4); the factors reproduce every Jacobian; P11 = Ḡ.

#![allow(non_snake_case)]

use faer::Mat;
use hsv_synth::linalg::{sigma_max, CMat};
use hsv_synth::model::FrequencyResponder;
use hsv_synth::problem::Problem;
use hsv_synth::uncertainty::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

fn mach8() -> Problem {
    Problem::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )))
    .unwrap()
}

const OMEGA: [f64; 5] = [0.03, 0.7, 5.0, 17.3, 80.0];

fn dist(a: &CMat, b: &CMat) -> f64 {
    let d = Mat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)] - b[(i, j)]);
    sigma_max(d.as_ref()).unwrap()
}

fn norm(a: &CMat) -> f64 {
    sigma_max(a.as_ref()).unwrap()
}

fn random_delta(rng: &mut ChaCha8Rng, pr: &Problem) -> Vec<f64> {
    pr.plant
        .parameters()
        .iter()
        .map(|p| rng.gen_range(-p.range..=p.range))
        .collect()
}

fn scalings(pr: &Problem) -> [SignalScaling; 2] {
    [
        SignalScaling::scaled(pr),
        SignalScaling::raw(pr.inputs.len(), pr.outputs.len()),
    ]
}

#[test]
fn upper_lft_equals_the_first_order_model() {
    let pr = mach8();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for sc in scalings(&pr) {
        for how in [Factorization::Separate, Factorization::Joint] {
            let lft = LftModel::build(&pr.plant, &sc, how).unwrap();
            let p = lft.response(&OMEGA).unwrap();
            for _ in 0..5 {
                let d = random_delta(&mut rng, &pr);
                let fo = FrequencyResponder::new(&lft.first_order(&d).unwrap()).unwrap();
                let dd = lft.delta_diagonal(&d).unwrap();
                for (k, &w) in OMEGA.iter().enumerate() {
                    let fu = p.upper_lft(k, &dd).unwrap();
                    let g1 = fo.eval(w).unwrap();
                    let e = dist(&fu, &g1) / norm(&g1);
                    assert!(e < 1e-10, "{how:?} {:?} ω {w}: {e:e}", sc.kind);
                }
            }
        }
    }
}

#[test]
fn both_factorizations_give_the_same_upper_lft() {
    let pr = mach8();
    let sc = SignalScaling::scaled(&pr);
    let sep = LftModel::build(&pr.plant, &sc, Factorization::Separate).unwrap();
    let joint = LftModel::build(&pr.plant, &sc, Factorization::Joint).unwrap();
    let (ps, pj) = (
        sep.response(&OMEGA).unwrap(),
        joint.response(&OMEGA).unwrap(),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..5 {
        let d = random_delta(&mut rng, &pr);
        let (ds, dj) = (
            sep.delta_diagonal(&d).unwrap(),
            joint.delta_diagonal(&d).unwrap(),
        );
        for k in 0..OMEGA.len() {
            let (a, b) = (ps.upper_lft(k, &ds).unwrap(), pj.upper_lft(k, &dj).unwrap());
            assert!(dist(&a, &b) < 1e-10 * norm(&a));
        }
    }
    // and P11 = Ḡ in both
    let g = FrequencyResponder::new(&sep.nominal).unwrap();
    for (k, &w) in OMEGA.iter().enumerate() {
        let gb = g.eval(w).unwrap();
        assert!(dist(&ps.P11[k], &gb) < 1e-12 * norm(&gb));
        assert!(dist(&pj.P11[k], &gb) < 1e-12 * norm(&gb));
    }
}

#[test]
fn error_against_the_exact_plant_is_second_order() {
    let pr = mach8();
    let sc = SignalScaling::scaled(&pr);
    let lft = LftModel::build(&pr.plant, &sc, Factorization::Joint).unwrap();
    let p = lft.response(&OMEGA).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let dir = random_delta(&mut rng, &pr);
    let err = |t: f64| -> f64 {
        let d: Vec<f64> = dir.iter().map(|x| t * x).collect();
        let exact = FrequencyResponder::new(&sc.apply(&pr.plant.at(&d).unwrap()).unwrap()).unwrap();
        let dd = lft.delta_diagonal(&d).unwrap();
        OMEGA
            .iter()
            .enumerate()
            .map(|(k, &w)| {
                let g = exact.eval(w).unwrap();
                dist(&p.upper_lft(k, &dd).unwrap(), &g) / norm(&g)
            })
            .fold(0.0, f64::max)
    };
    let e: Vec<f64> = [0.08, 0.04, 0.02, 0.01].iter().map(|&t| err(t)).collect();
    println!("linearization error at t·δ, t = 0.08, 0.04, 0.02, 0.01: {e:?}");
    for w in e.windows(2) {
        let ratio = w[0] / w[1];
        assert!((3.5..4.5).contains(&ratio), "ratio {ratio} in {e:?}");
    }
}

#[test]
fn factors_reproduce_every_jacobian() {
    let pr = mach8();
    for sc in scalings(&pr) {
        for how in [Factorization::Separate, Factorization::Joint] {
            let lft = LftModel::build(&pr.plant, &sc, how).unwrap();
            assert!(
                lft.max_reconstruction_error() < 1e-13,
                "{how:?} {:?}: {}",
                sc.kind,
                lft.max_reconstruction_error()
            );
            // assembled: [U1; U2] diag(Δ) [V1ᵀ V2ᵀ] = Σ δ_i [A_i B_i; C_i D_i] entry by entry
            let mut rng = ChaCha8Rng::seed_from_u64(4);
            let d = random_delta(&mut rng, &pr);
            let dd = lft.delta_diagonal(&d).unwrap();
            let (n, m, p) = (7, 3, 8);
            let L = Mat::from_fn(n + p, dd.len(), |i, l| {
                if i < n {
                    lft.U1[(i, l)]
                } else {
                    lft.U2[(i - n, l)]
                }
            });
            let R = Mat::from_fn(n + m, dd.len(), |j, l| {
                if j < n {
                    lft.V1[(j, l)]
                } else {
                    lft.V2[(j - n, l)]
                }
            });
            let stacked =
                |jac: &hsv_synth::model::Jacobian, i: usize, j: usize| match (i < n, j < n) {
                    (true, true) => jac.A[(i, j)],
                    (true, false) => jac.B[(i, j - n)],
                    (false, true) => jac.C[(i - n, j)],
                    (false, false) => jac.D[(i - n, j - n)],
                };
            let got = Mat::from_fn(n + p, n + m, |i, j| {
                (0..dd.len())
                    .map(|l| L[(i, l)] * dd[l] * R[(j, l)])
                    .sum::<f64>()
            });
            // each entry's scale Σ|δ_i J_i|, then row and column maxima: an error at
            // round-off of sqrt(row max · column max) is round-off in equilibrated
            // coordinates, which weighs graded rows and columns alike
            let sc = Mat::from_fn(n + p, n + m, |i, j| {
                lft.jacobians
                    .iter()
                    .map(|jac| (d[jac.parameter] * stacked(jac, i, j)).abs())
                    .sum::<f64>()
            });
            let rmax: Vec<f64> = (0..n + p)
                .map(|i| (0..n + m).map(|j| sc[(i, j)]).fold(0.0, f64::max))
                .collect();
            let cmax: Vec<f64> = (0..n + m)
                .map(|j| (0..n + p).map(|i| sc[(i, j)]).fold(0.0, f64::max))
                .collect();
            for i in 0..n + p {
                for j in 0..n + m {
                    let want: f64 = lft
                        .jacobians
                        .iter()
                        .map(|jac| d[jac.parameter] * stacked(jac, i, j))
                        .sum();
                    let err = (got[(i, j)] - want).abs();
                    assert!(
                        err <= 1e-12 * (rmax[i] * cmax[j]).sqrt(),
                        "{how:?} {:?} ({i},{j}): {} vs {want}",
                        sc_kind(&lft),
                        got[(i, j)]
                    );
                    // a nonzero entry is reproduced to its own relative precision
                    if sc[(i, j)] > 0.0 {
                        assert!(
                            err <= 1e-9 * sc[(i, j)],
                            "({i},{j}) {err:e} vs {}",
                            sc[(i, j)]
                        );
                    }
                }
            }
        }
    }
}

fn sc_kind(l: &LftModel) -> ScalingKind {
    l.scaling.kind
}

#[test]
fn block_sizes_do_not_depend_on_the_scaling() {
    let pr = mach8();
    let [s, r] = scalings(&pr);
    for how in [Factorization::Separate, Factorization::Joint] {
        let a = LftModel::build(&pr.plant, &s, how).unwrap().structure();
        let b = LftModel::build(&pr.plant, &r, how).unwrap().structure();
        assert_eq!(a, b, "{how:?}");
    }
}

#[test]
fn interconnection_names_its_channels() {
    let pr = mach8();
    let lft =
        LftModel::build(&pr.plant, &SignalScaling::scaled(&pr), Factorization::Joint).unwrap();
    let p = lft.interconnection().unwrap();
    let k = lft.total_size();
    assert_eq!((p.n_inputs(), p.n_outputs()), (3 + k, 8 + k));
    assert_eq!(p.inputs()[3], "d:P_inf#1");
    assert_eq!(p.outputs()[8], "z:P_inf#1");
    assert!(lft.delta_diagonal(&[0.0; 3]).is_err());
}
