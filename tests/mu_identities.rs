//! μ identities and invariances: one full block μ = σ̄(Q); one repeated complex scalar
//! μ = ρ(Q); complex structures with 2·(scalar blocks) + (full blocks) ≤ 3 have
//! μ = inf_D σ̄(DQD⁻¹) (Doyle 1982), so lower = upper; every bound is invariant under
//! Q → DQD⁻¹ for D in the commutant and under block-unitary similarity.

mod common;

use common::*;
use faer::linalg::solvers::DenseSolveCore;
use hsv_synth::linalg::{self, c64, CMat, Tolerance};
use hsv_synth::mu::{mu_bounds, Block, BlockStructure, MuBounds, MuSettings};
use rand::Rng;

const TOL: Tolerance = Tolerance::new(1e-10, 1e-7);

fn bounds(q: &CMat, s: &BlockStructure) -> MuBounds {
    let b = mu_bounds(q.as_ref(), s, &MuSettings::default(), None).unwrap();
    check_bounds(q, s, &b, TOL).unwrap();
    b
}

#[test]
fn one_full_block_gives_sigma_max_square_and_not() {
    let mut rng = rng(11);
    for (rows, cols) in [(1, 1), (3, 3), (2, 5), (6, 1), (4, 7)] {
        let s = BlockStructure::new(vec![Block::FullComplex { rows, cols }]).unwrap();
        let q = rand_mat(&mut rng, cols, rows);
        let b = bounds(&q, &s);
        let sig = sigma_max(&q);
        for (name, v) in [
            ("lower", b.lower),
            ("upper", b.upper),
            ("osborne", b.upper_osborne),
        ] {
            assert!(
                Tolerance::new(0.0, 1e-9).close(v, sig),
                "{rows}×{cols}: {name} {v} vs σ̄ {sig}"
            );
        }
        assert!(Tolerance::new(0.0, 1e-9).close(b.upper_perron, sig));
    }
}

#[test]
fn one_repeated_complex_scalar_gives_spectral_radius() {
    let mut rng = rng(12);
    for n in [1, 2, 3, 5, 8, 12] {
        let s = BlockStructure::new(vec![Block::ComplexScalar { repeat: n }]).unwrap();
        for _ in 0..5 {
            // random Q: diagonalizable with probability one, so inf_D σ̄(DQD⁻¹) = ρ is attained
            let q = rand_mat(&mut rng, n, n);
            let rho = linalg::spectral_radius(q.as_ref()).unwrap();
            let b = bounds(&q, &s);
            assert!(
                Tolerance::new(0.0, 1e-9).close(b.lower, rho),
                "n={n}: lower {} ρ {rho}",
                b.lower
            );
            assert!(
                Tolerance::new(0.0, 1e-5).close(b.upper, rho),
                "n={n}: upper {} ρ {rho}",
                b.upper
            );
        }
    }
}

/// Complex structures with 2S + F ≤ 3.
fn doyle_structures(rng: &mut rand_chacha::ChaCha8Rng) -> Vec<BlockStructure> {
    let mut out = Vec::new();
    let mut size = || 1 + rng.gen_range(0..4usize);
    for _ in 0..6 {
        out.push(
            BlockStructure::new(vec![
                Block::ComplexScalar { repeat: size() },
                Block::FullComplex {
                    rows: size(),
                    cols: size(),
                },
            ])
            .unwrap(),
        );
        out.push(
            BlockStructure::new(vec![
                Block::FullComplex {
                    rows: size(),
                    cols: size(),
                },
                Block::ComplexScalar { repeat: size() },
            ])
            .unwrap(),
        );
        let (a, b, c) = (size(), size(), size());
        out.push(
            BlockStructure::new(vec![
                Block::FullComplex { rows: a, cols: a },
                Block::FullComplex { rows: b, cols: b },
                Block::FullComplex { rows: c, cols: c },
            ])
            .unwrap(),
        );
        out.push(
            BlockStructure::new(vec![
                Block::FullComplex { rows: a, cols: b },
                Block::FullComplex { rows: c, cols: a },
            ])
            .unwrap(),
        );
        out.push(
            BlockStructure::new(vec![
                Block::ComplexScalar { repeat: 1 },
                Block::FullComplex { rows: b, cols: b },
            ])
            .unwrap(),
        );
    }
    out
}

#[test]
fn doyle_structures_have_equal_upper_and_lower_bounds() {
    let mut rng = rng(13);
    let mut worst: f64 = 0.0;
    for s in doyle_structures(&mut rng) {
        for _ in 0..4 {
            let (r, c) = s.q_shape();
            let q = rand_mat(&mut rng, r, c);
            let b = bounds(&q, &s);
            let gap = (b.upper - b.lower) / b.upper;
            worst = worst.max(gap);
            assert!(
                gap <= 1e-4,
                "{:?}: lower {} upper {} (gap {gap:e})",
                s.blocks(),
                b.lower,
                b.upper
            );
        }
    }
    eprintln!("worst relative gap on 2S+F ≤ 3 structures: {worst:e}");
}

