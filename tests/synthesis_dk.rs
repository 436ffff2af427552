//! The D–K iteration's parts: the held-scaling bound reproduces the D step's mixed-μ
//! bound, its K-step gradient matches finite differences for every element kind, and on
//! a problem whose best robust margin is known in closed form the iteration reaches it.
#![allow(non_snake_case)]

use hsv_synth::model::log_grid;
use hsv_synth::mu::scaling::HeldScaling;
use hsv_synth::mu::MuSettings;
use hsv_synth::problem::design::{ElementKindSpec, ElementSpec, LoopKind, MatrixSpec, ParamSpec};
use hsv_synth::problem::Problem;
use hsv_synth::synthesis::dk::dense::dense_peak_above;
use hsv_synth::synthesis::dk::objective::HeldObjective;
use hsv_synth::synthesis::dk::{dk_iteration, DkSettings};
use hsv_synth::synthesis::plant::design_model::DesignModel;
use hsv_synth::synthesis::plant::q::mu_sweep;
use hsv_synth::synthesis::{stabilize, StabilizeSettings, TunableStructure};
use std::path::Path;

fn mach8() -> Problem {
    Problem::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )))
    .unwrap()
}

fn structure(p: &Problem, name: &str) -> TunableStructure {
    let spec = p.design.as_ref().unwrap().structure(name).unwrap();
    TunableStructure::from_spec(spec, &p.inputs, &p.outputs).unwrap()
}

fn stabilized(model: &DesignModel, s: &TunableStructure) -> Vec<f64> {
    let r = stabilize(
        &model.nominal,
        s,
        &s.initial(),
        &StabilizeSettings::default(),
    )
    .unwrap();
    assert!(r.stable);
    r.x
}

/// notched (gain blend → second-order filter, roll-off, two PIs) plus a lead/lag and a
/// second-order state-space block on Mach 8.
fn all_kinds(p: &Problem) -> TunableStructure {
    let mut spec = p
        .design
        .as_ref()
        .unwrap()
        .structure("notched")
        .unwrap()
        .clone();
    let idx = |n: &str| p.outputs.iter().position(|s| s.name == n).unwrap();
    let inp = |n: &str| p.inputs.iter().position(|s| s.name == n).unwrap();
    let pos = |v: f64| ParamSpec {
        initial: v,
        lower: 0.0,
        upper: f64::INFINITY,
        fixed: false,
    };
    spec.elements.push(ElementSpec {
        name: "static".into(),
        loop_kind: LoopKind::Feedback,
        inputs: vec![idx("n_x")],
        outputs: vec![inp("mdot_f")],
        kind: ElementKindSpec::Gain {
            gain: vec![ParamSpec::free(0.001)],
        },
        line: 1,
    });
    spec.elements.push(ElementSpec {
        name: "lead".into(),
        loop_kind: LoopKind::Feedback,
        inputs: vec![idx("n_x")],
        outputs: vec![inp("A_d")],
        kind: ElementKindSpec::LeadLag {
            gain: vec![ParamSpec::free(0.002)],
            zero_rad_s: pos(1.0),
            pole_rad_s: pos(10.0),
        },
        line: 1,
    });
    let m = |r: usize, c: usize, v: &[f64]| MatrixSpec {
        initial: hsv_synth::linalg::RMat::from_fn(r, c, |i, j| v[i * c + j]),
        pattern: vec![vec![true; c]; r],
        fixed: false,
    };
    spec.elements.push(ElementSpec {
        name: "dyn".into(),
        loop_kind: LoopKind::Feedback,
        inputs: vec![idx("q_f"), idx("q_a")],
        outputs: vec![inp("delta_pitch")],
        kind: ElementKindSpec::StateSpace {
            order: 2,
            A: m(2, 2, &[-2.0, 3.0, 0.0, -5.0]),
            B: m(2, 2, &[0.01, -0.02, 0.03, 0.01]),
            C: m(1, 2, &[0.05, -0.04]),
            D: m(1, 2, &[0.0, 0.0]),
        },
        line: 1,
    });
    TunableStructure::from_spec(&spec, &p.inputs, &p.outputs).unwrap()
}

