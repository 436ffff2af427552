//! The exact linear fractional transformation (LFT) of one rational matrix-entry
//! expression ([`super::expr`]): for multipliers 1 + δ_i = 1 + range_i δ̃_i with the
//! normalized |δ̃_i| ≤ 1 (the box of the stated ranges),
//!
//!   s(δ̃) = d + c Δ̃ (I − D Δ̃)⁻¹ b,   Δ̃ = diag(δ̃_{p(1)}, …, δ̃_{p(r)}),
//!
//! an upper LFT F_u([D b; c d], Δ̃) whose channel k carries parameter p(k). It is built
//! step by step along the compiled tape with the LFT arithmetic of uncertain real
//! objects (Zhou, Doyle & Glover, *Robust and Optimal Control*, §10.2):
//!
//! - constant k: no channel, d = k; multiplier i: one channel, D = 0, b = 1, c = range_i,
//!   d = 1;
//! - sum: channels side by side (D block diagonal, b stacked, c side by side, d added);
//! - product s₁ s₂ (series connection, s₂ on the input side):
//!   D = [D₁ b₁c₂; 0 D₂], b = [b₁d₂; b₂], c = [c₁ d₁c₂], d = d₁d₂;
//! - inverse 1/s (needs d = s(0) ≠ 0): D − b c/d, b/d, −c/d, 1/d; a quotient is a product
//!   with an inverse, and s⁻ⁿ the inverse of sⁿ;
//! - integer power sⁿ, n > 0: the product of n copies (repetition n·r before reduction).
//!
//! det(I − D Δ̃) is the product of the normalized denominators s_k(δ̃)/s_k(0) of the
//! inverses (a product or sum is block triangular), so the LFT is well posed over the whole
//! box exactly when no denominator vanishes there. That is proved for each quotient by
//! interval arithmetic with bisection ([`DENOMINATOR_BOXES`] sub-boxes at most); a
//! denominator that changes sign, or cannot be proved nonzero, is an error naming the
//! step. Non-integer and variable exponents have no finite LFT and are errors too.
//! Repetitions are not reduced here: `uncertainty::exact_lft` reduces the assembled
//! matrix LFT. [`expr_polynomial`] expands the same tape into monomials of δ̃ when the
//! expression is a polynomial, so that `uncertainty::exact_lft` can write every entry's
//! products in one parameter order.

#![allow(non_snake_case)]

use super::expr::{CompiledExpr, Location, TapeOp, TapeOperand, TapeStep};
use crate::linalg::RMat;
use faer::Mat;
use thiserror::Error;

/// Largest number of sub-boxes the proof that a denominator has no zero in the box may
/// examine before it gives up (each is one interval evaluation of the tape).
pub const DENOMINATOR_BOXES: usize = 4096;

/// What a variable of the expression stands for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LftVariable {
    /// 1 + δ_i = 1 + range δ̃_i with |δ̃_i| ≤ 1
    Multiplier { parameter: usize, range: f64 },
    /// a fixed value (the entry's nominal value X0)
    Constant(f64),
}

/// Why an expression has no exact LFT (or none this construction can prove well posed).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ExprLftError {
    #[error("the exponent {exponent} at {at}{} is not an integer: x^p with non-integer p is not rational, so it has no exact LFT", in_def(.definition))]
    NonIntegerExponent {
        definition: Option<String>,
        at: Location,
        exponent: f64,
    },
    #[error("the exponent at {at}{} depends on the parameters: x^y is not rational, so it has no exact LFT", in_def(.definition))]
    VariableExponent {
        definition: Option<String>,
        at: Location,
    },
    #[error("the denominator of '{op}' at {at}{} {how} inside the parameter box, at δ = [{}] (relative variations): the LFT is not well posed there", in_def(.definition), fmt_delta(.delta))]
    DenominatorVanishes {
        op: char,
        definition: Option<String>,
        at: Location,
        /// "is zero" or "changes sign"
        how: &'static str,
        /// δ_i (not normalized), one per parameter
        delta: Vec<f64>,
    },
    #[error("the denominator of '{op}' at {at}{} could not be proved nonzero over the parameter box (interval arithmetic on {boxes} sub-boxes did not exclude 0)", in_def(.definition))]
    DenominatorNotProven {
        op: char,
        definition: Option<String>,
        at: Location,
        boxes: usize,
    },
}

