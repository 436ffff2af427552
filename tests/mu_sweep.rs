//! Frequency sweeps: identical results whatever the thread count, warm starts from a
//! previous sweep, and the peak refined between grid points.

mod common;

use common::*;
use faer::linalg::solvers::Solve;
use hsv_synth::linalg::{c64, CMat, Tolerance};
use hsv_synth::mu::{
    dscale, mixed, mu_bounds, refine_peak, refine_peaks, sweep, Block, BlockStructure,
    CentralPoint, MuBounds, MuSettings, SolveStatus, SweepResult, UpperBound, WarmStart,
};

/// Q(jω) = C (jωI − A)⁻¹ B of a random stable system, so μ(ω) has a peak.
struct System {
    a: CMat,
    b: CMat,
    c: CMat,
}

impl System {
    /// n states; Q is (Σ block cols)×(Σ block rows) of the structure.
    fn random(seed: u64, n: usize, s: &BlockStructure) -> Self {
        let (p, m) = s.q_shape();
        let mut rng = rng(seed);
        let mut a = rand_mat(&mut rng, n, n);
        for i in 0..n {
            a[(i, i)] -= c64::new(2.0 * n as f64 / 3.0, 0.0);
        }
        Self {
            a,
            b: rand_mat(&mut rng, n, m),
            c: rand_mat(&mut rng, p, n),
        }
    }
    fn q(&self, omega: f64) -> CMat {
        let n = self.a.nrows();
        let mut jwa = CMat::from_fn(n, n, |i, j| -self.a[(i, j)]);
        for i in 0..n {
            jwa[(i, i)] += c64::new(0.0, omega);
        }
        let x = jwa.partial_piv_lu().solve(&self.b);
        &self.c * &x
    }
    /// Q(jω) at every frequency of `om`.
    fn responses(&self, om: &[f64]) -> Vec<CMat> {
        om.iter().map(|&w| self.q(w)).collect()
    }
}

fn structure() -> BlockStructure {
    BlockStructure::new(vec![
        Block::RealScalar { repeat: 2 },
        Block::ComplexScalar { repeat: 1 },
        Block::FullComplex { rows: 2, cols: 1 },
    ])
    .unwrap()
}

/// Repeated real scalar blocks of the given sizes.
fn repeated_reals(blocks: &[usize]) -> BlockStructure {
    BlockStructure::new(
        blocks
            .iter()
            .map(|&r| Block::RealScalar { repeat: r })
            .collect(),
    )
    .unwrap()
}

fn grid(n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| 10f64.powf(-1.0 + 2.0 * k as f64 / (n - 1) as f64))
        .collect()
}

fn numbers(b: &MuBounds) -> Vec<f64> {
    let mut v = vec![
        b.lower,
        b.upper,
        b.upper_complex,
        b.upper_osborne,
        b.upper_perron,
        b.sigma_max,
    ];
    v.extend(b.d.flat());
    if let Some(g) = &b.g {
        v.extend(g.flat());
    }
    if let Some(p) = &b.perturbation {
        for j in 0..p.ncols() {
            for i in 0..p.nrows() {
                v.push(p[(i, j)].re);
                v.push(p[(i, j)].im);
            }
        }
    }
    v
}

fn run(
    threads: usize,
    om: &[f64],
    qs: &[CMat],
    s: &BlockStructure,
    st: &MuSettings,
    warm: Option<&SweepResult>,
) -> SweepResult {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| sweep(om, qs, s, st, warm).unwrap())
}

