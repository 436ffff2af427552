//! The structured singular value and its bounds.
//!
//! For a block structure Δ (see [`structure`], seed Eq. (8)) and a complex matrix Q,
//!
//! μ_Δ(Q) = 1 / min{ σ̄(Δ) : Δ ∈ Δ-structure, det(I − QΔ) = 0 }   (seed Eq. (2b)),
//!
//! with μ = 0 when no structured Δ makes I − QΔ singular. It is bracketed by
//!
//! lower ≤ μ(Q) ≤ upper (D–G, mixed) ≤ inf_D σ̄(DQD⁻¹) ≤ σ̄(D_o Q D_o⁻¹), and
//! inf_D σ̄(DQD⁻¹) ≤ λ̄(|Q|) (Perron; seed after Eq. (8)),
//!
//! where D runs over the scalings that commute with Δ and D_o is Osborne's balancing.
//! One file per bound, all with the same signature
//! `fn(Q, &BlockStructure, &MuSettings, Option<&WarmStart>) -> Result<_, MuError>`:
//! [`perron`], [`osborne`], [`dscale`] (optimal complex D), [`mixed`] (D–G),
//! [`lower`] (power iteration / real-axis ascent), and [`lmi`] (optimal D and D–G as LMIs
//! solved by clarabel, with its own settings). The optimal-D and D–G bounds are searched by
//! the method of [`MuSettings::upper_method`]: [`centers`] or [`bfgs`], dispatched in
//! `upper`; what the bounds hand those methods and take back from them is in `search_io`,
//! which both sides import. [`mu_bounds`] runs them all, each step feeding the next;
//! [`sweep()`] runs them over a frequency grid in parallel with deterministic warm starts.

pub mod axis;
pub mod bfgs;
pub mod centers;
pub mod dscale;
mod error;
pub mod lmi;
pub mod lower;
pub mod mixed;
pub mod osborne;
pub mod perron;
pub mod range;
pub mod scaling;
mod search_io;
pub mod structure;
pub mod sweep;
mod upper;

use std::time::Instant;

use faer::{c64, MatRef};

pub use axis::{axis_certificate, AxisCertificate, AxisSettings};
pub use bfgs::{BfgsDSettings, BfgsDgSettings, BfgsSettings, BfgsUpperSettings};
pub use centers::CentersSettings;
pub use error::MuError;
pub use lower::{LowerBound, LowerSettings};
pub use mixed::MixedSettings;
pub use osborne::OsborneSettings;
pub use perron::PerronSettings;
pub use scaling::{GScalings, Scalings};
pub use search_io::CentralPoint;
pub use structure::{Block, BlockStructure, DeltaPart};
pub use sweep::{
    refine_peak, refine_peaks, sweep, PeakInfo, SweepResult, LOCAL_PEAK_SHARE, MAX_LOCAL_PEAKS,
};
pub use upper::UpperMethod;

use crate::linalg::{kernels, CMat};

/// How an iterative bound ended. Only `Converged` means the stopping rule was met; the
/// others still come with a valid bound (the best found).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveStatus {
    Converged,
    /// Stopped at its iteration limit.
    IterationLimit,
    /// Could not improve any further (e.g. a line search or the lower-bound search found
    /// nothing).
    Stalled,
    /// Not computed (disabled in the settings).
    NotRun,
}

/// An upper bound with the scalings that prove it.
#[derive(Debug, Clone)]
pub struct UpperBound {
    pub bound: f64,
    pub d: Scalings,
    pub g: Option<GScalings>,
    pub iterations: usize,
    pub status: SolveStatus,
    /// A point on the search's path of centers, for the next warm start (method of centers
    /// only: the D–G search's, or the optimal-D search's for that bound).
    pub center: Option<CentralPoint>,
}

