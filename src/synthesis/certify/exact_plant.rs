//! Certification checks on the EXACT parametric plant G(δ), not on an LFT of it.
//!
//! Notation of the seed: each uncertain parameter is p_i = p̄_i (1 + δ_i), δ_i its
//! relative variation, and the stated uncertainty box is {|δ_i| ≤ range_i}. The box
//! scaled by s is
//!
//!   B(s) = {δ : |δ_i| ≤ s · range_i for every i},
//!
//! so B(1) is the stated box. A μ upper bound μ_peak computed on an LFT of the plant proves
//! robust stability of that LFT's model on B(s) for every s < 1/μ_peak. On the exact LFT
//! ([`crate::uncertainty::exact_lft`], `[analysis] lft = "exact"`, the default) that model
//! is the parametric plant itself, and an unstable exact plant inside B(s) is a defect. On
//! the first-order LFT G(δ) ≈ Ḡ + Σ_i δ_i ∂G/∂δ_i (seed Eq. (6)) it is the linearization:
//! the exact plant ([`ParametricPlant::at`]) differs from it at second order and beyond
//! (products such as f·c_1 or f·(t_1 + t_2)/2, ω² in the elastic stiffness), and the
//! certificate does not carry over by itself. Either way, these checks measure what the
//! certificate means for the exact plant, with the feedback law of a [`TunableStructure`]
//! at coordinates x closed around G_s(δ) = S_out⁻¹ G(δ) S_in (the scaled signals the
//! controller realization is written in):
//!
//! - [`closed_loop_at`]: the exact closed loop at one δ, its poles and spectral abscissa.
//!   A loop that is ill posed at δ (I − D_k D(δ) singular) counts as NOT stable: the
//!   interconnection has no proper closed loop there, and on either side a closed-loop
//!   pole passes through infinity.
//! - [`sample_exact`]: uniform random δ in B(s) ([`uniform_in_box`]). Samples can only
//!   refute a claim (one unstable δ in B(s) with s < 1/μ_peak shows the linearization
//!   error, or the defect, that broke the certificate); all stable is evidence, not proof.
//! - [`destabilizing_scale`]: along a direction d (|d_i| ≤ 1, max |d_i| = 1, δ_i =
//!   s · d_i · range_i), the smallest s at which the exact closed loop is not stable.
//!   Every value found is an upper bound on the exact robust-stability margin
//!   s_exact = inf{s : some δ ∈ B(s) destabilizes}, to compare with 1/μ_peak: a found
//!   s < 1/μ_peak is a point the certificate claims but the exact plant does not keep.
//!   The directions are the μ lower bound's destabilizing direction (where the LINEAR
//!   model loses stability, so the exact plant's scale there shows the linearization
//!   error directly), the 2^N vertices of the box (where an instability of a multi-affine
//!   dependence is most often first reached, though the stable set need not be convex,
//!   hence also) random directions; then a local search moves the best of these
//!   directions while its scale drops.
//!
//! Search along one direction: the nominal loop (s = 0) is checked first (if it is not
//! stable, the scale is 0). Then s is scanned on `scan_points` UNIFORMLY spaced values
//! s_max·j/scan_points, j = 1…scan_points, and the first unstable value is bisected
//! against the stable one before it to the relative tolerance. Uniform rather than
//! geometric spacing: the first-order model already certifies the loop near s = 0 (the
//! exact plant agrees with it to O(s²) there), so the resolution is needed around the
//! stated box and 1/μ_peak, s of order 1, where a geometric grid would be coarser. The
//! spacing is s_max/scan_points (4/24 ≈ 0.17 of the stated ranges with the defaults): an
//! instability confined to an interval of s thinner than that, between two scan points
//! that are both stable, can be stepped over, and the reported scale is then that of a
//! later loss of stability or none. s_max is `scale_max`, further capped per direction so
//! that every multiplier 1 + δ_i stays ≥ 0.05 (a parameter at or past zero, a pressure or
//! a control power with its sign reversed, is outside what the model describes).
//!
//! Every function draws all random numbers from seeded ChaCha8 streams before it
//! evaluates anything and evaluates in parallel into ordered slots, so its result does not
//! depend on the number of threads.

