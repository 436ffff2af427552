//! The Mach 8 problem against "What the seed's figures say" (mach8-model.md): Δa* peaks
//! at the elastic mode (Fig. 5), Δ_rigid rises by more than 20 dB from 1 rad/s to the mode
//! (Fig. 6), Δ_rigid beats Δ_cs near the mode and loses away from it (Fig. 7), the number
//! of unstable poles is invariant over the samples while every Δa is unstable, and the
//! LFT blocks are 14, 1, 1, 6, 6 (+ 2, 2, 2) when factored separately. The figures are
//! printed (run with --nocapture) so a reader can compare them with the seed.

use hsv_synth::model::log_grid;
use hsv_synth::problem::Problem;
use hsv_synth::report::to_db as db;
use hsv_synth::uncertainty::*;
use std::path::Path;
use std::sync::OnceLock;
use std::time::Instant;

/// The elastic pair of the nominal model (mach8-model.md: −0.473 ± 17.645j).
const MODE_RAD_S: f64 = 17.645;

struct Fixture {
    pr: Problem,
    sc: SignalScaling,
    om: Vec<f64>,
    add: AdditiveBounds,
    rig: RigidBounds,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let pr = Problem::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/problems/mach8_flex.toml"
        )))
        .unwrap();
        let sc = SignalScaling::scaled(&pr);
        let a = &pr.analysis;
        let om = log_grid(a.omega_min_rad_s, a.omega_max_rad_s, a.omega_points);
        let set = AdditiveSettings {
            samples: a.samples,
            seed: pr.seed,
            ..Default::default()
        };
        let add = additive_bounds(&pr.plant, &sc, &om, &set).unwrap();
        let deltas: Vec<Vec<f64>> = add.total.samples.iter().map(|s| s.delta.clone()).collect();
        let rig = rigid_bounds(
            &pr.plant,
            &pr.rigid_states,
            &sc,
            &om,
            &deltas,
            a.control_power_uncertainty,
        )
        .unwrap();
        Fixture {
            pr,
            sc,
            om,
            add,
            rig,
        }
    })
}

fn nearest(om: &[f64], w: f64) -> usize {
    (0..om.len())
        .min_by(|&a, &b| (om[a] - w).abs().total_cmp(&(om[b] - w).abs()))
        .unwrap()
}

#[test]
fn additive_bound_peaks_at_the_elastic_mode() {
    let f = fixture();
    let (w, s) = f.add.total.peak(&f.om);
    let k = nearest(&f.om, w);
    println!(
        "Δa* peak {:.3} rad/s: {:.2} dB, σ̄(Ḡ) there {:.2} dB",
        w,
        db(s),
        db(f.add.sigma_nominal[k])
    );
    for src in f.add.sources() {
        let (w, s) = src.peak(&f.om);
        println!("  {:>11}: peak {:8.3} rad/s {:7.2} dB", src.name, w, db(s));
    }
    // ω is uncertain by ±10 %, so the sup over samples peaks where a sampled resonance sits,
    // inside the band the mode can move in
    assert!(
        (0.85 * MODE_RAD_S..1.15 * MODE_RAD_S).contains(&w),
        "peak at {w} rad/s"
    );
    // "large against σ̄(Ḡ) there"
    assert!(
        s > f.add.sigma_nominal[k],
        "{s} vs {}",
        f.add.sigma_nominal[k]
    );
}

