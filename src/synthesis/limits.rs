//! What the plant allows a structure before any tuning ([`crate::model::limits`]; Skogestad
//! & Postlethwaite, ch. 5–6):
//!
//! - the tracked channel G_t (the outputs the structure's K2 elements read, to the inputs
//!   they drive, scaled signals): its RHP poles and zeros with their directions, and per
//!   real RHP zero z the bandwidth z/2, ‖S‖∞ ≥ |z + p̄|/|z − p| (directions included), the
//!   excursion an at-once step forces on the other tracked outputs, and the undershoot a
//!   step settled in 5 s with the others held must show;
//! - the loop at each plant input through the structure's feedback blend at its initial
//!   values, the other loops open: L_i(s) = K_u\[i, :\](s) G\[:, i\](s) (u = K_u y), its RHP
//!   poles and zeros, the same bounds, and the disk a loop with that ‖S‖∞ can have at
//!   most: |S − T| = |2S − 1| ≥ 2|S| − 1, so α ≤ 2/(2‖S‖∞ − 1);
//! - the stated requirements no controller can meet together, by the interpolation
//!   constraint ∫₀^∞ e^{−zt} y_zᴴ ỹ(t) dt = 0 of a step of tracked output i: settled
//!   within ±5 % from t_s on and never below −u before, ∫ e^{−zt} ỹ_i ≥
//!   ((1 − 0.05) e^{−z t_s} − u (1 − e^{−z t_s}))/z, while the other outputs, each within
//!   its coupling peak m_j, make up at most Σ_j m_j |y_{z,j}|/z. A pair whose left side is
//!   the larger is unreachable (for controllers that leave the inputs outside the channel
//!   still, as every bound here).

#![allow(non_snake_case)]

use crate::linalg::c64;
use crate::model::limits::{outside_coupling, rhp_limits, ZeroLimit};
use crate::model::{Stability, StateSpace};
use crate::problem::design::{LoopKind, StructureSpec};
use crate::problem::requirements::RequirementKind;
use crate::problem::Problem;
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::SynthesisError;
use faer::Mat;
use serde_json::{json, Value};

/// The band a step's settling time is read in (±5 %, the `step` requirement's).
const SETTLING_BAND: f64 = 0.05;

/// The limits of the tracked channel.
#[derive(Debug, Clone)]
pub struct ChannelLimits {
    /// plant inputs and tracked outputs of the channel (indices)
    pub inputs: Vec<usize>,
    pub outputs: Vec<usize>,
    pub rhp_poles: Vec<c64>,
    pub zeros: Vec<ZeroLimit>,
    /// per zero, |y_zᴴ G(z) e_j| / ‖G(z) e_j‖ for every plant input j
    pub along_zero: Vec<Vec<f64>>,
}

/// The limits of the loop at one plant input, the other loops open.
#[derive(Debug, Clone)]
pub struct LoopLimits {
    pub input: usize,
    pub rhp_poles: Vec<c64>,
    pub zeros: Vec<ZeroLimit>,
    /// the largest ‖S‖∞ bound of its zeros (1: none)
    pub peak_sensitivity_bound: f64,
    /// the gain margin (dB) of the largest disk that bound allows (∞: none)
    pub disk_margin_ceiling_db: f64,
    /// why its zeros could not be computed (then the lists are empty)
    pub unavailable: Option<String>,
}

/// Two stated requirements no controller can meet together.
#[derive(Debug, Clone)]
pub struct Unreachable {
    pub requirements: Vec<String>,
    pub why: String,
}

/// Everything a structure is limited by.
#[derive(Debug, Clone)]
pub struct StructureLimits {
    pub structure: String,
    /// None without tracked outputs; Err(why) for a channel that is not square
    pub tracked: Option<Result<ChannelLimits, String>>,
    pub loops: Vec<LoopLimits>,
    pub unreachable: Vec<Unreachable>,
}