#![allow(non_snake_case)]

use crate::linalg::{c64, eigenvalues_real};
use crate::model::{ModelError, ParametricPlant, StateSpace};
use crate::synthesis::controller::structure::{ControllerRealization, TunableStructure};
use crate::synthesis::plant::poles::closed_loop_matrix;
use crate::synthesis::SynthesisError;
use crate::uncertainty::SignalScaling;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

/// The multipliers 1 + δ_i are kept at or above this along a search direction.
pub const MIN_MULTIPLIER: f64 = 0.05;

/// Above this many vertices (2^N), that many random vertices are searched instead.
pub const MAX_VERTICES: usize = 4096;

/// Bisection steps on one direction at most: the tolerance ends it long before (about a
/// dozen steps shrink the default scan spacing to the default tolerance); the cap only
/// guards against a tolerance too small for f64 to resolve.
const MAX_BISECTIONS: usize = 200;

/// The local search's first step on each d_i (a quarter of the cube's half-width)…
const REFINE_FIRST_STEP: f64 = 0.25;
/// …halved where no move is taken; the search ends below this (seven halvings)…
const REFINE_LAST_STEP: f64 = 1.0 / 512.0;
/// …and a move is tried only where the loop is already unstable at s(1 − this·tolerance):
/// below the current scale by more than its bisection bracket, so that a move never wins
/// on the bracket's width alone.
const REFINE_BELOW_TOLERANCES: f64 = 2.0;

/// A μ margin certifies the OPEN box s < 1/μ_peak: a box read from a margin is shrunk by
/// this relative amount before it is sampled, to lie strictly inside.
pub const INSIDE_BOX: f64 = 1e-6;

/// At most this many unstable samples are listed in [`SampledPlants::unstable_deltas`].
pub const LISTED_UNSTABLE: usize = 10;

// Separate ChaCha8 streams, so that changing how many samples are drawn does not change
// the random directions (and the reverse).
/// The ChaCha8 stream of the certificate's sampled exact plants (and of the step-response
/// figure's, which draws its few from the start of the same stream).
pub const STREAM_SAMPLES: u64 = 0;
const STREAM_DIRECTIONS: u64 = 1;
const STREAM_VERTICES: u64 = 2;

/// Settings of [`sample_exact`] and [`destabilizing_scale`].
#[derive(Debug, Clone, Serialize)]
pub struct ExactSettings {
    /// uniform random δ drawn in the box scaled by `box_scale` (default 1000)
    pub samples: usize,
    /// random directions of the destabilizing-scale search (default 200)
    pub random_directions: usize,
    /// seed of the ChaCha8 streams (default 0)
    pub seed: u64,
    /// largest scale s of the ranges searched (default 4), further capped per direction
    /// so that every 1 + δ_i ≥ [`MIN_MULTIPLIER`]
    pub scale_max: f64,
    /// scale values scanned along a direction before bisection (default 24, uniform)
    pub scan_points: usize,
    /// relative tolerance of the bisection on s (default 1e-4)
    pub bisection_tolerance: f64,
    /// rounds of the local search that shrinks the smallest scale found by moving its
    /// direction (default 200; 0: no local search)
    pub refine_rounds: usize,
}

impl ExactSettings {
    /// Every setting in its valid range: `scale_max` finite and > 0, `bisection_tolerance`
    /// in (0, 1), `scan_points` ≥ 1.
    pub fn validate(&self) -> Result<(), SynthesisError> {
        let bad =
            |setting, value: f64, valid| Err(SynthesisError::bad_setting(setting, value, valid));
        if !(self.scale_max.is_finite() && self.scale_max > 0.0) {
            return bad(
                "exact.scale_max",
                self.scale_max,
                "a finite scale of the ranges > 0",
            );
        }
        let tol = self.bisection_tolerance;
        if !(tol.is_finite() && tol > 0.0 && tol < 1.0) {
            return bad(
                "exact.bisection_tolerance",
                tol,
                "a relative tolerance in (0, 1)",
            );
        }
        if self.scan_points == 0 {
            return bad("exact.scan_points", 0.0, "at least 1");
        }
        Ok(())
    }
}