#[test]
fn sweep_is_identical_with_one_and_two_threads() {
    let s = structure();
    let sys = System::random(21, 6, &s);
    let om = grid(40);
    let qs = sys.responses(&om);
    let st = MuSettings {
        sweep_chunk: 7,
        ..MuSettings::default()
    };
    let r1 = run(1, &om, &qs, &s, &st, None);
    let r2 = run(2, &om, &qs, &s, &st, None);
    for (k, (a, b)) in r1.bounds.iter().zip(&r2.bounds).enumerate() {
        assert_eq!(
            numbers(a),
            numbers(b),
            "frequency {k} differs between 1 and 2 threads"
        );
    }
    assert_eq!(r1.peak.grid_index, r2.peak.grid_index);
    // and again warm-started from the first sweep
    let w1 = run(1, &om, &qs, &s, &st, Some(&r1));
    let w2 = run(2, &om, &qs, &s, &st, Some(&r1));
    for (a, b) in w1.bounds.iter().zip(&w2.bounds) {
        assert_eq!(numbers(a), numbers(b));
    }
}

#[test]
fn warm_started_sweep_gives_valid_bounds_close_to_cold() {
    let s = structure();
    let sys = System::random(22, 5, &s);
    let om = grid(25);
    let qs = sys.responses(&om);
    let st = MuSettings::default();
    let cold = sweep(&om, &qs, &s, &st, None).unwrap();
    let warm = sweep(&om, &qs, &s, &st, Some(&cold)).unwrap();
    let tol = Tolerance::new(1e-10, 1e-7);
    for (k, (c, w)) in cold.bounds.iter().zip(&warm.bounds).enumerate() {
        check_bounds(&qs[k], &s, w, tol).unwrap();
        // the optimal-D bound is a convex-ish minimum: a warm start cannot make it worse
        assert!(
            w.upper_complex <= c.upper_complex * (1.0 + 1e-4),
            "k={k}: {} vs {}",
            w.upper_complex,
            c.upper_complex
        );
    }
}

/// Along a smooth stretch of a sweep, the scalings extrapolated from the two previous
/// points prove bounds at the next one closer to its optima than the previous point's
/// scalings do (error O(Δx²) against O(Δx)), and every bound they prove is valid.
#[test]
fn extrapolated_warm_start_is_closer_than_the_neighbour() {
    let s = structure();
    let sys = System::random(24, 6, &s);
    let st = MuSettings::default();
    let om = [0.50f64, 0.51, 0.525];
    let b: Vec<MuBounds> = om
        .iter()
        .map(|&w| mu_bounds(sys.q(w).as_ref(), &s, &st, None).unwrap())
        .collect();
    let t = (om[2] / om[1]).ln() / (om[1] / om[0]).ln();
    let w = WarmStart::extrapolated(&b[0], &b[1], t);
    let ahead = w
        .ahead
        .as_deref()
        .expect("both points have scalings of one shape");
    let q2 = sys.q(om[2]);
    let with = |d: &hsv_synth::mu::Scalings, g: Option<&hsv_synth::mu::GScalings>| MuBounds {
        d: d.clone(),
        g: g.cloned(),
        ..b[2].clone()
    };
    // optimal complex D: σ̄(D Q D⁻¹) above the optimum by less than half as much
    let sig = |d| scaled_sigma(&q2, &s, &with(d, None));
    let (plain, pred) = (sig(&b[1].d_complex), sig(ahead.d_complex.as_ref().unwrap()));
    let opt = b[2].upper_complex;
    assert!(pred >= opt * (1.0 - 1e-7) && plain >= opt * (1.0 - 1e-7));
    assert!(
        pred - opt < 0.5 * (plain - opt),
        "complex D: extrapolated {pred:.10} neighbour {plain:.10} optimum {opt:.10}"
    );
    // D–G: the bound √λ_max of the LMI with the given D and G
    assert!(b[2].mixed_bound && b[1].g.is_some());
    let dg = |d, g| lmi_lambda_max(&q2, &s, &with(d, Some(g))).max(0.0).sqrt();
    let plain = dg(&b[1].d, b[1].g.as_ref().unwrap());
    let pred = dg(ahead.d.as_ref().unwrap(), ahead.g.as_ref().unwrap());
    let opt = b[2].upper;
    assert!(pred >= opt * (1.0 - 1e-7) && plain >= opt * (1.0 - 1e-7));
    assert!(
        pred - opt < 0.5 * (plain - opt),
        "D–G: extrapolated {pred:.10} neighbour {plain:.10} optimum {opt:.10}"
    );
    // the D–G search's central point: extrapolated, its λ_max at the new point is nearer
    // the optimum than the neighbour's (D from X = DᴴD by Cholesky; G in Q's units)
    let at_center = |c: &hsv_synth::mu::CentralPoint| {
        let d: Vec<CMat> =
            c.x.iter()
                .map(|x| x.llt(faer::Side::Lower).unwrap().L().adjoint().to_owned())
                .collect();
        let g = hsv_synth::mu::GScalings {
            blocks: c.g.clone().unwrap(),
        };
        let d = hsv_synth::mu::Scalings { blocks: d };
        lmi_lambda_max(&q2, &s, &with(&d, Some(&g))).max(0.0).sqrt()
    };
    let plain = at_center(b[1].center.as_ref().expect("a central point"));
    let pred = at_center(
        ahead
            .center
            .as_ref()
            .expect("an extrapolated central point"),
    );
    eprintln!("center at the new point: extrapolated {pred:.10}, neighbour {plain:.10}, optimum {opt:.10}");
    assert!(pred >= opt * (1.0 - 1e-7) && plain >= opt * (1.0 - 1e-7));
    assert!(
        pred - opt < 0.5 * (plain - opt),
        "center: extrapolated {pred:.10} neighbour {plain:.10} optimum {opt:.10}"
    );
    // the predicted bounds are the line through the two proved ones
    let line = |a: f64, c: f64| c + t * (c - a);
    assert!((ahead.upper.unwrap() - line(b[0].upper, b[1].upper)).abs() < 1e-12);
    // a step that goes nowhere predicts nothing
    assert!(WarmStart::extrapolated(&b[0], &b[1], f64::NAN)
        .ahead
        .is_none());
}

