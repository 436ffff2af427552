//! Certification checks on the exact parametric plant (src/synthesis/exact.rs).
//!
//! A one-state plant ẋ = a f x + b c u, y = x + d e u with the static feedback u = −k y
//! has the closed-loop pole λ(δ) = a(1+δ_1) − b k (1+δ_2)/(1 + k d (1+δ_3)) and is ill
//! posed where 1 + k d (1+δ_3) = 0, so the destabilizing scales along a direction, the
//! smallest over the vertices and the unstable fraction of a sampled box are known in
//! closed form. On Mach 8 the reported scales are checked to be stability boundaries of
//! the exact closed loop, and the results to be reproducible and independent of the
//! number of threads.

use hsv_synth::problem::Problem;
use hsv_synth::synthesis::certify::exact_plant::{
    closed_loop_at, destabilizing_scale, sample_exact, DirectionScale, ExactSettings,
};
use hsv_synth::synthesis::plant::poles::{abscissa, closed_loop_matrix};
use hsv_synth::synthesis::{stabilize, StabilizeSettings, TunableStructure};
use hsv_synth::uncertainty::SignalScaling;
use std::path::Path;
use std::time::Instant;

/// Ranges of f, c, e.
const R: [f64; 3] = [0.2, 0.15, 0.3];

/// The one-state plant with nominal a, b, d and the gain k on y → u (K1: u = −k y).
fn tiny(a: f64, b: f64, d: f64, k: f64) -> Problem {
    let text = format!(
        r#"
[problem]
name = "tiny"
[[states]]
name = "x"
[[inputs]]
name = "u"
[[outputs]]
name = "y"
[plant]
A = [[{a:?}]]
B = [[{b:?}]]
C = [[1.0]]
D = [[{d:?}]]
[[parameters]]
name = "pole"
multiplier = "f"
range = {r1:?}
group = "g"
[[parameters]]
name = "power"
multiplier = "c"
range = {r2:?}
group = "g"
[[parameters]]
name = "feedthrough"
multiplier = "e"
range = {r3:?}
group = "g"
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
[[dependence]]
matrix = "D"
rows = ["y"]
cols = ["u"]
expr = "X0*e"
[design]
[[design.structures]]
name = "gain"
[[design.structures.elements]]
name = "k"
loop = "K1"
inputs = ["y"]
output = "u"
kind = "gain"
gain = {{ initial = [{k:?}] }}
"#,
        r1 = R[0],
        r2 = R[1],
        r3 = R[2],
    );
    Problem::parse(Path::new("tiny.toml"), &text).unwrap()
}

fn structure(p: &Problem, name: &str) -> TunableStructure {
    let spec = p.design.as_ref().unwrap().structure(name).unwrap();
    TunableStructure::from_spec(spec, &p.inputs, &p.outputs).unwrap()
}

/// λ(δ) of the tiny plant, by hand.
fn pole(a: f64, b: f64, d: f64, k: f64, delta: &[f64]) -> f64 {
    a * (1.0 + delta[0]) - b * k * (1.0 + delta[1]) / (1.0 + k * d * (1.0 + delta[2]))
}

fn at(s: f64, direction: &[f64], ranges: &[f64]) -> Vec<f64> {
    direction
        .iter()
        .zip(ranges)
        .map(|(d, r)| s * d * r)
        .collect()
}

/// With d = 0: λ = a(1+δ_1) − b k (1+δ_2) = 0 at s (a d_1 r_1 − b k d_2 r_2) = b k − a.
fn hand_scale(a: f64, b: f64, k: f64, direction: &[f64], s_max: f64) -> Option<f64> {
    let rate = a * direction[0] * R[0] - b * k * direction[1] * R[1];
    let s = (b * k - a) / rate;
    (rate > 0.0 && s <= s_max).then_some(s)
}

/// `found` is within the bisection tolerance above `exact` (the unstable end of the
/// bracket: the boundary itself counts as not stable).
fn close_above(found: f64, exact: f64, tol: f64) -> bool {
    found >= exact * (1.0 - 1e-12) && found <= exact * (1.0 + tol)
}