impl Default for ExactSettings {
    fn default() -> Self {
        Self {
            samples: 1000,
            random_directions: 200,
            seed: 0,
            scale_max: 4.0,
            scan_points: 24,
            bisection_tolerance: 1e-4,
            refine_rounds: 200,
        }
    }
}

/// The exact closed loop at one δ.
#[derive(Debug, Clone, Serialize)]
pub struct ExactLoop {
    pub delta: Vec<f64>,
    /// max Re λ of the closed loop; None if the loop is ill posed (or has no states)
    pub abscissa: Option<f64>,
    /// abscissa < 0 (false if ill posed)
    pub stable: bool,
    /// closed-loop poles [re, im], rightmost first; empty if ill posed
    pub poles: Vec<[f64; 2]>,
}

/// Monte Carlo over the scaled box.
#[derive(Debug, Clone, Serialize)]
pub struct SampledPlants {
    pub count: usize,
    /// s of the box B(s) sampled
    pub box_scale: f64,
    /// samples not stable (ill-posed ones included)
    pub unstable: usize,
    /// samples whose loop is ill posed
    pub ill_posed: usize,
    pub all_stable: bool,
    /// the largest abscissa over the well-posed samples (None if there are none)
    pub worst_abscissa: Option<f64>,
    /// the δ of `worst_abscissa` (empty if there is none)
    pub worst_delta: Vec<f64>,
    /// the first few unstable δ, in sample order (at most [`LISTED_UNSTABLE`])
    pub unstable_deltas: Vec<Vec<f64>>,
    /// every sample's closed-loop poles, for a pole map (count × (n + n_k); empty for an
    /// ill-posed sample)
    pub poles: Vec<Vec<[f64; 2]>>,
}

/// The destabilizing scale along one direction.
#[derive(Debug, Clone, Serialize)]
pub struct DirectionScale {
    /// d_i in [−1, 1] with max |d_i| = 1; δ_i = s · d_i · range_i
    pub direction: Vec<f64>,
    /// smallest s in (0, s_max] found not stable (the unstable end of the bisection
    /// bracket; 0 if the nominal loop is not stable); None if every scanned s was stable
    pub scale: Option<f64>,
    /// the largest s verified stable below `scale` (the stable end of the bracket, s_max
    /// if stable all along; None if the nominal loop is not stable)
    pub stable_scale: Option<f64>,
    /// the end of the search on this direction: `scale_max`, capped so 1 + δ_i ≥ 0.05
    pub s_max: f64,
    /// exact closed loops evaluated on this direction
    pub evaluations: usize,
}

/// The smallest destabilizing scales found.
#[derive(Debug, Clone, Serialize)]
pub struct DestabilizingScale {
    /// along the μ lower bound's destabilizing direction (normalized to max |d_i| = 1),
    /// if one was given
    pub along_lower_bound: Option<DirectionScale>,
    /// the smallest over the vertex directions d ∈ {−1, 1}^N (None if none searched)
    pub vertices: Option<DirectionScale>,
    /// true when 2^N > [`MAX_VERTICES`] and that many random vertices were searched
    /// instead of all
    pub vertices_sampled: bool,
    pub vertices_searched: usize,
    /// vertex directions on which stability was lost within s_max
    pub vertices_destabilizing: usize,
    /// the smallest over the random directions (None if none searched)
    pub random: Option<DirectionScale>,
    /// random directions on which stability was lost within s_max
    pub random_destabilizing: usize,
    /// the local search's result from the smallest of the three (None if none of them
    /// destabilizes, or the search is off)
    pub refined: Option<DirectionScale>,
    /// the smallest of the four (None if nothing was searched)
    pub smallest: Option<DirectionScale>,
    /// |Im λ| (rad/s, scaled time) of the rightmost closed-loop pole at `smallest`'s scale,
    /// the unstable end of its bracket: where the pole that lost stability crosses the
    /// imaginary axis (None if nothing destabilizes, the nominal loop is unstable or the
    /// loop there is ill posed). On the exact LFT, μ at this frequency is at least
    /// 1/scale.
    pub crossing_omega_rad_s: Option<f64>,
    pub directions_searched: usize,
    /// exact closed loops evaluated in all
    pub evaluations: usize,
}