#[test]
fn held_scalings_reproduce_the_d_step_bound() {
    let p = mach8();
    let model = DesignModel::flexible(&p).unwrap();
    let s = structure(&p, "classical");
    let x = stabilized(&model, &s);
    let grid = log_grid(0.1, 30.0, 6);
    let mu = MuSettings {
        skip_lower: true,
        skip_complex: true,
        ..MuSettings::default()
    };
    let d = mu_sweep(&model, &s, &x, &grid, &mu, None).unwrap();
    let held: Vec<HeldScaling> = d
        .bounds
        .iter()
        .map(|b| HeldScaling::of(b, &model.blocks))
        .collect();
    let plant = model.plant_on(&s, &grid).unwrap();
    let obj = HeldObjective {
        model: &model,
        structure: &s,
        plant: &plant,
        held: &held,
        columns: model.column_ranges(),
        nominal_margin_rad_s: 1e-3,
    };
    let h = obj.bounds(&x).unwrap();
    for (k, b) in d.bounds.iter().enumerate() {
        let beta = h[k].max(0.0).sqrt();
        assert!(
            (beta - b.upper).abs() <= 1e-6 * b.upper.max(1e-3),
            "ω = {}: held {beta} vs D step {}",
            grid[k],
            b.upper
        );
    }
}

#[test]
fn k_step_gradient_matches_central_differences_for_every_element_kind() {
    let p = mach8();
    let model = DesignModel::flexible(&p).unwrap();
    let s = all_kinds(&p);
    let x = stabilized(&model, &s);
    let grid = [0.3, 2.7, 17.6];
    let mu = MuSettings {
        skip_lower: true,
        skip_complex: true,
        ..MuSettings::default()
    };
    let d = mu_sweep(&model, &s, &x, &grid, &mu, None).unwrap();
    // at the D–G optimum the top eigenvalues coincide and h is not differentiable;
    // relaxed scalings (G halved) make the top eigenvalue simple, where the gradient is
    // the derivative
    let held: Vec<HeldScaling> = d
        .bounds
        .iter()
        .map(|b| HeldScaling::relaxed(b, &model.blocks, 0.5))
        .collect();
    let plant = model.plant_on(&s, &grid).unwrap();
    let obj = HeldObjective {
        model: &model,
        structure: &s,
        plant: &plant,
        held: &held,
        columns: model.column_ranges(),
        nominal_margin_rad_s: 1e-3,
    };
    let kinds: Vec<&str> = s.elements.iter().map(|e| e.kind.as_str()).collect();
    for k in [
        "gain",
        "pi",
        "lead_lag",
        "roll_off",
        "second_order",
        "state_space",
    ] {
        assert!(kinds.contains(&k), "{k} missing");
    }
    for (k, w) in grid.iter().enumerate() {
        let g = obj.gradient(k, &x).unwrap();
        let scale = g.iter().fold(1e-6f64, |m, v| m.max(v.abs()));
        for i in 0..x.len() {
            let mut best = f64::INFINITY;
            for step in [1e-3, 1e-4, 1e-5, 1e-6] {
                let h = step * x[i].abs().max(1.0);
                let at = |t: f64| {
                    let mut y = x.clone();
                    y[i] += t;
                    obj.bounds(&y).unwrap()[k]
                };
                let fd = (-at(2.0 * h) + 8.0 * at(h) - 8.0 * at(-h) + at(-2.0 * h)) / (12.0 * h);
                best = best.min((fd - g[i]).abs() / scale);
            }
            assert!(
                best < 1e-6,
                "ω = {w}: ∂h/∂{}: {} (relative error {best:.2e})",
                s.coordinates()[i].label,
                g[i]
            );
        }
    }
}

/// ẋ = a f x + b c u, y = x, u = −k y with f = 1 + δ_a, c = 1 + δ_b, |δ| ≤ 0.2: the loop
/// a(1 + δ_a) − b(1 + δ_b) k < 0 holds on the box scaled by s iff
/// s < (b k − a)/(0.2 (a + b k)), increasing in k, so the best gain is the upper bound
/// k = 3 and (a = b = 1) the best margin 2/(0.2·4) = 2.5, μ = 0.4.
const SCALAR: &str = r#"
[problem]
name = "scalar"
[[states]]
name = "x"
[[inputs]]
name = "u"
[[outputs]]
name = "y"
[plant]
A = [[1.0]]
B = [[1.0]]
C = [[1.0]]
D = [[0.0]]
[[parameters]]
name = "pole"
multiplier = "f"
range = 0.2
[[parameters]]
name = "power"
multiplier = "c"
range = 0.2
[[dependence]]
matrix = "A"
rows = ["x"]
cols = ["x"]
expr = "X0*f"
[[dependence]]
matrix = "B"
rows = ["x"]
cols = ["u"]
expr = "X0*c"
[rigid]
residualize = []
[design]
[[design.structures]]
name = "k"
[[design.structures.elements]]
name = "k"
loop = "K1"
inputs = ["y"]
output = "u"
kind = "gain"
gain = { initial = [2.0], lower = 0.5, upper = 3.0 }
"#;

