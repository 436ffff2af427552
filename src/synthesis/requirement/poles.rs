//! `poles` requirements: the closed-loop poles s with lo ≤ |s| ≤ hi (`band_rad_s`, default
//! every pole) of the exact plant with the structure's feedback law:
//!
//! - damping ζ = −Re s / |s| (a pole at s = 0 has ζ = 0), the least in the band at least
//!   `min_damping`;
//! - decay rate −Re s, the least in the band at least `min_decay_rad_s`.
//!
//! A band with no pole meets both (the figure is then +∞ with a note). The poles are the
//! eigenvalues of the exact closed loop ([`crate::synthesis::certify::exact_plant`]); an
//! ill-posed loop has no poles and misses every target.

use crate::problem::requirements::{RequirementKind, RequirementSpec};
use crate::problem::Problem;
use crate::synthesis::certify::certificate::Certified;
use crate::synthesis::certify::exact_plant::ExactLoop;
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::requirement::check::{check, Figure, Figures};
use crate::synthesis::requirement::contract::{Certification, Requirement, Tuned, TuningPoint};
use crate::synthesis::requirement::step::{certified, stated_of};
use crate::synthesis::SynthesisError;

/// The name of this requirement kind.
pub const NAME: &str = "poles";

/// A value with the pole [re, im] where it is reached.
pub type AtPole = (f64, [f64; 2]);

/// The least damping and the least decay rate (rad/s) of the poles in a band.
#[derive(Debug, Clone, Copy)]
pub struct BandExtremes {
    pub damping: AtPole,
    pub decay: AtPole,
}

/// The least damping and the least decay rate (rad/s) of the poles [re, im] with
/// lo ≤ |s| ≤ hi, each with the pole where it is reached; None when no pole is in the
/// band.
pub fn band_extremes(poles: &[[f64; 2]], band: [f64; 2]) -> Option<BandExtremes> {
    let inside: Vec<[f64; 2]> = poles
        .iter()
        .copied()
        .filter(|p| {
            let r = p[0].hypot(p[1]);
            r >= band[0] && r <= band[1]
        })
        .collect();
    let damping = |p: &[f64; 2]| {
        let r = p[0].hypot(p[1]);
        if r > 0.0 {
            -p[0] / r
        } else {
            0.0
        }
    };
    let least = |f: &dyn Fn(&[f64; 2]) -> f64| {
        inside
            .iter()
            .map(|p| (f(p), *p))
            .min_by(|a, b| a.0.total_cmp(&b.0))
    };
    Some(BandExtremes {
        damping: least(&damping)?,
        decay: least(&|p| -p[0])?,
    })
}

/// The figures of a poles requirement on one closed loop.
pub fn pole_figures(
    l: &ExactLoop,
    band: [f64; 2],
    min_damping: Option<f64>,
    min_decay: Option<f64>,
) -> Figures {
    let mut out = Vec::new();
    let ill = l.abscissa.is_none() && !l.stable;
    let ex = band_extremes(&l.poles, band);
    let at = |p: [f64; 2]| format!("at {:.4} {} {:.4}j", p[0], if p[1] < 0.0 { '−' } else { '+' }, p[1].abs());
    let mut add = |name: &'static str, target: Option<f64>, pick: &dyn Fn(&BandExtremes) -> AtPole| {
        let Some(t) = target else { return };
        out.push(match (&ex, ill) {
            (_, true) => Figure::at_least(name, f64::NEG_INFINITY, t).with_note("ill-posed closed loop"),
            (None, _) => Figure::at_least(name, f64::INFINITY, t).with_note("no pole in the band"),
            (Some(e), _) => {
                let (v, p) = pick(e);
                Figure::at_least(name, v, t).with_note(at(p))
            }
        });
    };
    add("min_damping", min_damping, &|e| e.damping);
    add("min_decay_rad_s", min_decay, &|e| e.decay);
    out
}

/// The poles requirements of the file.
pub struct Poles {
    specs: Vec<(usize, RequirementSpec)>,
}

/// Stated for every structure.
pub fn stated(
    problem: &Problem,
    _structure: &TunableStructure,
) -> Result<Option<Box<dyn Requirement>>, SynthesisError> {
    let specs: Vec<(usize, RequirementSpec)> = stated_of(problem)
        .into_iter()
        .filter(|(_, s)| matches!(s.kind, RequirementKind::Poles { .. }))
        .map(|(i, s)| (i, s.clone()))
        .collect();
    Ok((!specs.is_empty()).then(|| Box::new(Poles { specs }) as Box<dyn Requirement>))
}

impl Requirement for Poles {
    fn name(&self) -> &'static str {
        NAME
    }

    /// Every pole in the band (one of each conjugate pair) is a figure: damping
    /// ζ = −Re s/|s|, ∂ζ = (−|s|² ∂Re s + Re s (Re s ∂Re s + Im s ∂Im s))/|s|³, and decay
    /// −Re s, from the eigenvector derivatives of the poles.
    fn tuned(&self, at: &TuningPoint<'_>) -> Result<Vec<Tuned>, SynthesisError> {
        let n = at.loops.structure.n_coordinates();
        let mut out = Vec::new();
        for (index, spec) in &self.specs {
            let RequirementKind::Poles {
                band_rad_s: [lo, hi],
                min_damping,
                min_decay_rad_s,
            } = spec.kind
            else {
                unreachable!("filtered by kind")
            };
            for g in at.plants_for(spec.over) {
                let Some(poles) = at.loops.poles_sensitive(g)? else {
                    out.push(Tuned::missing(spec, *index, n));
                    continue;
                };
                for p in poles.iter().filter(|p| p.pole.im >= 0.0) {
                    let (re, im) = (p.pole.re, p.pole.im);
                    let r = re.hypot(im);
                    if r < lo || r > hi {
                        continue;
                    }
                    if let Some(t) = min_damping {
                        let (zeta, dz) = if r > 0.0 {
                            let dz = p
                                .d_re
                                .iter()
                                .zip(&p.d_im)
                                .map(|(dr, di)| (-r * r * dr + re * (re * dr + im * di)) / (r * r * r))
                                .collect();
                            (-re / r, dz)
                        } else {
                            (0.0, vec![0.0; n])
                        };
                        out.push(Tuned::of(spec, *index, zeta, dz, t, false));
                    }
                    if let Some(t) = min_decay_rad_s {
                        let dd = p.d_re.iter().map(|d| -d).collect();
                        out.push(Tuned::of(spec, *index, -re, dd, t, false));
                    }
                }
            }
        }
        Ok(out)
    }

    fn certify(&self, on: &Certification<'_>) -> Result<Certified, SynthesisError> {
        let mut targets = Vec::new();
        for (index, spec) in &self.specs {
            let RequirementKind::Poles {
                band_rad_s,
                min_damping,
                min_decay_rad_s,
            } = spec.kind
            else {
                unreachable!("filtered by kind")
            };
            let figures = |delta: &[f64]| -> Result<Figures, SynthesisError> {
                Ok(pole_figures(
                    &on.exact.at(delta)?,
                    band_rad_s,
                    min_damping,
                    min_decay_rad_s,
                ))
            };
            targets.push(check(spec, *index, on, &figures)?);
        }
        Ok(certified(NAME, targets))
    }
}
