//! Dev-only: finds the constant output feedback u = −K y (K = K1 + K2, physical units)
//! recorded in problems/mach8_flex.toml `[controller]`. Run:
//!
//!   cargo run --release --example stabilize_mach8
//!
//! Method: Nelder–Mead (8 deterministic restarts) over the six gains of a sparse,
//! physically motivated structure (see `structure()`), minimizing
//!
//!   f(k) = max(α, −0.5) + 0.01·‖S_in⁻¹ K S_out‖²_F + 2·max(0, 0.1 − ζ_el) + 0.1·max(0, ρ − 30)
//!
//! with α, ρ the largest real part and modulus of the closed-loop poles and ζ_el the
//! smallest damping of the elastic pair, each taken as the worst over a training set (the
//! nominal plant and every 4th of the 200 seeded samples of the additive set: the same δ's
//! as `additive_bounds`, problem seed, stream 0). The scaled-gain penalty keeps the gains
//! of order one in scaled signals; the ρ penalty keeps the loop from buying abscissa with
//! bandwidth (an unpenalized run pushed the elastic pair to −870 rad/s). The result is
//! checked on the nominal plant and on all 200 samples. A_cl = A − B (I + K D)⁻¹ K C in
//! physical units, u = −K y, K = K1 (K2 = 0).
#![allow(non_snake_case)]

use faer::prelude::Solve;
use faer::Mat;
use hsv_synth::linalg::{eigenvalues_real, RMat};
use hsv_synth::model::StateSpace;
use hsv_synth::problem::Problem;
use hsv_synth::uncertainty::{additive_bounds, AdditiveSettings, SignalScaling};
use std::path::Path;

fn acl(sys: &StateSpace, K: &RMat) -> RMat {
    let (A, B, C, D) = (sys.a(), sys.b(), sys.c(), sys.d());
    let m = B.ncols();
    // u = −(I + K D)⁻¹ K C x
    let ikd: RMat = Mat::<f64>::identity(m, m) + K * D;
    let kc: RMat = K * C;
    let x = ikd.partial_piv_lu().solve(&kc);
    A - B * x
}

/// Spectral abscissa, spectral radius and the smallest damping of poles above 5 rad/s
/// (the elastic pair) of the closed loop, from one eigenvalue computation.
fn closed_loop(sys: &StateSpace, K: &RMat) -> (f64, f64, f64) {
    match eigenvalues_real(acl(sys, K).as_ref()) {
        Err(_) => (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY),
        Ok(e) => (
            e.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max),
            e.iter().map(|z| z.norm()).fold(0.0, f64::max),
            e.iter()
                .filter(|z| z.im.abs() > 5.0)
                .map(|z| -z.re / z.norm())
                .fold(f64::INFINITY, f64::min),
        ),
    }
}
fn abscissa(sys: &StateSpace, K: &RMat) -> f64 {
    closed_loop(sys, K).0
}
fn elastic_damping(sys: &StateSpace, K: &RMat) -> f64 {
    closed_loop(sys, K).2
}

