//! Tunable controller elements. An element reads n_v signals v (measured outputs for K1,
//! tracking errors e = r − y for K2), forms the blend Σ_j k_j v_j and passes it through a
//! filter F(s, θ) of its kind:
//!
//!   gain          H(s) = [k_1 … k_nv]
//!   pi            H(s) = kp + ki / s                       (one integrator, kept at s = 0)
//!   lead_lag      H(s) = (s/z + 1)/(s/p + 1) · k           z, p > 0
//!   roll_off      H(s) = 1/(s/p + 1) · k                   p > 0
//!   second_order  H(s) = (s² + 2ζ_z ω_n s + ω_n²)/(s² + 2ζ_p ω_n s + ω_n²) · k
//!   state_space   H(s) = C (sI − A)⁻¹ B + D,  A = S − L Lᵀ − ε I
//!
//! Everything here is in SCALED signals (v_s = v / scale, u_s = u / scale), the
//! coordinates the D–K iteration works in; [`Coordinate`] maps each tuning coordinate to
//! its physical value.
//!
//! Poles stay in the open left half-plane for every coordinate value, by construction:
//! z, p, ω_n and ζ_p are tuned as their logarithms (p = e^x > 0), and the state-space A
//! is tuned through S (skew-symmetric) and L (lower triangular), so that
//! A + Aᵀ = −2 (L Lᵀ + ε I) ≺ 0 and every eigenvalue of A has real part ≤ −ε. Every
//! Hurwitz A is similar to such a matrix (through the Lyapunov solution P of
//! Aᵀ P + P A = −I), so the parametrization loses no stable state-space block. A PI's
//! integrator is the one pole on the axis, as the kind asks.
//!
//! Each element gives its response H(jω, x) with the exact ∂H/∂x_i in closed form (from
//! the formulas above, not from the realization) and a realization (A, B, C, D) with its
//! exact derivatives; tests check both against each other and against finite differences.

#![allow(non_snake_case)]

use crate::linalg::{c64, CMat, RMat};
use crate::problem::design::{ElementKindSpec, ElementSpec, LoopKind, MatrixSpec, ParamSpec};
use crate::synthesis::SynthesisError;
use faer::linalg::solvers::DenseSolveCore;
use faer::prelude::Solve;
use faer::Mat;
use serde::Serialize;

pub use crate::problem::design::STATE_SPACE_EPSILON;

/// How a tuning coordinate x maps to the parameter's physical value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "map", rename_all = "snake_case")]
pub enum CoordinateMap {
    /// physical = scale · x (a gain in scaled signals: scale = S_u / S_v)
    Linear { scale: f64 },
    /// physical = e^x (a pole, zero, natural frequency or pole damping: always > 0)
    Log,
}

impl CoordinateMap {
    pub fn to_physical(self, x: f64) -> f64 {
        match self {
            CoordinateMap::Linear { scale } => scale * x,
            CoordinateMap::Log => x.exp(),
        }
    }
    pub fn from_physical(self, v: f64) -> f64 {
        match self {
            CoordinateMap::Linear { scale } => v / scale,
            CoordinateMap::Log => v.ln(),
        }
    }
    /// The image of a physical bound (a Log lower bound of 0 becomes −∞).
    fn bound(self, v: f64) -> f64 {
        match self {
            CoordinateMap::Linear { scale } => v / scale,
            CoordinateMap::Log if v <= 0.0 => f64::NEG_INFINITY,
            CoordinateMap::Log => v.ln(),
        }
    }
}

/// One tuning coordinate: its name, map, start and bounds (in coordinates).
#[derive(Debug, Clone, Serialize)]
pub struct Coordinate {
    /// `element.parameter` or `element.parameter[signal]`
    pub label: String,
    pub map: CoordinateMap,
    pub initial: f64,
    pub lower: f64,
    pub upper: f64,
    pub fixed: bool,
}

