//! `step` requirements: the response y of a tracked output to a step of its own
//! reference by one scale (the other references at 0), in scaled signals, so the
//! reference is 1:
//!
//! - rise time: from the first time y reaches 0.1 to the first time it reaches 0.9;
//! - settling time: the last time |y − 1| > 0.05 (0 if never; +∞ if y is outside the band
//!   at the horizon or its final value y(∞) is);
//! - overshoot: 100 · max(0, max y − 1) %; undershoot: 100 · max(0, −min y) % (the most
//!   the response goes the wrong way).
//!
//! Crossing times are interpolated linearly between the samples of the common time grid
//! ([`TimeGrid`]). Stated for every structure that tracks the output; checked on the exact
//! plant ([`check`]), never certified.

use crate::problem::requirements::{RequirementKind, RequirementSpec, StepTargets};
use crate::problem::Problem;
use crate::synthesis::certify::certificate::{Certified, Findings, RequirementCheck};
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::requirement::check::{box_samples, check, Curves, Figure, Figures, TargetCheck};
use crate::synthesis::requirement::contract::{Certification, Requirement};
use crate::synthesis::requirement::response::{
    Loops, StepOutcome, TimeGrid, HORIZON_FACTOR, MIN_HORIZON_S,
};
use crate::synthesis::SynthesisError;

/// The name of this requirement kind.
pub const NAME: &str = "step";

/// The settling band: ±5 % of the reference.
pub const SETTLING_BAND: f64 = 0.05;

/// The figures of one response: rise and settling times (s, +∞ where they do not exist),
/// overshoot and undershoot (%).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepMetrics {
    pub rise_time_s: f64,
    pub settling_time_s: f64,
    pub overshoot_percent: f64,
    pub undershoot_percent: f64,
}

/// The time at which the samples (t_k, v_k) → (t_{k+1}, v_{k+1}) cross `level`, linearly.
pub fn crossing(t: &[f64], v: &[f64], k: usize, level: f64) -> f64 {
    let (a, b) = (v[k], v[k + 1]);
    if a == b {
        return t[k + 1];
    }
    t[k] + (level - a) / (b - a) * (t[k + 1] - t[k])
}

/// The first time `y` reaches `level` (from below), +∞ if never.
fn first_reaching(t: &[f64], y: &[f64], level: f64) -> f64 {
    match y.iter().position(|&v| v >= level) {
        None => f64::INFINITY,
        Some(0) => t[0],
        Some(k) => crossing(t, y, k - 1, level),
    }
}

/// The last time |y| (`excess`: the distance from where it should be) is above `band`,
/// 0 if never, +∞ if it still is at the end or `final_excess` is.
pub fn last_outside(t: &[f64], excess: &[f64], band: f64, final_excess: f64) -> f64 {
    if final_excess > band {
        return f64::INFINITY;
    }
    match excess.iter().rposition(|&e| e > band) {
        None => 0.0,
        Some(k) if k + 1 == excess.len() => f64::INFINITY,
        Some(k) => crossing(t, excess, k, band),
    }
}

/// The step figures of the response `y` on `t` with final value `final_value`.
pub fn step_metrics(t: &[f64], y: &[f64], final_value: f64) -> StepMetrics {
    let excess: Vec<f64> = y.iter().map(|v| (v - 1.0).abs()).collect();
    let max = y.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = y.iter().copied().fold(f64::INFINITY, f64::min);
    StepMetrics {
        rise_time_s: match first_reaching(t, y, 0.9) {
            t90 if t90.is_finite() => t90 - first_reaching(t, y, 0.1),
            never => never,
        },
        settling_time_s: last_outside(t, &excess, SETTLING_BAND, (final_value - 1.0).abs()),
        overshoot_percent: 100.0 * (max - 1.0).max(0.0),
        undershoot_percent: 100.0 * (-min).max(0.0),
    }
}

