//! What certification is asked ([`CertifySettings`]) and what it finds ([`Certificate`]):
//! for every requirement of [`crate::synthesis::requirement`], in the listed order, its
//! findings and the rules it broke. [`Certificate::verdict`] collects the broken rules:
//! it is the one verdict that the CLI's exit code and the report both read.

use crate::mu::axis::AxisCertificate;
use crate::problem::CertifyOn;
use crate::synthesis::certify::exact_plant::{
    DestabilizingScale, ExactLoop, ExactSettings, SampledPlants,
};
use crate::synthesis::requirement::check::TargetCheck;
use crate::synthesis::SynthesisError;
use serde::Serialize;
use std::ops::Deref;

/// Settings of the certification.
#[derive(Debug, Clone)]
pub struct CertifySettings {
    /// frequencies of the certification sweep (default 400: ten times the default design
    /// grid; a problem under `[analysis] certify = "axis"` takes the design grid's, from
    /// which the axis cover starts)
    pub points: usize,
    pub omega_min_rad_s: f64,
    pub omega_max_rad_s: f64,
    /// add ω = 0 where K(0) is finite (default true)
    pub include_dc: bool,
    pub exact: ExactSettings,
    /// what robust stability's μ certificate covers (`[analysis] certify`, default the
    /// whole axis: the cover of [`crate::mu::axis`] started from the grid's scalings)
    pub over: CertifyOn,
    /// exact plants whose weighted performance is sampled, with performance channels
    /// (default 200: each is a frequency response on the whole dense grid)
    pub performance_samples: usize,
}

impl Default for CertifySettings {
    fn default() -> Self {
        Self {
            points: 400,
            omega_min_rad_s: 0.01,
            omega_max_rad_s: 1000.0,
            include_dc: true,
            exact: ExactSettings::default(),
            over: CertifyOn::Axis,
            performance_samples: 200,
        }
    }
}

impl CertifySettings {
    /// Every setting in its valid range: at least one frequency, 0 < ω_min < ω_max, both
    /// finite, and the exact-plant settings ([`ExactSettings::validate`]).
    pub fn validate(&self) -> Result<(), SynthesisError> {
        if self.points == 0 {
            return Err(SynthesisError::bad_setting(
                "certify.points",
                "0",
                "at least 1 frequency",
            ));
        }
        let (lo, hi) = (self.omega_min_rad_s, self.omega_max_rad_s);
        if !(lo.is_finite() && lo > 0.0) {
            return Err(SynthesisError::bad_setting(
                "certify.omega_min_rad_s",
                lo,
                "a finite frequency > 0 (rad/s); ω = 0 is `include_dc`",
            ));
        }
        if !(hi.is_finite() && hi > lo) {
            return Err(SynthesisError::bad_setting(
                "certify.omega_max_rad_s",
                hi,
                "a finite frequency above omega_min_rad_s (rad/s)",
            ));
        }
        self.exact.validate()
    }
}

