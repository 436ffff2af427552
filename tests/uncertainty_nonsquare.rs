//! The seed's non-square criteria (Eqs. (3a)/(3b)), src/uncertainty/nonsquare.rs, checked
//! independently: the certificate recomputed with the SVD on the explicit matrices; a
//! fine grid plus local refinement over (log d1, log d2) for the two-variable input
//! criterion on Mach 8 frequencies; brute force for single samples; the closed form
//! inf_D σ̄(D a bᴴ D⁻¹) = Σ|a_i||b_i| for rank one; ρ ≤ value ≤ value(D = I); invariance
//! under a fixed diagonal similarity; thread-count invariance; and the Mach 8 figures.

#![allow(non_snake_case)]

use hsv_synth::linalg::{c64, sigma_max, CMat};
use hsv_synth::model::FrequencyResponder;
use hsv_synth::problem::Problem;
use hsv_synth::uncertainty::q22::{q22_unstructured, ControllerResponse};
use hsv_synth::uncertainty::{
    input_criterion, nonsquare_criteria, nonsquare_criteria_sampled, output_criterion,
    sampled_delta_a, scaled_sigma_inf, total_sample_deltas, AdditiveSettings, NonsquareSettings,
    SignalScaling, Verdict,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::time::Instant;

fn mach8() -> Problem {
    Problem::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )))
    .unwrap()
}

fn random(rng: &mut ChaCha8Rng, r: usize, c: usize) -> CMat {
    CMat::from_fn(r, c, |_, _| {
        c64::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0))
    })
}

fn mul(a: &CMat, b: &CMat) -> CMat {
    CMat::from_fn(a.nrows(), b.ncols(), |i, j| {
        (0..a.ncols()).map(|l| a[(i, l)] * b[(l, j)]).sum()
    })
}

/// σ̄(D M D⁻¹) by the SVD (faer), independent of the solver's kernels.
fn scaled_svd(m: &CMat, d: &[f64]) -> f64 {
    let a = CMat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)] * (d[i] / d[j]));
    sigma_max(a.as_ref()).unwrap()
}

fn max_scaled(ms: &[CMat], d: &[f64]) -> f64 {
    ms.iter().map(|m| scaled_svd(m, d)).fold(0.0, f64::max)
}

fn d_of(x: &[f64]) -> Vec<f64> {
    std::iter::once(1.0)
        .chain(x.iter().map(|v| v.exp()))
        .collect()
}

/// Grid over [−r, r]^n in log d, then a compass search from the best grid point down to
/// step 1e-7: an independent (slow) minimizer of max_i σ̄(D M_i D⁻¹).
fn brute_force(ms: &[CMat], n: usize, r: f64, points: usize) -> (f64, Vec<f64>) {
    let f = |x: &[f64]| max_scaled(ms, &d_of(x));
    let mut best = (f(&vec![0.0; n]), vec![0.0; n]);
    let total = points.pow(n as u32);
    for idx in 0..total {
        let mut k = idx;
        let x: Vec<f64> = (0..n)
            .map(|_| {
                let i = k % points;
                k /= points;
                -r + 2.0 * r * i as f64 / (points - 1) as f64
            })
            .collect();
        let v = f(&x);
        if v < best.0 {
            best = (v, x);
        }
    }
    let mut step = 2.0 * r / (points - 1) as f64;
    while step > 1e-7 {
        let mut improved = false;
        for i in 0..n {
            for sgn in [-1.0, 1.0] {
                let mut x = best.1.clone();
                x[i] += sgn * step;
                let v = f(&x);
                if v < best.0 {
                    best = (v, x);
                    improved = true;
                }
            }
        }
        if !improved {
            step *= 0.5;
        }
    }
    best
}

struct Mach8Data {
    omega: Vec<f64>,
    q22: Vec<CMat>,
    da: Vec<Vec<CMat>>,
}

fn mach8_data(omega: &[f64]) -> Mach8Data {
    let p = mach8();
    let scaling = SignalScaling::scaled(&p);
    let settings = AdditiveSettings {
        samples: p.analysis.samples,
        seed: p.seed,
        ..Default::default()
    };
    let deltas = total_sample_deltas(&p.plant, &settings);
    let da = sampled_delta_a(&p.plant, &scaling, &deltas, omega).unwrap();
    let c = p
        .controller
        .as_ref()
        .unwrap()
        .scaled(&p.input_scales(), &p.output_scales());
    let g = {
        let r = FrequencyResponder::new(&p.nominal_scaled().unwrap()).unwrap();
        omega
            .iter()
            .map(|&w| r.eval(w).unwrap())
            .collect::<Vec<_>>()
    };
    let q22 = q22_unstructured(
        &g,
        omega,
        &ControllerResponse::constant(&c.K1, &c.K2, omega),
    )
    .unwrap();
    Mach8Data {
        omega: omega.to_vec(),
        q22,
        da,
    }
}

