//! Robust stability (seed Eq. (2b)): the loop stays stable for every δ in the box. μ of
//! Q = N·R on the uncertainty channels (R = diag(range_i I_{k_i})) below 1/s at every
//! frequency proves it on B(s) for the model's LFT, so the margin 1/μ_peak_upper is the
//! fraction of the stated ranges guaranteed: on the exact LFT (`[analysis] lft = "exact"`,
//! the default) for the parametric plant itself, on the first-order one for its
//! linearization. Stated for every structure; its channels are the design model's own.
//!
//! Certified, never on the design grid alone:
//!
//! - mixed (D–G) upper and lower bounds on the dense grid, every local peak within
//!   [`crate::mu::LOCAL_PEAK_SHARE`] of the highest refined between points
//!   ([`crate::synthesis::certify::grid`]), and at the frequency where the exact plant's
//!   destabilizing pole crosses the imaginary axis (on the exact LFT μ there is at least
//!   1/scale, so the margin cannot exceed the exact plant's destabilizing scale);
//! - the lower bound's destabilizing Δ̃ as parameter values δ_i = range_i Δ̃_i, and the
//!   EXACT plant's closed loop there;
//! - closed-loop poles of seeded sampled EXACT plants inside the margin box, and the
//!   smallest scale of the ranges at which the exact plant loses stability (along the
//!   lower bound's δ, the vertices and random directions;
//!   [`crate::synthesis::certify::exact_plant`]).
//!
//! Its rules: no sampled exact plant inside the certified box is unstable, and the search
//! finds no destabilizing scale inside it; with a stated `robust_stability` requirement
//! (`[[design.requirements]]`), also the margin it asks, certified by μ. Either breach is the linearization error of the
//! first-order LFT showing (on the exact LFT it would be a defect); it is reported, not
//! hidden.

use crate::problem::requirements::{RequirementKind, RequirementSpec};
use crate::problem::Problem;
use crate::mu::axis::{axis_certificate, AxisCertificate, AxisSettings, AxisSystem};
use crate::mu::{MuSettings, SweepResult};
use crate::problem::CertifyOn;
use crate::synthesis::requirement::check::{
    AtDelta, CertifiedBound, Figure, SearchedWorst, TargetCheck,
};
use crate::synthesis::requirement::step::stated_of;
use crate::synthesis::certify::certificate::{
    Certified, Failure, Findings, RequirementCheck, SampledContradiction, StabilityCertificate,
};
use crate::synthesis::plant::q::mu_sweep;
use crate::synthesis::certify::exact_plant::INSIDE_BOX;
use crate::synthesis::certify::grid::{add_frequency, refined_sweep};
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::requirement::contract::{Certification, Objective, Requirement};
use crate::synthesis::SynthesisError;

/// The name of this requirement.
pub const NAME: &str = "robust_stability";

/// Lower and upper bounds are computed by different methods, each to its own tolerance:
/// the lower bound counts as at most the upper where it exceeds it by less than this,
/// relative…
pub const BOUND_ORDER_RELATIVE: f64 = 1e-6;
/// …plus this, absolute (where both are at round-off of zero).
pub const BOUND_ORDER_ABSOLUTE: f64 = 1e-12;

/// What an unstable exact plant inside the certified box means.
const LINEARIZATION_BROKE: &str = "the LFT's linearization error (with the exact LFT, a defect); the μ margin does not hold for the exact plant";

/// What an unstable exact plant inside a box certified on the grid only means.
const GRID_OR_LINEARIZATION: &str = "a μ peak between the grid's frequencies, or the LFT's linearization error; no margin holds (`[analysis] certify = \"axis\"` covers every frequency)";

/// Robust stability of the uncertainty channels, with the margin the file's
/// `robust_stability` requirement asks (index in the file, the requirement, its margin).
pub struct RobustStability {
    target: Option<(usize, RequirementSpec, f64)>,
}