/// Along a 16-point stretch of a sweep at 1000-point spacing over three decades (a random
/// system with n states, points k0.., each warm-started as `sweep` does:
/// [`WarmStart::extrapolated`] from the two before), `search` is run at every warm-started
/// point from the warm start as it is, which must hold the search's own central point
/// (`center`: with a G exactly for the D–G search, `with_g`), and from the warm start
/// without it (also in `ahead`). The two bounds must agree to 1e-7 at each point, and the
/// searches from the central points must take fewer Newton steps in all.
fn assert_center_starts_save_steps_along_a_sweep(
    blocks: &[usize],
    n: usize,
    k0: usize,
    center: fn(&mut WarmStart) -> &mut Option<CentralPoint>,
    with_g: bool,
    search: fn(&CMat, &BlockStructure, &MuSettings, &WarmStart) -> UpperBound,
) {
    let s = repeated_reals(blocks);
    let st = MuSettings {
        skip_lower: true,
        ..MuSettings::default()
    };
    let sys = System::random(5, n, &s);
    let om: Vec<f64> = (k0..k0 + 16)
        .map(|k| 10f64.powf(-1.0 + 3.0 * k as f64 / 999.0))
        .collect();
    let mut chain: Vec<MuBounds> = Vec::new();
    let (mut from_centers, mut from_optima) = (0, 0);
    for (k, &w) in om.iter().enumerate() {
        let q = sys.q(w);
        let warm = match chain.as_slice() {
            [.., b0, b1] => {
                let t = (w / om[k - 1]).ln() / (om[k - 1] / om[k - 2]).ln();
                Some(WarmStart::extrapolated(b0, b1, t))
            }
            [b1] => Some(WarmStart::from(b1)),
            [] => None,
        };
        if let Some(warm) = &warm {
            let mut plain = warm.clone();
            let c = center(&mut plain).take().expect("a central point");
            assert!(
                c.g.is_some() == with_g
                    && c.gap > 0.0
                    && c.gap <= st.upper_method.centers().unwrap().center_gap
            );
            if let Some(ahead) = plain.ahead.as_deref_mut() {
                center(ahead).take();
            }
            let (a, b) = (search(&q, &s, &st, warm), search(&q, &s, &st, &plain));
            let rel = (a.bound / b.bound - 1.0).abs();
            assert!(rel < 1e-7, "ω = {w}: bounds differ by {rel:e}");
            from_centers += a.iterations;
            from_optima += b.iterations;
        }
        chain.push(mu_bounds(q.as_ref(), &s, &st, warm.as_ref()).unwrap());
    }
    assert!(
        from_centers < from_optima,
        "Newton steps: {from_centers} from the centers, {from_optima} from the optima"
    );
}