/// The limits of `spec` on the scaled nominal plant `plant`.
pub fn structure_limits(
    problem: &Problem,
    plant: &StateSpace,
    spec: &StructureSpec,
) -> Result<StructureLimits, SynthesisError> {
    let (mut outputs, mut inputs) = (Vec::new(), Vec::new());
    for e in spec
        .elements
        .iter()
        .filter(|e| e.loop_kind == LoopKind::Tracking)
    {
        outputs.extend(e.inputs.iter().copied());
        inputs.extend(e.outputs.iter().copied());
    }
    for v in [&mut outputs, &mut inputs] {
        v.sort_unstable();
        v.dedup();
    }
    let tracked = if outputs.is_empty() {
        None
    } else if inputs.len() != outputs.len() {
        Some(Err(format!(
            "{} inputs to {} tracked outputs: not square, no transmission zeros",
            inputs.len(),
            outputs.len()
        )))
    } else {
        let channel = plant.channel(&inputs, &outputs)?;
        let zeros = rhp_limits(&channel)?;
        let whole = plant.channel(&(0..plant.n_inputs()).collect::<Vec<_>>(), &outputs)?;
        let along_zero = zeros
            .iter()
            .map(|l| outside_coupling(&whole, &l.zero))
            .collect::<Result<Vec<_>, _>>()?;
        Some(Ok(ChannelLimits {
            rhp_poles: rhp_poles(&channel)?,
            inputs,
            outputs,
            zeros,
            along_zero,
        }))
    };
    let structure = TunableStructure::from_spec(spec, &problem.inputs, &problem.outputs)?;
    let loops = input_loops(plant, &structure)?;
    let unreachable = match &tracked {
        Some(Ok(c)) => unreachable(problem, c),
        _ => Vec::new(),
    };
    Ok(StructureLimits {
        structure: spec.name.clone(),
        tracked,
        loops,
        unreachable,
    })
}

fn rhp_poles(g: &StateSpace) -> Result<Vec<c64>, SynthesisError> {
    Ok(g.poles()?
        .iter()
        .filter(|p| p.stability == Stability::Unstable)
        .map(|p| c64::new(p.re, p.im))
        .collect())
}

/// L_i = K_u\[i, :\] G\[:, i\] for every plant input the law drives, at the structure's
/// initial values: x = [x_g; x_k], ẋ_g = A x_g + b_i u, ẋ_k = A_k x_k + B_k (C x_g + d_i u),
/// y = C_k,i x_k + D_k,i (C x_g + d_i u).
fn input_loops(
    plant: &StateSpace,
    structure: &TunableStructure,
) -> Result<Vec<LoopLimits>, SynthesisError> {
    let law = structure.feedback_realization(&structure.initial())?;
    let (A, B, C, D) = (plant.a(), plant.b(), plant.c(), plant.d());
    let (n, p) = (plant.n_states(), plant.n_outputs());
    let nk = law.A.nrows();
    let mut out = Vec::new();
    for i in 0..plant.n_inputs() {
        let drives = (0..p).any(|j| law.D[(i, j)] != 0.0) || (0..nk).any(|j| law.C[(i, j)] != 0.0);
        if !drives {
            continue;
        }
        let kd: Vec<f64> = (0..p).map(|j| law.D[(i, j)]).collect();
        let series = StateSpace::new(
            Mat::from_fn(n + nk, n + nk, |r, c| match (r < n, c < n) {
                (true, true) => A[(r, c)],
                (true, false) => 0.0,
                (false, true) => (0..p).map(|l| law.B[(r - n, l)] * C[(l, c)]).sum(),
                (false, false) => law.A[(r - n, c - n)],
            }),
            Mat::from_fn(n + nk, 1, |r, _| {
                if r < n {
                    B[(r, i)]
                } else {
                    (0..p).map(|l| law.B[(r - n, l)] * D[(l, i)]).sum()
                }
            }),
            Mat::from_fn(1, n + nk, |_, c| {
                if c < n {
                    (0..p).map(|l| kd[l] * C[(l, c)]).sum()
                } else {
                    law.C[(i, c - n)]
                }
            }),
            Mat::from_fn(1, 1, |_, _| (0..p).map(|l| kd[l] * D[(l, i)]).sum()),
        )?;
        // a blend whose gains are all zero at the initial values closes no loop
        let silent = [1.0, 10.0].iter().all(|&w| {
            series
                .response_at(c64::new(0.0, w))
                .is_ok_and(|g| g[(0, 0)].norm() == 0.0)
        });
        if silent {
            continue;
        }
        // an integrator of the law at ω = 0 can sit on a zero of the plant's path there:
        // the loop's zeros are then left out, named
        let (zeros, poles, unavailable) = match (rhp_limits(&series), rhp_poles(&series)) {
            (Ok(z), Ok(p)) => (z, p, None),
            (Err(e), _) => (Vec::new(), Vec::new(), Some(e.to_string())),
            (_, Err(e)) => (Vec::new(), Vec::new(), Some(e.to_string())),
        };
        let ms = zeros
            .iter()
            .map(|z| z.peak_sensitivity_bound())
            .fold(1.0, f64::max);
        let ceiling = if ms > 1.0 {
            crate::synthesis::requirement::disk_margin::gain_margin_db(2.0 / (2.0 * ms - 1.0))
        } else {
            f64::INFINITY
        };
        out.push(LoopLimits {
            input: i,
            rhp_poles: poles,
            zeros,
            peak_sensitivity_bound: ms,
            disk_margin_ceiling_db: ceiling,
            unavailable,
        });
    }
    Ok(out)
}