/// Stated for every structure.
pub fn stated(
    problem: &Problem,
    _structure: &TunableStructure,
) -> Result<Option<Box<dyn Requirement>>, SynthesisError> {
    let target = stated_of(problem)
        .into_iter()
        .find_map(|(i, s)| match s.kind {
            RequirementKind::RobustStability { margin } => Some((i, s.clone(), margin)),
            _ => None,
        });
    Ok(Some(Box::new(RobustStability { target })))
}

/// The stated robust-stability requirement's row: certified by the μ margin (met when it
/// is at least `margin`), beside the smallest destabilizing scale of the exact plant the
/// search found (a figure the margin can never exceed on the exact LFT).
fn target_check(
    index: usize,
    spec: &RequirementSpec,
    margin: f64,
    found: &StabilityCertificate,
    ranges: &[f64],
) -> TargetCheck {
    let certified = Figure::at_least(
        "margin",
        // no margin: μ's bound is 0 (every box), or a sampled exact plant contradicts it
        // (none holds)
        match (found.stability_margin, &found.contradiction) {
            (Some(m), _) => m,
            (None, Some(_)) => 0.0,
            (None, None) => f64::INFINITY,
        },
        margin,
    );
    let smallest = found.destabilizing.smallest.as_ref();
    let scale = smallest.and_then(|d| d.scale).unwrap_or(f64::INFINITY);
    let mut exact = Figure::at_least("exact_destabilizing_scale", scale, margin);
    if !scale.is_finite() {
        exact = exact.with_note(format!(
            "stable on every direction searched up to {}",
            smallest.map_or(0.0, |d| d.s_max)
        ));
    }
    let delta = match smallest {
        Some(d) if scale.is_finite() => d
            .direction
            .iter()
            .zip(ranges)
            .map(|(&di, &r)| di * scale * r)
            .collect::<Vec<f64>>(),
        _ => vec![0.0; ranges.len()],
    };
    let ranges_delta = delta;
    let lft = match found.lft {
        Some(l) => format!("the μ upper bound on the {} LFT", l.as_str()),
        None => "the μ upper bound on the rigid model's LFT".into(),
    };
    let normalized = certified.normalized;
    TargetCheck {
        spec: spec.clone(),
        index,
        nominal: AtDelta {
            delta: vec![0.0; ranges_delta.len()],
            figures: Vec::new(),
            normalized: 0.0,
        },
        sampled: None,
        searched: Some(SearchedWorst {
            starts: found.destabilizing.directions_searched,
            evaluations: found.destabilizing.evaluations,
            worst: AtDelta {
                normalized: exact.normalized,
                delta: ranges_delta,
                figures: vec![exact],
            },
        }),
        certified: Some(CertifiedBound {
            figure: certified,
            by: lft,
            covers: Vec::new(),
        }),
        normalized,
        met: normalized <= 1.0,
        time_s: 0.0,
        curves: None,
    }
}

impl Requirement for RobustStability {
    fn name(&self) -> &'static str {
        NAME
    }

    fn objective(&self) -> Option<Objective> {
        Some(Objective::RobustStability)
    }

    fn certify(&self, on: &Certification<'_>) -> Result<Certified, SynthesisError> {
        let found = certify_stability(on)?;
        let mut failures = failures(&found);
        let targets: Vec<TargetCheck> = self
            .target
            .iter()
            .map(|(i, spec, margin)| target_check(*i, spec, *margin, &found, &on.exact.ranges()))
            .collect();
        failures.extend(targets.iter().filter_map(|t| t.failure(NAME)));
        Ok(Certified {
            check: RequirementCheck {
                name: NAME,
                failures,
            },
            findings: Findings::Stability(Box::new(found)),
            targets,
        })
    }
}