impl Coordinate {
    fn from_param(label: String, map: CoordinateMap, p: &ParamSpec) -> Self {
        let (mut lower, mut upper) = (map.bound(p.lower), map.bound(p.upper));
        if lower > upper {
            // a negative scale reverses the order of the bounds
            std::mem::swap(&mut lower, &mut upper);
        }
        Self {
            label,
            map,
            initial: map.from_physical(p.initial),
            lower,
            upper,
            fixed: p.fixed,
        }
    }
    fn internal(label: String, initial: f64, fixed: bool) -> Self {
        Self {
            label,
            map: CoordinateMap::Linear { scale: 1.0 },
            initial,
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            fixed,
        }
    }
}

/// A state-space realization (A, B, C, D) in scaled signals.
#[derive(Debug, Clone)]
pub struct Realization {
    pub A: RMat,
    pub B: RMat,
    pub C: RMat,
    pub D: RMat,
}

impl Realization {
    pub fn zeros(n: usize, inputs: usize, outputs: usize) -> Self {
        Self {
            A: Mat::zeros(n, n),
            B: Mat::zeros(n, inputs),
            C: Mat::zeros(outputs, n),
            D: Mat::zeros(outputs, inputs),
        }
    }
    /// C (sI − A)⁻¹ B + D.
    pub fn response(&self, s: c64) -> CMat {
        let n = self.A.nrows();
        let (p, m) = (self.D.nrows(), self.D.ncols());
        let mut h = Mat::from_fn(p, m, |i, j| c64::new(self.D[(i, j)], 0.0));
        if n == 0 {
            return h;
        }
        let sia = Mat::from_fn(n, n, |i, j| {
            (if i == j { s } else { c64::new(0.0, 0.0) }) - c64::new(self.A[(i, j)], 0.0)
        });
        let b = Mat::from_fn(n, m, |i, j| c64::new(self.B[(i, j)], 0.0));
        let x = sia.partial_piv_lu().solve(&b);
        for i in 0..p {
            for j in 0..m {
                for l in 0..n {
                    h[(i, j)] += self.C[(i, l)] * x[(l, j)];
                }
            }
        }
        h
    }
}

/// The shape of a state-space element's coordinates.
#[derive(Debug, Clone)]
pub struct StateSpaceShape {
    pub order: usize,
    pub outputs: usize,
}

impl StateSpaceShape {
    fn n_skew(&self) -> usize {
        self.order * (self.order.saturating_sub(1)) / 2
    }
    fn n_chol(&self) -> usize {
        self.order * (self.order + 1) / 2
    }
    /// A = S − L Lᵀ − ε I from the first n(n−1)/2 + n(n+1)/2 coordinates.
    fn a_matrix(&self, x: &[f64]) -> (RMat, RMat) {
        let n = self.order;
        let (S, L) = self.s_and_l(x);
        let A = Mat::from_fn(n, n, |i, j| {
            S[(i, j)]
                - (0..n).map(|l| L[(i, l)] * L[(j, l)]).sum::<f64>()
                - if i == j { STATE_SPACE_EPSILON } else { 0.0 }
        });
        (A, L)
    }
    fn s_and_l(&self, x: &[f64]) -> (RMat, RMat) {
        let n = self.order;
        let mut S = Mat::zeros(n, n);
        let mut L = Mat::zeros(n, n);
        let mut k = 0;
        for i in 0..n {
            for j in i + 1..n {
                S[(i, j)] = x[k];
                S[(j, i)] = -x[k];
                k += 1;
            }
        }
        for i in 0..n {
            for j in 0..=i {
                L[(i, j)] = x[k];
                k += 1;
            }
        }
        (S, L)
    }
    /// ∂A/∂x_k for the A-coordinates k < n_skew + n_chol.
    fn a_derivative(&self, L: &RMat, k: usize) -> RMat {
        let n = self.order;
        let mut dA = Mat::zeros(n, n);
        if k < self.n_skew() {
            let mut c = 0;
            for i in 0..n {
                for j in i + 1..n {
                    if c == k {
                        dA[(i, j)] = 1.0;
                        dA[(j, i)] = -1.0;
                    }
                    c += 1;
                }
            }
            return dA;
        }
        // L = Σ x E_ij: d(L Lᵀ) = E_ij Lᵀ + L E_ji
        let mut c = self.n_skew();
        for i in 0..n {
            for j in 0..=i {
                if c == k {
                    for l in 0..n {
                        dA[(i, l)] -= L[(l, j)];
                        dA[(l, i)] -= L[(l, j)];
                    }
                }
                c += 1;
            }
        }
        dA
    }
}