/// The exact plant with the feedback law fixed: the controller realization is computed
/// once, not per δ. Every check of this module, and every requirement certified on the
/// exact plant, evaluates its closed loops through one of these.
pub struct ExactClosedLoop<'a> {
    plant: &'a ParametricPlant,
    scaling: &'a SignalScaling,
    k: ControllerRealization,
}

impl<'a> ExactClosedLoop<'a> {
    /// The exact plant `plant` in the signals of `scaling` (the ones the structure's
    /// realization is written in, [`SignalScaling::scaled`]) closed by the structure's
    /// feedback law at x.
    pub fn new(
        plant: &'a ParametricPlant,
        scaling: &'a SignalScaling,
        structure: &TunableStructure,
        x: &[f64],
    ) -> Result<Self, SynthesisError> {
        let k = structure.feedback_realization(x)?;
        let g = plant.nominal();
        // closed_loop_matrix indexes D_k by the plant's sizes; a mismatch is an input error
        if k.D.nrows() != g.n_inputs() || k.D.ncols() != g.n_outputs() {
            return Err(ModelError::Dimension {
                matrix: "D_k",
                rows: k.D.nrows(),
                cols: k.D.ncols(),
                expected_rows: g.n_inputs(),
                expected_cols: g.n_outputs(),
                why: "the feedback law maps the plant outputs to the plant inputs",
            }
            .into());
        }
        Ok(Self { plant, scaling, k })
    }

    /// The parametric plant whose loop this is.
    pub fn plant(&self) -> &ParametricPlant {
        self.plant
    }

    /// The relative ranges of the plant's parameters, in parameter order.
    pub fn ranges(&self) -> Vec<f64> {
        ranges(self.plant)
    }

    /// G_s(δ) = S_out⁻¹ G(δ) S_in: the exact plant at δ in the controller's signals.
    pub fn plant_at(&self, delta: &[f64]) -> Result<StateSpace, SynthesisError> {
        Ok(self.scaling.apply(&self.plant.at(delta)?)?)
    }