#[test]
fn input_criterion_matches_grid_and_refinement_on_mach8_frequencies() {
    let data = mach8_data(&[0.3, 1.5, 6.0, 17.6, 40.0]);
    let st = NonsquareSettings::default();
    for k in 0..data.omega.len() {
        let ms: Vec<CMat> = data.da[k].iter().map(|d| mul(&data.q22[k], d)).collect();
        let got = input_criterion(&data.q22[k], &data.da[k], None, &st).unwrap();
        // the certificate, recomputed with the SVD at the returned D
        let cert = max_scaled(&ms, &got.d);
        assert!(
            (cert - got.value).abs() <= 1e-12 * got.value,
            "ω {}: certificate {cert} vs value {}",
            data.omega[k],
            got.value
        );
        let (bf, bx) = brute_force(&ms, 2, 6.0, 49);
        println!(
            "ω = {:6.2}: solver {:.9} (D = {:?}), grid + refinement {:.9} at log d {:?}, unscaled {:.6}",
            data.omega[k], got.value, got.d, bf, bx, got.unscaled
        );
        assert!(
            got.value <= bf * (1.0 + 1e-6),
            "ω {}: solver {} above brute force {bf}",
            data.omega[k],
            got.value
        );
        assert!(
            got.value >= bf * (1.0 - 1e-6),
            "ω {}: solver {} below brute force {bf}: the brute force missed the minimum?",
            data.omega[k],
            got.value
        );
    }
}

#[test]
fn single_sample_matches_brute_force() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let st = NonsquareSettings::default();
    for trial in 0..6 {
        // square 3×3: two scalings
        let m = random(&mut rng, 3, 3);
        let got = scaled_sigma_inf(std::slice::from_ref(&m), None, &st).unwrap();
        let (bf, _) = brute_force(std::slice::from_ref(&m), 2, 6.0, 41);
        assert!(
            (got.value - bf).abs() <= 1e-6 * bf,
            "3×3 trial {trial}: solver {} brute {bf}",
            got.value
        );
        // non-square: Δa 4×2, Q22 2×4, output criterion with three scalings
        let da = random(&mut rng, 4, 2);
        let q = random(&mut rng, 2, 4);
        let got = output_criterion(&q, std::slice::from_ref(&da), None, &st).unwrap();
        let n = mul(&da, &q);
        let (bf, _) = brute_force(std::slice::from_ref(&n), 3, 5.0, 17);
        assert!(
            (got.value - bf).abs() <= 1e-6 * bf,
            "4×2 trial {trial}: solver {} brute {bf}",
            got.value
        );
        assert!((max_scaled(std::slice::from_ref(&n), &got.d) - got.value).abs() <= 1e-12 * bf);
    }
}

#[test]
fn rank_one_has_the_closed_form_sum_of_products() {
    // inf_D σ̄(D a bᴴ D⁻¹) = inf ‖D a‖ ‖D⁻¹ b‖ = Σ |a_i| |b_i| (Cauchy–Schwarz, attained
    // at d_i² = |b_i| / |a_i|): Δa = a (8×1), Q22 = bᴴ (1×8), output criterion, 7 scalings
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let st = NonsquareSettings::default();
    for trial in 0..10 {
        let a = random(&mut rng, 8, 1);
        let b = random(&mut rng, 1, 8);
        let want: f64 = (0..8).map(|i| a[(i, 0)].norm() * b[(0, i)].norm()).sum();
        let got = output_criterion(&b, std::slice::from_ref(&a), None, &st).unwrap();
        assert!(
            (got.value - want).abs() <= 1e-7 * want,
            "trial {trial}: {} vs Σ|a||b| = {want} ({:?})",
            got.value,
            got.status
        );
        // the input side is 1×1: σ̄ = |b a| = ρ, no scaling to choose
        let inp = input_criterion(&b, std::slice::from_ref(&a), None, &st).unwrap();
        let ba: c64 = (0..8).map(|i| b[(0, i)] * a[(i, 0)]).sum();
        assert!((inp.value - ba.norm()).abs() <= 1e-13 * ba.norm());
    }
}