/// Robust stability's findings (requirement `robust_stability`): μ of the uncertainty
/// channels on the dense grid, and the checks on the exact plant.
#[derive(Debug, Clone, Serialize)]
pub struct StabilityCertificate {
    /// the LFT the μ bounds are computed on (None: the rigid model's)
    pub lft: Option<crate::problem::LftChoice>,
    pub omega_rad_s: Vec<f64>,
    pub mu_upper: Vec<f64>,
    pub mu_lower: Vec<f64>,
    pub mu_peak_upper: f64,
    pub mu_peak_lower: f64,
    pub omega_peak: f64,
    /// 1/upper of the bound that holds: the axis certificate's, or without one
    /// μ_peak_upper (None when that bound is 0, no destabilizing δ of any size, or when a
    /// sampled exact plant contradicts it: `contradiction`)
    pub stability_margin: Option<f64>,
    /// what the bound behind the margin covers: the whole axis or the grid's frequencies
    pub certified_on: CertifyOn,
    /// the μ certificate over the whole axis (under `over = Axis`, when it was obtained)
    pub axis_certificate: Option<AxisCertificate>,
    /// why there is none under `over = Axis` (the margin is then the grid's)
    pub axis_unavailable: Option<String>,
    /// a sampled exact plant inside the box the bound certifies whose loop is unstable
    pub contradiction: Option<SampledContradiction>,
    /// lower ≤ upper at every point
    pub lower_below_upper: bool,
    /// frequencies the bounds were computed on: the dense grid and the frequency where
    /// the exact plant's destabilizing pole crosses the axis
    /// ([`DestabilizingScale::crossing_omega_rad_s`])
    pub certified_on_grid: usize,
    /// the nominal closed loop (δ = 0) of the exact plant
    pub nominal: ExactLoop,
    /// the lower bound's destabilizing δ, parameter by parameter (relative variations)
    pub worst_delta: Vec<(String, f64)>,
    /// the exact plant's closed loop at `worst_delta`
    pub worst_exact: Option<ExactLoop>,
    /// sampled exact plants inside the box scaled by min(margin, 1)
    pub sampled: SampledPlants,
    pub destabilizing: DestabilizingScale,
}

/// An exact plant sampled inside the box μ certifies whose closed loop is not stable: the
/// certificate and the samples contradict each other, and no margin is printed.
#[derive(Debug, Clone, Serialize)]
pub struct SampledContradiction {
    /// the bound that claimed the box B(1/claimed_upper)
    pub claimed_upper: f64,
    /// the first unstable sample (relative variations, parameter order)
    pub delta: Vec<f64>,
    /// along t·δ, the smallest t·scale found unstable (bisection from the stable nominal
    /// loop; scale = max_i |δ_i| / range_i)
    pub crossing_scale: f64,
    /// |Im λ| of the rightmost pole there: where the pole crosses the imaginary axis
    pub crossing_omega_rad_s: f64,
    /// μ of Q at that frequency (on the exact LFT at least 1/crossing_scale)
    pub mu_lower_at_crossing: f64,
    pub mu_upper_at_crossing: f64,
}

impl StabilityCertificate {
    /// The upper bound behind the margin: the axis certificate's, or the grid's peak.
    pub fn certified_upper(&self) -> f64 {
        self.axis_certificate
            .as_ref()
            .map_or(self.mu_peak_upper, |c| c.upper)
    }

    /// The smallest scale of the ranges at which the search found the exact plant unstable,
    /// when that lies inside the box the margin certifies (the sampled box,
    /// min(margin, 1)): the LFT's linearization error showing, as an unstable sample does.
    /// None when the search found nothing that small.
    pub fn exact_unstable_inside(&self) -> Option<f64> {
        self.destabilizing
            .smallest
            .as_ref()
            .and_then(|d| d.scale)
            .filter(|&s| s < self.sampled.box_scale)
    }
}

/// Exact plants whose performance is sampled.
#[derive(Debug, Clone, Serialize)]
pub struct SampledPerformance {
    pub count: usize,
    /// s of the box B(s) sampled: min(1, 1/μ_peak_upper)
    pub box_scale: f64,
    /// samples whose exact closed loop is not stable (‖T_p‖ is then unbounded)
    pub unstable: usize,
    /// the largest ‖T_p(jω)‖ over the samples and the certification grid
    pub worst_norm: f64,
    /// the δ of `worst_norm` (relative variations, parameter order)
    pub worst_delta: Vec<f64>,
    /// every sample stable with ‖T_p‖ ≤ μ_peak_upper on the grid
    pub within_bound: bool,
}