    /// Closed-loop eigenvalues of `g` (the plant at some δ, [`Self::plant_at`]); None if
    /// the loop is ill posed.
    fn eigenvalues_of(&self, g: &StateSpace) -> Result<Option<Vec<c64>>, SynthesisError> {
        match closed_loop_matrix(g, &self.k) {
            Ok(cl) => Ok(Some(eigenvalues_real(cl.A.as_ref())?)),
            Err(SynthesisError::IllPosedLoop) => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// The closed loop at δ.
    pub fn at(&self, delta: &[f64]) -> Result<ExactLoop, SynthesisError> {
        self.loop_of(&self.plant_at(delta)?, delta)
    }

    /// The closed loop of `g`, the plant at `delta` ([`Self::plant_at`]), for a caller
    /// that needs the plant too.
    pub fn loop_of(&self, g: &StateSpace, delta: &[f64]) -> Result<ExactLoop, SynthesisError> {
        let Some(lambda) = self.eigenvalues_of(g)? else {
            return Ok(ExactLoop {
                delta: delta.to_vec(),
                abscissa: None,
                stable: false,
                poles: Vec::new(),
            });
        };
        let mut poles: Vec<[f64; 2]> = lambda.iter().map(|l| [l.re, l.im]).collect();
        poles.sort_by(|a, b| b[0].total_cmp(&a[0]).then(b[1].total_cmp(&a[1])));
        let abscissa = poles.first().map(|p| p[0]);
        Ok(ExactLoop {
            delta: delta.to_vec(),
            abscissa,
            // a loop without states has nothing to go unstable
            stable: abscissa.is_none_or(|a| a < 0.0),
            poles,
        })
    }

    fn stable(&self, delta: &[f64]) -> Result<bool, SynthesisError> {
        Ok(match self.eigenvalues_of(&self.plant_at(delta)?)? {
            None => false,
            Some(l) => l.iter().all(|l| l.re < 0.0),
        })
    }
}

/// Closed loop of the exact plant at δ with the structure's feedback law at x.
///
/// `scaling` must be the one the structure's realization is written in
/// ([`SignalScaling::scaled`]). An ill-posed loop (I − D_k D(δ) singular) is reported
/// with `abscissa: None`, `stable: false`.
pub fn closed_loop_at(
    plant: &ParametricPlant,
    scaling: &SignalScaling,
    structure: &TunableStructure,
    x: &[f64],
    delta: &[f64],
) -> Result<ExactLoop, SynthesisError> {
    ExactClosedLoop::new(plant, scaling, structure, x)?.at(delta)
}

fn bad_setting(name: &str, value: f64) -> SynthesisError {
    ModelError::BadScale {
        kind: "exact-plant setting",
        name: name.to_string(),
        value,
    }
    .into()
}

fn ranges(plant: &ParametricPlant) -> Vec<f64> {
    plant.parameters().iter().map(|p| p.range).collect()
}

/// Evaluates `f` on 0..n in parallel, keeping order and returning the first error in
/// index order (not whichever thread failed first).
fn ordered<T: Send>(
    n: usize,
    f: impl Fn(usize) -> Result<T, SynthesisError> + Sync + Send,
) -> Result<Vec<T>, SynthesisError> {
    let out: Vec<Result<T, SynthesisError>> = (0..n).into_par_iter().map(f).collect();
    out.into_iter().collect()
}

/// `count` δ uniform in B(box_scale) = {|δ_i| ≤ box_scale · range_i}, δ_i = box_scale ·
/// range_i · (2u − 1) with u uniform in [0, 1), drawn in order (sample by sample,
/// parameter by parameter) from the ChaCha8 stream `stream` of `seed`. Every sampling of
/// the box draws here: the exact plants of the certificate, of robust performance and of
/// the step-response figure, each on its own stream.
pub fn uniform_in_box(
    ranges: &[f64],
    box_scale: f64,
    count: usize,
    seed: u64,
    stream: u64,
) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    (0..count)
        .map(|_| {
            ranges
                .iter()
                .map(|&ri| box_scale * ri * (2.0 * rng.gen::<f64>() - 1.0))
                .collect()
        })
        .collect()
}

/// `settings.samples` δ uniform in B(box_scale) = {|δ_i| ≤ box_scale · range_i}, drawn
/// from the seeded RNG before any is evaluated, then evaluated in parallel
/// ([`ExactClosedLoop::sample`]).
pub fn sample_exact(
    plant: &ParametricPlant,
    scaling: &SignalScaling,
    structure: &TunableStructure,
    x: &[f64],
    box_scale: f64,
    settings: &ExactSettings,
) -> Result<SampledPlants, SynthesisError> {
    ExactClosedLoop::new(plant, scaling, structure, x)?.sample(box_scale, settings)
}

impl ExactClosedLoop<'_> {
    /// `settings.samples` δ uniform in B(box_scale) ([`uniform_in_box`], stream
    /// [`STREAM_SAMPLES`]), drawn before any is evaluated, then evaluated in parallel.
    ///
    /// The box is not capped: past box_scale · range_i = 1 a multiplier 1 + δ_i can reach
    /// 0. A `box_scale` that is not finite and > 0 is an input error
    /// ([`ModelError::BadScale`]).
    pub fn sample(
        &self,
        box_scale: f64,
        settings: &ExactSettings,
    ) -> Result<SampledPlants, SynthesisError> {
        if !(box_scale.is_finite() && box_scale > 0.0) {
            return Err(bad_setting("box_scale", box_scale));
        }
        let deltas = uniform_in_box(
            &self.ranges(),
            box_scale,
            settings.samples,
            settings.seed,
            STREAM_SAMPLES,
        );
        let loops = ordered(deltas.len(), |i| self.at(&deltas[i]))?;
        let mut worst: Option<(f64, usize)> = None;
        for (i, l) in loops.iter().enumerate() {
            if let Some(a) = l.abscissa {
                if worst.is_none_or(|(w, _)| a > w) {
                    worst = Some((a, i));
                }
            }
        }
        let unstable: Vec<&ExactLoop> = loops.iter().filter(|l| !l.stable).collect();
        Ok(SampledPlants {
            count: loops.len(),
            box_scale,
            unstable: unstable.len(),
            ill_posed: loops.iter().filter(|l| l.abscissa.is_none()).count(),
            all_stable: unstable.is_empty(),
            worst_abscissa: worst.map(|(a, _)| a),
            worst_delta: worst.map(|(_, i)| deltas[i].clone()).unwrap_or_default(),
            unstable_deltas: unstable
                .iter()
                .take(LISTED_UNSTABLE)
                .map(|l| l.delta.clone())
                .collect(),
            poles: loops.into_iter().map(|l| l.poles).collect(),
        })
    }
}