#[test]
fn one_state_plant_matches_closed_form() {
    let (a, b, d, k) = (1.0, 1.0, 0.0, 2.0);
    let p = tiny(a, b, d, k);
    let s = structure(&p, "gain");
    let x = s.initial();
    // the gain enters as u = −k y in the (unit-scale) signals
    assert_eq!(s.feedback_realization(&x).unwrap().D[(0, 0)], -k);
    let scaling = SignalScaling::scaled(&p);

    for delta in [
        [0.0, 0.0, 0.0],
        [0.2, -0.15, 0.3],
        [0.6, -0.3, 0.0],
        [-0.9, 0.4, -0.2],
    ] {
        let l = closed_loop_at(&p.plant, &scaling, &s, &x, &delta).unwrap();
        let exact = pole(a, b, d, k, &delta);
        assert_eq!(l.poles.len(), 1);
        let got = l.abscissa.unwrap();
        assert!((got - exact).abs() < 1e-12, "{delta:?}: {got} vs {exact}");
        assert_eq!(l.poles[0], [got, 0.0]);
        assert_eq!(l.stable, exact < 0.0, "{delta:?}");
        assert_eq!(l.delta, delta);
    }

    let set = ExactSettings::default();
    let tol = set.bisection_tolerance;
    // given unnormalized: (1, −2, 0) → (0.5, −1, 0); 1/(0.5·0.2 + 2·0.15) = 2.5
    let r = destabilizing_scale(&p.plant, &scaling, &s, &x, Some(&[1.0, -2.0, 0.0]), &set).unwrap();
    let g = r.along_lower_bound.as_ref().unwrap();
    assert_eq!(g.direction, [0.5, -1.0, 0.0]);
    assert_eq!(g.s_max, 4.0);
    assert!(close_above(g.scale.unwrap(), 2.5, tol), "{g:?}");
    assert!(g.stable_scale.unwrap() <= 2.5 && g.stable_scale.unwrap() >= 2.5 * (1.0 - tol));

    // vertices: (1, −1, ±1) at 1/(0.2 + 0.3) = 2; (−1, −1, ·) only at 10 > s_max; the
    // others never
    assert!(!r.vertices_sampled);
    assert_eq!(r.vertices_searched, 8);
    assert_eq!(r.vertices_destabilizing, 2);
    let v = r.vertices.as_ref().unwrap();
    assert_eq!(&v.direction[..2], [1.0, -1.0]);
    assert!(close_above(v.scale.unwrap(), 2.0, tol), "{v:?}");
    // every direction's cap: 1 + s d_i r_i ≥ 0.05 (here 0.95/0.15 > 4 and 0.95/0.3 < 4)
    let cap = |d: &[f64]| {
        d.iter()
            .zip(R)
            .filter(|(d, r)| *d * r < 0.0)
            .map(|(d, r)| 0.95 / (d * r).abs())
            .fold(4.0, f64::min)
    };
    assert_eq!(v.s_max, cap(&v.direction));

    // random: the best one's scale is its own closed-form value, and no smaller than the
    // vertices' (a linear functional of d peaks on a vertex)
    let rnd = r.random.as_ref().unwrap();
    assert_eq!(
        rnd.direction.iter().fold(0.0_f64, |m, d| m.max(d.abs())),
        1.0
    );
    assert!((rnd.s_max - cap(&rnd.direction)).abs() < 1e-15);
    let expected = hand_scale(a, b, k, &rnd.direction, rnd.s_max).unwrap();
    assert!(close_above(rnd.scale.unwrap(), expected, tol), "{rnd:?}");
    assert!(expected >= 2.0);
    assert!(r.random_destabilizing > 0 && r.random_destabilizing < set.random_directions);
    assert!(close_above(
        r.smallest.as_ref().unwrap().scale.unwrap(),
        2.0,
        tol
    ));
    assert_eq!(r.directions_searched, 1 + 8 + set.random_directions);
    // the one real pole crosses at the origin
    assert_eq!(r.crossing_omega_rad_s, Some(0.0));

    // a box known stable: λ ≤ 1.2 − 2·0.85 = −0.5 on B(1)
    let b1 = sample_exact(&p.plant, &scaling, &s, &x, 1.0, &set).unwrap();
    assert!(b1.all_stable && b1.unstable == 0 && b1.count == set.samples);
    let w = b1.worst_abscissa.unwrap();
    assert!(w <= -0.5 && (w - pole(a, b, d, k, &b1.worst_delta)).abs() < 1e-12);
    assert_eq!(b1.poles.len(), set.samples);
    let max_pole = b1.poles.iter().map(|p| p[0][0]).fold(f64::MIN, f64::max);
    assert_eq!(max_pole, w);

    // B(3) = [−0.6, 0.6] × [−0.45, 0.45] × ·: unstable where δ_1 − 2δ_2 ≥ 1, area
    // ∫_{0.1}^{0.6} (u/2 − 0.05) du = 0.0625 of 1.08
    let b3 = sample_exact(&p.plant, &scaling, &s, &x, 3.0, &set).unwrap();
    let n = set.samples as f64;
    let frac = 0.0625 / 1.08;
    let sigma = (n * frac * (1.0 - frac)).sqrt();
    assert!(!b3.all_stable);
    assert!(
        (b3.unstable as f64 - n * frac).abs() < 5.0 * sigma,
        "{} unstable of {n}, expected {:.1} ± {sigma:.1}",
        b3.unstable,
        n * frac
    );
    assert_eq!(b3.unstable_deltas.len(), b3.unstable.min(10));
    for delta in &b3.unstable_deltas {
        assert!(pole(a, b, d, k, delta) >= -1e-12, "{delta:?}");
        assert!(delta.iter().zip(R).all(|(x, r)| x.abs() <= 3.0 * r));
    }
    let unstable_poles = b3.poles.iter().filter(|p| p[0][0] >= 0.0).count();
    assert_eq!(unstable_poles, b3.unstable);
    assert!(b3.worst_abscissa.unwrap() > 0.0 && b3.worst_abscissa.unwrap() <= 0.5);
}