/// D_L Q D_R⁻¹ for D in the commutant: full invertible blocks on scalars (when `full`),
/// d·I on full blocks.
fn commutant_scaling(
    rng: &mut rand_chacha::ChaCha8Rng,
    s: &BlockStructure,
    q: &CMat,
    full: bool,
) -> CMat {
    let (r, c) = s.q_shape();
    let mut dl = CMat::zeros(r, r);
    let mut dr = CMat::zeros(c, c);
    for (i, b) in s.blocks().iter().enumerate() {
        let (rr, cc) = (s.q_rows(i), s.q_cols(i));
        let scale = 10f64.powf(rng.gen_range(-1.0..1.0));
        if b.is_scalar() && full {
            let m = rand_invertible(rng, rr.len());
            for a in 0..rr.len() {
                for bb in 0..rr.len() {
                    dl[(rr.start + a, rr.start + bb)] = m[(a, bb)] * scale;
                    dr[(cc.start + a, cc.start + bb)] = m[(a, bb)] * scale;
                }
            }
        } else {
            for k in rr {
                dl[(k, k)] = c64::new(scale, 0.0);
            }
            for k in cc {
                dr[(k, k)] = c64::new(scale, 0.0);
            }
        }
    }
    let dri = dr.partial_piv_lu().inverse();
    &(&dl * q) * &dri
}

fn assert_same(a: &MuBounds, b: &MuBounds, what: &str, lower_too: bool, fixed_d_bounds: bool) {
    let t = Tolerance::new(1e-9, 1e-5);
    assert!(
        t.close(a.upper_complex, b.upper_complex),
        "{what}: upper_complex {} vs {}",
        a.upper_complex,
        b.upper_complex
    );
    // the D–G search (method of centers on the GEVP, `mu::centers`) reaches its optimum to
    // about 1e-8 relative in λ = β²; the nonsmooth BFGS search it replaced managed ~1e-3
    let tm = Tolerance::new(1e-9, 1e-6);
    assert!(
        tm.close(a.upper, b.upper),
        "{what}: upper {} vs {}",
        a.upper,
        b.upper
    );
    if fixed_d_bounds {
        assert!(
            Tolerance::new(1e-9, 1e-6).close(a.upper_perron, b.upper_perron),
            "{what}: perron {} vs {}",
            a.upper_perron,
            b.upper_perron
        );
        assert!(
            t.close(a.upper_osborne, b.upper_osborne),
            "{what}: osborne {} vs {}",
            a.upper_osborne,
            b.upper_osborne
        );
    }
    if lower_too {
        assert!(
            t.close(a.lower, b.lower),
            "{what}: lower {} vs {}",
            a.lower,
            b.lower
        );
    }
}

#[test]
fn bounds_are_invariant_under_commuting_scalings() {
    let mut rng = rng(14);
    // diagonal d·I scalings: every bound is invariant (Perron and Osborne too)
    for _ in 0..40 {
        let s = rand_structure(&mut rng, false);
        let (r, c) = s.q_shape();
        let q = rand_mat(&mut rng, r, c);
        let q2 = commutant_scaling(&mut rng, &s, &q, false);
        let (a, b) = (bounds(&q, &s), bounds(&q2, &s));
        // μ itself is invariant; the lower bound is a local search, so compare it only on
        // structures where it is exact
        let exact = !s.has_real() && (a.upper - a.lower) <= 1e-6 * a.upper;
        assert_same(&a, &b, &format!("{:?}", s.blocks()), exact, true);
    }
    // full invertible blocks on repeated scalars: the optimal-D bounds are invariant
    for s in doyle_structures(&mut rng).into_iter().take(12) {
        let (r, c) = s.q_shape();
        let q = rand_mat(&mut rng, r, c);
        let q2 = commutant_scaling(&mut rng, &s, &q, true);
        let (a, b) = (bounds(&q, &s), bounds(&q2, &s));
        assert_same(&a, &b, &format!("{:?}", s.blocks()), true, false);
    }
}

#[test]
fn bounds_are_invariant_under_block_unitary_similarity() {
    let mut rng = rng(15);
    for case in 0..40 {
        let s = if case < 10 {
            BlockStructure::new(vec![Block::ComplexScalar {
                repeat: 1 + case % 5,
            }])
            .unwrap()
        } else {
            rand_structure(&mut rng, false)
        };
        let (r, c) = s.q_shape();
        let q = rand_mat(&mut rng, r, c);
        // Q → U_L Q U_Rᴴ: independent unitaries on the two sides of a full block, the same
        // one on both sides of a scalar block (so that UᴴδIU = δI)
        let mut ul = CMat::zeros(r, r);
        let mut ur = CMat::zeros(c, c);
        for (i, b) in s.blocks().iter().enumerate() {
            let (rr, cc) = (s.q_rows(i), s.q_cols(i));
            let a = rand_unitary(&mut rng, rr.len());
            let bm = if b.is_scalar() {
                a.clone()
            } else {
                rand_unitary(&mut rng, cc.len())
            };
            if b.is_real() {
                // real blocks keep δ real only under a real orthogonal similarity
                let o = CMat::from_fn(rr.len(), rr.len(), |x, y| {
                    c64::new(if x == y { 1.0 } else { 0.0 }, 0.0)
                });
                for x in 0..rr.len() {
                    for y in 0..rr.len() {
                        ul[(rr.start + x, rr.start + y)] = o[(x, y)];
                        ur[(cc.start + x, cc.start + y)] = o[(x, y)];
                    }
                }
                continue;
            }
            for x in 0..rr.len() {
                for y in 0..rr.len() {
                    ul[(rr.start + x, rr.start + y)] = a[(x, y)];
                }
            }
            for x in 0..cc.len() {
                for y in 0..cc.len() {
                    ur[(cc.start + x, cc.start + y)] = bm[(x, y)];
                }
            }
        }
        let q2 = &(&ul * &q) * ur.adjoint();
        let (a, b) = (bounds(&q, &s), bounds(&q2, &s));
        let exact = !s.has_real() && (a.upper - a.lower) <= 1e-6 * a.upper;
        assert_same(&a, &b, &format!("{:?}", s.blocks()), exact, true);
    }
}