/// δ_i = s · d_i · range_i: the point at scale s along the direction d.
fn delta_at(direction: &[f64], ranges: &[f64], s: f64) -> Vec<f64> {
    direction
        .iter()
        .zip(ranges)
        .map(|(&d, &r)| s * d * r)
        .collect()
}

/// s_max along d: `scale_max`, and no further than 1 + s·d_i·range_i = MIN_MULTIPLIER.
fn direction_cap(direction: &[f64], ranges: &[f64], scale_max: f64) -> f64 {
    direction
        .iter()
        .zip(ranges)
        .filter(|(&d, &r)| d * r < 0.0)
        .map(|(&d, &r)| (1.0 - MIN_MULTIPLIER) / (d * r).abs())
        .fold(scale_max, f64::min)
}

fn normalized(d: &[f64]) -> Vec<f64> {
    let m = d.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    if m > 0.0 && m.is_finite() {
        d.iter().map(|v| v / m).collect()
    } else {
        d.to_vec()
    }
}

/// Scan then bisection along one direction (see the module documentation).
fn search(
    ev: &ExactClosedLoop,
    ranges: &[f64],
    direction: Vec<f64>,
    nominal_stable: bool,
    settings: &ExactSettings,
) -> Result<DirectionScale, SynthesisError> {
    let s_max = direction_cap(&direction, ranges, settings.scale_max);
    if !nominal_stable {
        return Ok(DirectionScale {
            direction,
            scale: Some(0.0),
            stable_scale: None,
            s_max,
            evaluations: 0,
        });
    }
    let delta = |s: f64| delta_at(&direction, ranges, s);
    let n = settings.scan_points.max(1);
    let mut evaluations = 0;
    let mut lo = 0.0;
    let mut hi = None;
    for j in 1..=n {
        let s = s_max * j as f64 / n as f64;
        evaluations += 1;
        if !ev.stable(&delta(s))? {
            hi = Some(s);
            break;
        }
        lo = s;
    }
    let Some(mut hi) = hi else {
        return Ok(DirectionScale {
            direction,
            scale: None,
            stable_scale: Some(s_max),
            s_max,
            evaluations,
        });
    };
    for _ in 0..MAX_BISECTIONS {
        if hi - lo <= settings.bisection_tolerance * hi {
            break;
        }
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        evaluations += 1;
        if ev.stable(&delta(mid))? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(DirectionScale {
        direction,
        scale: Some(hi),
        stable_scale: Some(lo),
        s_max,
        evaluations,
    })
}

/// Orders by scale (None last), then by the smaller s_max (when nothing destabilizes, the
/// direction searched least far is the weakest statement), then first in search order.
fn smallest_of<'a>(scales: impl IntoIterator<Item = &'a DirectionScale>) -> Option<DirectionScale> {
    let key = |d: &DirectionScale| (d.scale.unwrap_or(f64::INFINITY), d.s_max);
    scales
        .into_iter()
        .fold(None::<&DirectionScale>, |best, d| match best {
            Some(b) => {
                let (kb, kd) = (key(b), key(d));
                if kd.0 < kb.0 || (kd.0 == kb.0 && kd.1 < kb.1) {
                    Some(d)
                } else {
                    Some(b)
                }
            }
            None => Some(d),
        })
        .cloned()
}

