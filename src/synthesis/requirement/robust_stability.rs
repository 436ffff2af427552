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
//! finds no destabilizing scale inside it. Either breach is the linearization error of the
//! first-order LFT showing (on the exact LFT it would be a defect); it is reported, not
//! hidden.

use crate::problem::Problem;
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

/// Robust stability of the uncertainty channels.
pub struct RobustStability;

/// Stated for every structure.
pub fn stated(
    _problem: &Problem,
    _structure: &TunableStructure,
) -> Result<Option<Box<dyn Requirement>>, SynthesisError> {
    Ok(Some(Box::new(RobustStability)))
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
        Ok(Certified {
            check: RequirementCheck {
                name: NAME,
                failures: failures(&found),
            },
            findings: Findings::Stability(Box::new(found)),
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
