//! Tunable elements and structures on seeded random problems: every kind's ∂H/∂x and
//! realization derivatives against central finite differences, the realization against
//! the closed-form response, the assembled controller against the elements, and the
//! closed loops N(jω, x) against the independent Q22 formulas of `uncertainty::q22`.
#![allow(non_snake_case)]

use hsv_synth::linalg::{c64, CMat, RMat};
use hsv_synth::model::StateSpace;
use hsv_synth::problem::design::{
    ElementKindSpec, ElementSpec, LoopKind, MatrixSpec, ParamSpec, StructureSpec,
    DEFAULT_START_DAMPING_RAD_S,
};
use hsv_synth::problem::Signal;
use hsv_synth::synthesis::controller::elements::Element;
use hsv_synth::synthesis::controller::structure::TunableStructure;
use hsv_synth::synthesis::plant::poles::{abscissa, closed_loop_matrix};
use hsv_synth::synthesis::GeneralizedPlant;
use hsv_synth::uncertainty::q22::{closed_loop_poles_dynamic, q22_unstructured};
use hsv_synth::uncertainty::{ControllerResponse, LftResponse, Q22Structured};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A derivative's error is measured against max(|∂N|, FLOOR·|N|): where the exact
/// derivative is 0 (a filter parameter behind a zero gain) the difference quotient is
/// pure roundoff, ε|N|/h, and the test then still demands |error| < 1e-9 |N|.
const FLOOR: f64 = 1e-3;

/// Step of the five-point central difference (error O(h⁴) against roundoff O(ε/h)).
const FD_STEP: f64 = 1e-3;
const FD_TOL: f64 = 1e-6;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn u(r: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * r.gen::<f64>()
}

fn gains(r: &mut ChaCha8Rng, n: usize) -> Vec<ParamSpec> {
    (0..n).map(|_| ParamSpec::free(u(r, -2.0, 2.0))).collect()
}

fn rmat(r: &mut ChaCha8Rng, rows: usize, cols: usize) -> RMat {
    RMat::from_fn(rows, cols, |_, _| u(r, -1.0, 1.0))
}

fn matrix_spec(m: RMat) -> MatrixSpec {
    let pattern = vec![vec![true; m.ncols()]; m.nrows()];
    MatrixSpec {
        initial: m,
        pattern,
        fixed: false,
    }
}

/// A random element of `kind` (0..6) reading `inputs`, driving `outputs`.
fn random_kind(r: &mut ChaCha8Rng, kind: usize, nv: usize, no: usize) -> ElementKindSpec {
    let pos = |r: &mut ChaCha8Rng, lo: f64, hi: f64| ParamSpec {
        initial: u(r, lo, hi),
        lower: 0.0,
        upper: f64::INFINITY,
        fixed: false,
    };
    match kind {
        0 => ElementKindSpec::Gain { gain: gains(r, nv) },
        1 => ElementKindSpec::Pi {
            kp: gains(r, nv),
            ki: gains(r, nv),
        },
        2 => ElementKindSpec::LeadLag {
            gain: gains(r, nv),
            zero_rad_s: pos(r, 0.3, 3.0),
            pole_rad_s: pos(r, 3.0, 30.0),
        },
        3 => ElementKindSpec::RollOff {
            gain: gains(r, nv),
            pole_rad_s: pos(r, 0.5, 50.0),
        },
        4 => ElementKindSpec::SecondOrder {
            gain: gains(r, nv),
            omega_n_rad_s: pos(r, 5.0, 25.0),
            zeta_zero: pos(r, 0.0, 0.2),
            zeta_pole: pos(r, 0.2, 1.0),
        },
        _ => {
            let n = 2 + r.gen_range(0..2);
            // a Hurwitz A that is not negative definite in the symmetric sense: an upper
            // triangle with a negative diagonal and large entries above it, seen through a
            // random similarity S = I + 0.3 R
            let T = RMat::from_fn(n, n, |i, j| match i.cmp(&j) {
                std::cmp::Ordering::Equal => -u(r, 0.5, 3.0),
                std::cmp::Ordering::Less => u(r, -4.0, 4.0),
                std::cmp::Ordering::Greater => 0.0,
            });
            let S = RMat::from_fn(n, n, |i, j| (i == j) as u8 as f64 + 0.3 * u(r, -1.0, 1.0));
            use faer::linalg::solvers::DenseSolveCore;
            let A = &S * &T * S.partial_piv_lu().inverse();
            ElementKindSpec::StateSpace {
                order: n,
                A: matrix_spec(A),
                B: matrix_spec(rmat(r, n, nv)),
                C: matrix_spec(rmat(r, no, n)),
                D: matrix_spec(rmat(r, no, nv)),
            }
        }
    }
}