/// The horizon of every step and coupling response of the file: [`HORIZON_FACTOR`] times
/// the longest time any of its requirements states, at least [`MIN_HORIZON_S`].
pub fn horizon_s(problem: &Problem) -> f64 {
    let longest = stated_of(problem)
        .iter()
        .flat_map(|(_, s)| match s.kind {
            RequirementKind::Step(t) => vec![t.rise_time_s, t.settling_time_s],
            RequirementKind::Coupling(c) => vec![c.back_within.map(|b| b.1)],
            _ => vec![],
        })
        .flatten()
        .fold(0.0, f64::max);
    (HORIZON_FACTOR * longest).max(MIN_HORIZON_S)
}

/// The file's requirements with their indices.
pub fn stated_of(problem: &Problem) -> Vec<(usize, &RequirementSpec)> {
    problem
        .design
        .iter()
        .flat_map(|d| d.requirements.iter().enumerate())
        .collect()
}

/// The step requirements of the file.
pub struct Steps {
    specs: Vec<(usize, RequirementSpec, StepTargets)>,
    horizon_s: f64,
}

/// Stated for a structure that tracks the output of some `step` requirement.
pub fn stated(
    problem: &Problem,
    structure: &TunableStructure,
) -> Result<Option<Box<dyn Requirement>>, SynthesisError> {
    let specs: Vec<(usize, RequirementSpec, StepTargets)> = stated_of(problem)
        .into_iter()
        .filter_map(|(i, s)| match s.kind {
            RequirementKind::Step(t) if structure.tracked.contains(&t.output) => {
                Some((i, s.clone(), t))
            }
            _ => None,
        })
        .collect();
    Ok((!specs.is_empty()).then(|| {
        Box::new(Steps {
            specs,
            horizon_s: horizon_s(problem),
        }) as Box<dyn Requirement>
    }))
}

/// The figures of a step for the targets `t`.
pub fn step_figures(t: &StepTargets, m: &StepMetrics, horizon_s: f64) -> Figures {
    let mut out = Vec::new();
    if let Some(target) = t.rise_time_s {
        let mut f = Figure::at_most("rise_time_s", m.rise_time_s, target);
        if !m.rise_time_s.is_finite() {
            f = f.with_note(format!("never reaches 90 % within the {horizon_s} s horizon"));
        }
        out.push(f);
    }
    if let Some(target) = t.settling_time_s {
        let mut f = Figure::at_most("settling_time_s", m.settling_time_s, target);
        if !m.settling_time_s.is_finite() {
            f = f.with_note(format!(
                "not within ±5 % from the {horizon_s} s horizon on, or its final value is not"
            ));
        }
        out.push(f);
    }
    if let Some(target) = t.overshoot_percent {
        out.push(Figure::at_most("overshoot_percent", m.overshoot_percent, target));
    }
    if let Some(target) = t.undershoot_percent {
        out.push(Figure::at_most("undershoot_percent", m.undershoot_percent, target));
    }
    out
}