/// The kind of an element, with what its coordinates mean.
#[derive(Debug, Clone)]
pub enum Kind {
    Gain,
    Pi,
    LeadLag,
    RollOff,
    SecondOrder,
    StateSpace(StateSpaceShape),
}

impl Kind {
    pub fn as_str(&self) -> &'static str {
        match self {
            Kind::Gain => "gain",
            Kind::Pi => "pi",
            Kind::LeadLag => "lead_lag",
            Kind::RollOff => "roll_off",
            Kind::SecondOrder => "second_order",
            Kind::StateSpace(_) => "state_space",
        }
    }
}

/// One tunable element in scaled signals.
#[derive(Debug, Clone)]
pub struct Element {
    pub name: String,
    pub loop_kind: LoopKind,
    /// plant outputs read (for K2: tracked outputs)
    pub inputs: Vec<usize>,
    /// plant inputs driven
    pub outputs: Vec<usize>,
    pub kind: Kind,
    /// the element's tuning coordinates, in the order its formulas use
    pub coordinates: Vec<Coordinate>,
}

/// Scaled coordinates of a gain k (physical) from plant input `u` driven by signal `v`:
/// k_s = k · S_v / S_u, so physical = (S_u / S_v) · k_s.
fn gain_map(input_scale: f64, signal_scale: f64) -> CoordinateMap {
    CoordinateMap::Linear {
        scale: input_scale / signal_scale,
    }
}

impl Element {
    /// Builds the element from its validated spec; `input_scales` are the plant inputs'
    /// scales (S_u), `output_scales` the plant outputs' (S_v).
    pub fn from_spec(
        spec: &ElementSpec,
        input_scales: &[f64],
        output_scales: &[f64],
        output_names: &[String],
    ) -> Result<Self, SynthesisError> {
        let nv = spec.inputs.len();
        let name = &spec.name;
        let su = input_scales[spec.outputs[0]];
        let gains = |what: &str, ps: &[ParamSpec]| -> Vec<Coordinate> {
            ps.iter()
                .zip(&spec.inputs)
                .map(|(p, &j)| {
                    Coordinate::from_param(
                        format!("{name}.{what}[{}]", output_names[j]),
                        gain_map(su, output_scales[j]),
                        p,
                    )
                })
                .collect()
        };
        let log = |what: &str, p: &ParamSpec| {
            Coordinate::from_param(format!("{name}.{what}"), CoordinateMap::Log, p)
        };
        let (kind, coordinates) = match &spec.kind {
            ElementKindSpec::Gain { gain } => (Kind::Gain, gains("gain", gain)),
            ElementKindSpec::Pi { kp, ki } => {
                let mut c = gains("kp", kp);
                c.extend(gains("ki", ki));
                (Kind::Pi, c)
            }
            ElementKindSpec::LeadLag {
                gain,
                zero_rad_s,
                pole_rad_s,
            } => {
                let mut c = gains("gain", gain);
                c.push(log("zero_rad_s", zero_rad_s));
                c.push(log("pole_rad_s", pole_rad_s));
                (Kind::LeadLag, c)
            }
            ElementKindSpec::RollOff { gain, pole_rad_s } => {
                let mut c = gains("gain", gain);
                c.push(log("pole_rad_s", pole_rad_s));
                (Kind::RollOff, c)
            }
            ElementKindSpec::SecondOrder {
                gain,
                omega_n_rad_s,
                zeta_zero,
                zeta_pole,
            } => {
                let mut c = gains("gain", gain);
                c.push(log("omega_n_rad_s", omega_n_rad_s));
                c.push(Coordinate::from_param(
                    format!("{name}.zeta_zero"),
                    CoordinateMap::Linear { scale: 1.0 },
                    zeta_zero,
                ));
                c.push(log("zeta_pole", zeta_pole));
                (Kind::SecondOrder, c)
            }
            ElementKindSpec::StateSpace { order, A, B, C, D } => {
                let shape = StateSpaceShape {
                    order: *order,
                    outputs: spec.outputs.len(),
                };
                let sv: Vec<f64> = spec.inputs.iter().map(|&j| output_scales[j]).collect();
                let su: Vec<f64> = spec.outputs.iter().map(|&i| input_scales[i]).collect();
                let c = state_space_coordinates(name, &shape, nv, A, B, C, D, &sv, &su)?;
                (Kind::StateSpace(shape), c)
            }
        };
        debug_assert!(!coordinates.is_empty() || nv == 0);
        Ok(Self {
            name: name.clone(),
            loop_kind: spec.loop_kind,
            inputs: spec.inputs.clone(),
            outputs: spec.outputs.clone(),
            kind,
            coordinates,
        })
    }