/// D–G searches warm-started from the neighbouring frequencies' central points (see
/// `CentralPoint`) need fewer Newton steps along a stretch of a sweep than those started
/// from the neighbours' optima alone, for the same bounds. At single points they need not:
/// at the one point of a [4, 2, 1] case (ω = 0.8) that this test replaced, the central
/// start took 86 steps against 69 once convergence was claimed only where H was factored
/// (`centers`), while along stretches it saves about half (16-point stretches from points
/// 0, 300 and 600 of seeds 5 and 31: 554 against 1095, 564/1020, 705/1276, 558/1270,
/// 590/1139, 744/1207). Before that change the two starts' bounds differed by 6.4e-6 at
/// ω = 0.103 of this stretch.
#[test]
fn dg_warm_start_from_the_neighbours_centers_saves_newton_steps_along_a_sweep() {
    assert_center_starts_save_steps_along_a_sweep(
        &[4, 2, 1],
        6,
        0,
        |w| &mut w.center,
        true,
        |q, s, st, w| mixed::upper_mixed(q.as_ref(), s, st, Some(w)).unwrap(),
    );
}

/// The optimal-D searches likewise, from their own central points (`center_complex`).
/// Where this pays depends on the system: on 16-point stretches of a 23×23
/// [11, 1, 1, 5, 5] sweep (seeds 5 and 31, from points 0, 300 and 600) at all six (704
/// against 892 steps on the stretch tested here), on the [4, 2, 1] case above from 21 %
/// fewer steps to 6 % more, and at the single point of it that the test before this one
/// used, 25 against 26.
#[test]
fn optimal_d_warm_start_from_the_neighbours_centers_saves_newton_steps_along_a_sweep() {
    assert_center_starts_save_steps_along_a_sweep(
        &[11, 1, 1, 5, 5],
        10,
        600,
        |w| &mut w.center_complex,
        false,
        |q, s, st, w| dscale::upper_complex(q.as_ref(), s, st, Some(w)).unwrap(),
    );
}