// Inputs: 0 δ_pitch, 1 A_d, 2 ṁ_f. Outputs: 0 α_m, 1 q_f, 2 q_a, 3 P2, 4 M, 5 Th_eng,
// 6 n_x, 7 n_z. Only α_m, q_f, q_a and M are fed back: their rows of D are zero, so K D = 0
// and no algebraic loop through the feedthrough (thrust, P2, n_x, n_z) can make
// I + K D(δ) near-singular for some sample (an earlier try with n_z and P2 did exactly that).
struct Gain {
    what: &'static str,
    entries: &'static [(usize, usize, f64)],
}
fn structure() -> Vec<Gain> {
    vec![
        // Short-period instability at 1.46 rad/s: M_α = 1.58 > 0 (statically unstable),
        // M_δ = −2.45, so δ_pitch ∝ +α (K < 0 in u = −K y) restores pitch stiffness.
        Gain {
            what: "alpha_m -> delta_pitch",
            entries: &[(0, 0, 1.0)],
        },
        // Pitch damping. Equal shares on q_f and q_a: (q_f + q_a)/2 = q exactly (the
        // Δτ η̇ terms cancel when Δτ1 = Δτ2), so this gain does not excite the mode.
        Gain {
            what: "q (mean of q_f, q_a) -> delta_pitch",
            entries: &[(0, 1, 0.5), (0, 2, 0.5)],
        },
        // Elastic-mode damping: (q_f − q_a)/2 = Δτ η̇, and the elevator drives η̈ strongly
        // (B(η̇, δ_pitch) = 674), so rate feedback through it adds damping to the 17.6 rad/s pair.
        Gain {
            what: "eta_dot (q_f - q_a) -> delta_pitch",
            entries: &[(0, 1, 0.5), (0, 2, -0.5)],
        },
        // Height–speed mode at 0.168 rad/s (eigenvector mostly h with u/h ≈ 0.06): no
        // altitude sensor, but Mach sees its speed component; trading speed against
        // flight path through pitch is the classical phugoid/height-mode loop.
        Gain {
            what: "M -> delta_pitch",
            entries: &[(0, 4, 1.0)],
        },
        // Speed hold: the slow speed pole (−0.0024) would otherwise set the abscissa;
        // fuel flow and diffuser both change thrust and so u.
        Gain {
            what: "M -> mdot_f",
            entries: &[(2, 4, 1.0)],
        },
        Gain {
            what: "M -> A_d",
            entries: &[(1, 4, 1.0)],
        },
    ]
}

fn build(k: &[f64], s: &[Gain], m: usize, p: usize) -> RMat {
    let mut K = Mat::zeros(m, p);
    for (g, &v) in s.iter().zip(k) {
        for &(i, j, w) in g.entries {
            K[(i, j)] += w * v;
        }
    }
    K
}

