//! A stated requirement ([`RequirementSpec`]) checked for one design on the EXACT plant:
//! its figures on the nominal plant; with `over = "box"`, the worst over sampled exact
//! plants in the box of stated ranges (the certificate's own draw: the same seeded
//! stream, on the full box) and a local worst-case search started from the worst
//! samples; the μ-certified bound where the requirement has one; met or not.
//!
//! **Normalization.** Every figure is turned into a number that is ≤ 1 exactly when its
//! target is met, so that a tuner can minimize the largest one ([`Figure::normalized`]):
//!
//! - an "at most" figure v with target t > 0: v / t (a target of 0 is read as 1 % or
//!   1 s: 1 + v);
//! - an "at least" figure v with target t > 0: 1 + (t − v)/t (linear in v, so also
//!   meaningful for v ≤ 0, an unstable pole's decay or damping; for t = 0: 1 − v), and
//!   0 where that is below 0 (v > 2t: met by a wide margin);
//! - a disk margin: α_required / α, with α the balanced disk's size (finite for an
//!   infinite gain margin).
//!
//! A requirement's normalized value is the largest of its figures'. A figure that does
//! not exist (a response that never settles within the horizon, an unstable or ill-posed
//! loop) is +∞ and shown as null with a note. Time-domain figures over the box are
//! evidence on the samples and the search, never a certificate; a disk margin over the
//! box is certified by μ where the samples meet it
//! ([`super::disk_margin::certified_disk`]), and its verdict then reads the certificate.

use crate::problem::requirements::{Over, RequirementSpec};
use crate::synthesis::certify::certificate::Failure;
use crate::synthesis::certify::exact_plant::{uniform_in_box, STREAM_SAMPLES};
use crate::synthesis::requirement::contract::Certification;
use crate::synthesis::SynthesisError;
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;

/// One figure of a requirement against its target.
#[derive(Debug, Clone, Serialize)]
pub struct Figure {
    /// the figure's name: the target's field in the problem file
    pub name: &'static str,
    /// its value in the field's units (+∞ when it does not exist: see `note`)
    pub value: f64,
    pub target: f64,
    /// the target is an upper bound (else a lower one)
    pub at_most: bool,
    /// ≤ 1 exactly when met (module documentation)
    pub normalized: f64,
    /// why the value is not a number, or what it was read on
    pub note: Option<String>,
}

impl Figure {
    /// v ≤ t: normalized v / t (1 + v for t = 0).
    pub fn at_most(name: &'static str, value: f64, target: f64) -> Self {
        let normalized = if target > 0.0 {
            value / target
        } else {
            1.0 + value
        };
        Self {
            name,
            value,
            target,
            at_most: true,
            normalized: not_nan(normalized),
            note: None,
        }
    }

    /// v ≥ t: normalized 1 + (t − v)/t (1 − v for t = 0), at least 0.
    pub fn at_least(name: &'static str, value: f64, target: f64) -> Self {
        let normalized = if target > 0.0 {
            1.0 + (target - value) / target
        } else {
            1.0 - value
        }
        .max(0.0);
        Self {
            name,
            value,
            target,
            at_most: false,
            normalized: not_nan(normalized),
            note: None,
        }
    }

    /// The same figure with its normalized value given (a disk margin's α_req / α).
    pub fn normalized_as(mut self, normalized: f64) -> Self {
        self.normalized = not_nan(normalized);
        self
    }

    pub fn with_note(mut self, note: impl Into<String>) -> Self {
        self.note = Some(note.into());
        self
    }

    /// The figure holds its target.
    pub fn met(&self) -> bool {
        self.normalized <= 1.0
    }
}

/// NaN (0/0, ∞/∞) counts as the worst: +∞.
fn not_nan(x: f64) -> f64 {
    if x.is_nan() {
        f64::INFINITY
    } else {
        x
    }
}

/// The figures of one requirement on one plant.
pub type Figures = Vec<Figure>;

/// The largest normalized value of `figures` (0 for none).
pub fn normalized(figures: &[Figure]) -> f64 {
    figures.iter().map(|f| f.normalized).fold(0.0, f64::max)
}

/// The figures at one δ.
#[derive(Debug, Clone, Serialize)]
pub struct AtDelta {
    /// relative parameter variations δ_i, in parameter order
    pub delta: Vec<f64>,
    pub figures: Figures,
    pub normalized: f64,
}

/// The worst over sampled exact plants in the box.
#[derive(Debug, Clone, Serialize)]
pub struct SampledWorst {
    pub count: usize,
    pub worst: AtDelta,
    /// samples whose normalized value is above 1
    pub missed: usize,
}

/// The local worst-case search from the worst samples.
#[derive(Debug, Clone, Serialize)]
pub struct SearchedWorst {
    /// samples it started from
    pub starts: usize,
    pub evaluations: usize,
    pub worst: AtDelta,
}