/// A second solve at the same point, warm-started from the first (as a D–K loop sweeping
/// again does), starts from the center where the first claimed convergence
/// (`CentralPoint::last`): along 8 points of a sweep the D–G search takes fewer than a
/// third of the Newton steps it takes without that point, for the same bounds, and the
/// optimal-D search fewer (its warm start from the optimum is already good: 8 against 16
/// steps here). With Q moved by 1e-6 the bounds still match cold solves.
#[test]
fn a_second_solve_at_the_same_point_starts_from_the_last_center() {
    let s = repeated_reals(&[4, 2, 1]);
    let st = MuSettings {
        skip_lower: true,
        ..MuSettings::default()
    };
    let sys = System::random(5, 6, &s);
    let om: Vec<f64> = (300..308)
        .map(|k| 10f64.powf(-1.0 + 3.0 * k as f64 / 999.0))
        .collect();
    let qs = sys.responses(&om);
    let first = sweep(&om, &qs, &s, &st, None).unwrap();
    type Search = fn(&CMat, &BlockStructure, &MuSettings, Option<&WarmStart>) -> UpperBound;
    let dg: Search = |q, s, st, w| mixed::upper_mixed(q.as_ref(), s, st, w).unwrap();
    let opt_d: Search = |q, s, st, w| dscale::upper_complex(q.as_ref(), s, st, w).unwrap();
    for (name, search, center, factor) in [
        (
            "D–G",
            dg,
            (|w| &mut w.center) as fn(&mut WarmStart) -> &mut Option<CentralPoint>,
            3,
        ),
        ("optimal D", opt_d, |w| &mut w.center_complex, 1),
    ] {
        let (mut with_last, mut without) = (0, 0);
        for (k, q) in qs.iter().enumerate() {
            let warm = WarmStart::from(&first.bounds[k]);
            let mut plain = warm.clone();
            let c = center(&mut plain).as_mut().expect("a central point");
            assert!(
                c.last.take().is_some(),
                "{name}, ω = {}: no last center",
                om[k]
            );
            let (a, b) = (
                search(q, &s, &st, Some(&warm)),
                search(q, &s, &st, Some(&plain)),
            );
            let before = if name == "D–G" {
                first.bounds[k].upper
            } else {
                first.bounds[k].upper_complex
            };
            for x in [a.bound, b.bound] {
                let rel = (x / before - 1.0).abs();
                assert!(rel < 1e-8, "{name}, ω = {}: {x} against {before}", om[k]);
            }
            with_last += a.iterations;
            without += b.iterations;
            // Q moved a little: the start is still valid, the bound that of a cold solve
            let moved = q * faer::Scale(c64::new(1.0 + 1e-6, 0.0));
            let (m, cold) = (
                search(&moved, &s, &st, Some(&warm)),
                search(&moved, &s, &st, None),
            );
            let rel = (m.bound / cold.bound - 1.0).abs();
            assert!(rel < 1e-7, "{name}, ω = {}, moved: {rel:e}", om[k]);
        }
        assert!(
            factor * with_last < without,
            "{name}: {with_last} Newton steps from the last centers, {without} without"
        );
    }
}

/// Without the optimal complex-D search (`skip_complex`) a sweep gives the same D–G bounds,
/// valid at every point, and says what it skipped: `upper_complex` is then the better of
/// Osborne's and Perron's scalings, status `NotRun`. On a structure without real blocks
/// there is no D–G bound to keep, and the setting changes nothing.
#[test]
fn sweep_without_the_complex_search_keeps_the_dg_bounds() {
    let s = structure();
    let sys = System::random(23, 6, &s);
    let om = grid(24);
    let qs = sys.responses(&om);
    let st = MuSettings::default();
    let skip = MuSettings {
        skip_complex: true,
        ..st
    };
    let full = sweep(&om, &qs, &s, &st, None).unwrap();
    let part = sweep(&om, &qs, &s, &skip, None).unwrap();
    let tol = Tolerance::new(1e-10, 1e-7);
    for (k, (a, b)) in full.bounds.iter().zip(&part.bounds).enumerate() {
        check_bounds(&qs[k], &s, b, tol).unwrap();
        let rel = (b.upper / a.upper - 1.0).abs();
        assert!(rel < 1e-7, "ω = {}: D–G bounds differ by {rel:e}", om[k]);
        assert_eq!(b.status.upper_complex, SolveStatus::NotRun);
        assert_ne!(a.status.upper_complex, SolveStatus::NotRun);
        assert!(b.upper_complex <= b.upper_osborne.min(b.upper_perron));
        assert!(b.upper_complex >= a.upper_complex * (1.0 - 1e-9));
    }
    let complex_only = BlockStructure::new(vec![
        Block::ComplexScalar { repeat: 2 },
        Block::FullComplex { rows: 2, cols: 2 },
    ])
    .unwrap();
    let q = rand_mat(&mut rng(4), 4, 4);
    let (a, b) = (
        mu_bounds(q.as_ref(), &complex_only, &st, None).unwrap(),
        mu_bounds(q.as_ref(), &complex_only, &skip, None).unwrap(),
    );
    assert_eq!(numbers(&a), numbers(&b));
    assert_ne!(b.status.upper_complex, SolveStatus::NotRun);
    // Q = 0: every bound is 0, none NaN
    let (p, m) = s.q_shape();
    let zero = mu_bounds(CMat::zeros(p, m).as_ref(), &s, &skip, None).unwrap();
    check_bounds(&CMat::zeros(p, m), &s, &zero, tol).unwrap();
    assert_eq!((zero.upper, zero.upper_complex), (0.0, 0.0));
}