/// Everything a caller may pass from a previous solve (e.g. the neighbouring frequency).
#[derive(Debug, Clone, Default)]
pub struct WarmStart {
    /// D of the previous upper bound (of the D–G bound when it was mixed).
    pub d: Option<Scalings>,
    /// D of the previous optimal complex-D bound: the better start for that search when
    /// the previous `d` belongs to a D–G bound.
    pub d_complex: Option<Scalings>,
    pub g: Option<GScalings>,
    pub perturbation: Option<CMat>,
    /// The bound `d` (with `g`) proved where they were computed: how far the warm start is
    /// from the new optimum is estimated from how much its bound moved, and the search's
    /// first level is placed accordingly (see [`CentersSettings::warm_start_gap`]).
    pub upper: Option<f64>,
    /// The bound `d_complex` proved where it was computed.
    pub upper_complex: Option<f64>,
    /// A central point of the previous D–G search: that search starts there when its first
    /// level is no higher than from the other candidates (see [`CentralPoint`]).
    pub center: Option<CentralPoint>,
    /// A central point of the previous optimal-D search, used by that search likewise.
    pub center_complex: Option<CentralPoint>,
    /// Further candidates of the same kind, predicted for the new point (see
    /// [`WarmStart::extrapolated`]); each search starts from the best candidate.
    pub ahead: Option<Box<WarmStart>>,
}

impl From<&MuBounds> for WarmStart {
    fn from(b: &MuBounds) -> Self {
        Self {
            d: Some(b.d.clone()),
            d_complex: Some(b.d_complex.clone()),
            g: b.g.clone(),
            perturbation: b.perturbation.clone(),
            upper: Some(b.upper),
            upper_complex: Some(b.upper_complex),
            center: b.center.clone(),
            center_complex: b.center_complex.clone(),
            ahead: None,
        }
    }
}

impl WarmStart {
    /// Whether the D's of this warm start and its `ahead` one fit the structure.
    pub fn check(&self, s: &BlockStructure) -> Result<(), MuError> {
        for w in self.candidates() {
            for d in [&w.d, &w.d_complex].into_iter().flatten() {
                d.check(s)?;
            }
        }
        Ok(())
    }

    /// This warm start, then its `ahead` one if any: the candidates a search picks from.
    pub(crate) fn candidates(&self) -> impl Iterator<Item = &WarmStart> {
        std::iter::once(self).chain(self.ahead.as_deref())
    }