/// Every figure of `targets` (name, target) at +∞, with why.
pub fn no_response(targets: &[(&'static str, f64)], why: &str) -> Figures {
    targets
        .iter()
        .map(|&(n, t)| Figure::at_most(n, f64::INFINITY, t).with_note(why))
        .collect()
}

/// The figures of a response y on the times t with its final value y(∞).
pub type ResponseFigures<'a> = dyn Fn(&[f64], &[f64], f64) -> Figures + Sync + 'a;

/// Responses drawn per requirement (the first of the box draw).
pub const DRAWN_SAMPLES: usize = 20;
/// Points of a drawn response at most.
const DRAWN_POINTS: usize = 800;

/// The figures of a time-domain requirement at every δ: the response of `output` to the
/// step of tracked output `reference`'s reference, read by `figures` (t, y, y(∞)), or every
/// figure of `names` at +∞ where the loop is unstable or ill posed; checked by [`check`],
/// with the responses drawn up to `drawn_until_s`.
#[allow(clippy::too_many_arguments)]
pub(super) fn time_check(
    on: &Certification<'_>,
    spec: &RequirementSpec,
    index: usize,
    reference: usize,
    output: usize,
    names: &[(&'static str, f64)],
    grid: &TimeGrid,
    drawn_until_s: f64,
    figures: &ResponseFigures<'_>,
) -> Result<TargetCheck, SynthesisError> {
    let loops = Loops::new(on.exact, on.structure, on.x)?;
    let tracked = on
        .structure
        .tracked
        .iter()
        .position(|&t| t == reference)
        .expect("stated only where tracked");
    let response = |delta: &[f64]| -> Result<StepOutcome, SynthesisError> {
        let g = loops.plant_at(delta)?;
        loops.step(&g, tracked, &[output], grid)
    };
    let at = |delta: &[f64]| -> Result<Figures, SynthesisError> {
        Ok(match response(delta)? {
            StepOutcome::IllPosed => no_response(names, "ill-posed closed loop"),
            StepOutcome::Unstable => no_response(names, "unstable closed loop"),
            StepOutcome::Stable(run) => figures(&grid.t_s, &run.y[0], run.final_value[0]),
        })
    };
    let mut out = check(spec, index, on, &at)?;
    // the drawn responses
    let end = grid
        .t_s
        .iter()
        .position(|&t| t > drawn_until_s)
        .unwrap_or(grid.t_s.len());
    let every = end.div_ceil(DRAWN_POINTS).max(1);
    let thin = |y: &[f64]| -> Vec<f64> { y[..end].iter().step_by(every).copied().collect() };
    let n = on.exact.ranges().len();
    let curve = |delta: &[f64]| -> Result<Option<Vec<f64>>, SynthesisError> {
        Ok(match response(delta)? {
            StepOutcome::Stable(run) => Some(thin(&run.y[0])),
            _ => None,
        })
    };
    if let Some(nominal) = curve(&vec![0.0; n])? {
        let mut sampled = Vec::new();
        if out.sampled.is_some() {
            for d in box_samples(on).iter().take(DRAWN_SAMPLES) {
                sampled.extend(curve(d)?.map(|y| (String::new(), y)));
            }
        }
        out.curves = Some(Curves {
            x: thin(&grid.t_s),
            nominal: vec![(String::new(), nominal)],
            sampled,
            frequency: false,
        });
    }
    Ok(out)
}

impl Requirement for Steps {
    fn name(&self) -> &'static str {
        NAME
    }

    fn certify(&self, on: &Certification<'_>) -> Result<Certified, SynthesisError> {
        let grid = TimeGrid::new(self.horizon_s);
        let h = grid.horizon_s();
        let mut targets = Vec::new();
        for (index, spec, t) in &self.specs {
            let names: Vec<(&'static str, f64)> =
                step_figures(t, &step_metrics(&[0.0, 1.0], &[0.0, 1.0], 1.0), h)
                    .iter()
                    .map(|f| (f.name, f.target))
                    .collect();
            let longest = [t.rise_time_s, t.settling_time_s]
                .into_iter()
                .flatten()
                .fold(0.0, f64::max);
            let figures = |ts: &[f64], y: &[f64], fin: f64| step_figures(t, &step_metrics(ts, y, fin), h);
            targets.push(time_check(
                on,
                spec,
                *index,
                t.output,
                t.output,
                &names,
                &grid,
                (3.0 * longest).max(10.0),
                &figures,
            )?);
        }
        Ok(certified(NAME, targets))
    }
}

/// The outcome of a kind's requirements: a failure for each hard one missed.
pub fn certified(kind: &'static str, targets: Vec<TargetCheck>) -> Certified {
    Certified {
        check: RequirementCheck {
            name: kind,
            failures: targets.iter().filter_map(|t| t.failure(kind)).collect(),
        },
        findings: Findings::CheckOnly,
        targets,
    }
}
