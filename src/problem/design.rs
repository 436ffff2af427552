//! The `[design]` section as validated data: named tunable controller structures for the
//! seed's law u = −K1(s) y + K2(s) e, e = r − y (section "Constructing the Linear
//! Fractional Transformation and Scaling"), each a list of elements. An element takes a
//! blend Σ_j k_j v_j of its input signals (measured outputs for K1, tracking errors of
//! tracked outputs for K2), passes it through a filter of its kind, and drives one plant
//! input (a state-space element may drive several). Every value here is in the PHYSICAL
//! units of the problem file; `synthesis::controller::structure` turns it into tuning coordinates.
//!
//! The types only hold what the file says after validation (names resolved to indices,
//! bounds checked); nothing here computes a response.

// A, B, C, D of a state-space element keep their matrix names (also in the code serde
// derives for them).
#![allow(non_snake_case)]

use crate::linalg::RMat;
use serde::Serialize;

/// A state-space element's eigenvalues keep Re λ ≤ −this (rad/s) during tuning (its A is
/// tuned as S − L Lᵀ − ε I with this ε), so its initial A must decay at least as fast.
pub const STATE_SPACE_EPSILON: f64 = 1e-6;

/// Which half of the seed's control law an element belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LoopKind {
    /// K1: feedback of measured outputs, u = −K1 y (the sign of `[controller]` K1)
    Feedback,
    /// K2: tracking through e = r − y, u = +K2 e
    Tracking,
}

impl LoopKind {
    pub fn as_str(self) -> &'static str {
        match self {
            LoopKind::Feedback => "K1",
            LoopKind::Tracking => "K2",
        }
    }
}

/// One scalar tunable parameter as the file states it (physical units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ParamSpec {
    pub initial: f64,
    /// may be −∞ (no lower bound)
    pub lower: f64,
    /// may be +∞ (no upper bound)
    pub upper: f64,
    /// held at `initial` during tuning
    pub fixed: bool,
}

impl ParamSpec {
    pub fn free(initial: f64) -> Self {
        Self {
            initial,
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            fixed: false,
        }
    }
}

/// A matrix of tunable entries of a state-space element (physical units of its signals;
/// the state coordinates are the file's).
#[derive(Debug, Clone, Serialize)]
pub struct MatrixSpec {
    /// initial values
    #[serde(skip)]
    pub initial: RMat,
    /// `pattern[(i, j)] == false` holds the entry at 0 (sparsity); all true when absent
    #[serde(skip)]
    pub pattern: Vec<Vec<bool>>,
    /// every entry held at its initial value
    pub fixed: bool,
}

/// The kind of an element and its parameters. `gain` has one entry per input signal
/// (the blend weights Σ_j k_j v_j, physical units: plant-input unit per signal unit).
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
// a structure holds a handful of elements: the state-space variant's size does not matter
#[allow(clippy::large_enum_variant)]
pub enum ElementKindSpec {
    /// u = Σ_j k_j v_j
    Gain { gain: Vec<ParamSpec> },
    /// u = Σ_j (kp_j + ki_j / s) v_j, one integrator
    Pi {
        kp: Vec<ParamSpec>,
        ki: Vec<ParamSpec>,
    },
    /// u = (s/z + 1)/(s/p + 1) · Σ_j k_j v_j (lead if z < p, lag if z > p); z, p > 0 rad/s
    LeadLag {
        gain: Vec<ParamSpec>,
        zero_rad_s: ParamSpec,
        pole_rad_s: ParamSpec,
    },
    /// u = 1/(s/p + 1) · Σ_j k_j v_j; p > 0 rad/s
    RollOff {
        gain: Vec<ParamSpec>,
        pole_rad_s: ParamSpec,
    },
    /// u = (s² + 2ζ_z ω_n s + ω_n²)/(s² + 2ζ_p ω_n s + ω_n²) · Σ_j k_j v_j (a notch when
    /// ζ_z < ζ_p); ω_n > 0 rad/s, ζ_z ≥ 0, ζ_p > 0
    SecondOrder {
        gain: Vec<ParamSpec>,
        omega_n_rad_s: ParamSpec,
        zeta_zero: ParamSpec,
        zeta_pole: ParamSpec,
    },
    /// ẋ = A x + B v, u = C x + D v of a fixed order n ≥ 1 (A Hurwitz initially)
    StateSpace {
        order: usize,
        #[allow(non_snake_case)]
        A: MatrixSpec,
        #[allow(non_snake_case)]
        B: MatrixSpec,
        #[allow(non_snake_case)]
        C: MatrixSpec,
        #[allow(non_snake_case)]
        D: MatrixSpec,
    },
}