    pub fn n_coordinates(&self) -> usize {
        self.coordinates.len()
    }

    /// Number of controller states.
    pub fn order(&self) -> usize {
        match &self.kind {
            Kind::Gain => 0,
            Kind::Pi | Kind::LeadLag | Kind::RollOff => 1,
            Kind::SecondOrder => 2,
            Kind::StateSpace(s) => s.order,
        }
    }

    fn n_signals(&self) -> usize {
        self.inputs.len()
    }

    /// H(s, x), outputs × inputs, in scaled signals.
    pub fn response(&self, x: &[f64], s: c64) -> CMat {
        let nv = self.n_signals();
        match &self.kind {
            Kind::StateSpace(_) => self.realization(x).response(s),
            Kind::Pi => Mat::from_fn(1, nv, |_, j| x[j] + x[nv + j] / s),
            _ => {
                let f = self.filter(x, s);
                Mat::from_fn(1, nv, |_, j| f * x[j])
            }
        }
    }

    /// The SISO filter F(s) of the blend kinds (1 for a gain).
    fn filter(&self, x: &[f64], s: c64) -> c64 {
        let nv = self.n_signals();
        let one = c64::new(1.0, 0.0);
        match &self.kind {
            Kind::Gain => one,
            Kind::LeadLag => {
                let (z, p) = (x[nv].exp(), x[nv + 1].exp());
                (s / z + one) / (s / p + one)
            }
            Kind::RollOff => one / (s / x[nv].exp() + one),
            Kind::SecondOrder => {
                let (w, zz, zp) = (x[nv].exp(), x[nv + 1], x[nv + 2].exp());
                (s * s + s * (2.0 * zz * w) + w * w) / (s * s + s * (2.0 * zp * w) + w * w)
            }
            Kind::Pi | Kind::StateSpace(_) => unreachable!("not a blend-and-filter kind"),
        }
    }

