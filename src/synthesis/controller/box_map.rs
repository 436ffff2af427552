//! The map from the optimizer's unconstrained variables z to the tuning coordinates x
//! within their bounds: fixed coordinates keep their value, and each free one is the
//! reflection of z into [lower, upper],
//!
//!   x = lower + |z − lower|                        (lower bound only; likewise upper)
//!   x = lower + tri(z − lower), tri folding R onto [0, upper − lower]   (both bounds)
//!
//! which is the identity inside the box and has slope ±1 everywhere. The composite
//! objective gains a kink at a bound, which the nonsmooth optimizer is made for; unlike a
//! smooth squashing map it has no flat spot where a start on a bound would stall.

use crate::synthesis::controller::elements::Coordinate;
use crate::synthesis::optim::bfgs::{minimize, Evaluation, Minimum, NonsmoothBfgsSettings};
use crate::synthesis::SynthesisError;

/// The reflection map of a structure's coordinates.
#[derive(Debug, Clone)]
pub struct BoxMap {
    /// coordinate values, the fixed ones used as they are
    base: Vec<f64>,
    /// (coordinate index, lower, upper) of each free coordinate
    free: Vec<(usize, f64, f64)>,
}

fn reflect(z: f64, lo: f64, hi: f64) -> (f64, f64) {
    match (lo.is_finite(), hi.is_finite()) {
        (false, false) => (z, 1.0),
        (true, false) => {
            if z >= lo {
                (z, 1.0)
            } else {
                (2.0 * lo - z, -1.0)
            }
        }
        (false, true) => {
            if z <= hi {
                (z, 1.0)
            } else {
                (2.0 * hi - z, -1.0)
            }
        }
        (true, true) => {
            let w = hi - lo;
            if w <= 0.0 {
                return (lo, 0.0);
            }
            let t = (z - lo).rem_euclid(2.0 * w);
            if t <= w {
                (lo + t, 1.0)
            } else {
                (lo + 2.0 * w - t, -1.0)
            }
        }
    }
}

impl BoxMap {
    /// The map for `coordinates`, with the fixed ones held at `values`.
    pub fn new(coordinates: &[&Coordinate], values: &[f64]) -> Self {
        let free = coordinates
            .iter()
            .enumerate()
            .filter(|(_, c)| !c.fixed)
            .map(|(i, c)| (i, c.lower, c.upper))
            .collect();
        Self {
            base: values.to_vec(),
            free,
        }
    }
    /// Number of free variables.
    pub fn len(&self) -> usize {
        self.free.len()
    }
    pub fn is_empty(&self) -> bool {
        self.free.is_empty()
    }
    /// z for coordinates x (inside the box: the free entries themselves, clamped).
    pub fn to_z(&self, x: &[f64]) -> Vec<f64> {
        self.free
            .iter()
            .map(|&(i, lo, hi)| x[i].clamp(lo, hi))
            .collect()
    }
    /// x(z) and the slopes dx_i/dz_i of the free coordinates.
    pub fn to_x(&self, z: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let mut x = self.base.clone();
        let slopes = self
            .free
            .iter()
            .zip(z)
            .map(|(&(i, lo, hi), &zi)| {
                let (v, s) = reflect(zi, lo, hi);
                x[i] = v;
                s
            })
            .collect();
        (x, slopes)
    }
    /// ∂f/∂z from ∂f/∂x (all coordinates) and the slopes of [`Self::to_x`].
    pub fn chain(&self, grad_x: &[f64], slopes: &[f64]) -> Vec<f64> {
        self.free
            .iter()
            .zip(slopes)
            .map(|(&(i, _, _), s)| grad_x[i] * s)
            .collect()
    }
    /// The index of each free variable's coordinate.
    pub fn free_coordinates(&self) -> impl Iterator<Item = usize> + '_ {
        self.free.iter().map(|f| f.0)
    }
}

/// Minimizes f(x) over the box from x0 (the start of `map`): BFGS on z with
/// x = x(z). `f` returns the value and ∂f/∂x over ALL coordinates (+∞ outside its
/// domain); its first error ends the search and is returned. Returns x at the minimum
/// found and the optimizer's record (in z).
pub fn minimize_in_box(
    map: &BoxMap,
    x0: &[f64],
    bfgs: &NonsmoothBfgsSettings,
    f: impl Fn(&[f64]) -> Result<(f64, Vec<f64>), SynthesisError>,
) -> Result<(Vec<f64>, Minimum), SynthesisError> {
    let mut failure = None;
    let objective = |z: &[f64]| {
        let (x, slopes) = map.to_x(z);
        match f(&x) {
            Ok((value, g)) => Evaluation {
                value,
                gradient: map.chain(&g, &slopes),
            },
            Err(e) => {
                failure.get_or_insert(e);
                Evaluation {
                    value: f64::INFINITY,
                    gradient: vec![0.0; map.len()],
                }
            }
        }
    };
    let r = minimize(objective, &map.to_z(x0), bfgs)?;
    if let Some(e) = failure {
        return Err(e);
    }
    Ok((map.to_x(&r.x).0, r))
}