impl ElementKindSpec {
    /// The number of scalar parameters of the element as the file states them, fixed ones
    /// included: one per gain entry and per filter constant; for a state-space element
    /// every entry of A and every entry of B, C, D its pattern leaves free.
    pub fn n_parameters(&self) -> usize {
        self.count(false)
    }

    /// The number of parameters tuning may change (those not fixed).
    pub fn n_tunable(&self) -> usize {
        self.count(true)
    }

    fn count(&self, tunable_only: bool) -> usize {
        let n = |ps: &[ParamSpec]| ps.iter().filter(|p| !(tunable_only && p.fixed)).count();
        let one = |p: &ParamSpec| n(std::slice::from_ref(p));
        let m = |x: &MatrixSpec| {
            if tunable_only && x.fixed {
                0
            } else {
                x.pattern.iter().flatten().filter(|&&b| b).count()
            }
        };
        match self {
            ElementKindSpec::Gain { gain } => n(gain),
            ElementKindSpec::Pi { kp, ki } => n(kp) + n(ki),
            ElementKindSpec::LeadLag {
                gain,
                zero_rad_s,
                pole_rad_s,
            } => n(gain) + one(zero_rad_s) + one(pole_rad_s),
            ElementKindSpec::RollOff { gain, pole_rad_s } => n(gain) + one(pole_rad_s),
            ElementKindSpec::SecondOrder {
                gain,
                omega_n_rad_s,
                zeta_zero,
                zeta_pole,
            } => n(gain) + one(omega_n_rad_s) + one(zeta_zero) + one(zeta_pole),
            ElementKindSpec::StateSpace { A, B, C, D, .. } => m(A) + m(B) + m(C) + m(D),
        }
    }

    pub fn as_str(&self) -> &'static str {
        match self {
            ElementKindSpec::Gain { .. } => "gain",
            ElementKindSpec::Pi { .. } => "pi",
            ElementKindSpec::LeadLag { .. } => "lead_lag",
            ElementKindSpec::RollOff { .. } => "roll_off",
            ElementKindSpec::SecondOrder { .. } => "second_order",
            ElementKindSpec::StateSpace { .. } => "state_space",
        }
    }
}

/// One element of a structure.
#[derive(Debug, Clone, Serialize)]
pub struct ElementSpec {
    pub name: String,
    #[serde(rename = "loop")]
    pub loop_kind: LoopKind,
    /// indices of the plant OUTPUTS it reads (measured y for K1; for K2 the outputs whose
    /// tracking error e = r − y it reads)
    pub inputs: Vec<usize>,
    /// indices of the plant INPUTS it drives (one, except for a state-space element)
    pub outputs: Vec<usize>,
    #[serde(flatten)]
    pub kind: ElementKindSpec,
    /// 1-based line of the element in the file, for messages
    pub line: usize,
}

/// The D–K iteration's start when a structure names none: a stabilized loop with spectral
/// abscissa below −0.1 rad/s. On Mach 8 `classical`, a barely stable start (α < −0.01) led
/// the iteration to large rate gains and a μ peak of 1.03 at the elastic mode; from
/// α < −0.1 it reached 0.56 with the peak near 5 rad/s (docs/synthesis.md).
pub const DEFAULT_START_DAMPING_RAD_S: f64 = 0.1;

/// Largest number of D–K starts a structure may list.
pub const MAX_DK_STARTS: usize = 16;