#[test]
fn ill_posed_loops_count_as_unstable() {
    // 1 + k d (1+δ_3) = 1 − 0.8 (1+δ_3) = 0 at δ_3 = 0.25 (inside ±0.3); before it the
    // pole is 1 − 2/(1 − 0.8(1+δ_3)) ≤ −9, after it positive
    let (a, b, d, k) = (1.0, 1.0, -0.4, 2.0);
    let p = tiny(a, b, d, k);
    let s = structure(&p, "gain");
    let x = s.initial();
    let scaling = SignalScaling::scaled(&p);

    let l = closed_loop_at(&p.plant, &scaling, &s, &x, &[0.0, 0.0, 0.25]).unwrap();
    assert!(
        l.abscissa.is_none() && !l.stable && l.poles.is_empty(),
        "{l:?}"
    );
    for (d3, stable) in [(0.25 - 1e-9, true), (0.25 + 1e-9, false), (0.0, true)] {
        let delta = [0.1, -0.1, d3];
        let l = closed_loop_at(&p.plant, &scaling, &s, &x, &delta).unwrap();
        assert_eq!(l.stable, stable, "{l:?}");
        let exact = pole(a, b, d, k, &delta);
        assert!(
            (l.abscissa.unwrap() - exact).abs() < 1e-6 * exact.abs(),
            "{l:?}"
        );
    }

    let set = ExactSettings::default();
    let tol = set.bisection_tolerance;
    let r = destabilizing_scale(&p.plant, &scaling, &s, &x, Some(&[0.0, 0.0, 1.0]), &set).unwrap();
    let expected = 0.25 / R[2];
    let g = r.along_lower_bound.as_ref().unwrap();
    assert!(close_above(g.scale.unwrap(), expected, tol), "{g:?}");
    // every vertex with d_3 = +1 crosses the singularity at the same s, nothing earlier
    let v = r.vertices.as_ref().unwrap();
    assert_eq!(v.direction[2], 1.0);
    assert!(close_above(v.scale.unwrap(), expected, tol), "{v:?}");
    assert!(r.smallest.as_ref().unwrap().scale.unwrap() >= expected * (1.0 - 1e-12));

    // B(1): unstable exactly where δ_3 > 0.25, a fraction 0.05/0.6 of the samples, and at
    // least the one at the singularity's side counted
    let b1 = sample_exact(&p.plant, &scaling, &s, &x, 1.0, &set).unwrap();
    let n = set.samples as f64;
    let frac = 0.05 / 0.6;
    let sigma = (n * frac * (1.0 - frac)).sqrt();
    assert!(
        (b1.unstable as f64 - n * frac).abs() < 5.0 * sigma,
        "{}",
        b1.unstable
    );
    for delta in &b1.unstable_deltas {
        assert!(delta[2] >= 0.25, "{delta:?}");
    }
}

fn mach8() -> Problem {
    Problem::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/mach8_flex.toml"
    )))
    .unwrap()
}

/// `d` is a boundary: not stable just above the reported scale, stable just below; a
/// direction stable all along is stable at its end.
fn check_boundary(
    what: &str,
    d: &DirectionScale,
    stable_at: &dyn Fn(&[f64]) -> bool,
    ranges: &[f64],
    tol: f64,
) {
    match d.scale {
        Some(s) => {
            assert!(s > 0.0 && s <= d.s_max, "{what}: {d:?}");
            assert!(
                !stable_at(&at(s * (1.0 + tol), &d.direction, ranges)),
                "{what}: {d:?}"
            );
            assert!(
                stable_at(&at(s * (1.0 - tol), &d.direction, ranges)),
                "{what}: {d:?}"
            );
        }
        None => assert!(
            stable_at(&at(d.s_max, &d.direction, ranges)),
            "{what}: {d:?}"
        ),
    }
}