fn signals(prefix: &str, n: usize, r: &mut ChaCha8Rng) -> Vec<Signal> {
    (0..n)
        .map(|i| Signal {
            name: format!("{prefix}{i}"),
            unit: String::new(),
            scale: u(r, 0.2, 5.0),
        })
        .collect()
}

fn distinct(r: &mut ChaCha8Rng, n: usize, of: usize) -> Vec<usize> {
    let mut all: Vec<usize> = (0..of).collect();
    for i in 0..of {
        let j = r.gen_range(i..of);
        all.swap(i, j);
    }
    let mut v = all[..n].to_vec();
    v.sort_unstable();
    v
}

/// A random structure with one element of each kind over m inputs and p outputs.
fn random_structure(
    r: &mut ChaCha8Rng,
    m: usize,
    p: usize,
) -> (StructureSpec, Vec<Signal>, Vec<Signal>) {
    let inputs = signals("u", m, r);
    let outputs = signals("y", p, r);
    let mut elements = Vec::new();
    for kind in 0..6 {
        let nv = 1 + r.gen_range(0..p.min(3));
        let no = if kind == 5 {
            1 + r.gen_range(0..m.min(2))
        } else {
            1
        };
        let loop_kind = if kind % 2 == 1 {
            LoopKind::Tracking
        } else {
            LoopKind::Feedback
        };
        elements.push(ElementSpec {
            name: format!("e{kind}"),
            loop_kind,
            inputs: distinct(r, nv, p),
            outputs: distinct(r, no, m),
            kind: random_kind(r, kind, nv, no),
            line: 1,
        });
    }
    (
        StructureSpec {
            name: "random".into(),
            description: String::new(),
            start_damping_rad_s: vec![DEFAULT_START_DAMPING_RAD_S],
            elements,
            line: 1,
        },
        inputs,
        outputs,
    )
}

fn rel_err(a: &CMat, b: &CMat) -> f64 {
    let mut num: f64 = 0.0;
    let mut den: f64 = 0.0;
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            num = num.max((a[(i, j)] - b[(i, j)]).norm());
            den = den.max(a[(i, j)].norm()).max(b[(i, j)].norm());
        }
    }
    num / den.max(1e-300)
}

/// Five-point central difference (−f(x+2h) + 8f(x+h) − 8f(x−h) + f(x−2h)) / 12h of f at x
/// along coordinate i; `comb` forms Σ c_k f_k / d.
fn central<T>(x: &[f64], i: usize, f: impl Fn(&[f64]) -> T, comb: impl Fn(&[T; 4], f64) -> T) -> T {
    let h = FD_STEP * x[i].abs().max(1.0);
    let at = |t: f64| {
        let mut y = x.to_vec();
        y[i] += t;
        f(&y)
    };
    comb(&[at(2.0 * h), at(h), at(-h), at(-2.0 * h)], 12.0 * h)
}

const STENCIL: [f64; 4] = [-1.0, 8.0, -8.0, 1.0];

fn cdiff(v: &[CMat; 4], d: f64) -> CMat {
    CMat::from_fn(v[0].nrows(), v[0].ncols(), |i, j| {
        v.iter()
            .zip(STENCIL)
            .map(|(m, c)| m[(i, j)] * c)
            .sum::<c64>()
            / d
    })
}