    /// The warm start from `b1` for a point t grid steps beyond it (t = (x − x₁)/(x₁ − x₀)
    /// in the sweep's variable, x₀ that of its predecessor `b0`), with as `ahead` the
    /// scalings extrapolated along the line through their two values: the Gram matrices
    /// DᴴD and the G blocks (in the LMI coordinates of D, D normalised as in [`Scalings`]),
    /// the bounds they proved, and the searches' [`CentralPoint`]s (X, and G for D–G).
    /// Where the optimal scalings move smoothly along the grid the extrapolated ones are
    /// off by O(Δx²), the neighbour's by O(Δx). A part whose extrapolated Gram matrix is
    /// not positive definite, or whose two scalings differ in shape, is not extrapolated.
    pub fn extrapolated(b0: &MuBounds, b1: &MuBounds, t: f64) -> Self {
        let mut w = Self::from(b1);
        if !(t.is_finite() && t > 0.0) {
            return w;
        }
        let line = |a: f64, b: f64| b + t * (b - a);
        let line_of = |a: &CMat, b: &CMat| -> Option<CMat> {
            (a.nrows() == b.nrows() && a.ncols() == b.ncols()).then(|| {
                CMat::from_fn(b.nrows(), b.ncols(), |i, j| {
                    b[(i, j)] + (b[(i, j)] - a[(i, j)]) * t
                })
            })
        };
        // D's factor of the extrapolated Gram matrix
        let gram_line = |a: &CMat, b: &CMat| {
            centers::factor_of_gram(&line_of(&(a.adjoint() * a), &(b.adjoint() * b))?)
        };
        let lines = |m0: &[CMat], m1: &[CMat], each: &dyn Fn(&CMat, &CMat) -> Option<CMat>| {
            (m0.len() == m1.len())
                .then(|| m0.iter().zip(m1).map(|(a, b)| each(a, b)).collect())
                .flatten()
        };
        let mut ahead = Self::default();
        if let Some(blocks) = lines(&b0.d_complex.blocks, &b1.d_complex.blocks, &gram_line) {
            ahead.d_complex = Some(Scalings { blocks });
            ahead.upper_complex = Some(line(b0.upper_complex, b1.upper_complex));
        }
        let g = match (&b0.g, &b1.g) {
            (Some(g0), Some(g1)) => lines(&g0.blocks, &g1.blocks, &line_of).map(Some),
            (None, None) => Some(None),
            _ => None,
        };
        if let (Some(g), Some(blocks)) = (g, lines(&b0.d.blocks, &b1.d.blocks, &gram_line)) {
            ahead.d = Some(Scalings { blocks });
            ahead.g = g.map(|blocks| GScalings { blocks });
            ahead.upper = Some(line(b0.upper, b1.upper));
        }
        // the searches' central points, along the line through the two at (nearly) the same
        // relative gap: where the D–G optimum lies ever farther out (G̃ growing without
        // bound) the optima move erratically but the centers smoothly
        let center_line = |c0: &Option<CentralPoint>, c1: &Option<CentralPoint>| {
            let (c0, c1) = (c0.as_ref()?, c1.as_ref()?);
            let x = lines(&c0.x, &c1.x, &line_of)?;
            let g = match (&c0.g, &c1.g) {
                (Some(g0), Some(g1)) => Some(lines(g0, g1, &line_of)?),
                (None, None) => None,
                _ => return None,
            };
            Some(CentralPoint {
                x,
                g,
                gap: c1.gap,
                lambda_max: None,
                last: None,
            })
        };
        ahead.center = center_line(&b0.center, &b1.center);
        ahead.center_complex = center_line(&b0.center_complex, &b1.center_complex);
        if ahead.d.is_some()
            || ahead.d_complex.is_some()
            || ahead.center.is_some()
            || ahead.center_complex.is_some()
        {
            w.ahead = Some(Box::new(ahead));
        }
        w
    }
}

/// Status of each part of a [`MuBounds`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MuStatus {
    /// Of the search that produced `upper`: the D–G search's where `g` is there, else that
    /// of `upper_complex` (the D–G search may have run and lost, see `upper_mixed`).
    pub upper: SolveStatus,
    pub lower: SolveStatus,
    pub upper_complex: SolveStatus,
    pub upper_mixed: SolveStatus,
    pub osborne: SolveStatus,
    pub perron: SolveStatus,
}

/// All bounds of one matrix.
#[derive(Debug, Clone)]
pub struct MuBounds {
    /// 1/σ̄(perturbation), or 0 when none was found.
    pub lower: f64,
    /// The mixed D–G bound when `mixed_bound`, else equal to `upper_complex`.
    pub upper: f64,
    /// inf_D σ̄(DQD⁻¹) with real blocks treated as complex.
    pub upper_complex: f64,
    /// σ̄(D_o Q D_o⁻¹) with Osborne's D_o.
    pub upper_osborne: f64,
    /// λ̄ of the block-norm matrix (Perron).
    pub upper_perron: f64,
    /// σ̄(Q).
    pub sigma_max: f64,
    /// A destabilising Δ with the structure: σ̄(Δ) = 1/lower, det(I − QΔ) = 0.
    pub perturbation: Option<CMat>,
    /// The scalings of `upper` (of `upper_complex` when not mixed).
    pub d: Scalings,
    /// The G of the D–G bound (present only when `mixed_bound`).
    pub g: Option<GScalings>,
    /// The scalings of `upper_complex`.
    pub d_complex: Scalings,
    /// Whether the D–G bound was searched for (structures with real blocks, the mixed bound
    /// enabled). `upper` is that bound only where `g` is there: elsewhere it lost to the
    /// optimal-D bound, whose D and status `upper` then carries.
    pub mixed_bound: bool,
    /// A point on the D–G search's path of centers, for the next warm start.
    pub center: Option<CentralPoint>,
    /// A point on the optimal-D search's path of centers, for the next warm start.
    pub center_complex: Option<CentralPoint>,
    pub status: MuStatus,
    pub solve_time_s: f64,
}