fn nelder_mead(
    f: &dyn Fn(&[f64]) -> f64,
    x0: &[f64],
    step: &[f64],
    iters: usize,
) -> (Vec<f64>, f64) {
    let n = x0.len();
    let mut pts: Vec<Vec<f64>> = vec![x0.to_vec()];
    for i in 0..n {
        let mut x = x0.to_vec();
        x[i] += step[i];
        pts.push(x);
    }
    let mut fv: Vec<f64> = pts.iter().map(|x| f(x)).collect();
    for _ in 0..iters {
        let mut idx: Vec<usize> = (0..=n).collect();
        idx.sort_by(|&a, &b| fv[a].total_cmp(&fv[b]));
        pts = idx.iter().map(|&i| pts[i].clone()).collect();
        fv = idx.iter().map(|&i| fv[i]).collect();
        let c: Vec<f64> = (0..n)
            .map(|j| pts[..n].iter().map(|x| x[j]).sum::<f64>() / n as f64)
            .collect();
        let at = |t: f64| -> Vec<f64> { (0..n).map(|j| c[j] + t * (pts[n][j] - c[j])).collect() };
        let xr = at(-1.0);
        let fr = f(&xr);
        if fr < fv[0] {
            let xe = at(-2.0);
            let fe = f(&xe);
            if fe < fr {
                pts[n] = xe;
                fv[n] = fe;
            } else {
                pts[n] = xr;
                fv[n] = fr;
            }
        } else if fr < fv[n - 1] {
            pts[n] = xr;
            fv[n] = fr;
        } else {
            let xc = if fr < fv[n] { at(-0.5) } else { at(0.5) };
            let fc = f(&xc);
            if fc < fv[n].min(fr) {
                pts[n] = xc;
                fv[n] = fc;
            } else {
                for i in 1..=n {
                    let best = pts[0].clone();
                    for (x, b) in pts[i].iter_mut().zip(&best) {
                        *x = b + 0.5 * (*x - b);
                    }
                    fv[i] = f(&pts[i]);
                }
            }
        }
    }
    let b = (0..=n).min_by(|&a, &b| fv[a].total_cmp(&fv[b])).unwrap();
    (pts[b].clone(), fv[b])
}

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "problems/mach8_flex.toml".into());
    let prob = Problem::load(Path::new(&path)).unwrap();
    let (m, p) = (prob.inputs.len(), prob.outputs.len());
    let nominal = prob.plant.nominal().clone();
    let raw = SignalScaling::raw(m, p);
    let st = structure();
    let settings = AdditiveSettings {
        samples: prob.analysis.samples,
        seed: prob.seed,
        per_parameter: false,
        per_group: false,
        refine: None,
    };
    let bounds = additive_bounds(&prob.plant, &raw, &[1.0], &settings).unwrap();
    let samples: Vec<StateSpace> = bounds
        .total
        .samples
        .iter()
        .map(|s| prob.plant.at(&s.delta).unwrap())
        .collect();
    // training set: nominal, every 10th sample
    let train: Vec<&StateSpace> = std::iter::once(&nominal)
        .chain(samples.iter().step_by(4))
        .collect();
    let (si, so) = (prob.input_scales(), prob.output_scales());
    let f = |k: &[f64]| {
        let K = build(k, &st, m, p);
        let (mut a, mut r, mut z) = (f64::NEG_INFINITY, 0.0_f64, f64::INFINITY);
        for s in &train {
            let (ai, ri, zi) = closed_loop(s, &K);
            (a, r, z) = (a.max(ai), r.max(ri), z.min(zi));
        }
        // scaled gains K_s = S_in⁻¹ K S_out, of order one when "reasonable"
        let ks: f64 = (0..m)
            .flat_map(|i| (0..p).map(move |j| (i, j)))
            .map(|(i, j)| (K[(i, j)] * so[j] / si[i]).powi(2))
            .sum();
        a.max(-0.5) + 1e-2 * ks + 2.0 * (0.1 - z).max(0.0) + 0.1 * (r - 30.0).max(0.0)
    };
    let mut best = (vec![0.0; st.len()], f(&vec![0.0; st.len()]));
    let step: Vec<f64> = st
        .iter()
        .map(|g| {
            let (i, j, _) = g.entries[0];
            si[i] / so[j]
        })
        .collect();
    for r in 0..8 {
        let x0: Vec<f64> = if r == 0 {
            best.0.clone()
        } else {
            best.0
                .iter()
                .zip(&step)
                .enumerate()
                .map(|(i, (x, s))| x + s * (((r * 7 + i * 13) % 11) as f64 / 5.0 - 1.0))
                .collect()
        };
        let (x, fx) = nelder_mead(&f, &x0, &step, 1500);
        if fx < best.1 {
            best = (x, fx);
        }
        eprintln!("restart {r}: f = {fx:.4}, best {:.4}", best.1);
    }
    let K = build(&best.0, &st, m, p);
    for (g, v) in st.iter().zip(&best.0) {
        println!("{:40} {v:.6e}", g.what);
    }
    println!("[controller]\nK1 = [");
    for i in 0..m {
        let row: Vec<String> = (0..p).map(|j| format!("{:.5e}", K[(i, j)])).collect();
        println!("  [ {} ],", row.join(", "));
    }
    println!("]");
    println!(
        "nominal abscissa {:.4}, elastic damping {:.4}",
        abscissa(&nominal, &K),
        elastic_damping(&nominal, &K)
    );
    let ab: Vec<f64> = samples.iter().map(|s| abscissa(s, &K)).collect();
    let z: Vec<f64> = samples.iter().map(|s| elastic_damping(s, &K)).collect();
    println!(
        "over {} samples: worst abscissa {:.4}, min elastic damping {:.4}",
        samples.len(),
        ab.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        z.iter().cloned().fold(f64::INFINITY, f64::min)
    );
    for (s, a) in bounds.total.samples.iter().zip(&ab) {
        if *a > -0.02 {
            println!(
                "  sample δ = {:?}: abscissa {a:.4}",
                s.delta
                    .iter()
                    .map(|x| (x * 1000.0).round() / 1000.0)
                    .collect::<Vec<_>>()
            );
        }
    }
    let e = eigenvalues_real(acl(&nominal, &K).as_ref()).unwrap();
    for z in e {
        println!("  {:.4} {:+.4}j", z.re, z.im);
    }
}