#[test]
fn value_lies_between_spectral_radius_and_unscaled_value_on_mach8() {
    let omega = hsv_synth::model::log_grid(0.01, 1000.0, 60);
    let data = mach8_data(&omega);
    let r = nonsquare_criteria(
        &data.omega,
        &data.q22,
        &data.da,
        &NonsquareSettings::default(),
    )
    .unwrap();
    for (k, p) in r.points.iter().enumerate() {
        for (which, b) in [("input", &p.input), ("output", &p.output)] {
            assert!(
                b.value <= b.unscaled * (1.0 + 1e-14),
                "{which} at ω {}: {} > unscaled {}",
                p.omega_rad_s,
                b.value,
                b.unscaled
            );
            assert!(
                b.value >= p.spectral_radius * (1.0 - 1e-10),
                "{which} at ω {}: {} < ρ {}",
                p.omega_rad_s,
                b.value,
                p.spectral_radius
            );
        }
        // output certificate recomputed on the explicit 8×8 matrices with the SVD
        let ns: Vec<CMat> = data.da[k].iter().map(|d| mul(d, &data.q22[k])).collect();
        let cert = max_scaled(&ns, &p.output.d);
        assert!(
            (cert - p.output.value).abs() <= 1e-10 * p.output.value,
            "ω {}: output certificate {cert} vs {}",
            p.omega_rad_s,
            p.output.value
        );
    }
}

#[test]
fn a_fixed_diagonal_similarity_does_not_change_the_infimum() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let st = NonsquareSettings::default();
    let ms: Vec<CMat> = (0..20).map(|_| random(&mut rng, 3, 3)).collect();
    let t = [1.0, 30.0, 0.02];
    let ts: Vec<CMat> = ms
        .iter()
        .map(|m| CMat::from_fn(3, 3, |i, j| m[(i, j)] * (t[i] / t[j])))
        .collect();
    let a = scaled_sigma_inf(&ms, None, &st).unwrap();
    let b = scaled_sigma_inf(&ts, None, &st).unwrap();
    assert!(
        (a.value - b.value).abs() <= 1e-7 * a.value,
        "{} vs {}",
        a.value,
        b.value
    );
    // and the D's compensate: d_b · t = d_a (up to the first entry's normalization)
    for (i, ti) in t.iter().enumerate() {
        let r = b.d[i] * ti / a.d[i];
        assert!((r - 1.0).abs() < 1e-3, "{:?} {:?}", a.d, b.d);
    }
}

#[test]
fn results_do_not_depend_on_the_number_of_threads() {
    let omega = hsv_synth::model::log_grid(0.1, 100.0, 40);
    let data = mach8_data(&omega);
    let st = NonsquareSettings {
        chunk: 8,
        ..Default::default()
    };
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| nonsquare_criteria(&data.omega, &data.q22, &data.da, &st).unwrap())
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.points, b.points);
}

#[test]
fn bad_shapes_are_errors() {
    let st = NonsquareSettings::default();
    let q = CMat::zeros(3, 8);
    assert!(input_criterion(&q, &[CMat::zeros(3, 8)], None, &st).is_err());
    assert!(output_criterion(&q, &[], None, &st).is_err());
    let z = input_criterion(&q, &[CMat::zeros(8, 3)], None, &st).unwrap();
    assert_eq!(z.value, 0.0);
    assert!(nonsquare_criteria(
        &[1.0, 2.0],
        std::slice::from_ref(&q),
        &[vec![CMat::zeros(8, 3)]],
        &st
    )
    .is_err());
}