    /// ∂H/∂x_i for every coordinate i, each outputs × inputs (scaled signals).
    pub fn response_derivatives(&self, x: &[f64], s: c64) -> Vec<CMat> {
        let nv = self.n_signals();
        let zero = c64::new(0.0, 0.0);
        let unit = |j: usize, v: c64| Mat::from_fn(1, nv, |_, c| if c == j { v } else { zero });
        let blend = |dF: c64| Mat::from_fn(1, nv, |_, c| dF * x[c]);
        let one = c64::new(1.0, 0.0);
        match &self.kind {
            Kind::Pi => (0..nv)
                .map(|j| unit(j, one))
                .chain((0..nv).map(|j| unit(j, one / s)))
                .collect(),
            Kind::StateSpace(shape) => self.state_space_response_derivatives(shape, x, s),
            _ => {
                let f = self.filter(x, s);
                let mut out: Vec<CMat> = (0..nv).map(|j| unit(j, f)).collect();
                match &self.kind {
                    Kind::Gain => {}
                    Kind::LeadLag => {
                        let (z, p) = (x[nv].exp(), x[nv + 1].exp());
                        let den = s / p + one;
                        // z ∂/∂z and p ∂/∂p of (s/z + 1)/(s/p + 1)
                        out.push(blend(-(s / z) / den));
                        out.push(blend((s / z + one) * (s / p) / (den * den)));
                    }
                    Kind::RollOff => {
                        let p = x[nv].exp();
                        let den = s / p + one;
                        out.push(blend((s / p) / (den * den)));
                    }
                    Kind::SecondOrder => {
                        let (w, zz, zp) = (x[nv].exp(), x[nv + 1], x[nv + 2].exp());
                        let num = s * s + s * (2.0 * zz * w) + w * w;
                        let den = s * s + s * (2.0 * zp * w) + w * w;
                        // ω ∂/∂ω, ∂/∂ζ_z, ζ_p ∂/∂ζ_p
                        let dnum_w = s * (2.0 * zz * w) + 2.0 * w * w;
                        let dden_w = s * (2.0 * zp * w) + 2.0 * w * w;
                        out.push(blend((dnum_w * den - num * dden_w) / (den * den)));
                        out.push(blend(s * (2.0 * w) / den));
                        out.push(blend(-num * s * (2.0 * zp * w) / (den * den)));
                    }
                    Kind::Pi | Kind::StateSpace(_) => unreachable!(),
                }
                out
            }
        }
    }

    fn state_space_response_derivatives(
        &self,
        shape: &StateSpaceShape,
        x: &[f64],
        s: c64,
    ) -> Vec<CMat> {
        let (n, nv, no) = (shape.order, self.n_signals(), shape.outputs);
        let r = self.realization(x);
        let (_, L) = shape.a_matrix(x);
        let cplx = |m: &RMat| Mat::from_fn(m.nrows(), m.ncols(), |i, j| c64::new(m[(i, j)], 0.0));
        let sia = Mat::from_fn(n, n, |i, j| {
            (if i == j { s } else { c64::new(0.0, 0.0) }) - c64::new(r.A[(i, j)], 0.0)
        });
        let lu = sia.partial_piv_lu();
        let RB = lu.solve(cplx(&r.B)); // (sI − A)⁻¹ B, n × nv
        let CR = lu
            .solve_transpose(cplx(&r.C).transpose())
            .transpose()
            .to_owned(); // C (sI − A)⁻¹, no × n
        let na = shape.n_skew() + shape.n_chol();
        let mut out = Vec::with_capacity(self.n_coordinates());
        for k in 0..na {
            let dA = cplx(&shape.a_derivative(&L, k));
            out.push(&CR * &dA * &RB);
        }
        for i in 0..n {
            for j in 0..nv {
                out.push(Mat::from_fn(no, nv, |a, b| {
                    if b == j {
                        CR[(a, i)]
                    } else {
                        c64::new(0.0, 0.0)
                    }
                }));
            }
        }
        for i in 0..no {
            for j in 0..n {
                out.push(Mat::from_fn(no, nv, |a, b| {
                    if a == i {
                        RB[(j, b)]
                    } else {
                        c64::new(0.0, 0.0)
                    }
                }));
            }
        }
        for i in 0..no {
            for j in 0..nv {
                out.push(Mat::from_fn(no, nv, |a, b| {
                    c64::new(if a == i && b == j { 1.0 } else { 0.0 }, 0.0)
                }));
            }
        }
        out
    }