#[test]
fn dk_reaches_the_closed_form_best_margin_of_a_scalar_loop() {
    let p = Problem::parse(Path::new("scalar.toml"), SCALAR).unwrap();
    let model = DesignModel::flexible(&p).unwrap();
    let s = structure(&p, "k");
    let settings = DkSettings {
        grid_points: 20,
        omega_min_rad_s: 1e-3,
        omega_max_rad_s: 100.0,
        ..DkSettings::default()
    };
    let r = dk_iteration(&model, &s, &s.initial(), &settings, |_| {}).unwrap();
    let k = s.physical_parameters(&r.x)[0].1;
    assert!((k - 3.0).abs() < 1e-3, "best gain {k}");
    assert!((r.mu_peak - 0.4).abs() < 1e-3, "μ peak {}", r.mu_peak);
    assert!(r.iterations.len() >= 2);
    assert!(r.iterations[0].mu_peak > r.mu_peak);
}

/// The K step's bound with re-optimized scalings: φ at x is the D step's peak, its
/// gradient (⟨Z, ∂F/∂x⟩ with the dual matrix Z of the D–G LMI, src/synthesis/dual.rs) is a
/// direction of ascent of the re-optimized μ̄² at every frequency, and where the D–G
/// optimum's dual conditions can be met it matches central differences of fresh D–G
/// searches componentwise. Measured on classical (max error relative to the largest
/// component): 1.7e-3 at 0.3 rad/s and 8.5e-2 at 2.7 rad/s, where the one-eigenvector
/// envelope gradient was off by 8.7e-2 and 3.8e-1 (the top eigenvalues coalesce at the
/// optimum); at 17.6 rad/s no W meets the conditions (the search's bound on G̃ is active)
/// and the one-eigenvector gradient stays, off by 3.2e-1.
#[test]
fn reoptimized_bound_is_the_d_step_peak_and_its_gradient_the_derivative() {
    use hsv_synth::synthesis::dk::objective::BoundObjective;
    let p = mach8();
    let model = DesignModel::flexible(&p).unwrap();
    let s = structure(&p, "classical");
    let x = stabilized(&model, &s);
    let mu = MuSettings {
        skip_lower: true,
        skip_complex: true,
        ..MuSettings::default()
    };
    for w in [0.3, 2.7, 17.6] {
        let grid = [w];
        let d = mu_sweep(&model, &s, &x, &grid, &mu, None).unwrap();
        let plant = model.plant_on(&s, &grid).unwrap();
        let obj = BoundObjective {
            model: &model,
            structure: &s,
            plant: &plant,
            columns: model.column_ranges(),
            nominal_margin_rad_s: 1e-3,
            mu,
            cache: std::sync::Mutex::new(
                d.bounds
                    .iter()
                    .map(|b| (b.clone(), HeldScaling::of(b, &model.blocks)))
                    .collect(),
            ),
            searches: Default::default(),
        };
        let (phi, g, _) = obj.evaluate(&x).unwrap();
        let peak = d.peak.bounds.upper;
        assert!(
            (phi.sqrt() - peak).abs() <= 1e-6 * peak,
            "ω = {w}: φ {} against the D step's {peak}",
            phi.sqrt()
        );
        let bound = |y: &[f64]| {
            mu_sweep(&model, &s, y, &grid, &mu, None)
                .unwrap()
                .peak
                .bounds
                .upper
                .powi(2)
        };
        let h = 1e-4;
        let fd: Vec<f64> = (0..x.len())
            .map(|i| {
                let mut a = x.clone();
                a[i] += h;
                let mut b = x.clone();
                b[i] -= h;
                (bound(&a) - bound(&b)) / (2.0 * h)
            })
            .collect();
        let largest = fd.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let error = g
            .iter()
            .zip(&fd)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0_f64, f64::max)
            / largest;
        let limit = match w {
            0.3 => 1e-2,
            2.7 => 0.15,
            _ => f64::INFINITY,
        };
        assert!(
            error <= limit,
            "ω = {w}: gradient {g:?} against central differences {fd:?}: error {error:.3e}"
        );
        let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        let along =
            |t: f64| -> Vec<f64> { x.iter().zip(&g).map(|(a, b)| a + t * b / norm).collect() };
        let slope = (bound(&along(h)) - bound(&along(-h))) / (2.0 * h);
        assert!(
            slope >= 0.5 * norm,
            "ω = {w}: the derivative of μ̄² along its gradient is {slope}, the gradient's length {norm}"
        );
    }
}