/// The step and coupling requirements the channel's real RHP zeros rule out together
/// (module documentation).
fn unreachable(problem: &Problem, c: &ChannelLimits) -> Vec<Unreachable> {
    let Some(d) = &problem.design else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for step in &d.requirements {
        let RequirementKind::Step(t) = step.kind else {
            continue;
        };
        let (Some(ts), Some(u)) = (t.settling_time_s, t.undershoot_percent) else {
            continue;
        };
        let Some(k) = c.outputs.iter().position(|&o| o == t.output) else {
            continue;
        };
        for l in c.zeros.iter().filter(|l| l.zero.im == 0.0) {
            let z = l.zero.re;
            let y = &l.zero.output_direction;
            let decay = (-z * ts).exp();
            let own = y[k].norm() * ((1.0 - SETTLING_BAND) * decay - u / 100.0 * (1.0 - decay));
            // the other tracked outputs, each bounded by its coupling requirement
            let mut others = 0.0;
            let mut named = vec![step.name.clone()];
            let mut bounded = true;
            for (j, &o) in c.outputs.iter().enumerate().filter(|&(j, _)| j != k) {
                if y[j].norm() == 0.0 {
                    continue;
                }
                let peak = d.requirements.iter().find_map(|r| match r.kind {
                    RequirementKind::Coupling(ct) if ct.reference == t.output && ct.output == o => {
                        Some((r.name.clone(), ct.peak))
                    }
                    _ => None,
                });
                match peak {
                    Some((name, m)) => {
                        others += m * y[j].norm();
                        named.push(name);
                    }
                    None => bounded = false,
                }
            }
            if bounded && own > others {
                out.push(Unreachable {
                    requirements: named,
                    why: format!(
                        "the RHP zero at {z:.5} rad/s: a step of {} settled within ±5 % by {ts} s with at most {u} % undershoot puts {own:.4}/z along the zero's direction, the other outputs' coupling peaks make up at most {others:.4}/z",
                        problem.outputs[t.output].name
                    ),
                });
            }
        }
    }
    out
}

fn complex_json(v: &[c64]) -> Value {
    json!(v.iter().map(|p| [p.re, p.im]).collect::<Vec<_>>())
}

fn zero_json(l: &ZeroLimit) -> Value {
    let finite = |x: f64| if x.is_finite() { json!(x) } else { Value::Null };
    json!({
        "zero": [l.zero.re, l.zero.im],
        "output_direction": l.zero.output_direction.iter().map(|y| [y.re, y.im]).collect::<Vec<_>>(),
        "input_direction": l.zero.input_direction.iter().map(|y| [y.re, y.im]).collect::<Vec<_>>(),
        "bandwidth_limit_rad_s": l.bandwidth_limit_rad_s,
        "peak_sensitivity_bound": finite(l.peak_sensitivity_bound()),
    })
}

impl StructureLimits {
    /// report.json's `limits` entry of this structure.
    pub fn json(&self, problem: &Problem) -> Value {
        let name = |s: &[crate::problem::Signal], ix: &[usize]| {
            ix.iter().map(|&i| s[i].name.clone()).collect::<Vec<_>>()
        };
        let tracked = match &self.tracked {
            None => Value::Null,
            Some(Err(why)) => json!({ "unavailable": why }),
            Some(Ok(c)) => json!({
                "inputs": name(&problem.inputs, &c.inputs),
                "outputs": name(&problem.outputs, &c.outputs),
                "rhp_poles": complex_json(&c.rhp_poles),
                "rhp_zeros": c.zeros.iter().zip(&c.along_zero).map(|(l, a)| {
                    let mut v = zero_json(l);
                    v["excursion_for_ideal_step"] = json!((0..c.outputs.len()).map(|k| {
                        let e = l.excursion_for_ideal_step(k);
                        if e.is_finite() { json!(e) } else { Value::Null }
                    }).collect::<Vec<_>>());
                    v["along_zero_by_input"] = json!(a);
                    v
                }).collect::<Vec<_>>(),
            }),
        };
        json!({
            "structure": self.structure,
            "tracked": tracked,
            "input_loops": self.loops.iter().map(|l| json!({
                "input": problem.inputs[l.input].name,
                "rhp_poles": complex_json(&l.rhp_poles),
                "rhp_zeros": l.zeros.iter().map(zero_json).collect::<Vec<_>>(),
                "peak_sensitivity_bound": l.peak_sensitivity_bound,
                "disk_margin_ceiling_db": if l.disk_margin_ceiling_db.is_finite() { json!(l.disk_margin_ceiling_db) } else { Value::Null },
                "unavailable": l.unavailable,
            })).collect::<Vec<_>>(),
            "unreachable": self.unreachable.iter().map(|u| json!({
                "requirements": u.requirements,
                "why": u.why,
            })).collect::<Vec<_>>(),
        })
    }
}
