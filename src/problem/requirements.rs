//! The `[[design.requirements]]` tables as validated data: what a flight-control engineer
//! states of a closed loop (systune's tuning goals), each with a name, a kind and its
//! targets, where it must hold (`over`: the nominal plant, or every exact plant in the
//! stated box) and whether it is a constraint (`hard`) or a goal to minimize (soft).
//! Signals are plant indices; every value is in the units the field's name says (s, %,
//! dB, rad/s), and responses are read in scaled signals (a signal divided by its scale).
//!
//! Each requirement applies to every structure designed that has the signals it reads:
//! a `step` or `coupling` to the structures that track its output or reference (the
//! step is of that output's reference), the other kinds to every structure and the
//! file's `[controller]`. When the file states any requirement, robust stability with
//! margin 1.0 is among them unless the file states its own.

use serde::Serialize;

/// Where a requirement must hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Over {
    /// the nominal plant (δ = 0)
    Nominal,
    /// every exact plant in the box of stated ranges
    Box,
}

impl Over {
    pub fn as_str(self) -> &'static str {
        match self {
            Over::Nominal => "nominal",
            Over::Box => "box",
        }
    }
}

/// Where the loops of a disk margin are broken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LoopPoint {
    /// at each plant input
    Inputs,
    /// at each plant output the controller reads
    Outputs,
}

impl LoopPoint {
    pub fn as_str(self) -> &'static str {
        match self {
            LoopPoint::Inputs => "inputs",
            LoopPoint::Outputs => "outputs",
        }
    }
}

/// The targets of a `step` requirement: the response of `output` to a step of its own
/// reference by one scale, the other references at 0. Each target is "at most".
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepTargets {
    pub output: usize,
    /// 10 % → 90 % of the reference (s)
    pub rise_time_s: Option<f64>,
    /// the last time the response is outside ±5 % of the reference (s)
    pub settling_time_s: Option<f64>,
    /// the most the response exceeds the reference, % of the reference
    pub overshoot_percent: Option<f64>,
    /// the most the response goes the wrong way (below 0), % of the reference
    pub undershoot_percent: Option<f64>,
}

/// The targets of a `coupling` requirement: the response of `output` (divided by its
/// scale) to a step of `reference`'s reference by one scale.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CouplingTargets {
    pub reference: usize,
    pub output: usize,
    /// largest |y| / scale, at most
    pub peak: f64,
    /// (band, time_s): |y| / scale ≤ band from time_s on
    pub back_within: Option<(f64, f64)>,
}

/// The kind of a requirement and its targets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RequirementKind {
    Step(StepTargets),
    Coupling(CouplingTargets),
    /// the balanced disk margin (skew 0) of each loop broken in turn at `at`
    /// (`all_loops`: of every loop there at once), at least `gain_margin_db`
    DiskMargin {
        at: LoopPoint,
        all_loops: bool,
        gain_margin_db: f64,
    },
    /// the closed-loop poles with lo ≤ |s| ≤ hi: damping at least `min_damping`, decay
    /// rate −Re s at least `min_decay_rad_s`
    Poles {
        band_rad_s: [f64; 2],
        min_damping: Option<f64>,
        min_decay_rad_s: Option<f64>,
    },
    /// μ certifies stability on the box scaled by `margin`
    RobustStability {
        margin: f64,
    },
}

impl RequirementKind {
    /// The kind as the file spells it.
    pub fn as_str(&self) -> &'static str {
        match self {
            RequirementKind::Step(_) => "step",
            RequirementKind::Coupling(_) => "coupling",
            RequirementKind::DiskMargin { .. } => "disk_margin",
            RequirementKind::Poles { .. } => "poles",
            RequirementKind::RobustStability { .. } => "robust_stability",
        }
    }
}

/// One validated requirement.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RequirementSpec {
    pub name: String,
    pub kind: RequirementKind,
    pub over: Over,
    /// a constraint (a miss fails the run) rather than a goal
    pub hard: bool,
    /// 1-based line of its table in the file (0: the default robust stability)
    pub line: usize,
}

/// The margin of the robust stability every file with requirements has by default.
pub const DEFAULT_ROBUST_STABILITY_MARGIN: f64 = 1.0;
