//! Nominal decay (a trial requirement): the nominal exact closed loop's spectral abscissa
//! is below −[`MIN_DECAY_RAD_S`], certified on the exact nominal loop itself.

use crate::problem::Problem;
use crate::synthesis::certify::certificate::{Certified, Failure, Findings, RequirementCheck};
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::requirement::contract::{Certification, Requirement};
use crate::synthesis::SynthesisError;

/// The name of this requirement.
pub const NAME: &str = "nominal_decay";

/// The slowest decay allowed (rad/s).
pub const MIN_DECAY_RAD_S: f64 = 0.05;

/// The nominal loop decays at least at [`MIN_DECAY_RAD_S`].
pub struct NominalDecay;

/// Stated for every structure.
pub fn stated(
    _problem: &Problem,
    _structure: &TunableStructure,
) -> Result<Option<Box<dyn Requirement>>, SynthesisError> {
    Ok(Some(Box::new(NominalDecay)))
}

impl Requirement for NominalDecay {
    fn name(&self) -> &'static str {
        NAME
    }

    fn certify(&self, on: &Certification<'_>) -> Result<Certified, SynthesisError> {
        let mut failures = Vec::new();
        let abscissa = on.nominal.abscissa.unwrap_or(f64::NEG_INFINITY);
        if abscissa >= -MIN_DECAY_RAD_S {
            failures.push(Failure {
                requirement: NAME,
                finding: format!("the nominal exact loop's spectral abscissa is {abscissa:.4} rad/s"),
                consequence: format!("it decays slower than the {MIN_DECAY_RAD_S} rad/s required"),
            });
        }
        Ok(Certified {
            check: RequirementCheck {
                name: NAME,
                failures,
            },
            findings: Findings::CheckOnly,
        })
    }
}
