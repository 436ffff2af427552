//! What a cover reports: sup_ω μ(M(jω)) ≤ `upper`, proved interval by interval with each
//! interval's (D, G, β), the fallbacks the cover needed and where, and the best lower
//! bound met on the way with its frequency and destabilising Δ. Serialised as report.json's
//! `axis_certificate` (`d` and `g` in the flat layout of [`crate::mu::scaling`]; a null
//! frequency is ω = ∞).

use serde::{Serialize, Serializer};

use crate::linalg::CMat;
use crate::mu::{BlockStructure, GScalings, Scalings};

use super::scalings::FixedScalings;
use super::AxisError;

/// The certificate.
#[derive(Debug, Clone, Serialize)]
pub struct AxisCertificate {
    /// max_k β_k: sup over ω ∈ [0, ∞] of μ(M(jω)) is below it.
    pub upper: f64,
    /// Contiguous pieces of [0, ∞] in increasing ω, the last one reaching ∞.
    pub intervals: Vec<AxisInterval>,
    pub fallbacks: Fallbacks,
    pub lower: AxisLower,
    /// Where the level had to rise above the sweep's peak (1 + tol): where a grid missed.
    pub level_raises: Vec<LevelRaise>,
    /// μ-bound solves (new scalings) the cover needed.
    pub mu_solves: usize,
    /// Interval tests (Hamiltonian eigenproblems) run.
    pub interval_tests: usize,
    /// Joint-scaling LMIs solved ([`super::joint`]).
    pub joint_solves: usize,
    pub solve_time_s: f64,
}

/// One piece [ω_lo, ω_hi] of the cover with the scalings that hold on it.
#[derive(Debug, Clone, Serialize)]
pub struct AxisInterval {
    pub omega_lo_rad_s: f64,
    /// None: ∞ (ω = ∞ included).
    pub omega_hi_rad_s: Option<f64>,
    pub beta: f64,
    #[serde(serialize_with = "flat_d")]
    pub d: Scalings,
    #[serde(serialize_with = "flat_g")]
    pub g: Option<GScalings>,
    /// Where the scalings were tested (None: ω = ∞).
    pub centre_rad_s: Option<f64>,
    /// The whole interval the test proved, of which the piece is a part.
    pub proved_lo_rad_s: f64,
    pub proved_hi_rad_s: Option<f64>,
}

impl AxisInterval {
    /// The piece's scalings as the tests use them.
    pub fn scalings(&self, s: &BlockStructure) -> Result<FixedScalings, AxisError> {
        FixedScalings::new(s, &self.d, self.g.as_ref())
    }
}

fn flat_d<S: Serializer>(d: &Scalings, s: S) -> Result<S::Ok, S::Error> {
    d.flat().serialize(s)
}

fn flat_g<S: Serializer>(g: &Option<GScalings>, s: S) -> Result<S::Ok, S::Error> {
    g.as_ref().map(GScalings::flat).serialize(s)
}

/// How often, and where, the cover left its plain path.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Fallbacks {
    pub count: usize,
    pub at: Vec<Fallback>,
}

impl Fallbacks {
    pub(super) fn push(&mut self, f: Fallback) {
        self.count += 1;
        self.at.push(f);
    }
}

/// One fallback.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fallback {
    /// None: at ω = ∞.
    pub omega_rad_s: Option<f64>,
    pub kind: FallbackKind,
    /// The level the interval was proved at.
    pub beta: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FallbackKind {
    /// The D–G scalings read a lower bound than the optimal complex-D ones but did not
    /// prove it beyond round-off (‖G̃‖ near its cap, or ‖N‖ ≫ β): the complex-D scalings
    /// (G = 0) were used there.
    DgRoundOff,
    /// An interval ended at a clustered crossing (a bound nearly flat at β, where the
    /// crossing is ill conditioned) and the cover split there.
    ClusteredCrossing,
    /// New scalings at the frontier would lift the level, or made no headway: the
    /// bound's local peak beyond the frontier was searched, the level raised to it and an
    /// interval proved there (`omega_rad_s` is the peak's frequency).
    PeakSearch,
    /// The level at a stalled frontier was raised to make headway: by (1 + tol)^(2^k)
    /// steps, and after half the allowed raises to the least level that scalings computed
    /// there prove (robstab's rule).
    StallRaise,
}

/// The level rising above what the cover had proved so far.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LevelRaise {
    /// None: at ω = ∞.
    pub omega_rad_s: Option<f64>,
    pub from: f64,
    pub to: f64,
}

/// The best lower bound met: a structured Δ with det(I − M(jω)Δ) = 0 and σ̄(Δ) = 1/value.
#[derive(Debug, Clone, Serialize)]
pub struct AxisLower {
    pub value: f64,
    /// None: at ω = ∞ (or no lower bound found).
    pub omega_rad_s: Option<f64>,
    pub perturbation: Option<ComplexRows>,
}

/// A complex matrix as row-major real and imaginary parts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ComplexRows {
    pub re: Vec<Vec<f64>>,
    pub im: Vec<Vec<f64>>,
}

impl ComplexRows {
    pub fn of(m: &CMat) -> Self {
        let rows = |f: &dyn Fn(usize, usize) -> f64| -> Vec<Vec<f64>> {
            (0..m.nrows())
                .map(|i| (0..m.ncols()).map(|j| f(i, j)).collect())
                .collect()
        };
        Self {
            re: rows(&|i, j| m[(i, j)].re),
            im: rows(&|i, j| m[(i, j)].im),
        }
    }
}
