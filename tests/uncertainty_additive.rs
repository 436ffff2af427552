//! Additive bounds (seed Eq. (5)) on closed-form systems: for G(δ) = (1+δ) Ḡ the
//! difference is δ Ḡ, so σ̄(G(δ) − Ḡ) = |δ|·|Ḡ| and the sampled sup approaches
//! range·|Ḡ| from below; the refinement reaches it. Plus errors, warnings, determinism.

use hsv_synth::linalg::c64;
use hsv_synth::model::{log_grid, ModelError};
use hsv_synth::problem::Problem;
use hsv_synth::uncertainty::*;
use std::path::Path;

fn problem(text: &str) -> Problem {
    Problem::parse(Path::new("test.toml"), text).unwrap()
}

/// Ḡ = 3/(s + 2), gain parameter `k` on B (±20 %), `g` on D (±10 %, D̄ = 0.5).
const FIRST_ORDER: &str = r#"
[problem]
name = "first_order"
[[states]]
name = "x"
[[inputs]]
name = "u"
[[outputs]]
name = "y"
[plant]
A = [[-2.0]]
B = [[3.0]]
C = [[1.0]]
D = [[0.5]]
[[parameters]]
name = "k"
multiplier = "c"
range = 0.2
group = "gain"
[[parameters]]
name = "g"
multiplier = "e"
range = 0.1
group = "feedthrough"
[[dependence]]
matrix = "B"
rows = ["x"]
cols = ["u"]
expr = "X0*c"
[[dependence]]
matrix = "D"
rows = ["y"]
cols = ["u"]
expr = "X0*e"
"#;

fn gbar(w: f64) -> c64 {
    c64::new(3.0, 0.0) / c64::new(2.0, w)
}

#[test]
fn single_gain_parameter_bound_approaches_range_times_nominal() {
    let pr = problem(FIRST_ORDER);
    let om = log_grid(0.01, 100.0, 60);
    let set = AdditiveSettings {
        samples: 200,
        ..Default::default()
    };
    let a = additive_bounds(&pr.plant, &SignalScaling::raw(1, 1), &om, &set).unwrap();
    let k = &a.per_parameter[0];
    assert_eq!(k.name, "k");
    let max_abs = k
        .samples
        .iter()
        .map(|s| s.delta[0].abs())
        .fold(0.0, f64::max);
    for (i, &w) in om.iter().enumerate() {
        let exact = 0.2 * gbar(w).norm();
        // sup_i |δ_i| |Ḡ|, exactly, and close to the range
        assert!((k.sigma[i] - max_abs * gbar(w).norm()).abs() < 1e-13 * exact);
        assert!(k.sigma[i] <= exact * (1.0 + 1e-14) && k.sigma[i] > 0.97 * exact);
    }
    // the other parameter alone: |δ_g|·|D̄| = |δ_g|·0.5, flat in ω
    let g = &a.per_parameter[1];
    assert!(g.sigma.iter().all(|&s| s <= 0.05 + 1e-15 && s > 0.048));
    // groups are p-named and in order of first appearance
    let names: Vec<&str> = a.per_group.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["gain", "feedthrough"]);
    // samples of a source vary only its parameters and stay in the box
    assert!(k
        .samples
        .iter()
        .all(|s| s.delta[1] == 0.0 && s.delta[0].abs() <= 0.2));
    assert!(a
        .total
        .samples
        .iter()
        .all(|s| s.delta[0].abs() <= 0.2 && s.delta[1].abs() <= 0.1));
    assert_eq!(a.nominal_unstable_poles, 0);
    assert!(a.total.samples.iter().all(|s| s.unstable_poles == 0));
    assert!(a.warnings.is_empty(), "{:?}", a.warnings);
}

#[test]
fn refinement_reaches_the_box_corner_and_reports_its_raise() {
    let pr = problem(FIRST_ORDER);
    let om = log_grid(0.01, 100.0, 40);
    let set = AdditiveSettings {
        samples: 20,
        per_parameter: false,
        per_group: false,
        refine: Some(RefineSettings::default()),
        ..Default::default()
    };
    let a = additive_bounds(&pr.plant, &SignalScaling::raw(1, 1), &om, &set).unwrap();
    let r = a.refinement.as_ref().unwrap();
    // the worst case is a corner: |Δa| = |δ_k Ḡ + δ_g D̄| ≤ 0.2|Ḡ| + 0.05
    for p in &r.points {
        let corner = (0.2 * gbar(p.omega_rad_s) + c64::new(0.05, 0.0)).norm();
        assert!(
            (p.refined - corner).abs() < 1e-9 * corner,
            "ω {}: {} vs {}",
            p.omega_rad_s,
            p.refined,
            corner
        );
        assert!(p.refined >= p.sampled && p.raise_db >= 0.0);
    }
    assert!(r.max_raise_db >= 0.0);
    for (after, before) in a.total.sigma.iter().zip(&r.sigma_sampled) {
        assert!(after >= before);
    }
    assert!(a.total.samples.iter().any(|s| s.refined));
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let pr = problem(FIRST_ORDER);
    let om = log_grid(0.1, 10.0, 30);
    let set = AdditiveSettings {
        samples: 64,
        refine: Some(RefineSettings {
            peak_frequencies: 1,
            starts: 2,
            ..Default::default()
        }),
        ..Default::default()
    };
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| additive_bounds(&pr.plant, &SignalScaling::raw(1, 1), &om, &set).unwrap())
    };
    let (a, b) = (run(1), run(3));
    for (x, y) in a.sources().zip(b.sources()) {
        assert_eq!(x.sigma, y.sigma);
        assert_eq!(x.samples, y.samples);
    }
}