/// The smallest scale s of the ranges at which the exact closed loop loses stability,
/// along the given direction (normalized to max |d_i| = 1; typically the μ lower bound's
/// destabilizing direction), along the 2^N vertex directions (4096 random vertices when
/// 2^N exceeds that) and along `settings.random_directions` random directions (each d
/// uniform in [−1, 1]^N, normalized to max |d_i| = 1). The search on each direction is
/// described in the module documentation; directions run in parallel. A `scale_max` or
/// `bisection_tolerance` that is not finite and > 0 is an input error
/// ([`ModelError::BadScale`]), as is a given direction of the wrong length.
pub fn destabilizing_scale(
    plant: &ParametricPlant,
    scaling: &SignalScaling,
    structure: &TunableStructure,
    x: &[f64],
    lower_bound_direction: Option<&[f64]>,
    settings: &ExactSettings,
) -> Result<DestabilizingScale, SynthesisError> {
    ExactClosedLoop::new(plant, scaling, structure, x)?
        .destabilizing_scale(lower_bound_direction, settings)
}

impl ExactClosedLoop<'_> {
    /// [`destabilizing_scale`] of this loop.
    pub fn destabilizing_scale(
        &self,
        lower_bound_direction: Option<&[f64]>,
        settings: &ExactSettings,
    ) -> Result<DestabilizingScale, SynthesisError> {
        if !(settings.scale_max.is_finite() && settings.scale_max > 0.0) {
            return Err(bad_setting("scale_max", settings.scale_max));
        }
        let tol = settings.bisection_tolerance;
        if !(tol.is_finite() && tol > 0.0) {
            return Err(bad_setting("bisection_tolerance", tol));
        }
        let ev = self;
        let r = self.ranges();
        let n = r.len();
        if let Some(d) = lower_bound_direction {
            if d.len() != n {
                return Err(ModelError::NameCount {
                    kind: "direction entry",
                    given: d.len(),
                    expected: n,
                }
                .into());
            }
        }

        // every direction is drawn before any is searched
        let vertex = |bits: u64| -> Vec<f64> {
            (0..n)
                .map(|i| if bits >> i & 1 == 1 { 1.0 } else { -1.0 })
                .collect()
        };
        let all_vertices = n < 63 && (1usize << n) <= MAX_VERTICES;
        let vertices: Vec<Vec<f64>> = if all_vertices {
            (0..1u64 << n).map(vertex).collect()
        } else {
            let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
            rng.set_stream(STREAM_VERTICES);
            (0..MAX_VERTICES)
                .map(|_| {
                    (0..n)
                        .map(|_| if rng.gen::<bool>() { 1.0 } else { -1.0 })
                        .collect()
                })
                .collect()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
        rng.set_stream(STREAM_DIRECTIONS);
        let random: Vec<Vec<f64>> = (0..settings.random_directions)
            .map(|_| {
                let d: Vec<f64> = (0..n).map(|_| 2.0 * rng.gen::<f64>() - 1.0).collect();
                normalized(&d)
            })
            .collect();
        let given: Vec<Vec<f64>> = lower_bound_direction.map(normalized).into_iter().collect();

        // the nominal loop is common to every direction
        let nominal_stable = ev.stable(&vec![0.0; n])?;
        let directions: Vec<&Vec<f64>> = given.iter().chain(&vertices).chain(&random).collect();
        let found = ordered(directions.len(), |i| {
            search(ev, &r, directions[i].clone(), nominal_stable, settings)
        })?;
        let (g, rest) = found.split_at(given.len());
        let (v, rnd) = rest.split_at(vertices.len());
        let along_lower_bound = g.first().cloned();
        let vertices_best = smallest_of(v);
        let random_best = smallest_of(rnd);
        let found_best = smallest_of(
            along_lower_bound
                .iter()
                .chain(&vertices_best)
                .chain(&random_best),
        );
        let refined = match &found_best {
            Some(b) if settings.refine_rounds > 0 && b.scale.is_some_and(|s| s > 0.0) => {
                Some(refine(ev, &r, b, settings)?)
            }
            _ => None,
        };
        let smallest = smallest_of(found_best.iter().chain(&refined));
        let crossing = match &smallest {
            Some(DirectionScale {
                direction,
                scale: Some(s),
                ..
            }) if *s > 0.0 => Some(ev.at(&delta_at(direction, &r, *s))?),
            _ => None,
        };
        let destabilizing = |s: &[DirectionScale]| s.iter().filter(|d| d.scale.is_some()).count();
        Ok(DestabilizingScale {
            along_lower_bound,
            vertices: vertices_best,
            vertices_sampled: !all_vertices,
            vertices_searched: v.len(),
            vertices_destabilizing: destabilizing(v),
            random: random_best,
            random_destabilizing: destabilizing(rnd),
            smallest,
            crossing_omega_rad_s: crossing
                .as_ref()
                .and_then(|l| l.poles.first())
                .map(|p| p[1].abs()),
            directions_searched: found.len(),
            // + 1: the nominal loop
            evaluations: 1
                + found.iter().map(|d| d.evaluations).sum::<usize>()
                + refined.as_ref().map_or(0, |d| d.evaluations)
                + usize::from(crossing.is_some()),
            refined,
        })
    }
}

