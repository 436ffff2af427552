//! μ at the edges of the f64 range and of its definition: scale covariance
//! μ(cQ) = c μ(Q) (seed Eq. (2b)) at magnitudes 1e±300, matrices with exact zero rows or
//! columns, and Q whose σ̄ lies far above μ, each against a closed form or an invariant.

mod common;

use common::{check_bounds, det_distance, rand_mat, rng, sigma_max};
use hsv_synth::linalg::{c64, CMat, Tolerance};
use hsv_synth::mu::range::RANGE_LOG2;
use hsv_synth::mu::{mu_bounds, Block, BlockStructure, MuBounds, MuError, MuSettings};

fn bounds(q: &CMat, s: &BlockStructure) -> Result<MuBounds, MuError> {
    mu_bounds(q.as_ref(), s, &MuSettings::default(), None)
}

fn scaled(q: &CMat, c: f64) -> CMat {
    CMat::from_fn(q.nrows(), q.ncols(), |i, j| q[(i, j)] * c)
}

/// The structure of a reported defect: [real 2, complex 1, full 1×1].
fn issue_structure() -> BlockStructure {
    BlockStructure::new(vec![
        Block::RealScalar { repeat: 2 },
        Block::ComplexScalar { repeat: 1 },
        Block::FullComplex { rows: 1, cols: 1 },
    ])
    .unwrap()
}

