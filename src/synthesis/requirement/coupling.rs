//! `coupling` requirements: the response y of an output (divided by its scale) to a step
//! of another tracked output's reference by one scale, the other references at 0:
//!
//! - peak: max |y|, at most `peak`;
//! - with `back_within = [band, time_s]`: the last time |y| > band (0 if never; +∞ if
//!   |y| > band at the horizon or |y(∞)| > band), at most time_s.
//!
//! Stated for every structure that tracks the reference; read on the common time grid of
//! [`super::step`], checked on the exact plant ([`super::check::check`]), never certified.

use crate::problem::requirements::{CouplingTargets, RequirementKind, RequirementSpec};
use crate::problem::Problem;
use crate::synthesis::certify::certificate::Certified;
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::requirement::check::{Figure, Figures};
use crate::synthesis::requirement::contract::{Certification, Requirement, Tuned, TuningPoint};
use crate::synthesis::requirement::response::TimeGrid;
use crate::synthesis::requirement::step::{
    certified, coupling_reads, horizon_s, stated_of, time_check, time_tuned,
};
use crate::synthesis::SynthesisError;

/// The name of this requirement kind.
pub const NAME: &str = "coupling";

/// The coupling requirements of the file.
pub struct Couplings {
    specs: Vec<(usize, RequirementSpec, CouplingTargets)>,
    horizon_s: f64,
}

/// Stated for a structure that tracks the reference of some `coupling` requirement.
pub fn stated(
    problem: &Problem,
    structure: &TunableStructure,
) -> Result<Option<Box<dyn Requirement>>, SynthesisError> {
    let specs: Vec<(usize, RequirementSpec, CouplingTargets)> = stated_of(problem)
        .into_iter()
        .filter_map(|(i, s)| match s.kind {
            RequirementKind::Coupling(c) if structure.tracked.contains(&c.reference) => {
                Some((i, s.clone(), c))
            }
            _ => None,
        })
        .collect();
    Ok((!specs.is_empty()).then(|| {
        Box::new(Couplings {
            specs,
            horizon_s: horizon_s(problem),
        }) as Box<dyn Requirement>
    }))
}

/// The largest |y| and the last time |y| > `band` (with |y(∞)| = |final_value|).
pub fn coupling_metrics(t: &[f64], y: &[f64], final_value: f64, band: f64) -> (f64, f64) {
    let [peak, back] = coupling_reads(t, y, final_value, band);
    (peak.value, back.value)
}

/// The figures of a coupling for the targets `c`.
pub fn coupling_figures(c: &CouplingTargets, t: &[f64], y: &[f64], fin: f64, horizon_s: f64) -> Figures {
    let band = c.back_within.map_or(f64::INFINITY, |b| b.0);
    let (peak, back) = coupling_metrics(t, y, fin, band);
    let mut out = vec![Figure::at_most("peak", peak, c.peak)];
    if let Some((band, time_s)) = c.back_within {
        let mut f = Figure::at_most("back_within", back, time_s);
        f = f.with_note(if back.is_finite() {
            format!("last time |y| > {band}")
        } else {
            format!("|y| > {band} at the {horizon_s} s horizon, or its final value is")
        });
        out.push(f);
    }
    out
}

impl Requirement for Couplings {
    fn name(&self) -> &'static str {
        NAME
    }

    fn tuned(&self, at: &TuningPoint<'_>) -> Result<Vec<Tuned>, SynthesisError> {
        let mut out = Vec::new();
        for (index, spec, c) in &self.specs {
            let band = c.back_within.map_or(f64::INFINITY, |b| b.0);
            let targets = [Some(c.peak), c.back_within.map(|b| b.1)];
            let reads = |ts: &[f64], y: &[f64], fin: f64| coupling_reads(ts, y, fin, band).to_vec();
            out.extend(time_tuned(at, spec, *index, c.reference, c.output, &targets, &reads)?);
        }
        Ok(out)
    }

    fn certify(&self, on: &Certification<'_>) -> Result<Certified, SynthesisError> {
        let grid = TimeGrid::new(self.horizon_s);
        let h = grid.horizon_s();
        let mut targets = Vec::new();
        for (index, spec, c) in &self.specs {
            let mut names = vec![("peak", c.peak)];
            names.extend(c.back_within.map(|b| ("back_within", b.1)));
            let drawn = c.back_within.map_or(20.0, |b| 1.5 * b.1);
            let figures = |ts: &[f64], y: &[f64], fin: f64| coupling_figures(c, ts, y, fin, h);
            targets.push(time_check(
                on,
                spec,
                *index,
                c.reference,
                c.output,
                &names,
                &grid,
                drawn,
                &figures,
            )?);
        }
        Ok(certified(NAME, targets))
    }
}