/// The Mach 8 figures: 200 samples × the problem's 500-frequency grid, scaled signals,
/// the problem file's controller.
#[test]
fn mach8_criteria_figures() {
    let p = mach8();
    let a = &p.analysis;
    let omega = hsv_synth::model::log_grid(a.omega_min_rad_s, a.omega_max_rad_s, a.omega_points);
    let scaling = SignalScaling::scaled(&p);
    let deltas = total_sample_deltas(
        &p.plant,
        &AdditiveSettings {
            samples: a.samples,
            seed: p.seed,
            ..Default::default()
        },
    );
    let t0 = Instant::now();
    let (r, assumptions) = nonsquare_criteria_sampled(
        &p.plant,
        &scaling,
        p.controller.as_ref().unwrap(),
        &deltas,
        &omega,
        &NonsquareSettings::default(),
    )
    .unwrap();
    let elapsed = t0.elapsed();
    assert_eq!(r.samples, 200);
    assert_eq!(r.points.len(), 500);
    assert!(assumptions.nominal_closed_loop_stable);
    assert_eq!(assumptions.samples_with_other_unstable_pole_count, 0);
    let peak_of = |f: &dyn Fn(&hsv_synth::uncertainty::NonsquarePoint) -> f64| {
        r.points
            .iter()
            .map(|p| (f(p), p.omega_rad_s))
            .fold(
                (f64::NEG_INFINITY, 0.0),
                |a, b| if b.0 > a.0 { b } else { a },
            )
    };
    let iu = peak_of(&|p| p.input.unscaled);
    let ou = peak_of(&|p| p.output.unscaled);
    let rho = peak_of(&|p| p.spectral_radius);
    let evals: usize = r
        .points
        .iter()
        .map(|p| p.input.evaluations + p.output.evaluations)
        .sum();
    let limited = r
        .points
        .iter()
        .filter(|p| {
            p.input.status == hsv_synth::uncertainty::ScalingStatus::IterationLimit
                || p.output.status == hsv_synth::uncertainty::ScalingStatus::IterationLimit
        })
        .count();
    println!(
        "Mach 8, {} samples × {} frequencies, {} threads: {:.2} s ({} single-sample σ̄ evaluations; {} frequencies at an iteration limit)",
        r.samples,
        r.points.len(),
        rayon::current_num_threads(),
        elapsed.as_secs_f64(),
        evals,
        limited
    );
    println!(
        "input (3a):  peak {:.4} at {:.3} rad/s (unscaled peak {:.4} at {:.3}); certifies: {} ({} failing frequencies)",
        r.input.peak, r.input.peak_omega_rad_s, iu.0, iu.1, r.input.certifies, r.input.failing_frequencies
    );
    println!(
        "output (3b): peak {:.4} at {:.3} rad/s (unscaled peak {:.4} at {:.3}); certifies: {} ({} failing frequencies)",
        r.output.peak, r.output.peak_omega_rad_s, ou.0, ou.1, r.output.certifies, r.output.failing_frequencies
    );
    println!(
        "lower bound max ρ(Q22 Δa): peak {:.4} at {:.3} rad/s",
        rho.0, rho.1
    );
    println!("verdict: {:?}", r.verdict);
    let at = |w: f64| r.points.iter().find(|q| q.omega_rad_s == w).unwrap();
    println!(
        "D_in at the input peak: {:?}",
        at(r.input.peak_omega_rad_s).input.d
    );
    println!(
        "D_out at the output peak: {:?}",
        at(r.output.peak_omega_rad_s).output.d
    );
    for q in r.points.iter().filter(|q| {
        q.input.status == hsv_synth::uncertainty::ScalingStatus::IterationLimit
            || q.output.status == hsv_synth::uncertainty::ScalingStatus::IterationLimit
    }) {
        println!(
            "iteration limit at {:.3} rad/s: input {:.6} ({:?}), output {:.6} ({:?}), ρ {:.6}, D_out {:?}",
            q.omega_rad_s, q.input.value, q.input.status, q.output.value, q.output.status, q.spectral_radius, q.output.d
        );
    }
    println!("caveat: {}", r.caveat);
    assert_eq!(
        r.verdict,
        match (r.input.certifies, r.output.certifies) {
            (true, true) => Verdict::Both,
            (true, false) => Verdict::InputOnly,
            (false, true) => Verdict::OutputOnly,
            (false, false) => Verdict::Neither,
        }
    );
    assert!(r.input.peak >= rho.0 * (1.0 - 1e-10) && r.output.peak >= rho.0 * (1.0 - 1e-10));
}

/// The output criterion has 7 scalings, too many for a grid: instead, a compass search
/// with the SVD on the explicit 8×8 matrices, started at the solver's D, must not find a
/// lower max (a falsification check of the optimum; convexity makes local = global).
#[test]
fn output_criterion_cannot_be_improved_by_a_compass_search_on_mach8() {
    let data = mach8_data(&[0.05, 1.0, 15.718]);
    let st = NonsquareSettings::default();
    for k in 0..data.omega.len() {
        let ns: Vec<CMat> = data.da[k].iter().map(|d| mul(d, &data.q22[k])).collect();
        let got = output_criterion(&data.q22[k], &data.da[k], None, &st).unwrap();
        let mut x: Vec<f64> = got.d[1..].iter().map(|v| v.ln()).collect();
        let f = |x: &[f64]| max_scaled(&ns, &d_of(x));
        let mut best = f(&x);
        assert!((best - got.value).abs() <= 1e-10 * got.value);
        let mut step = 0.5;
        while step > 1e-6 {
            let mut improved = false;
            for i in 0..x.len() {
                for sgn in [-1.0, 1.0] {
                    let mut y = x.clone();
                    y[i] += sgn * step;
                    let v = f(&y);
                    if v < best {
                        (best, x, improved) = (v, y, true);
                    }
                }
            }
            if !improved {
                step *= 0.5;
            }
        }
        println!(
            "ω = {}: solver {:.9}, after compass search {:.9}; log d solver {:?}, compass {:?}; top σ at solver D: {:?}",
            data.omega[k], got.value, best, got.d[1..].iter().map(|v| v.ln()).collect::<Vec<_>>(), x,
            { let mut v: Vec<f64> = ns.iter().map(|m| scaled_svd(m, &got.d)).collect(); v.sort_by(|a, b| b.total_cmp(a)); v.truncate(5); v }
        );
        assert!(
            best >= got.value * (1.0 - 1e-6),
            "ω {}: compass search lowered {} to {best}",
            data.omega[k],
            got.value
        );
    }
}