/// A named tunable structure.
#[derive(Debug, Clone, Serialize)]
pub struct StructureSpec {
    pub name: String,
    pub description: String,
    /// the D–K iteration runs once from each: the nominal loop stabilized until its
    /// spectral abscissa is below −this (rad/s; or the best the stabilization reaches
    /// beyond its margin), and the design with the lowest design-grid peak is kept
    /// (default [`DEFAULT_START_DAMPING_RAD_S`] alone)
    pub start_damping_rad_s: Vec<f64>,
    pub elements: Vec<ElementSpec>,
    /// 1-based line of the structure in the file, for messages
    pub line: usize,
}

impl StructureSpec {
    /// The number of scalar parameters of all elements (see [`ElementKindSpec::n_parameters`]).
    pub fn n_parameters(&self) -> usize {
        self.elements.iter().map(|e| e.kind.n_parameters()).sum()
    }

    /// The number of parameters tuning may change.
    pub fn n_tunable(&self) -> usize {
        self.elements.iter().map(|e| e.kind.n_tunable()).sum()
    }

    /// The plant outputs tracked by K2 elements, in plant order (the entries of r).
    pub fn tracked_outputs(&self) -> Vec<usize> {
        let mut t: Vec<usize> = self
            .elements
            .iter()
            .filter(|e| e.loop_kind == LoopKind::Tracking)
            .flat_map(|e| e.inputs.iter().copied())
            .collect();
        t.sort_unstable();
        t.dedup();
        t
    }
}

/// A first-order performance weight of the textbook form
/// W(s) = (s/M + ω_B)/(s + ω_B A): gain 1/A at DC, 1/M at high frequency, crossing 1 near
/// ω_B. It acts on the SCALED signal (the signal divided by its scale).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WeightSpec {
    /// the plant output (tracking error) or input (control) it weighs
    pub signal: usize,
    /// high-frequency bound M (> 0)
    pub m: f64,
    /// low-frequency bound A (> 0)
    pub a: f64,
    /// ω_B > 0, rad/s
    pub omega_b_rad_s: f64,
}

/// The seed's "Performance Robustness" channels r → W_e e and r → W_u u, closed with a
/// fictitious full complex block.
#[derive(Debug, Clone, Default, Serialize)]
pub struct PerformanceSpec {
    /// weights on tracking errors e_i = r_i − y_i (signal: plant output index)
    pub tracking_error: Vec<WeightSpec>,
    /// weights on plant inputs u_j (signal: plant input index)
    pub control: Vec<WeightSpec>,
}

/// Settings of the `[design]` section.
#[derive(Debug, Clone, Serialize)]
pub struct DesignSettings {
    /// the structure designed when none is asked for (default: the first)
    pub default_structure: String,
    /// stabilization stops once the nominal closed-loop spectral abscissa is below
    /// −margin (rad/s; default 0.01)
    pub stabilization_margin_rad_s: f64,
    /// seeded random starts tried after the initial values (default 20)
    pub random_starts: usize,
    /// tune each D–K design to the stated requirements afterwards (default false)
    pub tune_to_requirements: bool,
}

impl Default for DesignSettings {
    fn default() -> Self {
        Self {
            default_structure: String::new(),
            stabilization_margin_rad_s: 0.01,
            random_starts: 20,
            tune_to_requirements: false,
        }
    }
}

/// The validated `[design]` section.
#[derive(Debug, Clone, Serialize)]
pub struct DesignSpec {
    pub settings: DesignSettings,
    /// the measured plant outputs (indices, plant order; every output when the file does
    /// not list them); every element reads only these
    pub measured: Vec<usize>,
    pub structures: Vec<StructureSpec>,
    pub performance: Option<PerformanceSpec>,
    /// `[[design.requirements]]`, in the file's order (empty when the file states none)
    pub requirements: Vec<super::requirements::RequirementSpec>,
}

impl DesignSpec {
    pub fn structure(&self, name: &str) -> Option<&StructureSpec> {
        self.structures.iter().find(|s| s.name == name)
    }
    pub fn default_structure(&self) -> &StructureSpec {
        self.structure(&self.settings.default_structure)
            .unwrap_or(&self.structures[0])
    }
}