/// Equal entries, up to those that fall below the normal f64 range (which lose bits).
fn equal_to_underflow(a: &CMat, b: &CMat) -> bool {
    let close = |x: f64, y: f64| x == y || (x - y).abs() < f64::MIN_POSITIVE;
    (a.nrows(), a.ncols()) == (b.nrows(), b.ncols())
        && (0..a.nrows()).all(|i| {
            (0..a.ncols())
                .all(|j| close(a[(i, j)].re, b[(i, j)].re) && close(a[(i, j)].im, b[(i, j)].im))
        })
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

#[test]
fn tiny_and_huge_matrices_give_the_scaled_bounds() {
    let s = issue_structure();
    let q = rand_mat(&mut rng(23), 4, 4);
    let b = bounds(&q, &s).unwrap();
    check_bounds(&q, &s, &b, Tolerance::new(1e-9, 1e-7)).unwrap();
    for c in [1e-300, 1e-200, 1e-20, 1e20, 1e200, 1e300] {
        let bc = bounds(&scaled(&q, c), &s).unwrap_or_else(|e| panic!("c = {c}: {e}"));
        // the searches run on a rescaled Q (largest entry in [1, 2)) instead of on Q
        // itself, so they stop at other points within their tolerances
        for (what, x, y) in [
            ("upper", bc.upper, b.upper),
            ("upper_complex", bc.upper_complex, b.upper_complex),
            ("upper_osborne", bc.upper_osborne, b.upper_osborne),
            ("sigma_max", bc.sigma_max, b.sigma_max),
        ] {
            assert!(rel(x / c, y) < 1e-7, "c = {c}: {what} {x} against {c}·{y}");
        }
        assert!(bc.lower > 0.0 && bc.lower <= bc.upper, "c = {c}: {bc:?}");
        assert!(
            bc.lower / c > 0.99 * b.lower,
            "c = {c}: lower {} against {c}·{}",
            bc.lower,
            b.lower
        );
        // Δ scales by 1/c: det(I − cQ·Δ) = 0, read on Q itself
        let delta = bc.perturbation.as_ref().unwrap();
        assert!(det_distance(&q, &scaled(delta, c)) < 1e-7, "c = {c}");
        assert!(rel(1.0 / sigma_max(&scaled(delta, c)), bc.lower / c) < 1e-12);
    }
}

#[test]
fn bounds_outside_the_range_scale_exactly_by_powers_of_two() {
    // Q·2^k for |k| beyond the range is solved as the same normalised matrix, so every
    // figure and certificate is 2^k times that of the normalised one, to the bit
    let s = issue_structure();
    let q = rand_mat(&mut rng(5), 4, 4);
    let reference = bounds(&scaled(&q, 2f64.powi(-RANGE_LOG2 - 10)), &s).unwrap();
    let norm = 2f64.powi(RANGE_LOG2 + 10);
    for k in [-1000, -600, -RANGE_LOG2 - 1, RANGE_LOG2 + 2, 500, 1000] {
        let c = 2f64.powi(k);
        let b = bounds(&scaled(&q, c), &s).unwrap();
        // Q·c = (Q/norm)·norm·c, in that order: c·norm may overflow, x·c underflow
        let r = |x: f64| x * norm * c;
        assert_eq!(b.upper, r(reference.upper), "k = {k}");
        assert_eq!(b.lower, r(reference.lower), "k = {k}");
        assert_eq!(b.upper_complex, r(reference.upper_complex), "k = {k}");
        assert_eq!(b.upper_perron, r(reference.upper_perron), "k = {k}");
        assert_eq!(b.sigma_max, r(reference.sigma_max), "k = {k}");
        assert_eq!(b.d, reference.d, "k = {k}: D is scale free");
        let (g, g0) = (b.g.unwrap(), reference.g.clone().unwrap());
        for (a, a0) in g.blocks.iter().zip(&g0.blocks) {
            let want = scaled(&scaled(a0, norm), c);
            assert!(
                equal_to_underflow(a, &want),
                "k = {k}: G scales like Q: {a:?} {want:?}"
            );
        }
        let (p, p0) = (
            b.perturbation.unwrap(),
            reference.perturbation.clone().unwrap(),
        );
        let want = scaled(&scaled(&p0, 1.0 / norm), 1.0 / c);
        assert!(equal_to_underflow(&p, &want), "k = {k}: Δ scales like 1/Q");
    }
}

#[test]
fn rank_one_matrix_at_1e_minus_300_matches_the_closed_form() {
    // Q = u vᴴ with 1×1 complex blocks: μ = Σ |u_i||v_i| (Packard & Doyle 1993, §9.1)
    let mut r = rng(7);
    let (u, v) = (rand_mat(&mut r, 4, 1), rand_mat(&mut r, 4, 1));
    let s = BlockStructure::new(vec![Block::ComplexScalar { repeat: 1 }; 4]).unwrap();
    for c in [1.0, 1e-300, 1e300] {
        let q = CMat::from_fn(4, 4, |i, j| u[(i, 0)] * v[(j, 0)].conj() * c);
        let mu: f64 = (0..4)
            .map(|i| u[(i, 0)].norm() * v[(i, 0)].norm())
            .sum::<f64>()
            * c;
        let b = bounds(&q, &s).unwrap();
        assert!(
            rel(b.upper, mu) < 1e-6,
            "c = {c}: upper {} against {mu}",
            b.upper
        );
        assert!(
            rel(b.lower, mu) < 1e-6,
            "c = {c}: lower {} against {mu}",
            b.lower
        );
    }
}

#[test]
fn largest_finite_entries_give_the_bound_or_name_the_overflow() {
    let s = BlockStructure::new(vec![Block::ComplexScalar { repeat: 1 }; 2]).unwrap();
    let z = |x: f64| c64::new(x, 0.0);
    // diag(1e308, 1e308): μ = 1e308, representable
    let q = CMat::from_fn(2, 2, |i, j| z(if i == j { 1e308 } else { 0.0 }));
    let b = bounds(&q, &s).unwrap();
    assert!(
        rel(b.upper, 1e308) < 1e-12 && rel(b.lower, 1e308) < 1e-12,
        "{b:?}"
    );
    assert!(b.lower <= b.upper);
    // all entries 1e308: σ̄ = 2e308 overflows, and the error says what to do
    let q = CMat::from_fn(2, 2, |_, _| z(1e308));
    match bounds(&q, &s) {
        Err(e @ MuError::OutOfRange { .. }) => {
            let m = e.to_string();
            assert!(
                m.contains("σ̄(Q)") && m.contains("divide the matrices"),
                "{m}"
            );
        }
        other => panic!("expected OutOfRange, got {other:?}"),
    }
    // smallest subnormal entries: Δ would need σ̄ = 1/μ ≈ 2^1074, beyond f64
    let q = CMat::from_fn(2, 2, |i, j| z(if i == j { 5e-324 } else { 0.0 }));
    match bounds(&q, &s) {
        Err(e @ MuError::OutOfRange { .. }) => {
            assert!(e.to_string().contains("multiply the matrices"), "{e}")
        }
        other => panic!("expected OutOfRange, got {other:?}"),
    }
}

#[test]
fn identity_gives_lower_equal_to_upper_not_above() {
    // μ(I) = 1 for every structure; both bounds attain it, and round-off once put the
    // lower one an ulp above the upper one (found by the generated mu inputs)
    for s in [
        BlockStructure::new(vec![Block::ComplexScalar { repeat: 1 }; 2]).unwrap(),
        BlockStructure::new(vec![Block::RealScalar { repeat: 2 }]).unwrap(),
        BlockStructure::new(vec![Block::FullComplex { rows: 3, cols: 3 }]).unwrap(),
    ] {
        let n = s.q_shape().0;
        for c in [1.0, 1e308, 1e-300] {
            let q = CMat::from_fn(n, n, |i, j| c64::new(if i == j { c } else { 0.0 }, 0.0));
            let b = bounds(&q, &s).unwrap();
            assert!(b.lower <= b.upper, "c = {c}: {} > {}", b.lower, b.upper);
            assert!(
                rel(b.lower, c) < 1e-12 && rel(b.upper, c) < 1e-12,
                "c = {c}"
            );
        }
    }
}

#[test]
fn zero_rows_and_columns_leave_the_other_blocks_loop() {
    // Q = [[Q11, Q12], [0, 0]] or [[Q11, 0], [Q21, 0]] (block 2's rows or columns zero):
    // det(I − QΔ) = det(I − Q11 Δ1), so μ = μ_Δ1(Q11) = σ̄(Q11) for a full block Δ1
    let mut r = rng(11);
    let s = BlockStructure::new(vec![
        Block::FullComplex { rows: 2, cols: 2 },
        Block::ComplexScalar { repeat: 2 },
    ])
    .unwrap();
    let q11 = rand_mat(&mut r, 2, 2);
    let rest = rand_mat(&mut r, 4, 4);
    let mu = sigma_max(&q11);
    for zero_rows in [true, false] {
        let q = CMat::from_fn(4, 4, |i, j| match (i < 2, j < 2) {
            (true, true) => q11[(i, j)],
            (false, _) if zero_rows => c64::new(0.0, 0.0),
            (_, false) if !zero_rows => c64::new(0.0, 0.0),
            _ => rest[(i, j)],
        });
        let b = bounds(&q, &s).unwrap();
        assert!(
            rel(b.upper, mu) < 1e-6,
            "rows {zero_rows}: {} vs {mu}",
            b.upper
        );
        assert!(
            rel(b.lower, mu) < 1e-9,
            "rows {zero_rows}: {} vs {mu}",
            b.lower
        );
        check_bounds(&q, &s, &b, Tolerance::new(1e-9, 1e-6)).unwrap();
    }
    // a real scalar reading a zero row: Q = [[a, b], [0, 0]], μ = |a| for real a
    let s = BlockStructure::new(vec![
        Block::RealScalar { repeat: 1 },
        Block::ComplexScalar { repeat: 1 },
    ])
    .unwrap();
    let q = CMat::from_fn(2, 2, |i, j| c64::new([[-2.5, 7.0], [0.0, 0.0]][i][j], 0.0));
    let b = bounds(&q, &s).unwrap();
    assert!(
        rel(b.upper, 2.5) < 1e-6 && rel(b.lower, 2.5) < 1e-9,
        "{b:?}"
    );
    // all of Q zero: μ = 0, no Δ
    let b = bounds(&CMat::zeros(2, 2), &s).unwrap();
    assert_eq!((b.lower, b.upper, b.sigma_max), (0.0, 0.0, 0.0));
    assert!(b.perturbation.is_none());
}

#[test]
fn sigma_max_far_above_mu() {
    // upper-triangular Q with scalar blocks: QΔ is triangular, det(I − QΔ) =
    // Π(1 − q_ii δ_i), so μ = max |q_ii| however large the coupling above the diagonal
    // (σ̄ = 1e8 here); the optimal D lies at infinity and is only approached
    for s in [
        BlockStructure::new(vec![Block::ComplexScalar { repeat: 1 }; 2]).unwrap(),
        BlockStructure::new(vec![Block::RealScalar { repeat: 1 }; 2]).unwrap(),
    ] {
        for (diag, mu) in [([1.0, 0.5], 1.0), ([0.0, 0.0], 0.0)] {
            let q = CMat::from_fn(2, 2, |i, j| {
                c64::new(
                    match (i, j) {
                        (0, 1) => 1e8,
                        (i, j) if i == j => diag[i],
                        _ => 0.0,
                    },
                    0.0,
                )
            });
            let b = bounds(&q, &s).unwrap();
            assert!(b.sigma_max > 1e8 * 0.99);
            assert!(b.upper <= mu + 1e-6, "{s:?} μ = {mu}: upper {}", b.upper);
            assert!(b.lower >= mu * (1.0 - 1e-9) && b.lower <= b.upper, "{b:?}");
        }
    }
}

#[test]
fn warm_started_dg_bound_is_never_below_the_verified_lower_bound() {
    // found by tests/generated_input.rs: a two-point sweep over triangular Q with a
    // repeated real block and σ̄ = 1e8. Warm-started from the first point, the D–G search
    // at the second returned G̃ ≈ 1e7 whose λ_max read 0.6960² while μ = 0.6983 (the
    // triangle's largest real diagonal entry, det(I − δQ) = (1 − 0.698δ)(1 + 0.112δ)):
    // the round-off of the certificate exceeded β² itself
    use hsv_synth::mu::sweep::sweep;
    let s = BlockStructure::new(vec![Block::RealScalar { repeat: 2 }]).unwrap();
    let tri = |a: f64, b: f64| {
        let v = [[a, 1e8], [0.0, b]];
        CMat::from_fn(2, 2, |i, j| c64::new(v[i][j], 0.0))
    };
    let qs = vec![
        tri(-0.6673515805065955, -0.9920615366839068),
        tri(0.6983070611552309, -0.11226870707058358),
    ];
    let r = sweep(&[1.0, 10.0], &qs, &s, &MuSettings::default(), None).unwrap();
    for (b, mu) in r
        .bounds
        .iter()
        .zip([0.9920615366839068, 0.6983070611552309])
    {
        assert!(b.lower <= b.upper, "lower {} > upper {}", b.lower, b.upper);
        assert!(
            b.upper >= mu * (1.0 - 1e-12),
            "upper {} below μ = {mu}",
            b.upper
        );
        assert!(
            rel(b.lower, mu) < 1e-9,
            "lower {} against μ = {mu}",
            b.lower
        );
    }
}

#[test]
fn sweep_from_a_tiny_matrix_to_a_normal_one() {
    // found by tests/generated_input.rs: Q = 1e-308·I then a normal Q. The first point's
    // Δ (σ̄ = 1e308) warm-started the second, whose structure check squared it to ∞ and
    // failed the sweep ("the warm perturbation has the wrong shape")
    use hsv_synth::mu::sweep::sweep;
    let s = BlockStructure::new(vec![Block::RealScalar { repeat: 2 }]).unwrap();
    let eye = CMat::from_fn(2, 2, |i, j| {
        c64::new(if i == j { 1e-308 } else { 0.0 }, 0.0)
    });
    let q = rand_mat(&mut rng(3), 2, 2);
    let r = sweep(
        &[1.0, 10.0],
        &[eye, q.clone()],
        &s,
        &MuSettings::default(),
        None,
    )
    .unwrap();
    assert!(rel(r.bounds[0].upper, 1e-308) < 1e-12);
    let cold = bounds(&q, &s).unwrap();
    assert!(rel(r.bounds[1].upper, cold.upper) < 1e-6);
}