/// A μ-certified bound of a requirement's figure over the box.
#[derive(Debug, Clone, Serialize)]
pub struct CertifiedBound {
    pub figure: Figure,
    /// what certifies it
    pub by: String,
    /// the covers of the whole frequency axis it rests on, where they are its own (a disk
    /// margin's, one per loop; robust stability's cover is the design's `axis_certificate`)
    pub covers: Vec<LoopCover>,
}

/// The axis cover of μ of one loop's disk beside the parameters' blocks
/// ([`super::disk_margin::certified_disk`]).
#[derive(Debug, Clone, Serialize)]
pub struct LoopCover {
    /// the loop (or "all N loops at the …")
    pub loops: String,
    /// the disk size the μ problem was set at
    pub alpha: f64,
    pub axis_certificate: crate::mu::axis::AxisCertificate,
}

/// One stated requirement checked for one design.
#[derive(Debug, Clone, Serialize)]
pub struct TargetCheck {
    pub spec: RequirementSpec,
    /// its index among the file's requirements (the order of the reports)
    pub index: usize,
    pub nominal: AtDelta,
    /// over the box: the sampled exact plants
    pub sampled: Option<SampledWorst>,
    /// over the box: the local search from the worst samples
    pub searched: Option<SearchedWorst>,
    pub certified: Option<CertifiedBound>,
    /// the normalized value the verdict reads: the nominal one for `over = "nominal"`;
    /// over the box the largest of nominal, sampled and searched, and of the certified
    /// one where there is one
    pub normalized: f64,
    pub met: bool,
    pub time_s: f64,
    /// responses drawn in the report's figures (not in report.json)
    #[serde(skip)]
    pub curves: Option<Curves>,
}

/// Responses of a requirement for the report's figures: on the nominal plant (drawn
/// bold) and on sampled exact plants (thin), each labelled.
#[derive(Debug, Clone)]
pub struct Curves {
    pub x: Vec<f64>,
    pub nominal: Vec<(String, Vec<f64>)>,
    pub sampled: Vec<(String, Vec<f64>)>,
    /// the x axis is frequency (rad/s, log), else time (s)
    pub frequency: bool,
}

impl TargetCheck {
    /// The worst figures found: the certified bound's where there is one, else the worst of
    /// the sampled, searched and nominal plants (the nominal alone for `over = "nominal"`).
    pub fn worst(&self) -> &AtDelta {
        let mut w = &self.nominal;
        for c in [
            self.sampled.as_ref().map(|s| &s.worst),
            self.searched.as_ref().map(|s| &s.worst),
        ]
        .into_iter()
        .flatten()
        {
            if c.normalized > w.normalized {
                w = c;
            }
        }
        w
    }

    /// The rule broken when a hard requirement is missed: which, and by how much.
    pub fn failure(&self, kind: &'static str) -> Option<Failure> {
        if self.met || !self.spec.hard {
            return None;
        }
        let w = if self.spec.over == Over::Nominal {
            &self.nominal
        } else {
            self.worst()
        };
        let (where_, missed): (String, Vec<String>) = match (&self.certified, self.spec.over) {
            (Some(c), Over::Box) => (format!("by {}", c.by), vec![describe_miss(&c.figure)]),
            (_, Over::Nominal) => (
                "on the nominal plant".into(),
                w.figures
                    .iter()
                    .filter(|f| !f.met())
                    .map(describe_miss)
                    .collect(),
            ),
            _ => (
                "at the worst of the sampled exact plants and the search in the box".into(),
                w.figures
                    .iter()
                    .filter(|f| !f.met())
                    .map(describe_miss)
                    .collect(),
            ),
        };
        Some(Failure {
            requirement: kind,
            finding: format!(
                "hard requirement `{}` is missed {where_}: {}",
                self.spec.name,
                missed.join("; ")
            ),
            consequence: format!("normalized value {} (≤ 1 is met)", show(self.normalized, 3)),
        })
    }
}

/// "settling_time_s 12.3 against at most 5".
pub fn describe_miss(f: &Figure) -> String {
    format!(
        "{} {} against at {} {}{}",
        f.name,
        show(f.value, 4),
        if f.at_most { "most" } else { "least" },
        f.target,
        f.note
            .as_ref()
            .map(|n| format!(" ({n})"))
            .unwrap_or_default()
    )
}

/// A value with `digits` significant decimals, or "∞".
pub fn show(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else if x > 0.0 {
        "∞".into()
    } else {
        "−∞".into()
    }
}

/// The local search's first move on each δ_i, as a fraction of its range…
const SEARCH_FIRST_STEP: f64 = 0.25;
/// …halved where no move raises the value, until below this.
const SEARCH_LAST_STEP: f64 = 1.0 / 16.0;
/// The search starts from this many of the worst samples…
pub const SEARCH_STARTS: usize = 2;
/// …and evaluates at most this many plants from each.
const SEARCH_MAX_EVALUATIONS: usize = 128;