/// The rules of robust stability that `found` breaks.
fn failures(found: &StabilityCertificate) -> Vec<Failure> {
    let mut out = Vec::new();
    let sampled = &found.sampled;
    if let Some(x) = &found.contradiction {
        out.push(Failure {
            requirement: NAME,
            finding: format!(
                "{} of {} sampled exact plants inside the certified box (scale {:.3} of the ranges) are unstable; the first, δ = ({}), loses stability at scale {:.4} along its direction, its pole crossing the axis at {:.4} rad/s, where μ lies in [{:.4}, {:.4}] against the claimed {:.4}",
                sampled.unstable,
                sampled.count,
                sampled.box_scale,
                x.delta.iter().map(|d| format!("{d:.4}")).collect::<Vec<_>>().join(", "),
                x.crossing_scale,
                x.crossing_omega_rad_s,
                x.mu_lower_at_crossing,
                x.mu_upper_at_crossing,
                x.claimed_upper,
            ),
            consequence: match found.certified_on {
                CertifyOn::Grid => GRID_OR_LINEARIZATION.into(),
                CertifyOn::Axis => LINEARIZATION_BROKE.into(),
            },
        });
    }
    if let Some(scale) = found.exact_unstable_inside() {
        out.push(Failure {
            requirement: NAME,
            finding: format!(
                "the exact plant is unstable at {:.4} of the ranges, inside the certified box (scale {:.3})",
                scale, sampled.box_scale
            ),
            consequence: LINEARIZATION_BROKE.into(),
        });
    }
    out
}

/// μ of the uncertainty channels on the dense grid and the exact plant's checks.
fn certify_stability(on: &Certification<'_>) -> Result<StabilityCertificate, SynthesisError> {
    let (model, structure, x) = (on.model, on.structure, on.x);
    let mut sweep = refined_sweep(model, structure, x, &on.grid)?;
    let params = on.problem.plant.parameters();
    let direction = sweep
        .peak
        .bounds
        .perturbation
        .as_ref()
        .map(|p| model.perturbation_delta(params.len(), p).0);
    let destabilizing = on
        .exact
        .destabilizing_scale(direction.as_deref(), &on.settings.exact)?;
    // where the exact plant's pole crosses the axis, μ on the exact LFT is at least
    // 1/scale: that frequency joins the sweep, so that the margin never claims a box
    // in which the search has already found an unstable exact plant (a kink between
    // grid points, or a peak the grid did not resolve)
    if let Some(w) = destabilizing.crossing_omega_rad_s {
        if w > 0.0 || on.grid.first() == Some(&0.0) {
            add_frequency(&mut sweep, model, structure, x, w)?;
        }
    }
    let peak = &sweep.peak.bounds;
    // over the whole axis from the grid's scalings: the margin is then 1/upper of the
    // cover, with no frequency left unchecked
    let axis = match on.settings.over {
        CertifyOn::Axis => Some(axis_cover(on, &sweep)),
        CertifyOn::Grid => None,
    };
    let (axis_certificate, axis_unavailable) = match axis {
        Some(Ok(c)) => (Some(c), None),
        Some(Err(why)) => (None, Some(why)),
        None => (None, None),
    };
    let upper = axis_certificate.as_ref().map_or(peak.upper, |c| c.upper);
    let margin = (upper > 0.0).then(|| 1.0 / upper);
    let mu_upper: Vec<f64> = sweep.bounds.iter().map(|b| b.upper).collect();
    let mu_lower: Vec<f64> = sweep.bounds.iter().map(|b| b.lower).collect();
    let lower_below_upper = sweep
        .bounds
        .iter()
        .chain(std::iter::once(peak))
        .all(|b| b.lower <= b.upper * (1.0 + BOUND_ORDER_RELATIVE) + BOUND_ORDER_ABSOLUTE);

    // the lower bound's Δ̃ (σ̄ = 1/lower) as δ_i = range_i Δ̃_i: on the model's LFT it
    // puts a closed-loop pole at jω_peak
    let delta = match &peak.perturbation {
        Some(p) => model.perturbation_delta(params.len(), p).1,
        None => vec![0.0; params.len()],
    };
    let worst_exact = match peak.perturbation {
        Some(_) => Some(on.exact.at(&delta)?),
        None => None,
    };
    let box_scale = margin.unwrap_or(1.0).min(1.0) * (1.0 - INSIDE_BOX);
    let sampled = on.exact.sample(box_scale, &on.settings.exact)?;
    let contradiction = match sampled.unstable_deltas.first() {
        Some(d) => Some(contradiction(on, upper, d)?),
        None => None,
    };
    Ok(StabilityCertificate {
        lft: model.lft_kind,
        mu_peak_upper: peak.upper,
        mu_peak_lower: peak.lower,
        omega_peak: sweep.peak.omega_rad_s,
        stability_margin: margin.filter(|_| contradiction.is_none()),
        certified_on: if axis_certificate.is_some() {
            CertifyOn::Axis
        } else {
            CertifyOn::Grid
        },
        axis_certificate,
        axis_unavailable,
        contradiction,
        lower_below_upper,
        certified_on_grid: sweep.omega_rad_s.len(),
        omega_rad_s: sweep.omega_rad_s.clone(),
        mu_upper,
        mu_lower,
        nominal: on.nominal.clone(),
        worst_delta: params
            .iter()
            .zip(&delta)
            .map(|(p, &d)| (p.name.clone(), d))
            .collect(),
        worst_exact,
        sampled,
        destabilizing,
    })
}