fn rdiff(v: &[RMat; 4], d: f64) -> RMat {
    RMat::from_fn(v[0].nrows(), v[0].ncols(), |i, j| {
        v.iter()
            .zip(STENCIL)
            .map(|(m, c)| m[(i, j)] * c)
            .sum::<f64>()
            / d
    })
}

/// The error of a derivative against its finite difference, relative to the larger of
/// the two (or to `floor` where both are tiny).
fn check(what: &str, exact: &CMat, fd: &CMat, floor: f64) {
    let mut num: f64 = 0.0;
    let mut den: f64 = floor;
    for j in 0..exact.ncols() {
        for i in 0..exact.nrows() {
            num = num.max((exact[(i, j)] - fd[(i, j)]).norm());
            den = den.max(exact[(i, j)].norm());
        }
    }
    assert!(
        num / den <= FD_TOL,
        "{what}: relative error {:.3e}",
        num / den
    );
}

fn elements_of(r: &mut ChaCha8Rng) -> Vec<Element> {
    let (spec, inputs, outputs) = random_structure(r, 3, 4);
    let su: Vec<f64> = inputs.iter().map(|s| s.scale).collect();
    let sy: Vec<f64> = outputs.iter().map(|s| s.scale).collect();
    let names: Vec<String> = outputs.iter().map(|s| s.name.clone()).collect();
    spec.elements
        .iter()
        .map(|e| Element::from_spec(e, &su, &sy, &names).unwrap())
        .collect()
}

#[test]
fn every_kind_response_derivative_matches_central_differences() {
    for seed in 0..8 {
        let mut r = rng(seed);
        for e in elements_of(&mut r) {
            let x: Vec<f64> = e.coordinates.iter().map(|c| c.initial).collect();
            for &w in &[0.05, 0.7, 3.0, 17.6, 120.0] {
                let s = c64::new(0.0, w);
                let d = e.response_derivatives(&x, s);
                assert_eq!(d.len(), e.n_coordinates());
                for (i, di) in d.iter().enumerate() {
                    let fd = central(&x, i, |x| e.response(x, s), cdiff);
                    check(
                        &format!(
                            "seed {seed} {} ({}) ∂H/∂x{i} at {w}",
                            e.name,
                            e.kind.as_str()
                        ),
                        di,
                        &fd,
                        FLOOR * e.response(&x, s).norm_max().max(1.0),
                    );
                }
            }
        }
    }
}

#[test]
fn every_kind_realization_reproduces_the_closed_form_response() {
    for seed in 0..8 {
        let mut r = rng(100 + seed);
        for e in elements_of(&mut r) {
            let x: Vec<f64> = e.coordinates.iter().map(|c| c.initial).collect();
            let real = e.realization(&x);
            assert_eq!(real.A.nrows(), e.order());
            for k in 0..20 {
                let w = 10f64.powf(-2.0 + 4.0 * k as f64 / 19.0);
                let s = c64::new(0.0, w);
                let err = rel_err(&real.response(s), &e.response(&x, s));
                assert!(
                    err < 1e-10,
                    "seed {seed} {} at {w}: {err:.3e}",
                    e.kind.as_str()
                );
            }
        }
    }
}

#[test]
fn every_kind_realization_derivative_matches_central_differences() {
    for seed in 0..6 {
        let mut r = rng(200 + seed);
        for e in elements_of(&mut r) {
            let x: Vec<f64> = e.coordinates.iter().map(|c| c.initial).collect();
            let d = e.realization_derivatives(&x);
            for (i, di) in d.iter().enumerate() {
                for (which, exact, f) in [
                    (
                        "A",
                        &di.A,
                        (|r: &hsv_synth::synthesis::Realization| r.A.clone()) as fn(&_) -> RMat,
                    ),
                    ("B", &di.B, |r| r.B.clone()),
                    ("C", &di.C, |r| r.C.clone()),
                    ("D", &di.D, |r| r.D.clone()),
                ] {
                    let fd = central(&x, i, |x| f(&e.realization(x)), rdiff);
                    let scale = fd.norm_max().max(exact.norm_max()).max(1.0);
                    let err = (exact - &fd).norm_max() / scale;
                    assert!(
                        err < FD_TOL,
                        "seed {seed} {} ∂{which}/∂x{i}: {err:.3e}",
                        e.kind.as_str()
                    );
                }
            }
        }
    }
}

