//! problems/mach8_flex.toml against ../shared/design/mach8-model.md: the nominal model
//! equals Appendix A entry by entry (an independent transcription below), the open-loop
//! poles are where the seed and the design note put them, the exact Jacobians agree with
//! central differences and with hand-derived values, and their ranks are those listed.

#![allow(non_snake_case)]

use hsv_synth::model::Stability;
use hsv_synth::problem::Problem;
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

// Appendix A as printed in mach8-model.md (row-major).
const A: [[f64; 7]; 7] = [
    [0.0, 0.0, -7.9248e+03, 7.9248e+03, 0.0, 0.0, 0.0],
    [
        1.5026e-04,
        -3.2374e-03,
        -5.2818e+01,
        -3.2200e+01,
        2.3762e-02,
        5.7314e-01,
        7.5583e-03,
    ],
    [
        1.1744e-07,
        -3.1848e-07,
        -3.3921e-02,
        0.0,
        1.0,
        1.4681e-04,
        2.8801e-06,
    ],
    [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
    [
        -5.7586e-06,
        -9.6079e-06,
        1.5833e+00,
        0.0,
        -5.1609e-02,
        9.2411e-02,
        -1.8285e-04,
    ],
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
    [
        -7.4858e-01,
        1.0158e-01,
        2.4280e+03,
        0.0,
        -7.4847e+00,
        -3.1086e+02,
        -9.4975e-01,
    ],
];
const B: [[f64; 3]; 7] = [
    [0.0, 0.0, 0.0],
    [-6.4349e+01, -7.4619e+01, 1.7175e+02],
    [-1.4482e-02, -1.5955e-02, -3.0690e-03],
    [0.0, 0.0, 0.0],
    [-2.4548e+00, 8.1106e-01, 7.0711e-01],
    [0.0, 0.0, 0.0],
    [6.7395e+02, -2.9252e+01, 3.0100e+01],
];
const C: [[f64; 7]; 8] = [
    [0.0, 0.0, 1.0, 0.0, 0.0, 1.7453e-02, 0.0],
    [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.7453e-02],
    [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.7453e-02],
    [
        -4.6971e-05,
        2.0641e-04,
        6.2428e+00,
        0.0,
        -1.0921e-02,
        1.0896e-01,
        0.0,
    ],
    [-5.3709e-06, 1.0095e-03, 0.0, 0.0, 0.0, 0.0, 0.0],
    [
        -3.5754e-01,
        6.0213e-01,
        1.8399e+04,
        0.0,
        -3.2185e+01,
        3.2112e+02,
        0.0,
    ],
    [
        4.6665e-06,
        -1.0054e-04,
        -1.6403e+00,
        0.0,
        7.3794e-04,
        1.7799e-02,
        2.3473e-04,
    ],
    [
        -2.8902e-05,
        7.8381e-05,
        8.3483e+00,
        0.0,
        -9.8275e-03,
        -3.6132e-02,
        -7.0883e-04,
    ],
];
const D: [[f64; 3]; 8] = [
    [0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0],
    [0.0, -7.2289e+00, 0.0],
    [0.0, 0.0, 0.0],
    [0.0, -3.1581e+04, 8.1676e+04],
    [-1.9984e+00, -2.3174e+00, 5.3337e+00],
    [3.5643e+00, 3.9266e+00, 7.5531e-01],
];

fn assert_equal<const N: usize>(name: &str, got: &hsv_synth::linalg::RMat, want: &[[f64; N]]) {
    assert_eq!((got.nrows(), got.ncols()), (want.len(), N), "{name} size");
    for (i, row) in want.iter().enumerate() {
        for (j, &w) in row.iter().enumerate() {
            assert_eq!(got[(i, j)], w, "{name}({}, {})", i + 1, j + 1);
        }
    }
}

#[test]
fn nominal_model_equals_appendix_a_entry_by_entry() {
    let p = mach8();
    let g = p.plant.nominal();
    assert_equal("A", g.a(), &A);
    assert_equal("B", g.b(), &B);
    assert_equal("C", g.c(), &C);
    assert_equal("D", g.d(), &D);
    // and evaluating the parametric plant at δ = 0 reproduces it exactly
    let g0 = p.plant.at(&[0.0; 8]).unwrap();
    assert_equal("A(δ=0)", g0.a(), &A);
    assert_equal("B(δ=0)", g0.b(), &B);
    assert_equal("C(δ=0)", g0.c(), &C);
    assert_equal("D(δ=0)", g0.d(), &D);
    assert!(p.warnings.is_empty(), "{:?}", p.warnings);
}

#[test]
fn open_loop_poles_are_where_the_seed_puts_them() {
    let p = mach8();
    let poles = p.plant.nominal().poles().unwrap();
    let unstable: Vec<_> = poles
        .iter()
        .filter(|q| q.stability == Stability::Unstable)
        .collect();
    assert_eq!(unstable.len(), 2);
    assert!(unstable.iter().all(|q| q.im == 0.0));
    assert!(
        unstable.iter().any(|q| (q.re - 1.462).abs() < 0.005),
        "{unstable:?}"
    );
    assert!(
        unstable.iter().any(|q| (q.re - 0.168).abs() < 0.002),
        "{unstable:?}"
    );
    let elastic: Vec<_> = poles.iter().filter(|q| q.im.abs() > 1.0).collect();
    assert_eq!(elastic.len(), 2);
    for q in elastic {
        assert!((q.re + 0.473).abs() < 0.002, "{q:?}");
        assert!((q.im.abs() - 17.645).abs() < 0.005, "{q:?}");
    }
}

#[test]
fn jacobian_ranks_are_those_of_the_design_note() {
    let p = mach8();
    let want = [
        ("P_inf", [4, 3, 4, 3]),
        ("omega", [1, 0, 0, 0]),
        ("zeta", [1, 0, 0, 0]),
        ("dtau1", [3, 1, 2, 0]),
        ("dtau2", [3, 1, 2, 0]),
        ("elev_power", [0, 1, 0, 1]),
        ("diff_power", [0, 1, 0, 1]),
        ("fuel_power", [0, 1, 0, 1]),
    ];
    let jac = p.plant.jacobians().unwrap();
    for ((name, ranks), (param, j)) in want.iter().zip(p.plant.parameters().iter().zip(&jac)) {
        assert_eq!(&param.name, name);
        assert_eq!(&j.ranks(), ranks, "{name}");
    }
    // separate factorization block sizes 14, 1, 1, 6, 6 (mach8-model.md)
    let sizes: Vec<usize> = jac.iter().map(|j| j.ranks().iter().sum()).collect();
    assert_eq!(&sizes[..5], &[14, 1, 1, 6, 6]);
}

#[test]
fn jacobians_match_hand_derived_values() {
    let p = mach8();
    let jac = p.plant.jacobians().unwrap();
    let idx = |n: &str| {
        p.plant
            .parameters()
            .iter()
            .position(|q| q.name == n)
            .unwrap()
    };
    // ∂A(7,6)/∂δω = −2·18², ∂A(7,7)/∂δζ = −2·0.02·18
    assert!((jac[idx("omega")].A[(6, 5)] - (-2.0 * 18.0 * 18.0)).abs() < 1e-12);
    assert!((jac[idx("zeta")].A[(6, 6)] - (-2.0 * 0.02 * 18.0)).abs() < 1e-12);
    // ∂A(7,7)/∂δω = −2ζ̄ω̄ too (the damping term is 2ζω); ∂A(7,6)/∂δP = a76 = X0 + ω̄²
    assert!((jac[idx("omega")].A[(6, 6)] - (-2.0 * 0.02 * 18.0)).abs() < 1e-12);
    assert!((jac[idx("P_inf")].A[(6, 5)] - (-310.86 + 324.0)).abs() < 1e-9);
    // pressure scales every aerodynamic entry: ∂A(2,3)/∂δP = X0, kinematic A(2,4) = −g does not
    assert_eq!(jac[idx("P_inf")].A[(1, 2)], A[1][2]);
    assert_eq!(jac[idx("P_inf")].A[(1, 3)], 0.0);
    // sensors see the mode shape: ∂C(1,6)/∂δτ1 = Δτ1
    assert_eq!(jac[idx("dtau1")].C[(0, 5)], 1.7453e-02);
    assert_eq!(jac[idx("dtau2")].C[(2, 6)], -1.7453e-02);
}

#[test]
fn jacobians_agree_with_central_differences_at_random_points() {
    let p = mach8();
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let n = p.plant.parameters().len();
    for _ in 0..10 {
        let delta: Vec<f64> = p
            .plant
            .parameters()
            .iter()
            .map(|q| rng.gen_range(-q.range..q.range))
            .collect();
        let jac = p.plant.jacobians_at(&delta).unwrap();
        for i in 0..n {
            let h = 1e-6;
            let mut dp = delta.clone();
            let mut dm = delta.clone();
            dp[i] += h;
            dm[i] -= h;
            let (gp, gm) = (p.plant.at(&dp).unwrap(), p.plant.at(&dm).unwrap());
            let pairs = [
                (gp.a(), gm.a(), &jac[i].A),
                (gp.b(), gm.b(), &jac[i].B),
                (gp.c(), gm.c(), &jac[i].C),
                (gp.d(), gm.d(), &jac[i].D),
            ];
            for (k, (mp, mm, j)) in pairs.into_iter().enumerate() {
                for r in 0..j.nrows() {
                    for c in 0..j.ncols() {
                        let fd = (mp[(r, c)] - mm[(r, c)]) / (2.0 * h);
                        let scale = mp[(r, c)].abs().max(1.0);
                        assert!(
                            (fd - j[(r, c)]).abs() <= 1e-6 * scale,
                            "parameter {i}, matrix {}, entry ({r},{c}): AD {} vs FD {fd}",
                            ["A", "B", "C", "D"][k],
                            j[(r, c)]
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn rigid_model_keeps_five_states_and_the_dc_gain() {
    let p = mach8();
    let names: Vec<&str> = p.rigid_states.iter().map(|s| s.as_str()).collect();
    assert_eq!(names, ["eta", "eta_dot"]);
    let g = p.plant.nominal();
    let r = g.residualize(&names).unwrap();
    assert_eq!(r.states(), ["h", "u", "alpha", "theta", "q"]);
    let w = [0.0];
    let (a, b) = (g.freq_response(&w).unwrap(), r.freq_response(&w).unwrap());
    for i in 0..8 {
        for j in 0..3 {
            let (x, y) = (a.values[0][(i, j)], b.values[0][(i, j)]);
            // at 1e-3 rad/s the elastic dynamics are quasi-static: only O(ω) differences remain
            assert!(
                (x - y).norm() <= 1e-3 * x.norm().max(1e-6),
                "({i},{j}) {x} vs {y}"
            );
        }
    }
}

#[test]
fn scaled_plant_divides_by_output_and_multiplies_by_input_scales() {
    let p = mach8();
    let s = p.nominal_scaled().unwrap();
    // D(Th_eng, mdot_f) = 8.1676e4 lb/ft per slug/s → 8.1676e4·1/1e4
    assert!((s.d()[(5, 2)] - 8.1676).abs() < 1e-12);
    // B(q, delta_pitch) = −2.4548 ·0.1745
    assert!((s.b()[(4, 0)] - (-2.4548 * 0.1745)).abs() < 1e-12);
}