impl ExprLftError {
    /// The definition whose text holds the offending step, if any.
    pub fn definition(&self) -> Option<&str> {
        match self {
            ExprLftError::NonIntegerExponent { definition, .. }
            | ExprLftError::VariableExponent { definition, .. }
            | ExprLftError::DenominatorVanishes { definition, .. }
            | ExprLftError::DenominatorNotProven { definition, .. } => definition.as_deref(),
        }
    }
    /// Where the offending step is, within its text (see [`ExprLftError::definition`]).
    pub fn location(&self) -> Location {
        match self {
            ExprLftError::NonIntegerExponent { at, .. }
            | ExprLftError::VariableExponent { at, .. }
            | ExprLftError::DenominatorVanishes { at, .. }
            | ExprLftError::DenominatorNotProven { at, .. } => *at,
        }
    }
}

fn in_def(d: &Option<String>) -> String {
    match d {
        Some(d) => format!(" in definition '{d}'"),
        None => String::new(),
    }
}

fn fmt_delta(d: &[f64]) -> String {
    d.iter()
        .map(|x| format!("{x:.6}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// s(δ̃) = d + c Δ̃ (I − D Δ̃)⁻¹ b with channel k carrying parameter `channel_parameter[k]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarLft {
    pub channel_parameter: Vec<usize>,
    /// r×r
    pub D: RMat,
    /// r
    pub b: Vec<f64>,
    /// r
    pub c: Vec<f64>,
    pub d: f64,
}

impl ScalarLft {
    pub fn constant(k: f64) -> Self {
        Self {
            channel_parameter: Vec::new(),
            D: Mat::zeros(0, 0),
            b: Vec::new(),
            c: Vec::new(),
            d: k,
        }
    }

    /// 1 + range δ̃ for parameter `parameter`.
    pub fn multiplier(parameter: usize, range: f64) -> Self {
        Self {
            channel_parameter: vec![parameter],
            D: Mat::zeros(1, 1),
            b: vec![1.0],
            c: vec![range],
            d: 1.0,
        }
    }

    /// Number of channels r (the size of Δ̃).
    pub fn size(&self) -> usize {
        self.b.len()
    }

    fn scaled(mut self, k: f64) -> Self {
        self.c.iter_mut().for_each(|x| *x *= k);
        self.d *= k;
        self
    }

    fn sum(a: &Self, b: &Self, sign: f64) -> Self {
        let (r1, r2) = (a.size(), b.size());
        Self {
            channel_parameter: [a.channel_parameter.as_slice(), &b.channel_parameter].concat(),
            D: Mat::from_fn(r1 + r2, r1 + r2, |i, j| match (i < r1, j < r1) {
                (true, true) => a.D[(i, j)],
                (false, false) => b.D[(i - r1, j - r1)],
                _ => 0.0,
            }),
            b: [a.b.as_slice(), &b.b].concat(),
            c: a.c
                .iter()
                .copied()
                .chain(b.c.iter().map(|x| sign * x))
                .collect(),
            d: a.d + sign * b.d,
        }
    }

    /// s₁·s₂ as a series connection (s₂ on the input side).
    fn product(a: &Self, b: &Self) -> Self {
        if a.size() == 0 {
            return b.clone().scaled(a.d);
        }
        if b.size() == 0 {
            return a.clone().scaled(b.d);
        }
        let (r1, r2) = (a.size(), b.size());
        Self {
            channel_parameter: [a.channel_parameter.as_slice(), &b.channel_parameter].concat(),
            D: Mat::from_fn(r1 + r2, r1 + r2, |i, j| match (i < r1, j < r1) {
                (true, true) => a.D[(i, j)],
                (true, false) => a.b[i] * b.c[j - r1],
                (false, true) => 0.0,
                (false, false) => b.D[(i - r1, j - r1)],
            }),
            b: a.b
                .iter()
                .map(|x| x * b.d)
                .chain(b.b.iter().copied())
                .collect(),
            c: a.c
                .iter()
                .copied()
                .chain(b.c.iter().map(|x| a.d * x))
                .collect(),
            d: a.d * b.d,
        }
    }

    /// 1/s; the caller has checked that s has no zero in the box, so d = s(0) ≠ 0.
    fn inverse(&self) -> Self {
        let r = self.size();
        let d = self.d;
        Self {
            channel_parameter: self.channel_parameter.clone(),
            D: Mat::from_fn(r, r, |i, j| self.D[(i, j)] - self.b[i] * self.c[j] / d),
            b: self.b.iter().map(|x| x / d).collect(),
            c: self.c.iter().map(|x| -x / d).collect(),
            d: 1.0 / d,
        }
    }

    fn power(&self, n: u32) -> Self {
        let mut out = ScalarLft::constant(1.0);
        for _ in 0..n {
            out = ScalarLft::product(&out, self);
        }
        out
    }

    /// s(δ̃) for normalized parameter values (one per parameter), or None if I − D Δ̃ is
    /// singular there.
    pub fn eval(&self, delta_normalized: &[f64]) -> Option<f64> {
        let r = self.size();
        if r == 0 {
            return Some(self.d);
        }
        let dd: Vec<f64> = self
            .channel_parameter
            .iter()
            .map(|&p| delta_normalized[p])
            .collect();
        let lhs = Mat::from_fn(r, r, |i, j| {
            (if i == j { 1.0 } else { 0.0 }) - self.D[(i, j)] * dd[j]
        });
        let x = crate::linalg::solve_real(&lhs, &Mat::from_fn(r, 1, |i, _| self.b[i]))?;
        Some(self.d + (0..r).map(|k| self.c[k] * dd[k] * x[(k, 0)]).sum::<f64>())
    }
}

/// The exact LFT of `expr`, whose variable slot `j` stands for `variables[j]`.
pub fn expr_lft(expr: &CompiledExpr, variables: &[LftVariable]) -> Result<ScalarLft, ExprLftError> {
    let steps = expr.steps();
    let n_params = variables
        .iter()
        .filter_map(|v| match v {
            LftVariable::Multiplier { parameter, .. } => Some(parameter + 1),
            LftVariable::Constant(_) => None,
        })
        .max()
        .unwrap_or(0);
    let mut done: Vec<ScalarLft> = Vec::with_capacity(steps.len());
    let get = |o: TapeOperand, done: &[ScalarLft]| -> ScalarLft {
        match o {
            TapeOperand::Const(c) => ScalarLft::constant(c),
            TapeOperand::Var(j) => match variables[j] {
                LftVariable::Multiplier { parameter, range } => {
                    ScalarLft::multiplier(parameter, range)
                }
                LftVariable::Constant(c) => ScalarLft::constant(c),
            },
            TapeOperand::Step(k) => done[k].clone(),
        }
    };
    for (k, step) in steps.iter().enumerate() {
        let lft = match step.op {
            TapeOp::Add(a, b) => ScalarLft::sum(&get(a, &done), &get(b, &done), 1.0),
            TapeOp::Sub(a, b) => ScalarLft::sum(&get(a, &done), &get(b, &done), -1.0),
            TapeOp::Neg(a) => get(a, &done).scaled(-1.0),
            TapeOp::Mul(a, b) => ScalarLft::product(&get(a, &done), &get(b, &done)),
            TapeOp::Div(a, b) => {
                check_denominator(&steps, variables, n_params, b, step, '/')?;
                ScalarLft::product(&get(a, &done), &get(b, &done).inverse())
            }
            TapeOp::Powi(a, n) => {
                let base = get(a, &done);
                let p = base.power(n.unsigned_abs());
                if n < 0 {
                    check_denominator(&steps, variables, n_params, a, step, '^')?;
                    p.inverse()
                } else {
                    p
                }
            }
            TapeOp::Powf(_, exponent) => {
                return Err(ExprLftError::NonIntegerExponent {
                    definition: step.definition.clone(),
                    at: step.at,
                    exponent,
                })
            }
            TapeOp::Pow(..) => {
                return Err(ExprLftError::VariableExponent {
                    definition: step.definition.clone(),
                    at: step.at,
                })
            }
        };
        debug_assert_eq!(done.len(), k);
        done.push(lft);
    }
    Ok(get(expr.result_operand(), &done))
}

// ---------------------------------------------------------------------------------------
// The same expression as a polynomial in δ̃, when it is one.
// ---------------------------------------------------------------------------------------

/// A polynomial in the normalized δ̃: exponent vector (one entry per parameter) to
/// coefficient, no zero coefficients.
pub type Polynomial = std::collections::BTreeMap<Vec<u32>, f64>;

/// Most terms [`expr_polynomial`] builds before it gives up on an expression.
pub const POLYNOMIAL_TERMS: usize = 512;

/// The expression expanded into monomials of the normalized δ̃, when it is a polynomial
/// (constants, multipliers, sums, products, non-negative integer powers, quotients by a
/// constant); `None` otherwise (a non-constant denominator, a non-integer or variable
/// exponent: [`expr_lft`] realizes or rejects those) and when an intermediate result has
/// more than [`POLYNOMIAL_TERMS`] terms. A coefficient that cancels to within the
/// round-off of the terms it sums (4 ε Σ|terms|) is dropped.
pub fn expr_polynomial(
    expr: &CompiledExpr,
    variables: &[LftVariable],
    n_params: usize,
) -> Option<Polynomial> {
    let constant = |k: f64| -> Polynomial {
        let mut p = Polynomial::new();
        if k != 0.0 {
            p.insert(vec![0; n_params], k);
        }
        p
    };
    let value_of = |p: &Polynomial| -> Option<f64> {
        match p.len() {
            0 => Some(0.0),
            1 => p
                .iter()
                .next()
                .filter(|(e, _)| e.iter().all(|&x| x == 0))
                .map(|(_, c)| *c),
            _ => None,
        }
    };
    let steps = expr.steps();
    let mut done: Vec<Polynomial> = Vec::with_capacity(steps.len());
    let get = |o: TapeOperand, done: &[Polynomial]| -> Polynomial {
        match o {
            TapeOperand::Const(c) => constant(c),
            TapeOperand::Var(j) => match variables[j] {
                LftVariable::Multiplier { parameter, range } => {
                    let mut p = constant(1.0);
                    let mut e = vec![0; n_params];
                    e[parameter] = 1;
                    if range != 0.0 {
                        p.insert(e, range);
                    }
                    p
                }
                LftVariable::Constant(c) => constant(c),
            },
            TapeOperand::Step(k) => done[k].clone(),
        }
    };
    for step in &steps {
        let p = match step.op {
            TapeOp::Add(a, b) => poly_sum(&get(a, &done), &get(b, &done), 1.0),
            TapeOp::Sub(a, b) => poly_sum(&get(a, &done), &get(b, &done), -1.0),
            TapeOp::Neg(a) => poly_scaled(get(a, &done), -1.0),
            TapeOp::Mul(a, b) => poly_product(&get(a, &done), &get(b, &done))?,
            TapeOp::Div(a, b) => {
                let d = value_of(&get(b, &done)).filter(|d| *d != 0.0)?;
                poly_scaled(get(a, &done), 1.0 / d)
            }
            TapeOp::Powi(a, n) => {
                let base = get(a, &done);
                if n < 0 {
                    constant(value_of(&base).filter(|d| *d != 0.0)?.powi(n))
                } else {
                    let mut out = constant(1.0);
                    for _ in 0..n {
                        out = poly_product(&out, &base)?;
                    }
                    out
                }
            }
            TapeOp::Powf(..) | TapeOp::Pow(..) => return None,
        };
        done.push(p);
    }
    Some(get(expr.result_operand(), &done))
}

fn poly_scaled(mut p: Polynomial, k: f64) -> Polynomial {
    p.values_mut().for_each(|c| *c *= k);
    p.retain(|_, c| *c != 0.0);
    p
}

fn poly_sum(a: &Polynomial, b: &Polynomial, sign: f64) -> Polynomial {
    let mut out = a.clone();
    for (e, c) in b {
        let x = out.entry(e.clone()).or_insert(0.0);
        let size = x.abs() + c.abs();
        *x += sign * c;
        if x.abs() <= 4.0 * f64::EPSILON * size {
            out.remove(e);
        }
    }
    out
}

fn poly_product(a: &Polynomial, b: &Polynomial) -> Option<Polynomial> {
    let mut acc: std::collections::BTreeMap<Vec<u32>, (f64, f64)> = Default::default();
    for (ea, ca) in a {
        for (eb, cb) in b {
            let e: Vec<u32> = ea.iter().zip(eb).map(|(x, y)| x + y).collect();
            let t = acc.entry(e).or_insert((0.0, 0.0));
            t.0 += ca * cb;
            t.1 += (ca * cb).abs();
        }
        if acc.len() > POLYNOMIAL_TERMS {
            return None;
        }
    }
    Some(
        acc.into_iter()
            .filter(|(_, (c, size))| c.abs() > 4.0 * f64::EPSILON * size)
            .map(|(e, (c, _))| (e, c))
            .collect(),
    )
}

// ---------------------------------------------------------------------------------------
// Is a denominator free of zeros over the box? Interval arithmetic with bisection.
// ---------------------------------------------------------------------------------------

type Interval = (f64, f64);

fn imul(a: Interval, b: Interval) -> Interval {
    let p = [a.0 * b.0, a.0 * b.1, a.1 * b.0, a.1 * b.1];
    (
        p.iter().copied().fold(f64::INFINITY, f64::min),
        p.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    )
}

fn irecip(a: Interval) -> Interval {
    if a.0 <= 0.0 && a.1 >= 0.0 {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        (1.0 / a.1, 1.0 / a.0)
    }
}

fn ipowi(a: Interval, n: i32) -> Interval {
    let m = n.unsigned_abs() as i32;
    let p = if m == 0 {
        (1.0, 1.0)
    } else if m % 2 == 1 || a.0 >= 0.0 {
        (a.0.powi(m), a.1.powi(m))
    } else if a.1 <= 0.0 {
        (a.1.powi(m), a.0.powi(m))
    } else {
        (0.0, a.0.powi(m).max(a.1.powi(m)))
    };
    if n < 0 {
        irecip(p)
    } else {
        p
    }
}

/// Value of every step up to `upto` over the box lo ≤ δ̃ ≤ hi (intervals), or at a point
/// (lo = hi). A NaN bound (∞ − ∞) widens to the whole line.
fn eval_steps(
    steps: &[TapeStep],
    variables: &[LftVariable],
    upto: Option<usize>,
    lo: &[f64],
    hi: &[f64],
) -> Vec<Interval> {
    let n = upto.map_or(0, |k| k + 1);
    let mut out: Vec<Interval> = Vec::with_capacity(n);
    let whole = (f64::NEG_INFINITY, f64::INFINITY);
    for step in &steps[..n] {
        let get = |o: TapeOperand, out: &[Interval]| -> Interval {
            operand_interval(o, variables, out, lo, hi)
        };
        let v = match step.op {
            TapeOp::Add(a, b) => {
                let (x, y) = (get(a, &out), get(b, &out));
                (x.0 + y.0, x.1 + y.1)
            }
            TapeOp::Sub(a, b) => {
                let (x, y) = (get(a, &out), get(b, &out));
                (x.0 - y.1, x.1 - y.0)
            }
            TapeOp::Neg(a) => {
                let x = get(a, &out);
                (-x.1, -x.0)
            }
            TapeOp::Mul(a, b) => imul(get(a, &out), get(b, &out)),
            TapeOp::Div(a, b) => imul(get(a, &out), irecip(get(b, &out))),
            TapeOp::Powi(a, n) => ipowi(get(a, &out), n),
            TapeOp::Powf(..) | TapeOp::Pow(..) => whole,
        };
        out.push(if v.0.is_nan() || v.1.is_nan() {
            whole
        } else {
            v
        });
    }
    out
}

fn operand_interval(
    o: TapeOperand,
    variables: &[LftVariable],
    steps: &[Interval],
    lo: &[f64],
    hi: &[f64],
) -> Interval {
    match o {
        TapeOperand::Const(c) => (c, c),
        TapeOperand::Var(j) => match variables[j] {
            LftVariable::Multiplier { parameter, range } => {
                let (a, b) = (1.0 + range * lo[parameter], 1.0 + range * hi[parameter]);
                (a.min(b), a.max(b))
            }
            LftVariable::Constant(c) => (c, c),
        },
        TapeOperand::Step(k) => steps[k],
    }
}

/// The parameters an operand depends on (structurally).
fn dependence(steps: &[TapeStep], variables: &[LftVariable], o: TapeOperand, out: &mut Vec<usize>) {
    let mut stack = vec![o];
    let mut seen = vec![false; steps.len()];
    while let Some(o) = stack.pop() {
        match o {
            TapeOperand::Const(_) => {}
            TapeOperand::Var(j) => {
                if let LftVariable::Multiplier { parameter, .. } = variables[j] {
                    if !out.contains(&parameter) {
                        out.push(parameter);
                    }
                }
            }
            TapeOperand::Step(k) => {
                if !seen[k] {
                    seen[k] = true;
                    let (a, b) = match steps[k].op {
                        TapeOp::Add(a, b)
                        | TapeOp::Sub(a, b)
                        | TapeOp::Mul(a, b)
                        | TapeOp::Div(a, b)
                        | TapeOp::Pow(a, b) => (a, Some(b)),
                        TapeOp::Neg(a) | TapeOp::Powi(a, _) | TapeOp::Powf(a, _) => (a, None),
                    };
                    stack.push(a);
                    stack.extend(b);
                }
            }
        }
    }
}

fn check_denominator(
    steps: &[TapeStep],
    variables: &[LftVariable],
    n_params: usize,
    denominator: TapeOperand,
    step: &TapeStep,
    op: char,
) -> Result<(), ExprLftError> {
    let upto = match denominator {
        TapeOperand::Step(k) => Some(k),
        _ => None,
    };
    let value = |lo: &[f64], hi: &[f64]| -> Interval {
        let out = eval_steps(steps, variables, upto, lo, hi);
        operand_interval(denominator, variables, &out, lo, hi)
    };
    let mut params = Vec::new();
    dependence(steps, variables, denominator, &mut params);
    let zero = vec![0.0; n_params];
    let nominal = value(&zero, &zero).0;
    let physical = |p: &[f64]| -> Vec<f64> {
        (0..n_params)
            .map(|i| {
                let range = variables
                    .iter()
                    .find_map(|v| match v {
                        LftVariable::Multiplier { parameter, range } if *parameter == i => {
                            Some(*range)
                        }
                        _ => None,
                    })
                    .unwrap_or(0.0);
                range * p[i]
            })
            .collect()
    };
    let vanishes = |at: &[f64], how| ExprLftError::DenominatorVanishes {
        op,
        definition: step.definition.clone(),
        at: step.at,
        how,
        delta: physical(at),
    };
    if nominal == 0.0 || !nominal.is_finite() {
        return Err(vanishes(&zero, "is zero"));
    }
    let mut boxes = vec![(vec![-1.0; n_params], vec![1.0; n_params])];
    let mut examined = 0;
    while let Some((lo, hi)) = boxes.pop() {
        examined += 1;
        let (a, b) = value(&lo, &hi);
        // a margin for the rounding of the interval bounds themselves
        let slack = 1e-12 * a.abs().max(b.abs());
        if a - slack > 0.0 || b + slack < 0.0 {
            continue;
        }
        let mid: Vec<f64> = lo.iter().zip(&hi).map(|(l, h)| 0.5 * (l + h)).collect();
        let v = value(&mid, &mid).0;
        if v == 0.0 {
            return Err(vanishes(&mid, "is zero"));
        }
        if v.signum() != nominal.signum() {
            return Err(vanishes(&mid, "changes sign"));
        }
        if examined >= DENOMINATOR_BOXES || params.is_empty() {
            return Err(ExprLftError::DenominatorNotProven {
                op,
                definition: step.definition.clone(),
                at: step.at,
                boxes: examined,
            });
        }
        let widest = params
            .iter()
            .copied()
            .max_by(|&i, &j| (hi[i] - lo[i]).total_cmp(&(hi[j] - lo[j])))
            .unwrap_or(0);
        let (mut hi1, mut lo2) = (hi.clone(), lo.clone());
        hi1[widest] = mid[widest];
        lo2[widest] = mid[widest];
        boxes.push((lo, hi1));
        boxes.push((lo2, hi));
    }
    Ok(())
}