    /// A realization (A, B, C, D) of H(s, x), scaled signals.
    pub fn realization(&self, x: &[f64]) -> Realization {
        let nv = self.n_signals();
        let row = |off: usize| Mat::from_fn(1, nv, |_, j| x[off + j]);
        let scalar = |v: f64| Mat::from_fn(1, 1, |_, _| v);
        match &self.kind {
            Kind::Gain => Realization {
                A: Mat::zeros(0, 0),
                B: Mat::zeros(0, nv),
                C: Mat::zeros(1, 0),
                D: row(0),
            },
            Kind::Pi => Realization {
                A: scalar(0.0),
                B: row(nv),
                C: scalar(1.0),
                D: row(0),
            },
            Kind::LeadLag => {
                // F = p/z + (p − p²/z)/(s + p)
                let (z, p) = (x[nv].exp(), x[nv + 1].exp());
                Realization {
                    A: scalar(-p),
                    B: row(0),
                    C: scalar(p - p * p / z),
                    D: Mat::from_fn(1, nv, |_, j| p / z * x[j]),
                }
            }
            Kind::RollOff => {
                let p = x[nv].exp();
                Realization {
                    A: scalar(-p),
                    B: row(0),
                    C: scalar(p),
                    D: Mat::zeros(1, nv),
                }
            }
            Kind::SecondOrder => {
                // ẋ1 = x2, ẋ2 = −ω² x1 − 2ζ_p ω x2 + kᵀv, u = 2(ζ_z − ζ_p) ω x2 + kᵀv
                let (w, zz, zp) = (x[nv].exp(), x[nv + 1], x[nv + 2].exp());
                let mut A = Mat::zeros(2, 2);
                A[(0, 1)] = 1.0;
                A[(1, 0)] = -w * w;
                A[(1, 1)] = -2.0 * zp * w;
                let B = Mat::from_fn(2, nv, |i, j| if i == 1 { x[j] } else { 0.0 });
                let mut C = Mat::zeros(1, 2);
                C[(0, 1)] = 2.0 * (zz - zp) * w;
                Realization { A, B, C, D: row(0) }
            }
            Kind::StateSpace(shape) => {
                let (n, no) = (shape.order, shape.outputs);
                let (A, _) = shape.a_matrix(x);
                let mut k = shape.n_skew() + shape.n_chol();
                let mut take = |r: usize, c: usize| {
                    let m = Mat::from_fn(r, c, |i, j| x[k + i * c + j]);
                    k += r * c;
                    m
                };
                let B = take(n, nv);
                let C = take(no, n);
                let D = take(no, nv);
                Realization { A, B, C, D }
            }
        }
    }

