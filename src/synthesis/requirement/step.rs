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
use crate::synthesis::requirement::contract::{Certification, Requirement, Tuned, TuningPoint};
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

/// A figure read off a sampled response, with its weights on the samples: the figure
/// moves by Σ_k w_k ∂v_k when the samples move by ∂v_k (empty where it is +∞ or
/// constant). The tuner's gradients are these weights applied to ∂y/∂x.
#[derive(Debug, Clone, PartialEq)]
pub struct Read {
    pub value: f64,
    pub weights: Vec<(usize, f64)>,
}

impl Read {
    fn constant(value: f64) -> Self {
        Self {
            value,
            weights: Vec::new(),
        }
    }

    /// Σ_k w_k d_k.
    pub fn along(&self, d: &[f64]) -> f64 {
        self.weights.iter().map(|&(k, w)| w * d[k]).sum()
    }

    fn scaled(mut self, by: f64) -> Self {
        self.value *= by;
        self.weights.iter_mut().for_each(|w| w.1 *= by);
        self
    }
}

/// The time at which the samples (t_k, v_k) → (t_{k+1}, v_{k+1}) cross `level`, linearly.
pub fn crossing(t: &[f64], v: &[f64], k: usize, level: f64) -> f64 {
    crossing_read(t, v, k, level, [1.0, 1.0]).value
}

/// [`crossing`] with its weights on the samples behind v_k and v_{k+1} (`slope`: ∂v/∂y
/// of each): t_c = t_k + (L − a)/(b − a)·Δt moves by (L − b)Δt/(b − a)² per a and
/// −(L − a)Δt/(b − a)² per b.
fn crossing_read(t: &[f64], v: &[f64], k: usize, level: f64, slope: [f64; 2]) -> Read {
    let (a, b) = (v[k], v[k + 1]);
    if a == b {
        return Read::constant(t[k + 1]);
    }
    let dt = t[k + 1] - t[k];
    let d2 = (b - a) * (b - a);
    Read {
        value: t[k] + (level - a) / (b - a) * dt,
        weights: vec![
            (k, slope[0] * (level - b) * dt / d2),
            (k + 1, -slope[1] * (level - a) * dt / d2),
        ],
    }
}

/// The first time `y` reaches `level` (from below), +∞ if never.
fn first_reaching(t: &[f64], y: &[f64], level: f64) -> Read {
    match y.iter().position(|&v| v >= level) {
        None => Read::constant(f64::INFINITY),
        Some(0) => Read::constant(t[0]),
        Some(k) => crossing_read(t, y, k - 1, level, [1.0, 1.0]),
    }
}

/// The last time |y| (`excess`: the distance from where it should be, with `slope`
/// ∂excess/∂y at each sample) is above `band`, 0 if never, +∞ if it still is at the end
/// or `final_excess` is.
fn last_outside_read(
    t: &[f64],
    excess: &[f64],
    slope: &[f64],
    band: f64,
    final_excess: f64,
) -> Read {
    if final_excess > band {
        return Read::constant(f64::INFINITY);
    }
    match excess.iter().rposition(|&e| e > band) {
        None => Read::constant(0.0),
        Some(k) if k + 1 == excess.len() => Read::constant(f64::INFINITY),
        Some(k) => crossing_read(t, excess, k, band, [slope[k], slope[k + 1]]),
    }
}

/// The last time |y| (`excess`) is above `band`, 0 if never, +∞ if it still is at the end
/// or `final_excess` is.
pub fn last_outside(t: &[f64], excess: &[f64], band: f64, final_excess: f64) -> f64 {
    last_outside_read(t, excess, &vec![1.0; excess.len()], band, final_excess).value
}

/// The distance |y − centre| with its slope sign(y − centre) at each sample.
pub fn distance_from(y: &[f64], centre: f64) -> (Vec<f64>, Vec<f64>) {
    y.iter()
        .map(|v| ((v - centre).abs(), if *v >= centre { 1.0 } else { -1.0 }))
        .unzip()
}

/// The largest sample with its weight.
fn largest(v: &[f64], slope: &[f64]) -> Read {
    let (k, &m) = v
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .expect("a nonempty response");
    Read {
        value: m,
        weights: vec![(k, slope[k])],
    }
}