/// The dense check searches only the frequencies where a neighbouring design frequency's
/// scalings do not already prove the threshold, and must decide as a D–G search at every
/// dense frequency does: no peak above a threshold just over the dense peak, and the dense
/// peak's own frequency for a threshold just under it.
#[test]
fn screened_dense_check_decides_as_the_full_dense_sweep() {
    let p = mach8();
    let model = DesignModel::flexible(&p).unwrap();
    let s = structure(&p, "classical");
    let x = stabilized(&model, &s);
    let mu = DkSettings::default().mu;
    let design = mu_sweep(&model, &s, &x, &log_grid(0.01, 1000.0, 20), &mu, None).unwrap();
    let dense = log_grid(0.01, 1000.0, 120);
    let full = mu_sweep(&model, &s, &x, &dense, &mu, None).unwrap();
    let peak = full.peak.bounds.upper;
    assert!(
        peak > design.peak.bounds.upper * 1.001,
        "the dense grid finds more"
    );
    let above = |t: f64| dense_peak_above(&model, &s, &x, &design, &dense, t, &mu).unwrap();
    assert_eq!(above(peak * (1.0 + 1e-6)), None);
    assert_eq!(above(peak * (1.0 - 1e-6)), Some(full.peak.grid_index));
    // a threshold far below: the answer is the dense peak as well
    assert_eq!(
        above(0.5 * design.peak.bounds.upper),
        Some(full.peak.grid_index)
    );
}

/// Two D–K starts on the scalar loop above: the gain starts at k = 2 (α = −1), so the
/// start damped to 0.1 rad/s is the initial gain itself and the one damped to 1.5 rad/s
/// has k > 2.5. Both reach the closed-form optimum (k = 3, μ = 0.4); the design keeps
/// the start with the lower design-grid peak and reports both.
#[test]
fn design_runs_every_start_and_keeps_the_lowest_peak() {
    use hsv_synth::synthesis::certify::CertifySettings;
    use hsv_synth::synthesis::pipeline::{design, DesignSettings};
    use hsv_synth::synthesis::plant::design_model::ModelKind;
    let text = SCALAR.replace(
        "name = \"k\"\n[[design.structures.elements]]",
        "name = \"k\"\nstart_damping_rad_s = [0.1, 1.5]\n[[design.structures.elements]]",
    );
    let p = Problem::parse(Path::new("scalar.toml"), &text).unwrap();
    let spec = p.design.as_ref().unwrap().structure("k").unwrap().clone();
    assert_eq!(spec.start_damping_rad_s, vec![0.1, 1.5]);
    let settings = DesignSettings {
        dk: DkSettings {
            grid_points: 20,
            omega_min_rad_s: 1e-3,
            omega_max_rad_s: 100.0,
            ..DkSettings::default()
        },
        certify: CertifySettings {
            points: 200,
            omega_min_rad_s: 1e-3,
            omega_max_rad_s: 100.0,
            ..CertifySettings::default()
        },
        ..DesignSettings::default()
    };
    let d = design(&p, &spec, ModelKind::Flexible, &settings, &|_| {}).unwrap();
    assert_eq!(d.starts.len(), 2);
    assert!(d.starts.iter().all(|s| s.stable && s.iterations >= 1));
    assert!(
        (d.starts[0].abscissa + 1.0).abs() < 1e-9,
        "{:?}",
        d.starts[0]
    );
    assert!(d.starts[1].abscissa < -1.5, "{:?}", d.starts[1]);
    let peaks: Vec<f64> = d.starts.iter().map(|s| s.design_peak.unwrap()).collect();
    let best = if peaks[1] < peaks[0] { 1 } else { 0 };
    assert_eq!(
        d.starts.iter().map(|s| s.kept).collect::<Vec<_>>(),
        [best == 0, best == 1]
    );
    assert_eq!(d.design_peak, Some(peaks[best]));
    for p in &peaks {
        assert!((p - 0.4).abs() < 1e-3, "peaks {peaks:?}");
    }
    let k = d.parameters[0].1;
    assert!((k - 3.0).abs() < 1e-3, "kept gain {k}");
    let c = d.certificate.as_ref().unwrap();
    assert!(
        (c.mu_peak_upper - 0.4).abs() < 1e-3,
        "certified {}",
        c.mu_peak_upper
    );
}