    /// ∂(A, B, C, D)/∂x_i for every coordinate i.
    // indexed loops: each line is one entry of the derivative formulas
    #[allow(clippy::needless_range_loop)]
    pub fn realization_derivatives(&self, x: &[f64]) -> Vec<Realization> {
        let nv = self.n_signals();
        let (n, no) = (self.order(), self.realization_outputs());
        let mut out: Vec<Realization> = (0..self.n_coordinates())
            .map(|_| Realization::zeros(n, nv, no))
            .collect();
        match &self.kind {
            Kind::Gain => (0..nv).for_each(|j| out[j].D[(0, j)] = 1.0),
            Kind::Pi => (0..nv).for_each(|j| {
                out[j].D[(0, j)] = 1.0;
                out[nv + j].B[(0, j)] = 1.0;
            }),
            Kind::LeadLag => {
                let (z, p) = (x[nv].exp(), x[nv + 1].exp());
                for j in 0..nv {
                    out[j].B[(0, j)] = 1.0;
                    out[j].D[(0, j)] = p / z;
                }
                // z ∂/∂z
                out[nv].C[(0, 0)] = p * p / z;
                for j in 0..nv {
                    out[nv].D[(0, j)] = -p / z * x[j];
                }
                // p ∂/∂p
                out[nv + 1].A[(0, 0)] = -p;
                out[nv + 1].C[(0, 0)] = p - 2.0 * p * p / z;
                for j in 0..nv {
                    out[nv + 1].D[(0, j)] = p / z * x[j];
                }
            }
            Kind::RollOff => {
                let p = x[nv].exp();
                (0..nv).for_each(|j| out[j].B[(0, j)] = 1.0);
                out[nv].A[(0, 0)] = -p;
                out[nv].C[(0, 0)] = p;
            }
            Kind::SecondOrder => {
                let (w, zz, zp) = (x[nv].exp(), x[nv + 1], x[nv + 2].exp());
                for j in 0..nv {
                    out[j].B[(1, j)] = 1.0;
                    out[j].D[(0, j)] = 1.0;
                }
                // ω ∂/∂ω
                out[nv].A[(1, 0)] = -2.0 * w * w;
                out[nv].A[(1, 1)] = -2.0 * zp * w;
                out[nv].C[(0, 1)] = 2.0 * (zz - zp) * w;
                // ∂/∂ζ_z
                out[nv + 1].C[(0, 1)] = 2.0 * w;
                // ζ_p ∂/∂ζ_p
                out[nv + 2].A[(1, 1)] = -2.0 * zp * w;
                out[nv + 2].C[(0, 1)] = -2.0 * zp * w;
            }
            Kind::StateSpace(shape) => {
                let (_, L) = shape.a_matrix(x);
                let na = shape.n_skew() + shape.n_chol();
                for (k, o) in out.iter_mut().enumerate().take(na) {
                    o.A = shape.a_derivative(&L, k);
                }
                let mut k = na;
                for i in 0..n {
                    for j in 0..nv {
                        out[k].B[(i, j)] = 1.0;
                        k += 1;
                    }
                }
                for i in 0..no {
                    for j in 0..n {
                        out[k].C[(i, j)] = 1.0;
                        k += 1;
                    }
                }
                for i in 0..no {
                    for j in 0..nv {
                        out[k].D[(i, j)] = 1.0;
                        k += 1;
                    }
                }
            }
        }
        out
    }

    fn realization_outputs(&self) -> usize {
        match &self.kind {
            Kind::StateSpace(s) => s.outputs,
            _ => 1,
        }
    }
}