#[test]
fn state_space_poles_stay_in_the_left_half_plane_for_any_coordinates() {
    let mut r = rng(7);
    for e in elements_of(&mut r) {
        if e.kind.as_str() != "state_space" {
            continue;
        }
        for _ in 0..200 {
            let x: Vec<f64> = (0..e.n_coordinates())
                .map(|_| u(&mut r, -10.0, 10.0))
                .collect();
            let a = e.realization(&x).A;
            let ev = hsv_synth::linalg::eigenvalues_real(a.as_ref()).unwrap();
            assert!(ev.iter().all(|l| l.re < 0.0), "{ev:?}");
        }
    }
}

/// y → u physical feedback law against −K(jω) = K_v [I; −E] from the elements.
#[test]
fn realization_of_the_feedback_law_equals_minus_k_at_20_frequencies() {
    for seed in 0..6 {
        let mut r = rng(300 + seed);
        let (spec, inputs, outputs) = random_structure(&mut r, 3, 4);
        let s = TunableStructure::from_spec(&spec, &inputs, &outputs).unwrap();
        let x = s.initial();
        let ss = s.feedback_state_space(&x).unwrap();
        let real = hsv_synth::synthesis::Realization {
            A: ss.a().clone(),
            B: ss.b().clone(),
            C: ss.c().clone(),
            D: ss.d().clone(),
        };
        let (m, p) = (3, 4);
        for k in 0..20 {
            let w = 10f64.powf(-2.0 + 4.0 * k as f64 / 19.0);
            let Kv = s.response(&x, w).unwrap();
            // physical −K: u_phys = S_u K_v,y S_y⁻¹ y_phys, with e = −E y folded in
            let minus_k = CMat::from_fn(m, p, |i, j| {
                let t = s.tracked.iter().position(|&t| t == j);
                let v = Kv[(i, j)] - t.map(|t| Kv[(i, p + t)]).unwrap_or(c64::new(0.0, 0.0));
                v * (inputs[i].scale / outputs[j].scale)
            });
            let err = rel_err(&real.response(c64::new(0.0, w)), &minus_k);
            assert!(err < 1e-10, "seed {seed} at {w}: {err:.3e}");
        }
    }
}

fn random_plant(r: &mut ChaCha8Rng, n: usize, m: usize, p: usize) -> StateSpace {
    let mut A = rmat(r, n, n);
    for i in 0..n {
        A[(i, i)] -= 1.0;
    }
    StateSpace::new(
        A,
        rmat(r, n, m),
        rmat(r, p, n),
        RMat::from_fn(p, m, |_, _| 0.1 * u(r, -1.0, 1.0)),
    )
    .unwrap()
}