/// Settings of all bounds, with documented defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuSettings {
    pub perron: PerronSettings,
    pub osborne: OsborneSettings,
    pub mixed: MixedSettings,
    /// The search of the optimal-D and D–G bounds, with its settings (default the method of
    /// centers, [`UpperMethod::Centers`]).
    pub upper_method: UpperMethod,
    pub lower: LowerSettings,
    /// Skip the lower bound (default false), e.g. inside a D–K step that needs only D.
    pub skip_lower: bool,
    /// Skip the optimal complex-D search where the D–G bound is computed (structures with
    /// real blocks, `mixed.enabled`; default false), e.g. in a sweep or a D–K step that
    /// needs only the D–G bound and the lower bound. `upper_complex` is then σ̄(D Q D⁻¹)
    /// for the better of Osborne's and Perron's D, with status `NotRun`, and the D–G search
    /// starts from that D, which takes fewer Newton steps to the same D–G bound
    /// (docs/performance.md).
    pub skip_complex: bool,
    /// Frequencies per warm-start chain in a sweep (default 16). Results depend on it, not
    /// on the number of threads.
    pub sweep_chunk: usize,
    /// Steps of the peak refinement at most (default 40; see [`refine_peak`]).
    pub peak_refine_iter: usize,
    /// The peak refinement stops once the upper bound varies by less than this, relative,
    /// over the best point's bracket, ends included, or once the secant bound of neither
    /// side of the apex exceeds the best point by more than this (default 1e-6): a peak
    /// concave near its apex cannot then be higher than the best point found by more than
    /// about that.
    pub peak_refine_tol: f64,
}

impl Default for MuSettings {
    fn default() -> Self {
        Self {
            perron: PerronSettings::default(),
            osborne: OsborneSettings::default(),
            mixed: MixedSettings::default(),
            upper_method: UpperMethod::default(),
            lower: LowerSettings::default(),
            skip_lower: false,
            skip_complex: false,
            sweep_chunk: 16,
            peak_refine_iter: 40,
            peak_refine_tol: 1e-6,
        }
    }
}

impl MuSettings {
    pub fn validate(&self) -> Result<(), MuError> {
        self.perron.validate()?;
        self.osborne.validate()?;
        self.mixed.validate()?;
        self.upper_method.validate()?;
        self.lower.validate()?;
        if !(self.peak_refine_tol.is_finite() && self.peak_refine_tol >= 0.0) {
            return Err(MuError::Settings {
                field: "peak_refine_tol",
                reason: "must be finite and ≥ 0".into(),
            });
        }
        if self.sweep_chunk == 0 {
            return Err(MuError::Settings {
                field: "sweep_chunk",
                reason: "must be at least 1".into(),
            });
        }
        Ok(())
    }
}

/// All bounds of μ_Δ(Q): Perron, Osborne, optimal complex D, mixed D–G and the lower bound
/// with its perturbation. `warm` (e.g. the neighbouring frequency's result) seeds the D, G
/// and Δ searches. A Q of extreme magnitude is solved as 2^−e Q and its bounds scaled back
/// ([`range`]); a figure beyond the f64 range is then [`MuError::OutOfRange`].
pub fn mu_bounds(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &MuSettings,
    warm: Option<&WarmStart>,
) -> Result<MuBounds, MuError> {
    let t0 = Instant::now();
    settings.validate()?;
    s.validate_q(q)?;
    let warm_in_range = warm.and_then(range::warm_delta_in_range);
    let warm = warm_in_range.as_ref().or(warm);
    let Some(e) = range::out_of_range_exponent(q) else {
        return bounds_in_range(q, s, settings, warm, t0).map(lower_within_round_off);
    };
    let qs = range::scaled_q(q, -e);
    let warm_s = warm.map(|w| range::scaled_warm(w, -e));
    let b = bounds_in_range(qs.as_ref(), s, settings, warm_s.as_ref(), t0)?;
    range::scaled_bounds(lower_within_round_off(b), e)
}