#[test]
fn refined_peak_is_at_least_the_grid_peak() {
    let s = structure();
    let sys = System::random(23, 6, &s);
    let om = grid(15);
    let qs = sys.responses(&om);
    let st = MuSettings::default();
    let mut r = sweep(&om, &qs, &s, &st, None).unwrap();
    let grid_peak = r.peak.bounds.upper;
    let peak = refine_peak(&mut r, |w| sys.q(w), &s, &st).unwrap();
    assert!(peak.bounds.upper >= grid_peak);
    let k = peak.grid_index;
    let (lo, hi) = (om[k.saturating_sub(1)], om[(k + 1).min(om.len() - 1)]);
    assert!(peak.omega_rad_s >= lo && peak.omega_rad_s <= hi);
    check_bounds(
        &sys.q(peak.omega_rad_s),
        &s,
        &peak.bounds,
        Tolerance::new(1e-10, 1e-7),
    )
    .unwrap();
}

#[test]
fn sweep_rejects_mismatched_lengths() {
    let s = structure();
    let (r, c) = s.q_shape();
    let qs = vec![CMat::zeros(r, c)];
    assert!(sweep(&[1.0, 2.0], &qs, &s, &MuSettings::default(), None).is_err());
    assert!(sweep(&[], &[], &s, &MuSettings::default(), None).is_err());
}

/// One full complex 1×1 block (μ = |q|), swept with default settings on a coarse grid,
/// 15 log-spaced frequencies from 0.1 to 10 rad/s.
fn coarse_sweep_of_one_full_block(
    q_of: impl Fn(f64) -> CMat,
) -> (BlockStructure, MuSettings, SweepResult) {
    let s = BlockStructure::new(vec![Block::FullComplex { rows: 1, cols: 1 }]).unwrap();
    let om: Vec<f64> = (0..15)
        .map(|k| 10f64.powf(-1.0 + 2.0 * k as f64 / 14.0))
        .collect();
    let qs: Vec<CMat> = om.iter().map(|&w| q_of(w)).collect();
    let st = MuSettings::default();
    let r = sweep(&om, &qs, &s, &st, None).unwrap();
    (s, st, r)
}

/// A lightly damped second-order resonance with one full complex block, where μ = |Q|:
/// Q(jω) = ωn² / (ωn² − ω² + 2jζωnω) peaks at ω_r = ωn√(1 − 2ζ²) with
/// |Q| = 1 / (2ζ√(1 − ζ²)). A coarse grid misses it; the refinement must find both.
#[test]
fn refined_peak_of_a_resonance_is_the_closed_form_one() {
    let (wn, zeta) = (2.0f64, 0.05f64);
    let q_of = |w: f64| {
        CMat::from_fn(1, 1, |_, _| {
            c64::new(wn * wn, 0.0) / c64::new(wn * wn - w * w, 2.0 * zeta * wn * w)
        })
    };
    let (s, st, mut r) = coarse_sweep_of_one_full_block(q_of);
    let peak = refine_peak(&mut r, q_of, &s, &st).unwrap();
    let w_r = wn * (1.0 - 2.0 * zeta * zeta).sqrt();
    let mu_r = 1.0 / (2.0 * zeta * (1.0 - zeta * zeta).sqrt());
    assert!(peak.refined);
    assert!(
        (peak.omega_rad_s - w_r).abs() <= 1e-3 * w_r,
        "ω {} vs {w_r}",
        peak.omega_rad_s
    );
    assert!(
        (peak.bounds.upper - mu_r).abs() <= 1e-5 * mu_r,
        "μ {} vs {mu_r}",
        peak.bounds.upper
    );
    assert!((peak.bounds.lower - mu_r).abs() <= 1e-5 * mu_r);
}