#[test]
fn closed_loop_poles_agree_with_the_uncertainty_module() {
    for seed in 0..6 {
        let mut r = rng(400 + seed);
        let (spec, inputs, outputs) = random_structure(&mut r, 3, 4);
        let s = TunableStructure::from_spec(&spec, &inputs, &outputs).unwrap();
        let x = s.initial();
        let plant = random_plant(&mut r, 5, 3, 4);
        // ours: scaled signals; the uncertainty module's: physical, u = −K(s) y
        let scaled = plant.scaled(&s.input_scales, &s.output_scales).unwrap();
        let cl = closed_loop_matrix(&scaled, &s.feedback_realization(&x).unwrap()).unwrap();
        let mut ours = hsv_synth::linalg::eigenvalues_real(cl.A.as_ref()).unwrap();
        let k = s.feedback_state_space(&x).unwrap();
        let neg = StateSpace::new(k.a().clone(), k.b().clone(), -k.c(), -k.d()).unwrap();
        let theirs = closed_loop_poles_dynamic(&plant, &neg).unwrap();
        let mut theirs: Vec<c64> = theirs.poles.iter().map(|p| c64::new(p.re, p.im)).collect();
        let key = |a: &c64, b: &c64| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im));
        ours.sort_by(key);
        theirs.sort_by(key);
        assert_eq!(ours.len(), theirs.len());
        for (a, b) in ours.iter().zip(&theirs) {
            assert!(
                (a - b).norm() < 1e-7 * b.norm().max(1.0),
                "seed {seed}: {a} vs {b}"
            );
        }
    }
}

#[test]
fn abscissa_gradient_matches_central_differences_where_the_rightmost_eigenvalue_is_simple() {
    let mut tested = 0;
    for seed in 0..20 {
        let mut r = rng(500 + seed);
        let (spec, inputs, outputs) = random_structure(&mut r, 3, 4);
        let s = TunableStructure::from_spec(&spec, &inputs, &outputs).unwrap();
        let x = s.initial();
        let plant = random_plant(&mut r, 5, 3, 4)
            .scaled(&s.input_scales, &s.output_scales)
            .unwrap();
        let alpha = |x: &[f64]| {
            let cl = closed_loop_matrix(&plant, &s.feedback_realization(x).unwrap()).unwrap();
            abscissa(&cl, &[]).unwrap().value
        };
        let cl = closed_loop_matrix(&plant, &s.feedback_realization(&x).unwrap()).unwrap();
        let d: Vec<_> = s
            .realization_derivatives(&x)
            .unwrap()
            .iter()
            .map(|d| s.feedback_of(d))
            .collect();
        let a = abscissa(&cl, &d).unwrap();
        // simple: one active eigenvalue, well separated from the next real part
        let mut re: Vec<f64> = a.eigenvalues.iter().map(|l| l.re).collect();
        re.sort_by(|a, b| b.total_cmp(a));
        let rightmost = a.eigenvalues.iter().find(|l| l.re == re[0]).unwrap();
        let gap = if rightmost.im.abs() > 1e-9 {
            re[2]
        } else {
            re[1]
        };
        if a.active.len() != 1 || re[0] - gap < 1e-3 {
            continue;
        }
        tested += 1;
        for i in 0..x.len() {
            let fd = central(&x, i, alpha, |v, d| {
                v.iter().zip(STENCIL).map(|(a, c)| a * c).sum::<f64>() / d
            });
            let err =
                (fd - a.gradient[i]).abs() / a.gradient.iter().fold(1e-3f64, |m, g| m.max(g.abs()));
            assert!(
                err < FD_TOL,
                "seed {seed} x{i}: {} vs fd {fd}",
                a.gradient[i]
            );
        }
    }
    assert!(
        tested >= 10,
        "only {tested} cases had a simple rightmost eigenvalue"
    );
}

/// A random LFT response with K uncertainty channels.
fn random_lft(r: &mut ChaCha8Rng, omega: &[f64], m: usize, p: usize, k: usize) -> LftResponse {
    let cm = |r: &mut ChaCha8Rng, a: usize, b: usize| {
        CMat::from_fn(a, b, |_, _| c64::new(u(r, -1.0, 1.0), u(r, -1.0, 1.0)))
    };
    LftResponse {
        omega_rad_s: omega.to_vec(),
        P11: omega.iter().map(|_| cm(r, p, m)).collect(),
        P12: omega.iter().map(|_| cm(r, p, k)).collect(),
        P21: omega.iter().map(|_| cm(r, k, m)).collect(),
        P22: omega.iter().map(|_| cm(r, k, k)).collect(),
    }
}

