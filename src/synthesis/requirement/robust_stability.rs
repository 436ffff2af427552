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
use crate::synthesis::requirement::check::{
    AtDelta, CertifiedBound, Figure, SearchedWorst, TargetCheck,
};
use crate::synthesis::requirement::step::stated_of;
use crate::synthesis::certify::certificate::{
    Certified, Failure, Findings, RequirementCheck, StabilityCertificate,
};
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
        found.stability_margin.unwrap_or(f64::INFINITY),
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
    if sampled.unstable > 0 {
        out.push(Failure {
            requirement: NAME,
            finding: format!(
                "{} of {} sampled exact plants inside the certified box (scale {:.3} of the ranges) are unstable",
                sampled.unstable, sampled.count, sampled.box_scale
            ),
            consequence: LINEARIZATION_BROKE.into(),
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
    let margin = (peak.upper > 0.0).then(|| 1.0 / peak.upper);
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
    Ok(StabilityCertificate {
        lft: model.lft_kind,
        mu_peak_upper: peak.upper,
        mu_peak_lower: peak.lower,
        omega_peak: sweep.peak.omega_rad_s,
        stability_margin: margin,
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