/// Coordinates of a state-space element: A through (S, L) after a similarity transform
/// T that makes A + Aᵀ ≺ −2εI, then B, C, D in scaled signals (row-major).
#[allow(clippy::too_many_arguments)]
fn state_space_coordinates(
    name: &str,
    shape: &StateSpaceShape,
    nv: usize,
    A: &MatrixSpec,
    B: &MatrixSpec,
    C: &MatrixSpec,
    D: &MatrixSpec,
    signal_scales: &[f64],
    input_scales: &[f64],
) -> Result<Vec<Coordinate>, SynthesisError> {
    let n = shape.order;
    let no = shape.outputs;
    // scaled signals: B_s = B S_v, C_s = S_u⁻¹ C, D_s = S_u⁻¹ D S_v
    let mut Bs = Mat::from_fn(n, nv, |i, j| B.initial[(i, j)] * signal_scales[j]);
    let mut Cs = Mat::from_fn(no, n, |i, j| C.initial[(i, j)] / input_scales[i]);
    let Ds = Mat::from_fn(no, nv, |i, j| {
        D.initial[(i, j)] * signal_scales[j] / input_scales[i]
    });
    let mut At = A.initial.clone();
    let patterned = |m: &MatrixSpec| m.pattern.iter().flatten().any(|&b| !b);
    let sym = |a: &RMat| {
        Mat::from_fn(n, n, |i, j| {
            -(a[(i, j)] + a[(j, i)]) / 2.0 - if i == j { STATE_SPACE_EPSILON } else { 0.0 }
        })
    };
    let mut L = sym(&At)
        .llt(faer::Side::Lower)
        .ok()
        .map(|c| c.L().to_owned());
    if L.is_none() {
        if patterned(B) || patterned(C) {
            return Err(SynthesisError::StateSpaceCoordinates {
                element: name.to_string(),
                reason: "with a sparsity pattern on B or C the initial A must satisfy A + Aᵀ ≺ 0 \
                         (the state coordinates cannot be changed without breaking the pattern)"
                    .into(),
            });
        }
        let T = lyapunov_transform(&At).ok_or_else(|| SynthesisError::StateSpaceCoordinates {
            element: name.to_string(),
            reason: "the initial A is not Hurwitz enough to be written as S − L Lᵀ − εI".into(),
        })?;
        let Tinv = T.partial_piv_lu().inverse();
        At = &T * &At * &Tinv;
        Bs = &T * &Bs;
        Cs = &Cs * &Tinv;
        L = sym(&At)
            .llt(faer::Side::Lower)
            .ok()
            .map(|c| c.L().to_owned());
    }
    let L = L.ok_or_else(|| SynthesisError::StateSpaceCoordinates {
        element: name.to_string(),
        reason: format!(
            "the initial A has an eigenvalue with real part above −{STATE_SPACE_EPSILON}"
        ),
    })?;
    let mut c = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            c.push(Coordinate::internal(
                format!("{name}.A.S[{},{}]", i + 1, j + 1),
                (At[(i, j)] - At[(j, i)]) / 2.0,
                A.fixed,
            ));
        }
    }
    for i in 0..n {
        for j in 0..=i {
            c.push(Coordinate::internal(
                format!("{name}.A.L[{},{}]", i + 1, j + 1),
                L[(i, j)],
                A.fixed,
            ));
        }
    }
    let free = |m: &MatrixSpec, i: usize, j: usize| {
        !m.fixed
            && m.pattern
                .get(i)
                .and_then(|r| r.get(j))
                .copied()
                .unwrap_or(true)
    };
    for (what, spec, vals) in [("B", B, &Bs), ("C", C, &Cs), ("D", D, &Ds)] {
        for i in 0..vals.nrows() {
            for j in 0..vals.ncols() {
                c.push(Coordinate::internal(
                    format!("{name}.{what}[{},{}]", i + 1, j + 1),
                    vals[(i, j)],
                    !free(spec, i, j),
                ));
            }
        }
    }
    Ok(c)
}

/// T with T A T⁻¹ + (T A T⁻¹)ᵀ ≺ 0: P = Tᵀ T solves Aᵀ P + P A = −I (None if A is not
/// Hurwitz).
fn lyapunov_transform(A: &RMat) -> Option<RMat> {
    let n = A.nrows();
    // vec(Aᵀ P + P A) = (I ⊗ Aᵀ + Aᵀ ⊗ I) vec(P), column-major vec
    let K = Mat::from_fn(n * n, n * n, |r, c| {
        let (i, j) = (r % n, r / n);
        let (k, l) = (c % n, c / n);
        let mut v = 0.0;
        if l == j {
            v += A[(k, i)];
        }
        if k == i {
            v += A[(l, j)];
        }
        v
    });
    let rhs = Mat::from_fn(n * n, 1, |r, _| if r % n == r / n { -1.0 } else { 0.0 });
    let p = K.partial_piv_lu().solve(&rhs);
    let P = Mat::from_fn(n, n, |i, j| (p[(i + j * n, 0)] + p[(j + i * n, 0)]) / 2.0);
    if !(0..n * n).all(|k| p[(k, 0)].is_finite()) {
        return None;
    }
    let llt = P.llt(faer::Side::Lower).ok()?;
    Some(llt.L().transpose().to_owned())
}