#[test]
fn mach8_exact_plant_around_the_stabilized_classical_structure() {
    let p = mach8();
    let scaling = SignalScaling::scaled(&p);
    let plant_scaled = p.nominal_scaled().unwrap();
    let s = structure(&p, "classical");
    let stab = stabilize(
        &plant_scaled,
        &s,
        &s.initial(),
        &StabilizeSettings::default(),
    )
    .unwrap();
    assert!(stab.stable, "{stab:?}");
    let x = &stab.x;
    let n = p.plant.parameters().len();
    let ranges: Vec<f64> = p.plant.parameters().iter().map(|q| q.range).collect();

    // the exact plant at δ = 0 is the nominal one: same abscissa as poles.rs
    let nominal = closed_loop_at(&p.plant, &scaling, &s, x, &vec![0.0; n]).unwrap();
    let k = s.feedback_realization(x).unwrap();
    let alpha = abscissa(&closed_loop_matrix(&plant_scaled, &k).unwrap(), &[])
        .unwrap()
        .value;
    let a0 = nominal.abscissa.unwrap();
    assert!(nominal.stable);
    assert!(
        (a0 - alpha).abs() < 1e-9 * alpha.abs().max(1.0),
        "{a0} vs {alpha}"
    );
    assert!((a0 - stab.abscissa).abs() < 1e-9 * alpha.abs().max(1.0));
    assert_eq!(nominal.poles.len(), plant_scaled.n_states() + s.order());

    let set = ExactSettings::default();
    let t = Instant::now();
    let tiny_box = sample_exact(&p.plant, &scaling, &s, x, 1e-6, &set).unwrap();
    let t_sample = t.elapsed();
    assert!(tiny_box.all_stable && tiny_box.count == 1000);
    assert!((tiny_box.worst_abscissa.unwrap() - a0).abs() < 1e-3 * a0.abs().max(1.0));

    let t = Instant::now();
    let b1 = sample_exact(&p.plant, &scaling, &s, x, 1.0, &set).unwrap();
    let t_b1 = t.elapsed();

    // a stand-in for the μ lower bound's direction (not normalized on purpose)
    let given: Vec<f64> = (0..n)
        .map(|i| if i % 2 == 0 { 0.5 } else { -0.25 })
        .collect();
    let t = Instant::now();
    let r = destabilizing_scale(&p.plant, &scaling, &s, x, Some(&given), &set).unwrap();
    let t_scale = t.elapsed();
    assert_eq!(r.vertices_searched, 1 << n);
    assert!(!r.vertices_sampled);
    assert_eq!(r.directions_searched, 1 + (1 << n) + set.random_directions);
    let g = r.along_lower_bound.as_ref().unwrap();
    assert_eq!(g.direction[0], 1.0);
    assert_eq!(g.direction[1], -0.5);

    let stable_at = |delta: &[f64]| {
        closed_loop_at(&p.plant, &scaling, &s, x, delta)
            .unwrap()
            .stable
    };
    let tol = set.bisection_tolerance;
    for (what, d) in [
        ("lower bound", &r.along_lower_bound),
        ("vertices", &r.vertices),
        ("random", &r.random),
        ("smallest", &r.smallest),
    ] {
        check_boundary(what, d.as_ref().unwrap(), &stable_at, &ranges, tol);
    }
    let smallest = r.smallest.as_ref().unwrap().scale;
    // the crossing frequency is that of the rightmost pole at the smallest scale, just
    // right of the axis (the bracket's unstable end)
    let sm = r.smallest.as_ref().unwrap();
    let at_smallest = closed_loop_at(
        &p.plant,
        &scaling,
        &s,
        x,
        &at(sm.scale.unwrap(), &sm.direction, &ranges),
    )
    .unwrap();
    let crossing = r.crossing_omega_rad_s.unwrap();
    assert!(at_smallest
        .poles
        .iter()
        .any(|q| q[0] >= 0.0 && q[0] < 1e-3 && (q[1].abs() - crossing).abs() < 1e-12));
    for d in [&r.along_lower_bound, &r.vertices, &r.random] {
        let sc = d.as_ref().unwrap().scale;
        assert!(sc.unwrap_or(f64::INFINITY) >= smallest.unwrap_or(f64::INFINITY));
    }

    // the same results again, and with one thread
    let again = destabilizing_scale(&p.plant, &scaling, &s, x, Some(&given), &set).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let (single, single_b1) = pool.install(|| {
        (
            destabilizing_scale(&p.plant, &scaling, &s, x, Some(&given), &set).unwrap(),
            sample_exact(&p.plant, &scaling, &s, x, 1.0, &set).unwrap(),
        )
    });
    assert_eq!(json(&r), json(&again));
    assert_eq!(json(&r), json(&single));
    assert_eq!(json(&b1), json(&single_b1));

    let show = |d: &Option<DirectionScale>| {
        d.as_ref()
            .map(|d| format!("{:?} (s_max {:.3})", d.scale, d.s_max))
            .unwrap_or_default()
    };
    println!(
        "mach8 classical: nominal abscissa {a0:.6}; B(1e-6) worst {:.6}; B(1): {} of {} \
         unstable, worst abscissa {:?}; destabilizing scale: lower-bound stand-in {}, \
         vertices {} ({} of {} destabilize), random {} ({} of {}), {} evaluations; \
         sample_exact(1000) {:.3} s (B(1) {:.3} s), destabilizing_scale {:.3} s",
        tiny_box.worst_abscissa.unwrap(),
        b1.unstable,
        b1.count,
        b1.worst_abscissa,
        show(&r.along_lower_bound),
        show(&r.vertices),
        r.vertices_destabilizing,
        r.vertices_searched,
        show(&r.random),
        r.random_destabilizing,
        set.random_directions,
        r.evaluations,
        t_sample.as_secs_f64(),
        t_b1.as_secs_f64(),
        t_scale.as_secs_f64(),
    );
}