/// Robust performance's findings (requirement `robust_performance`).
#[derive(Debug, Clone, Serialize)]
pub struct PerformanceCertificate {
    pub omega_rad_s: Vec<f64>,
    pub mu_upper: Vec<f64>,
    pub mu_lower: Vec<f64>,
    pub mu_peak_upper: f64,
    pub mu_peak_lower: f64,
    pub omega_peak: f64,
    /// μ_peak_upper < 1: the weighted performance ‖T_p‖_∞ < 1 for every δ in the box
    pub robust_performance: bool,
    /// the lower bound's destabilizing δ (relative variations) and ‖T_p(jω_peak)‖ of the
    /// exact plant there (at least μ_peak_lower on the exact LFT)
    pub worst_delta: Vec<(String, f64)>,
    pub worst_norm: Option<f64>,
    pub sampled: SampledPerformance,
}

/// One rule of a requirement that the certification found broken.
#[derive(Debug, Clone, Serialize)]
pub struct Failure {
    /// the requirement whose rule it is
    pub requirement: &'static str,
    /// what was found, as a clause ("3 of 1000 sampled exact plants … are unstable")
    pub finding: String,
    /// what it means for the design
    pub consequence: String,
}

impl Failure {
    /// "finding: consequence".
    pub fn sentence(&self) -> String {
        format!("{}: {}", self.finding, self.consequence)
    }
}

/// One requirement's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct RequirementCheck {
    /// the requirement's name (its file under `requirement/`)
    pub name: &'static str,
    /// every rule of the requirement that the certification found broken
    pub failures: Vec<Failure>,
}

impl RequirementCheck {
    /// The requirement holds as certified.
    pub fn met(&self) -> bool {
        self.failures.is_empty()
    }
}

/// A requirement's findings in full, beside its check: the report draws the two built-in
/// requirements' figures from them; a requirement whose check says all it found has none.
#[derive(Debug, Clone)]
pub enum Findings {
    Stability(Box<StabilityCertificate>),
    Performance(Box<PerformanceCertificate>),
    CheckOnly,
}

/// What one requirement's certification found.
#[derive(Debug, Clone)]
pub struct Certified {
    pub check: RequirementCheck,
    pub findings: Findings,
    /// the stated requirements (`[[design.requirements]]`) it checked, each against its
    /// targets
    pub targets: Vec<TargetCheck>,
}

/// What the certification found on the flexible uncertain plant, requirement by
/// requirement. Robust stability is certified for every design, first: its findings are
/// the certificate's own fields (through `Deref`), as μ and its margin are what every
/// other check is read against.
#[derive(Debug, Clone, Serialize)]
pub struct Certificate {
    pub stability: StabilityCertificate,
    /// robust performance on the same LFT, when the problem has performance channels
    /// and the structure tracks an output
    pub performance: Option<PerformanceCertificate>,
    /// every requirement's outcome, in the listed order
    pub requirements: Vec<RequirementCheck>,
    /// every stated requirement checked, in the problem file's order
    pub targets: Vec<TargetCheck>,
}

impl Deref for Certificate {
    type Target = StabilityCertificate;
    fn deref(&self) -> &StabilityCertificate {
        &self.stability
    }
}

impl Certificate {
    /// Assembles the requirements' outcomes, in the listed order. Robust stability is
    /// stated for every structure ([`crate::synthesis::requirement::Requirements::stated`]),
    /// so its findings are among them.
    pub fn from_certified(certified: Vec<Certified>) -> Self {
        let mut stability = None;
        let mut performance = None;
        let mut requirements = Vec::with_capacity(certified.len());
        let mut targets = Vec::new();
        for c in certified {
            targets.extend(c.targets);
            match c.findings {
                Findings::Stability(s) => stability = Some(*s),
                Findings::Performance(p) => performance = Some(*p),
                Findings::CheckOnly => {}
            }
            requirements.push(c.check);
        }
        Self {
            stability: stability.expect("robust stability is stated for every structure"),
            performance,
            requirements,
            targets: {
                targets.sort_by_key(|t: &TargetCheck| t.index);
                targets
            },
        }
    }

    /// Every rule the certification found broken, requirement by requirement in the
    /// listed order (empty: every requirement holds as certified).
    pub fn verdict(&self) -> Vec<&Failure> {
        self.requirements.iter().flat_map(|r| &r.failures).collect()
    }
}