#[test]
fn rigid_error_rises_by_more_than_20_db_to_the_mode() {
    let f = fixture();
    let k1 = nearest(&f.om, 1.0);
    let band: Vec<usize> = (0..f.om.len())
        .filter(|&k| (0.85 * MODE_RAD_S..1.15 * MODE_RAD_S).contains(&f.om[k]))
        .collect();
    let kmax = *band
        .iter()
        .max_by(|&&a, &&b| f.rig.sigma_rigid_error[a].total_cmp(&f.rig.sigma_rigid_error[b]))
        .unwrap();
    let rise = db(f.rig.sigma_rigid_error[kmax]) - db(f.rig.sigma_rigid_error[k1]);
    println!(
        "σ̄(Δ_rigid): {:.2} dB at {:.3} rad/s, {:.2} dB at {:.3} rad/s: rise {:.1} dB",
        db(f.rig.sigma_rigid_error[k1]),
        f.om[k1],
        db(f.rig.sigma_rigid_error[kmax]),
        f.om[kmax],
        rise
    );
    assert!(rise > 20.0, "rise {rise} dB");
    // near the mode the parametric and parametric + rigid bounds are of similar size
    let km = nearest(&f.om, MODE_RAD_S);
    let (pa, pr) = (
        db(f.add.total.sigma[km]),
        db(f.rig.sigma_param_plus_rigid[km]),
    );
    println!(
        "at {:.3} rad/s: Δa* {pa:.2} dB, Δa*+rigid {pr:.2} dB",
        f.om[km]
    );
    assert!((pa - pr).abs() < 6.0);
    for w in [0.1, 1.0, 5.0, 40.0, 100.0] {
        let k = nearest(&f.om, w);
        println!(
            "  {:8.3} rad/s: Δa* {:7.2} dB, Δa*+rigid {:7.2} dB, Δ_rigid {:7.2} dB",
            f.om[k],
            db(f.add.total.sigma[k]),
            db(f.rig.sigma_param_plus_rigid[k]),
            db(f.rig.sigma_rigid_error[k])
        );
    }
}

#[test]
fn rigid_error_beats_control_power_only_near_the_mode() {
    let f = fixture();
    let r = &f.rig;
    for w in [2.0, MODE_RAD_S, 18.0, 60.0] {
        let k = nearest(&f.om, w);
        println!(
            "{:8.3} rad/s: Δ_rigid {:7.2} dB, Δ_cs {:7.2} dB",
            f.om[k],
            db(r.sigma_rigid_error[k]),
            db(r.sigma_control_power[k])
        );
    }
    for w in [MODE_RAD_S, 18.0] {
        let k = nearest(&f.om, w);
        assert!(r.sigma_rigid_error[k] > r.sigma_control_power[k], "at {w}");
    }
    for (k, &w) in f.om.iter().enumerate() {
        if !(5.0..=40.0).contains(&w) {
            assert!(
                r.sigma_control_power[k] > r.sigma_rigid_error[k],
                "Δ_cs ≤ Δ_rigid at {w} rad/s"
            );
        }
    }
    assert_eq!(r.sign_patterns, 8);
}

#[test]
fn unstable_pole_count_is_invariant_but_every_delta_a_is_unstable() {
    let f = fixture();
    assert_eq!(f.add.nominal_unstable_poles, 2);
    let samples: Vec<(Vec<f64>, usize)> = f
        .add
        .all_samples()
        .map(|s| (s.delta.clone(), s.unstable_poles))
        .collect();
    assert_eq!(samples.len(), 11 * 200);
    let c = assumptions::check_pole_count(2, &samples);
    assert_eq!(c.status, CheckStatus::Pass, "{:?}", c.details);
    let deltas: Vec<Vec<f64>> = f
        .add
        .total
        .samples
        .iter()
        .map(|s| s.delta.clone())
        .collect();
    let d = assumptions::delta_a_stability(&f.pr.plant, &f.sc, &deltas).unwrap();
    println!("{d:?}");
    assert_eq!(d.unstable, d.samples);
    assert_eq!(d.with_all_nominal_unstable_poles, d.samples);
    assert_eq!(
        assumptions::check_delta_a(Some(&d)).status,
        CheckStatus::Violated
    );
    assert!(f.add.warnings.is_empty(), "{:?}", f.add.warnings);
}