/// Bit-identical comparison through the serialized form (what report.json holds).
fn json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap()
}

/// λ(δ) = −1 + 2 δ_c − 4 δ_f² (u = −0·y): along d, δ = s d r with r = 0.25, λ = 0 at
/// 0.5 s d_c − 0.25 s² d_f² = 1, smallest s = 2 at d = (0, 1), a point inside a face. No
/// vertex destabilizes (s² − 2s + 4 has no real root); random directions land above 2;
/// the local search from the best of them reaches 2.
#[test]
fn local_search_finds_the_destabilizing_scale_inside_a_face() {
    let text = r#"
[problem]
name = "face"
[[states]]
name = "x"
[[inputs]]
name = "u"
[[outputs]]
name = "y"
[plant]
A = [[-1.0]]
B = [[1.0]]
C = [[1.0]]
D = [[0.0]]
[[parameters]]
name = "curvature"
multiplier = "f"
range = 0.25
[[parameters]]
name = "slope"
multiplier = "c"
range = 0.25
[[dependence]]
matrix = "A"
rows = ["x"]
cols = ["x"]
expr = "X0 + 2*(c - 1) - 4*(f - 1)^2"
[design]
[[design.structures]]
name = "gain"
[[design.structures.elements]]
name = "k"
loop = "K1"
inputs = ["y"]
output = "u"
kind = "gain"
gain = { initial = [0.0] }
"#;
    let p = Problem::parse(Path::new("face.toml"), text).unwrap();
    let s = structure(&p, "gain");
    let x = s.initial();
    let scaling = SignalScaling::scaled(&p);
    let set = ExactSettings {
        random_directions: 30,
        ..ExactSettings::default()
    };
    let r = destabilizing_scale(&p.plant, &scaling, &s, &x, None, &set).unwrap();
    assert_eq!(r.vertices_destabilizing, 0);
    let random = r.random.as_ref().unwrap().scale.unwrap();
    assert!(random > 2.0 * (1.0 + 1e-3), "random best {random}");
    let refined = r.refined.as_ref().unwrap();
    let scale = refined.scale.unwrap();
    assert!(
        (2.0 * (1.0 - 1e-12)..=2.0 * (1.0 + 2e-3)).contains(&scale),
        "refined {scale} at {:?}",
        refined.direction
    );
    assert!(refined.direction[0].abs() < 0.05 && refined.direction[1] == 1.0);
    assert_eq!(r.smallest.as_ref().unwrap().scale, Some(scale));
    // the scale is a stability boundary of the exact loop
    let stable = |t: f64| {
        closed_loop_at(
            &p.plant,
            &scaling,
            &s,
            &x,
            &at(t, &refined.direction, &[0.25, 0.25]),
        )
        .unwrap()
        .stable
    };
    assert!(!stable(scale) && stable(refined.stable_scale.unwrap()));
}