/// The local search from a destabilizing direction: a compass search on d over the faces
/// of the cube (each d_i moved by ±h, then d normalized to max |d_i| = 1). A move is
/// taken when the exact loop is already unstable along it at s(1 − 2·tolerance), s the
/// smallest scale so far, and its own scale (scan and bisection, as every direction) is
/// smaller; h halves from 1/4 when no move is, down to 1/512. Every scale it reports is
/// that of an unstable exact loop, so it stays an upper bound on the exact margin; it
/// finds a local minimum of s(d), where the vertices and random directions only sample.
/// `evaluations` counts the whole search.
fn refine(
    ev: &ExactClosedLoop,
    ranges: &[f64],
    start: &DirectionScale,
    settings: &ExactSettings,
) -> Result<DirectionScale, SynthesisError> {
    let mut best = start.clone();
    let mut evaluations = 0;
    let mut h = REFINE_FIRST_STEP;
    let n = best.direction.len();
    for _ in 0..settings.refine_rounds {
        if h < REFINE_LAST_STEP {
            break;
        }
        let s = best.scale.expect("a destabilizing start");
        let t = s * (1.0 - REFINE_BELOW_TOLERANCES * settings.bisection_tolerance);
        let candidates: Vec<Vec<f64>> = (0..2 * n)
            .map(|c| {
                let mut d = best.direction.clone();
                let sign = if c % 2 == 0 { 1.0 } else { -1.0 };
                d[c / 2] = (d[c / 2] + sign * h).clamp(-1.0, 1.0);
                normalized(&d)
            })
            .filter(|d| d != &best.direction)
            .collect();
        let below = ordered(candidates.len(), |i| {
            let d = &candidates[i];
            if t > direction_cap(d, ranges, settings.scale_max) {
                return Ok(false);
            }
            Ok(!ev.stable(&delta_at(d, ranges, t))?)
        })?;
        evaluations += candidates.len();
        let moves: Vec<&Vec<f64>> = candidates
            .iter()
            .zip(&below)
            .filter(|(_, &b)| b)
            .map(|(d, _)| d)
            .collect();
        let searched = ordered(moves.len(), |i| {
            search(ev, ranges, moves[i].clone(), true, settings)
        })?;
        evaluations += searched.iter().map(|d| d.evaluations).sum::<usize>();
        match smallest_of(&searched) {
            Some(m) if m.scale.is_some_and(|m| m < s) => best = m,
            _ => h *= 0.5,
        }
    }
    best.evaluations = start.evaluations + evaluations;
    Ok(best)
}