/// The cover of [0, ∞] for Q(s) = N(s, x)·R, started from `sweep`'s scalings; why not,
/// when it cannot be given (a model without a state space of Q, an unstable loop, a cover
/// that stopped short).
fn axis_cover(on: &Certification<'_>, sweep: &SweepResult) -> Result<AxisCertificate, String> {
    let q = on
        .model
        .q_state_space(on.structure, on.x)
        .map_err(|e| format!("Q(s) has no state space: {e}"))?
        .ok_or("the model has no LFT state space (the rigid model or performance channels)")?;
    AxisSystem::new(&q, &on.model.blocks)
        .and_then(|system| axis_certificate(&system, sweep, &AxisSettings::default()))
        .map_err(|e| e.to_string())
}

/// Bisection steps on the scale of an unstable sample's δ (the bracket narrows to 2⁻⁴⁰ of
/// it).
const CROSSING_BISECTIONS: usize = 40;

/// What an unstable sample `delta` inside the certified box shows: where along t·δ the
/// exact loop loses stability, the frequency its pole crosses the axis at, and μ of Q
/// there.
fn contradiction(
    on: &Certification<'_>,
    claimed_upper: f64,
    delta: &[f64],
) -> Result<SampledContradiction, SynthesisError> {
    let at = |t: f64| delta.iter().map(|d| t * d).collect::<Vec<f64>>();
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..CROSSING_BISECTIONS {
        let mid = 0.5 * (lo + hi);
        if on.exact.at(&at(mid))?.stable {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // poles are listed rightmost first
    let crossing_omega_rad_s = on
        .exact
        .at(&at(hi))?
        .poles
        .first()
        .map_or(0.0, |p| p[1].abs());
    let scale = delta
        .iter()
        .zip(on.problem.plant.parameters())
        .map(|(d, p)| d.abs() / p.range)
        .fold(0.0, f64::max);
    let point = mu_sweep(
        on.model,
        on.structure,
        on.x,
        &[crossing_omega_rad_s],
        &MuSettings::default(),
        None,
    )?;
    Ok(SampledContradiction {
        claimed_upper,
        delta: delta.to_vec(),
        crossing_scale: hi * scale,
        crossing_omega_rad_s,
        mu_lower_at_crossing: point.bounds[0].lower,
        mu_upper_at_crossing: point.bounds[0].upper,
    })
}
