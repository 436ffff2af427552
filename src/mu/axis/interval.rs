//! The interval test: fixed scalings (D, G) that prove β at a centre ω_c prove it on the
//! whole interval between the nearest crossings on either side (0 and ∞ included as ends).
//! Φ(ω) is continuous in ω and Hermitian, so its eigenvalues can change sign only where
//! det Φ(ω) = 0; between two consecutive crossings Φ keeps the inertia it has at ω_c.
//!
//! The interval returned is the proved one: the negativity at ω_c holds beyond its
//! round-off bound, and each end lies a crossing's radius before the crossing's computed
//! frequency ([`super::rounding`]).

use super::hamiltonian::{crossings, Crossing};
use super::system::{PointCheck, ScaledLoop};
use super::AxisError;

/// Where the scalings are checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Centre {
    Finite(f64),
    /// ω = ∞, where M = D_M.
    Infinity,
}

/// A proved interval of [0, ∞].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end, rad/s (0 includes ω = 0).
    pub lo_rad_s: f64,
    /// Upper end, rad/s; None for ∞ (ω = ∞ included).
    pub hi_rad_s: Option<f64>,
    /// An end is set by a clustered crossing (see [`Crossing::clustered`]).
    pub ill_conditioned_end: bool,
}

impl Interval {
    pub fn contains(&self, omega_rad_s: f64) -> bool {
        omega_rad_s >= self.lo_rad_s && self.hi_rad_s.is_none_or(|h| omega_rad_s <= h)
    }
}

/// What the test found.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    Proved(Interval),
    /// The scalings do not prove β at the centre beyond round-off.
    NotNegative,
    /// A crossing's radius reaches the centre (β is met there to within round-off).
    CentreOnCrossing,
    /// R = Φ(∞) is singular to working precision: no Hamiltonian at this β.
    Untestable,
}

/// The test of one (scalings, β, centre).
#[derive(Debug, Clone, PartialEq)]
pub struct IntervalTest {
    pub verdict: Verdict,
    /// The check at the centre.
    pub centre: PointCheck,
    /// The crossing candidates found (empty unless the Hamiltonian was formed).
    pub crossings: Vec<Crossing>,
}

/// The interval around `centre` on which the scalings of `lp` prove β.
pub fn interval_around(
    lp: &ScaledLoop<'_>,
    beta: f64,
    centre: Centre,
) -> Result<IntervalTest, AxisError> {
    let omega_c = match centre {
        Centre::Finite(w) if w.is_finite() && w >= 0.0 => Some(w),
        Centre::Finite(w) => {
            return Err(AxisError::Settings {
                field: "centre",
                reason: format!("a centre must be a finite frequency ≥ 0, got {w}"),
            })
        }
        Centre::Infinity => None,
    };
    let point = lp.point(omega_c)?;
    let test = |verdict, crossings| IntervalTest {
        verdict,
        centre: point.clone(),
        crossings,
    };
    if !point.proves(beta)? {
        return Ok(test(Verdict::NotNegative, Vec::new()));
    }
    let Some(set) = crossings(lp, beta)? else {
        return Ok(test(Verdict::Untestable, Vec::new()));
    };
    let verdict = carve(&set.crossings, omega_c);
    Ok(test(verdict, set.crossings))
}

/// The interval around ω_c (None: ∞) free of every crossing's disc, clipped to [0, ∞].
fn carve(crossings: &[Crossing], omega_c: Option<f64>) -> Verdict {
    let mut lo = (0.0, false);
    let mut hi: Option<(f64, bool)> = None;
    for c in crossings {
        let (below, above) = (
            c.omega_rad_s - c.radius_rad_s,
            c.omega_rad_s + c.radius_rad_s,
        );
        if above < 0.0 {
            continue;
        }
        match omega_c {
            Some(w) if below <= w && w <= above => return Verdict::CentreOnCrossing,
            Some(w) if below > w => {
                if hi.is_none_or(|(h, _)| below < h) {
                    hi = Some((below, c.clustered));
                }
            }
            _ => {
                if above > lo.0 {
                    lo = (above, c.clustered);
                }
            }
        }
    }
    Verdict::Proved(Interval {
        lo_rad_s: lo.0,
        hi_rad_s: hi.map(|h| h.0),
        ill_conditioned_end: lo.1 || hi.is_some_and(|h| h.1),
    })
}