#[test]
fn zero_samples_and_empty_grid_are_errors_with_the_fix() {
    let pr = problem(FIRST_ORDER);
    let set = AdditiveSettings {
        samples: 0,
        ..Default::default()
    };
    let e = additive_bounds(&pr.plant, &SignalScaling::raw(1, 1), &[1.0], &set).unwrap_err();
    assert_eq!(e, UncertaintyError::ZeroSamples);
    assert!(e.to_string().contains("samples"));
    let e = additive_bounds(
        &pr.plant,
        &SignalScaling::raw(1, 1),
        &[],
        &Default::default(),
    )
    .unwrap_err();
    assert_eq!(e, UncertaintyError::EmptyGrid);
}

#[test]
fn a_grid_on_an_imaginary_axis_pole_is_a_model_error() {
    let text = FIRST_ORDER
        .replace(
            "[[states]]\nname = \"x\"",
            "[[states]]\nname = \"x\"\n[[states]]\nname = \"v\"",
        )
        .replace("A = [[-2.0]]", "A = [[0.0, 1.0], [-4.0, 0.0]]")
        .replace("B = [[3.0]]", "B = [[0.0], [3.0]]")
        .replace("C = [[1.0]]", "C = [[1.0, 0.0]]")
        .replace("rows = [\"x\"]", "rows = [\"v\"]");
    let pr = problem(&text);
    let e = additive_bounds(
        &pr.plant,
        &SignalScaling::raw(1, 1),
        &[1.0, 2.0],
        &Default::default(),
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            UncertaintyError::Model(ModelError::FrequencyOnPole { .. })
        ),
        "{e:?}"
    );
}

#[test]
fn a_parameter_nothing_depends_on_is_a_warning() {
    let text = FIRST_ORDER.replace(
        "[[dependence]]\nmatrix = \"D\"\nrows = [\"y\"]\ncols = [\"u\"]\nexpr = \"X0*e\"\n",
        "",
    );
    let pr = problem(&text);
    let a = additive_bounds(
        &pr.plant,
        &SignalScaling::raw(1, 1),
        &[1.0],
        &Default::default(),
    )
    .unwrap();
    assert!(a
        .warnings
        .contains(&UncertaintyWarning::ParameterWithoutEffect {
            parameter: "g".into()
        }));
    assert!(a.per_parameter[1].sigma.iter().all(|&s| s == 0.0));
}

#[test]
fn ranges_that_change_the_unstable_pole_count_are_reported_not_hidden() {
    // A = 0.05 + δ (δ ∈ ±0.5): the pole crosses the imaginary axis inside the box
    let text = FIRST_ORDER
        .replace("A = [[-2.0]]", "A = [[0.05]]")
        .replace("range = 0.2", "range = 0.5")
        .replace(
            "matrix = \"B\"\nrows = [\"x\"]\ncols = [\"u\"]\nexpr = \"X0*c\"",
            "matrix = \"A\"\nrows = [\"x\"]\ncols = [\"x\"]\nexpr = \"X0 + (c - 1)\"",
        );
    let pr = problem(&text);
    let a = additive_bounds(
        &pr.plant,
        &SignalScaling::raw(1, 1),
        &log_grid(0.1, 10.0, 10),
        &Default::default(),
    )
    .unwrap();
    assert_eq!(a.nominal_unstable_poles, 1);
    let differing = a.all_samples().filter(|s| s.unstable_poles != 1).count();
    assert!(differing > 0);
    assert!(a.warnings.iter().any(|w| matches!(
        w,
        UncertaintyWarning::UnstablePoleCountChanges { differing_samples, .. } if *differing_samples == differing
    )));
    let samples: Vec<(Vec<f64>, usize)> = a
        .all_samples()
        .map(|s| (s.delta.clone(), s.unstable_poles))
        .collect();
    let c = assumptions::check_pole_count(1, &samples);
    assert_eq!(c.status, CheckStatus::Violated);
    assert_eq!(c.details.len(), differing);
}