#[test]
fn lft_blocks_and_linearization_error() {
    let f = fixture();
    let sep = LftModel::build(&f.pr.plant, &f.sc, Factorization::Separate).unwrap();
    let joint = LftModel::build(&f.pr.plant, &f.sc, Factorization::Joint).unwrap();
    let s: Vec<(String, usize)> = sep
        .structure()
        .into_iter()
        .map(|b| (b.parameter, b.size))
        .collect();
    let expected = [
        ("P_inf", 14),
        ("omega", 1),
        ("zeta", 1),
        ("dtau1", 6),
        ("dtau2", 6),
        ("elev_power", 2),
        ("diff_power", 2),
        ("fuel_power", 2),
    ];
    assert_eq!(
        s,
        expected
            .iter()
            .map(|(n, k)| (n.to_string(), *k))
            .collect::<Vec<_>>()
    );
    let j: Vec<usize> = joint.structure().iter().map(|b| b.size).collect();
    println!(
        "separate {:?} (total {}), joint {:?} (total {})",
        s.iter().map(|x| x.1).collect::<Vec<_>>(),
        sep.total_size(),
        j,
        joint.total_size()
    );
    assert_eq!(j.len(), 8);
    for (a, b) in j.iter().zip(&s) {
        assert!(*a <= b.1);
    }
    assert!(joint.total_size() < sep.total_size());
    println!(
        "max reconstruction error: separate {:.2e}, joint {:.2e}",
        sep.max_reconstruction_error(),
        joint.max_reconstruction_error()
    );
    assert!(sep.max_reconstruction_error() < 1e-13);
    assert!(joint.max_reconstruction_error() < 1e-13);

    let deltas: Vec<Vec<f64>> = f
        .add
        .total
        .samples
        .iter()
        .map(|s| s.delta.clone())
        .collect();
    let lin = joint
        .linearization_error(&f.pr.plant, &deltas, &f.om)
        .unwrap();
    println!(
        "linearization_error {:.4} (sample {}, {:.3} rad/s)",
        lin.max_relative, lin.at_sample, lin.at_omega_rad_s
    );
    assert!(lin.max_relative.is_finite() && lin.max_relative > 0.0 && lin.max_relative < 1.0);
    let c = assumptions::check_linearization(Some(&lin), 0.1);
    assert_eq!(c.numbers["linearization_error"], lin.max_relative);
}

#[test]
fn assumption_list_is_complete_and_ordered() {
    let f = fixture();
    let samples: Vec<(Vec<f64>, usize)> = f
        .add
        .total
        .samples
        .iter()
        .map(|s| (s.delta.clone(), s.unstable_poles))
        .collect();
    let checks = check_assumptions(&AssumptionInputs {
        plant: &f.pr.plant,
        scaling: &f.sc,
        samples: &samples,
        nominal_unstable_poles: f.add.nominal_unstable_poles,
        closed_loop: None,
        linearization: None,
        linearization_limit: 0.1,
        check_delta_a: true,
    })
    .unwrap();
    let names: Vec<&str> = checks.iter().map(|c| c.name).collect();
    assert_eq!(
        names,
        [
            "nominal_closed_loop_stable",
            "unstable_pole_count_invariant",
            "delta_a_stable",
            "lft_linearization_small",
            "independent_parameters"
        ]
    );
    let st: Vec<CheckStatus> = checks.iter().map(|c| c.status).collect();
    use CheckStatus::*;
    assert_eq!(st, [NotChecked, Pass, Violated, NotChecked, NotChecked]);
    // serializes for report.json
    let json = serde_json::to_string(&checks).unwrap();
    assert!(json.contains("\"status\":\"violated\""));
}

#[test]
fn refinement_raises_the_sampled_bound_by_a_reported_amount() {
    let f = fixture();
    let set = AdditiveSettings {
        per_parameter: false,
        per_group: false,
        refine: Some(RefineSettings::default()),
        ..Default::default()
    };
    let a = additive_bounds(&f.pr.plant, &f.sc, &f.om, &set).unwrap();
    let r = a.refinement.as_ref().unwrap();
    for p in &r.points {
        println!(
            "refined at {:.3} rad/s: {:.2} → {:.2} dB (+{:.2} dB, {} evaluations)",
            p.omega_rad_s,
            db(p.sampled),
            db(p.refined),
            p.raise_db,
            p.evaluations
        );
        assert!(p.refined >= p.sampled);
        assert!(p
            .delta
            .iter()
            .zip(f.pr.plant.parameters())
            .all(|(d, q)| d.abs() <= q.range));
    }
    println!("max raise over the grid {:.2} dB", r.max_raise_db);
    assert!(r.max_raise_db >= 0.0);
    // the refined maximizers are samples too, and obey the pole-count assumption
    assert!(a.total.samples.iter().all(|s| s.unstable_poles == 2));
}

#[test]
fn timing_of_the_total_bound() {
    // criterion-free: printed, never asserted
    let f = fixture();
    let set = AdditiveSettings {
        per_parameter: false,
        per_group: false,
        ..Default::default()
    };
    let t = Instant::now();
    let a = additive_bounds(&f.pr.plant, &f.sc, &f.om, &set).unwrap();
    println!(
        "additive total bound, {} samples × {} frequencies: {:.3} s on {} threads",
        a.total.samples.len(),
        f.om.len(),
        t.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    assert_eq!(a.total.sigma, f.add.total.sigma);
}