/// How far (relative) the lower bound may exceed the upper bound by round-off alone.
const LOWER_ROUND_OFF: f64 = 64.0 * f64::EPSILON;

/// lower = 1/σ̄(Δ) and upper = σ̄(D Q D⁻¹) come from different computations: where both
/// attain μ (Q = I, a diagonal Q) the lower one can come out a few ulps above the upper
/// one. It is then set to the upper one, with Δ scaled to keep σ̄(Δ) = 1/lower; a larger
/// excess is left for the tests to see.
fn lower_within_round_off(mut b: MuBounds) -> MuBounds {
    if b.lower > b.upper && b.lower <= b.upper * (1.0 + LOWER_ROUND_OFF) {
        let f = b.upper / b.lower;
        b.lower = b.upper;
        if let Some(p) = &mut b.perturbation {
            *p = CMat::from_fn(p.nrows(), p.ncols(), |i, j| p[(i, j)] * f);
        }
    }
    b
}

/// [`mu_bounds`] of a validated Q in the range of [`range`].
fn bounds_in_range(
    q: MatRef<'_, c64>,
    s: &BlockStructure,
    settings: &MuSettings,
    warm: Option<&WarmStart>,
    t0: Instant,
) -> Result<MuBounds, MuError> {
    if let Some(w) = warm {
        w.check(s)?;
    }
    let sigma_max = kernels::sigma_max(q)?;
    let per = perron::perron(q, s, settings, None)?;
    let osb = osborne::osborne(q, s, settings, None)?;
    let with_mixed = s.has_real() && settings.mixed.enabled;
    let opt = if with_mixed && settings.skip_complex {
        search_io::DOptimum::best_of(q, s, &[&osb, &per])?
    } else {
        dscale::optimal_d_from(q, s, settings, &[&osb.d, &per.d], warm)?
    };
    let cplx = dscale::not_above_osborne(&opt.bound, &osb);
    let mixed = with_mixed
        .then(|| mixed::upper_mixed_from(q, s, settings, &opt, warm))
        .transpose()?;
    let (lower, perturbation, lower_status) = if settings.skip_lower {
        (0.0, None, SolveStatus::NotRun)
    } else {
        let upper = mixed
            .as_ref()
            .map_or(cplx.bound, |m| m.bound.min(cplx.bound));
        let lb = lower::lower_from(q, opt.scaled.as_ref(), s, &settings.lower, warm, upper)?;
        (lb.bound, lb.perturbation, lb.status)
    };
    let center = mixed.as_ref().and_then(|m| m.center.clone());
    let (upper, d, g, mixed_bound, mixed_status, upper_status) = match mixed {
        // a D–G "bound" below a verified lower bound is round-off, not a certificate (‖G̃‖
        // and ‖N‖ large against β, where σ̄(Q) ≫ μ); the optimal-D bound stands
        Some(m) if m.bound <= cplx.bound && lower <= m.bound * (1.0 + LOWER_ROUND_OFF) => {
            (m.bound, m.d, m.g, true, m.status, m.status)
        }
        Some(m) => (
            cplx.bound,
            cplx.d.clone(),
            None,
            true,
            m.status,
            cplx.status,
        ),
        None => (
            cplx.bound,
            cplx.d.clone(),
            None,
            false,
            SolveStatus::NotRun,
            cplx.status,
        ),
    };
    Ok(MuBounds {
        lower,
        upper,
        upper_complex: cplx.bound,
        upper_osborne: osb.bound,
        upper_perron: per.bound,
        sigma_max,
        perturbation,
        d,
        g,
        d_complex: cplx.d.clone(),
        mixed_bound,
        center,
        center_complex: opt.bound.center.clone(),
        status: MuStatus {
            upper: upper_status,
            lower: lower_status,
            upper_complex: cplx.status,
            upper_mixed: mixed_status,
            osborne: osb.status,
            perron: per.status,
        },
        solve_time_s: t0.elapsed().as_secs_f64(),
    })
}