/// The feedback K = K1 + K2 E of u = −K y (scaled) from K_v = [−K1 | K2].
fn feedback_gain(s: &TunableStructure, Kv: &CMat) -> CMat {
    let p = s.n_outputs;
    CMat::from_fn(s.n_inputs, p, |i, j| {
        let t = s.tracked.iter().position(|&t| t == j);
        -(Kv[(i, j)] - t.map(|t| Kv[(i, p + t)]).unwrap_or(c64::new(0.0, 0.0)))
    })
}

#[test]
fn structured_and_unstructured_closed_loops_equal_the_q22_formulas() {
    for seed in 0..5 {
        let mut r = rng(600 + seed);
        let (spec, inputs, outputs) = random_structure(&mut r, 3, 4);
        let s = TunableStructure::from_spec(&spec, &inputs, &outputs).unwrap();
        let x = s.initial();
        let omega = [0.1, 1.0, 10.0];
        let lft = random_lft(&mut r, &omega, 3, 4, 6);
        let gp = GeneralizedPlant::structured(&lft, &s, None).unwrap();
        let ours = gp.closed_loop(&s, &x).unwrap();
        let k = ControllerResponse::from_fn(&omega, |w| {
            let K = feedback_gain(&s, &s.response(&x, w).unwrap());
            (K.clone(), CMat::zeros(3, 4))
        });
        let theirs = Q22Structured::new(lft.clone()).q22(&k).unwrap();
        for (a, b) in ours.iter().zip(&theirs) {
            assert!(
                rel_err(a, b) < 1e-10,
                "structured seed {seed}: {:.3e}",
                rel_err(a, b)
            );
        }
        let gu = GeneralizedPlant::unstructured(&omega, &lft.P11, &s, None).unwrap();
        let ours = gu.closed_loop(&s, &x).unwrap();
        let theirs = q22_unstructured(&lft.P11, &omega, &k).unwrap();
        for (a, b) in ours.iter().zip(&theirs) {
            assert!(
                rel_err(a, b) < 1e-10,
                "unstructured seed {seed}: {:.3e}",
                rel_err(a, b)
            );
        }
    }
}

#[test]
fn closed_loop_gradient_matches_central_differences_with_and_without_performance() {
    use hsv_synth::problem::design::{PerformanceSpec, WeightSpec};
    use hsv_synth::synthesis::PerformanceWeights;
    for seed in 0..4 {
        let mut r = rng(700 + seed);
        let (spec, inputs, outputs) = random_structure(&mut r, 3, 4);
        let s = TunableStructure::from_spec(&spec, &inputs, &outputs).unwrap();
        let x = s.initial();
        let omega = [0.03, 0.8, 17.0];
        let lft = random_lft(&mut r, &omega, 3, 4, 5);
        let perf = PerformanceSpec {
            tracking_error: vec![WeightSpec {
                signal: s.tracked[0],
                m: 2.0,
                a: 1e-3,
                omega_b_rad_s: 0.5,
            }],
            control: vec![WeightSpec {
                signal: 1,
                m: 0.1,
                a: 10.0,
                omega_b_rad_s: 20.0,
            }],
        };
        let weights = PerformanceWeights::new(&perf, &s).unwrap();
        for w in [None, Some(&weights)] {
            let gp = GeneralizedPlant::structured(&lft, &s, w).unwrap();
            let (n, dn) = gp.closed_loop_gradient(&s, &x).unwrap();
            if w.is_some() {
                assert_eq!(n[0].nrows(), 5 + 2);
                assert_eq!(n[0].ncols(), 5 + s.tracked.len());
            }
            for k in 0..omega.len() {
                for (i, dni) in dn[k].iter().enumerate() {
                    let fd = central(&x, i, |x| gp.closed_loop(&s, x).unwrap()[k].clone(), cdiff);
                    check(
                        &format!("seed {seed} perf {} ∂N/∂x{i} at {}", w.is_some(), omega[k]),
                        dni,
                        &fd,
                        FLOOR * n[k].norm_max().max(1.0),
                    );
                }
            }
        }
    }
}