/// A kinked peak, as μ peaks of real structures are: with one full complex 1×1 block
/// μ = |q(ω)|, and q = 2 exp(−3|ln(ω/0.7)|) left of 0.7, 2 exp(−0.3|ln(ω/0.7)|) right of
/// it (convex flanks, as at real-μ peaks). The refinement must find ω = 0.7 and μ = 2,
/// and in far fewer evaluations of Q than the ~2 per halving that bisection needs from
/// the grid spacing down to the tolerance.
#[test]
fn refined_kinked_peak_is_found_in_few_evaluations() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let q_of = |w: f64| {
        let x = (w / 0.7).ln();
        let v = 2.0
            * if x < 0.0 {
                (3.0 * x).exp()
            } else {
                (-0.3 * x).exp()
            };
        CMat::from_fn(1, 1, |_, _| c64::new(v, 0.0))
    };
    let (s, st, mut r) = coarse_sweep_of_one_full_block(q_of);
    let calls = AtomicUsize::new(0);
    let peak = refine_peak(
        &mut r,
        |w| {
            calls.fetch_add(1, Ordering::Relaxed);
            q_of(w)
        },
        &s,
        &st,
    )
    .unwrap();
    assert!(peak.refined);
    assert!(
        (peak.bounds.upper - 2.0).abs() <= 2.0 * 2.0 * st.peak_refine_tol,
        "μ {}",
        peak.bounds.upper
    );
    assert!(
        (peak.omega_rad_s - 0.7).abs() <= 1e-4 * 0.7,
        "ω {}",
        peak.omega_rad_s
    );
    // grid spacing 0.33 in ln ω down to 1e-6/3: bisection needs ~20 halvings, 2 each
    let n = calls.load(Ordering::Relaxed);
    assert!(n <= 20, "{n} evaluations");
}

/// Two peaks, μ = |q| with one full complex 1×1 block: a broad one of 1 on a grid point
/// (ω = 10^(−4/7) ≈ 0.268, q = exp(−0.2|ln(ω/0.268)|)) and a sharp kink of 1.5 at
/// ω = 3 between grid points (q = 1.5 exp(−6|ln(ω/3)|)), whose grid neighbours reach only
/// 0.768. Refining the grid's highest point finds 1; refining every local maximum
/// within half of it finds the closed-form sup 1.5 at 3 rad/s.
#[test]
fn refined_peaks_find_a_sharp_peak_that_is_second_on_the_grid() {
    let w_broad = 10f64.powf(-4.0 / 7.0);
    let q_of = |w: f64| {
        let broad = (-0.2 * (w / w_broad).ln().abs()).exp();
        let sharp = 1.5 * (-6.0 * (w / 3.0).ln().abs()).exp();
        CMat::from_fn(1, 1, |_, _| c64::new(broad.max(sharp), 0.0))
    };
    let (s, st, r) = coarse_sweep_of_one_full_block(q_of);
    assert!((r.peak.bounds.upper - 1.0).abs() < 1e-9);
    let mut only_highest = r.clone();
    let p = refine_peak(&mut only_highest, q_of, &s, &st).unwrap();
    assert!(p.bounds.upper < 1.0 + 1e-6, "μ {}", p.bounds.upper);
    // a share above the sharp peak's grid value (0.768) leaves it out
    let mut above = r.clone();
    let p = refine_peaks(&mut above, q_of, &s, &st, 0.8, 16).unwrap();
    assert!(p.bounds.upper < 1.0 + 1e-6, "μ {}", p.bounds.upper);
    let mut all = r.clone();
    let p = refine_peaks(&mut all, q_of, &s, &st, 0.5, 16).unwrap();
    assert!(p.refined);
    assert!(
        (p.bounds.upper - 1.5).abs() <= 1.5 * 2.0 * st.peak_refine_tol,
        "μ {}",
        p.bounds.upper
    );
    assert!(
        (p.omega_rad_s - 3.0).abs() <= 1e-4 * 3.0,
        "ω {}",
        p.omega_rad_s
    );
    assert_eq!(all.peak.bounds.upper, p.bounds.upper);
}
