//! Certification of a designed controller on the FLEXIBLE uncertain plant, never on the
//! design grid alone: each requirement of [`crate::synthesis::requirement`] in turn, on
//! the same controller, LFT and exact plant ([`Certification`]), into one
//! [`Certificate`] with its verdict. The steps, one file each:
//!
//! - [`grid`]: the dense grid (at least ten times the design grid, and ω = 0 where K(0)
//!   is finite), the μ sweep with every high local peak refined between points, and single
//!   frequencies added where the exact plant points;
//! - [`exact_plant`]: the checks on the exact parametric plant G(δ): its closed loop at one
//!   δ, seeded samples in the box, and the smallest destabilizing scale of the ranges;
//! - [`certificate`]: what certification is asked and what it found, requirement by
//!   requirement, and the rules found broken ([`Certificate::verdict`]).

pub mod certificate;
pub mod exact_plant;
pub mod grid;

pub use certificate::{Certificate, CertifySettings};

use crate::synthesis::requirement::{Certification, Requirements};
use crate::synthesis::SynthesisError;

/// Certifies every requirement of `requirements`, in order, on `on`.
pub fn certify(
    on: &Certification<'_>,
    requirements: &Requirements,
) -> Result<Certificate, SynthesisError> {
    let certified = requirements
        .iter()
        .map(|r| r.certify(on))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Certificate::from_certified(certified))
}
