//! μ bounds on seeded random matrices and structures: ordering, certificates, bad input.

mod common;

use common::*;
use faer::linalg::solvers::Solve;
use hsv_synth::linalg::{c64, CMat, Tolerance};
use hsv_synth::mu::{
    mu_bounds, BfgsUpperSettings, Block, BlockStructure, CentersSettings, DeltaPart, MuError,
    MuSettings, SolveStatus, UpperMethod, WarmStart,
};
use rand::Rng;

const TOL: Tolerance = Tolerance::new(1e-10, 1e-7);

#[test]
fn thousand_random_problems_have_ordered_bounds_and_a_destabilising_delta() {
    let mut rng = rng(20240611);
    let settings = MuSettings::default();
    let mut failures = Vec::new();
    let (mut with_delta, mut mixed) = (0, 0);
    for case in 0..1100 {
        // a few large problems (up to 30×30) among many small ones keep the file fast
        let large = case % 200 == 0;
        let s = rand_structure(&mut rng, large);
        let (r, c) = s.q_shape();
        let scale = 10f64.powf(rng.gen_range(-2.0..2.0));
        let q = &rand_mat(&mut rng, r, c) * faer::Scale(c64::new(scale, 0.0));
        let b = mu_bounds(q.as_ref(), &s, &settings, None).unwrap();
        with_delta += b.perturbation.is_some() as usize;
        mixed += b.mixed_bound as usize;
        if let Err(e) = check_bounds(&q, &s, &b, TOL) {
            failures.push(format!("case {case} {:?}: {e}", s.blocks()));
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
    // the lower bound must find a Δ in the vast majority of cases (complex ones: always)
    assert!(
        with_delta > 900,
        "only {with_delta} of 1100 cases found a perturbation"
    );
    let _ = mixed;
}

#[test]
fn warm_start_from_a_neighbour_gives_valid_bounds() {
    let mut rng = rng(7);
    let settings = MuSettings::default();
    for _ in 0..50 {
        let s = rand_structure(&mut rng, false);
        let (r, c) = s.q_shape();
        let q = rand_mat(&mut rng, r, c);
        let b0 = mu_bounds(q.as_ref(), &s, &settings, None).unwrap();
        let q1 = &q + &(&rand_mat(&mut rng, r, c) * faer::Scale(c64::new(1e-3, 0.0)));
        let b1 = mu_bounds(q1.as_ref(), &s, &settings, Some(&WarmStart::from(&b0))).unwrap();
        check_bounds(&q1, &s, &b1, TOL).unwrap();
    }
}

#[test]
fn iteration_limit_is_a_status_with_a_valid_bound() {
    let mut rng = rng(3);
    let s =
        BlockStructure::new((0..8).map(|_| Block::ComplexScalar { repeat: 1 }).collect()).unwrap();
    let q = rand_mat(&mut rng, 8, 8);
    // each search method with its own iteration budget cut to one step
    let mut bfgs = BfgsUpperSettings::default();
    bfgs.optimal_d.bfgs.max_iter = 1;
    let centers = CentersSettings {
        max_newton: 1,
        ..Default::default()
    };
    for method in [UpperMethod::Bfgs(bfgs), UpperMethod::Centers(centers)] {
        let settings = MuSettings {
            upper_method: method,
            ..Default::default()
        };
        let b = mu_bounds(q.as_ref(), &s, &settings, None).unwrap();
        assert_eq!(b.status.upper_complex, SolveStatus::IterationLimit);
        check_bounds(&q, &s, &b, TOL).unwrap();
    }
}

#[test]
fn zero_matrix_has_zero_bounds_and_no_perturbation() {
    let s = BlockStructure::new(vec![
        Block::RealScalar { repeat: 2 },
        Block::ComplexScalar { repeat: 1 },
        Block::FullComplex { rows: 1, cols: 2 },
    ])
    .unwrap();
    let (r, c) = s.q_shape();
    let q = CMat::zeros(r, c);
    let b = mu_bounds(q.as_ref(), &s, &MuSettings::default(), None).unwrap();
    assert_eq!(b.lower, 0.0);
    assert!(b.perturbation.is_none());
    assert_eq!(b.upper, 0.0);
    assert_eq!(b.upper_perron, 0.0);
}

#[test]
fn nilpotent_matrix_has_mu_zero_for_a_repeated_scalar() {
    // μ for δI is ρ(Q) = 0; the upper bound tends to 0 as D grows unboundedly.
    let s = BlockStructure::new(vec![Block::ComplexScalar { repeat: 2 }]).unwrap();
    let mut q = CMat::zeros(2, 2);
    q[(0, 1)] = c64::new(1.0, 0.0);
    let b = mu_bounds(q.as_ref(), &s, &MuSettings::default(), None).unwrap();
    assert_eq!(b.lower, 0.0);
    assert!(b.upper < 1e-3, "upper {}", b.upper);
    check_bounds(&q, &s, &b, TOL).unwrap();
}

#[test]
fn non_square_q_for_a_square_structure_is_a_dimension_error() {
    let s = BlockStructure::new(vec![Block::ComplexScalar { repeat: 2 }]).unwrap();
    let q = CMat::zeros(2, 3);
    let e = mu_bounds(q.as_ref(), &s, &MuSettings::default(), None).unwrap_err();
    assert!(matches!(
        e,
        MuError::Dimension {
            rows: 2,
            cols: 3,
            expected_rows: 2,
            expected_cols: 2
        }
    ));
    assert!(e.to_string().contains("2×3"));
}

#[test]
fn non_square_full_block_needs_the_transposed_shape() {
    // Δ is 2×3, so Q must be 3×2.
    let s = BlockStructure::new(vec![Block::FullComplex { rows: 2, cols: 3 }]).unwrap();
    assert_eq!(s.q_shape(), (3, 2));
    assert!(mu_bounds(CMat::zeros(2, 3).as_ref(), &s, &MuSettings::default(), None).is_err());
    assert!(mu_bounds(CMat::zeros(3, 2).as_ref(), &s, &MuSettings::default(), None).is_ok());
}

#[test]
fn nan_and_inf_are_errors_with_their_position() {
    let s = BlockStructure::new(vec![
        Block::ComplexScalar { repeat: 1 },
        Block::RealScalar { repeat: 1 },
    ])
    .unwrap();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut q = CMat::zeros(2, 2);
        q[(1, 0)] = c64::new(0.0, bad);
        let e = mu_bounds(q.as_ref(), &s, &MuSettings::default(), None).unwrap_err();
        assert_eq!(e, MuError::NonFinite { row: 1, col: 0 });
    }
}

#[test]
fn empty_structure_and_zero_sizes_are_errors() {
    assert_eq!(
        BlockStructure::new(vec![]).unwrap_err(),
        MuError::EmptyStructure
    );
    assert!(matches!(
        BlockStructure::new(vec![
            Block::ComplexScalar { repeat: 1 },
            Block::RealScalar { repeat: 0 }
        ]),
        Err(MuError::ZeroSizeBlock { index: 1, .. })
    ));
    assert!(matches!(
        BlockStructure::new(vec![Block::FullComplex { rows: 2, cols: 0 }]),
        Err(MuError::ZeroSizeBlock {
            index: 0,
            what: "cols"
        })
    ));
}

#[test]
fn invalid_settings_are_errors() {
    let s = BlockStructure::new(vec![Block::ComplexScalar { repeat: 1 }]).unwrap();
    let q = CMat::zeros(1, 1);
    let st = MuSettings {
        sweep_chunk: 0,
        ..MuSettings::default()
    };
    assert!(matches!(
        mu_bounds(q.as_ref(), &s, &st, None),
        Err(MuError::Settings {
            field: "sweep_chunk",
            ..
        })
    ));
    let mut st = MuSettings::default();
    st.perron.fill = 0.0;
    assert!(mu_bounds(q.as_ref(), &s, &st, None).is_err());
}

#[test]
fn warm_start_of_the_wrong_shape_is_an_error() {
    let s = BlockStructure::new(vec![Block::ComplexScalar { repeat: 2 }]).unwrap();
    let s1 = BlockStructure::new(vec![Block::ComplexScalar { repeat: 1 }]).unwrap();
    let q = CMat::zeros(2, 2);
    let b1 = mu_bounds(
        CMat::zeros(1, 1).as_ref(),
        &s1,
        &MuSettings::default(),
        None,
    )
    .unwrap();
    let e = mu_bounds(
        q.as_ref(),
        &s,
        &MuSettings::default(),
        Some(&WarmStart::from(&b1)),
    );
    assert!(matches!(e, Err(MuError::WarmStart { .. })));
}

#[test]
fn assemble_builds_the_structure_and_rejects_mismatched_parts() {
    let s = BlockStructure::new(vec![
        Block::RealScalar { repeat: 2 },
        Block::FullComplex { rows: 1, cols: 2 },
    ])
    .unwrap();
    let full = CMat::from_fn(1, 2, |_, j| c64::new(j as f64, 1.0));
    let d = s
        .assemble(&[DeltaPart::Real(0.5), DeltaPart::Full(full.clone())])
        .unwrap();
    assert_eq!((d.nrows(), d.ncols()), (3, 4));
    assert_eq!(d[(1, 1)], c64::new(0.5, 0.0));
    assert_eq!(d[(2, 3)], c64::new(1.0, 1.0));
    assert_eq!(s.structure_defect(d.as_ref()), 0.0);
    assert!(s
        .assemble(&[
            DeltaPart::Complex(c64::new(0.0, 1.0)),
            DeltaPart::Full(full)
        ])
        .is_err());
    assert!(s.assemble(&[DeltaPart::Real(1.0)]).is_err());
}

#[test]
fn standalone_bounds_agree_with_mu_bounds_and_dg_beats_complex_on_real_blocks() {
    use hsv_synth::mu::{dscale, lower, mixed, osborne, perron};
    let mut rng = rng(31);
    let s = BlockStructure::new(vec![
        Block::RealScalar { repeat: 1 },
        Block::RealScalar { repeat: 1 },
        Block::RealScalar { repeat: 1 },
    ])
    .unwrap();
    let st = MuSettings::default();
    for _ in 0..10 {
        let q = rand_mat(&mut rng, 3, 3);
        let b = mu_bounds(q.as_ref(), &s, &st, None).unwrap();
        let p = perron::perron(q.as_ref(), &s, &st, None).unwrap();
        let o = osborne::osborne(q.as_ref(), &s, &st, None).unwrap();
        let c = dscale::upper_complex(q.as_ref(), &s, &st, None).unwrap();
        let m = mixed::upper_mixed(q.as_ref(), &s, &st, None).unwrap();
        let l = lower::lower(q.as_ref(), &s, &st, None).unwrap();
        assert_eq!(p.bound, b.upper_perron);
        assert_eq!(o.bound, b.upper_osborne);
        assert!(TOL.close(c.bound, b.upper_complex));
        assert!(TOL.close(m.bound, b.upper));
        assert!(b.mixed_bound && m.g.is_some());
        assert!(m.bound <= c.bound + TOL.bound(c.bound));
        assert!(l.bound <= m.bound + TOL.bound(m.bound));
    }
}

/// Q(jω) = C (jωI − A)⁻¹ B + D of a real-coefficient system (n = 10) at ω = 1e-3, real
/// blocks [11, 1, 1, 5, 5]. At ω = 0 (Q real) the planned starts find a real eigenvalue
/// of QΔ near the upper bound; the slightest imaginary part of Q loses it (real μ is
/// discontinuous at ω = 0) and those starts found no Δ at all: the fallback directions
/// must find one, and it must be a verified destabilising perturbation.
#[test]
fn nearly_real_q_with_real_blocks_still_gets_a_destabilising_delta() {
    let mut rng = rng(7);
    let re = |x: CMat| CMat::from_fn(x.nrows(), x.ncols(), |i, j| c64::new(x[(i, j)].re, 0.0));
    let n = 10;
    let mut a = re(rand_mat(&mut rng, n, n));
    for i in 0..n {
        a[(i, i)] -= c64::new(2.0 * n as f64 / 3.0, 0.0);
    }
    let b = re(rand_mat(&mut rng, n, 23));
    let c = re(rand_mat(&mut rng, 23, n));
    let d = re(rand_mat(&mut rng, 23, 23)) * faer::Scale(c64::new(0.1, 0.0));
    let s = BlockStructure::new(
        [11, 1, 1, 5, 5]
            .iter()
            .map(|&r| Block::RealScalar { repeat: r })
            .collect(),
    )
    .unwrap();
    let settings = MuSettings::default();
    for omega in [0.0, 1e-3] {
        let mut jwa = CMat::from_fn(n, n, |i, j| -a[(i, j)]);
        for i in 0..n {
            jwa[(i, i)] += c64::new(0.0, omega);
        }
        let x = jwa.partial_piv_lu().solve(&b);
        let q = &(&c * &x) + &d;
        let bounds = mu_bounds(q.as_ref(), &s, &settings, None).unwrap();
        check_bounds(&q, &s, &bounds, TOL).unwrap();
        assert!(
            bounds.perturbation.is_some() && bounds.lower > 0.1 * bounds.upper,
            "ω = {omega}: lower {} upper {}",
            bounds.lower,
            bounds.upper
        );
    }
}