/// Checks `spec` (the `index`-th of the file) for the design of `on`: `figures` gives its
/// figures at a δ (relative variations, parameter order).
pub fn check(
    spec: &RequirementSpec,
    index: usize,
    on: &Certification<'_>,
    figures: &(dyn Fn(&[f64]) -> Result<Figures, SynthesisError> + Sync),
) -> Result<TargetCheck, SynthesisError> {
    let start = Instant::now();
    let ranges = on.exact.ranges();
    let at = |delta: Vec<f64>| -> Result<AtDelta, SynthesisError> {
        let f = figures(&delta)?;
        Ok(AtDelta {
            normalized: normalized(&f),
            delta,
            figures: f,
        })
    };
    let nominal = at(vec![0.0; ranges.len()])?;
    let (sampled, searched) = match spec.over {
        Over::Nominal => (None, None),
        Over::Box => {
            let deltas = box_samples(on);
            let all = deltas
                .into_par_iter()
                .map(at)
                .collect::<Result<Vec<_>, _>>()?;
            let mut order: Vec<usize> = (0..all.len()).collect();
            // worst first; equal values in sample order
            order.sort_by(|&a, &b| all[b].normalized.total_cmp(&all[a].normalized));
            let missed = all.iter().filter(|a| a.normalized > 1.0).count();
            let searched = search(&all, &order, &ranges, &at)?;
            let sampled = order.first().map(|&i| SampledWorst {
                count: all.len(),
                worst: all[i].clone(),
                missed,
            });
            (sampled, searched)
        }
    };
    let mut out = TargetCheck {
        spec: spec.clone(),
        index,
        nominal,
        sampled,
        searched,
        certified: None,
        normalized: 0.0,
        met: false,
        time_s: 0.0,
        curves: None,
    };
    out.normalized = out.worst().normalized;
    out.met = out.normalized <= 1.0;
    out.time_s = start.elapsed().as_secs_f64();
    Ok(out)
}

/// The δ of the certificate's sampled exact plants ([`STREAM_SAMPLES`], the certificate's
/// count and seed) drawn on the full box of stated ranges.
pub fn box_samples(on: &Certification<'_>) -> Vec<Vec<f64>> {
    let s = &on.settings.exact;
    uniform_in_box(&on.exact.ranges(), 1.0, s.samples, s.seed, STREAM_SAMPLES)
}

/// Compass search in the box, from each of the [`SEARCH_STARTS`] worst samples whose value
/// is finite, for a larger normalized value: moves of ± step · range_i on one δ_i at a
/// time (clipped to the box), all tried at once, the best taken; the step halves when
/// none raises the value.
fn search(
    all: &[AtDelta],
    order: &[usize],
    ranges: &[f64],
    at: &(dyn Fn(Vec<f64>) -> Result<AtDelta, SynthesisError> + Sync),
) -> Result<Option<SearchedWorst>, SynthesisError> {
    let starts: Vec<&AtDelta> = order
        .iter()
        .map(|&i| &all[i])
        .filter(|a| a.normalized.is_finite())
        .take(SEARCH_STARTS)
        .collect();
    if starts.is_empty() {
        return Ok(None);
    }
    let mut evaluations = 0;
    let mut best: Option<AtDelta> = None;
    for s in &starts {
        let mut here = (*s).clone();
        let mut step = SEARCH_FIRST_STEP;
        let mut used = 0;
        while step >= SEARCH_LAST_STEP && used < SEARCH_MAX_EVALUATIONS {
            let moves: Vec<Vec<f64>> = (0..ranges.len())
                .flat_map(|i| [-1.0, 1.0].map(move |sign| (i, sign)))
                .filter_map(|(i, sign)| {
                    let mut d = here.delta.clone();
                    d[i] = (d[i] + sign * step * ranges[i]).clamp(-ranges[i], ranges[i]);
                    (d[i] != here.delta[i]).then_some(d)
                })
                .collect();
            used += moves.len();
            let tried = moves
                .into_par_iter()
                .map(at)
                .collect::<Result<Vec<_>, _>>()?;
            match tried
                .into_iter()
                .max_by(|a, b| a.normalized.total_cmp(&b.normalized))
            {
                Some(t) if t.normalized > here.normalized => here = t,
                _ => step *= 0.5,
            }
            if !here.normalized.is_finite() {
                break;
            }
        }
        evaluations += used;
        if best.as_ref().is_none_or(|b| here.normalized > b.normalized) {
            best = Some(here);
        }
    }
    Ok(best.map(|worst| SearchedWorst {
        starts: starts.len(),
        evaluations,
        worst,
    }))
}