/// The step figures of `y` with their weights ([`StepMetrics`]' order: rise, settling,
/// overshoot, undershoot).
pub fn step_reads(t: &[f64], y: &[f64], final_value: f64) -> [Read; 4] {
    let (excess, slope) = distance_from(y, 1.0);
    let rise = match first_reaching(t, y, 0.9) {
        t90 if t90.value.is_finite() => {
            let t10 = first_reaching(t, y, 0.1);
            let mut weights = t90.weights;
            weights.extend(t10.weights.into_iter().map(|(k, w)| (k, -w)));
            Read {
                value: t90.value - t10.value,
                weights,
            }
        }
        never => never,
    };
    let ones = vec![1.0; y.len()];
    let max = largest(y, &ones);
    let neg: Vec<f64> = y.iter().map(|v| -v).collect();
    let min = largest(&neg, &vec![-1.0; y.len()]);
    let positive_part = |r: Read| if r.value > 0.0 { r } else { Read::constant(0.0) };
    [
        rise,
        last_outside_read(t, &excess, &slope, SETTLING_BAND, (final_value - 1.0).abs()),
        positive_part(Read {
            value: max.value - 1.0,
            weights: max.weights,
        })
        .scaled(100.0),
        positive_part(min).scaled(100.0),
    ]
}

/// The step figures of the response `y` on `t` with final value `final_value`.
pub fn step_metrics(t: &[f64], y: &[f64], final_value: f64) -> StepMetrics {
    let [rise, settling, over, under] = step_reads(t, y, final_value);
    StepMetrics {
        rise_time_s: rise.value,
        settling_time_s: settling.value,
        overshoot_percent: over.value,
        undershoot_percent: under.value,
    }
}

/// The largest |y| and the last time |y| > `band` (with |y(∞)| = |final_value|), with
/// their weights.
pub fn coupling_reads(t: &[f64], y: &[f64], final_value: f64, band: f64) -> [Read; 2] {
    let (abs, slope) = distance_from(y, 0.0);
    [
        largest(&abs, &slope),
        last_outside_read(t, &abs, &slope, band, final_value.abs()),
    ]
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
    let loops = Loops::new(on.structure, on.x)?;
    let tracked = on
        .structure
        .tracked
        .iter()
        .position(|&t| t == reference)
        .expect("stated only where tracked");
    let response = |delta: &[f64]| -> Result<StepOutcome, SynthesisError> {
        let g = on.exact.plant_at(delta)?;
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

/// The figures of a response y on the times t with its final value y(∞), with their
/// weights on the samples.
pub type ResponseReads<'a> = dyn Fn(&[f64], &[f64], f64) -> Vec<Read> + 'a;

/// A figure the tuner reads: a time that does not exist (never reached, never settled)
/// is taken as the horizon, without a gradient, so that the tuner sees a finite value.
pub fn tuning_value(r: &Read, horizon_s: f64) -> f64 {
    if r.value.is_finite() {
        r.value
    } else {
        horizon_s
    }
}

/// The tuner's figures of the response of `output` to the step of tracked output
/// `reference`'s reference at every plant `spec` is held on, read by `reads` (t, y,
/// y(∞)) against `targets` (at most).
pub(super) fn time_tuned(
    at: &TuningPoint<'_>,
    spec: &RequirementSpec,
    index: usize,
    reference: usize,
    output: usize,
    targets: &[Option<f64>],
    reads: &ResponseReads<'_>,
) -> Result<Vec<Tuned>, SynthesisError> {
    let structure = at.loops.structure;
    let n = structure.n_coordinates();
    let tracked = structure
        .tracked
        .iter()
        .position(|&t| t == reference)
        .expect("stated only where tracked");
    let h = at.time.horizon_s();
    let mut out = Vec::new();
    for g in at.plants_for(spec.over) {
        match at.loops.step_sensitive(g, tracked, &[output], at.time)? {
            Err(_) => out.push(Tuned::missing(spec, index, n)),
            Ok(s) => {
                let rs = reads(&at.time.t_s, &s.run.y[0], s.run.final_value[0]);
                for (r, target) in rs.iter().zip(targets) {
                    let Some(target) = *target else { continue };
                    let dv = s.dy.iter().map(|d| r.along(&d[0])).collect();
                    out.push(Tuned::of(spec, index, tuning_value(r, h), dv, target, true));
                }
            }
        }
    }
    Ok(out)
}

impl Requirement for Steps {
    fn name(&self) -> &'static str {
        NAME
    }

    fn tuned(&self, at: &TuningPoint<'_>) -> Result<Vec<Tuned>, SynthesisError> {
        let mut out = Vec::new();
        for (index, spec, t) in &self.specs {
            let targets = [
                t.rise_time_s,
                t.settling_time_s,
                t.overshoot_percent,
                t.undershoot_percent,
            ];
            let reads = |ts: &[f64], y: &[f64], fin: f64| step_reads(ts, y, fin).to_vec();
            out.extend(time_tuned(at, spec, *index, t.output, t.output, &targets, &reads)?);
        }
        Ok(out)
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
