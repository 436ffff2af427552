//! The responses of one exact closed loop that the stated requirements read, in scaled
//! signals (every signal divided by its scale), for the structure at x closed around the
//! exact plant G_s(δ):
//!
//! - [`Loops::step`]: the response to a unit step of one tracked output's reference
//!   (one scale unit, the other references at 0), sampled exactly on a common
//!   [`TimeGrid`]: x_{k+1} = Φ x_k + Γ with [Φ Γ; 0 1] = exp([A_cl b; 0 0]·Δt), one
//!   exponential per step size and plant, so that fast poles (near −500 rad/s on Mach 8)
//!   cost nothing;
//! - [`Loops::sensitivity`]: the sensitivity S(jω) at the plant inputs (or at the measured
//!   outputs) with every loop closed: a signal d added at input i (u_i = controller's
//!   u_i + d) and read there gives S_ii = 1/(1 + L_i), L_i the loop broken at input i with
//!   the others closed. It is the closed loop of the plant padded with the inputs
//!   [u; d_y] and the outputs [y + d_y; u], around the feedback law that reads y + d_y.

#![allow(non_snake_case)]

use crate::linalg::{c64, eigenvalues_real, CMat, RMat};
use crate::model::StateSpace;
use crate::problem::requirements::LoopPoint;
use crate::synthesis::controller::structure::{ControllerRealization, TunableStructure};
use crate::synthesis::plant::poles::{closed_loop_matrix, closed_loop_with_inputs, Eigen};
use crate::synthesis::plant::step::{expm, reference_loop, reference_map};
use crate::synthesis::SynthesisError;
use faer::prelude::Solve;
use faer::Mat;

/// The time grid's step up to [`FINE_UNTIL_S`] (s): rise times of a second or two are read
/// to a few per cent…
pub const FINE_STEP_S: f64 = 0.01;
/// …until this time (s)…
pub const FINE_UNTIL_S: f64 = 10.0;
/// …and this step (s) after it, to the horizon.
pub const COARSE_STEP_S: f64 = 0.25;
/// The horizon is at least this (s)…
pub const MIN_HORIZON_S: f64 = 20.0;
/// …and this many times the longest time any requirement states, so that a settling or a
/// return read at time T has stayed put for three times as long again.
pub const HORIZON_FACTOR: f64 = 4.0;

/// The common time grid of the step responses: [`FINE_STEP_S`] to [`FINE_UNTIL_S`], then
/// [`COARSE_STEP_S`] to the horizon.
#[derive(Debug, Clone)]
pub struct TimeGrid {
    pub t_s: Vec<f64>,
    /// (step, number of steps), in order
    phases: Vec<(f64, usize)>,
}

impl TimeGrid {
    /// The grid from 0 to `horizon_s` (at least [`MIN_HORIZON_S`]).
    pub fn new(horizon_s: f64) -> Self {
        let h = horizon_s.max(MIN_HORIZON_S);
        let fine = (FINE_UNTIL_S.min(h) / FINE_STEP_S).round() as usize;
        let coarse = ((h - FINE_UNTIL_S).max(0.0) / COARSE_STEP_S).ceil() as usize;
        let mut phases = vec![(FINE_STEP_S, fine)];
        if coarse > 0 {
            phases.push((COARSE_STEP_S, coarse));
        }
        let mut t_s = vec![0.0];
        let mut t0 = 0.0;
        for &(dt, n) in &phases {
            for k in 1..=n {
                t_s.push(t0 + dt * k as f64);
            }
            t0 += dt * n as f64;
        }
        Self { t_s, phases }
    }

    pub fn horizon_s(&self) -> f64 {
        *self.t_s.last().expect("the grid starts at 0")
    }
}

/// The responses of some outputs to one reference step.
#[derive(Debug, Clone)]
pub struct StepRun {
    /// one response per output asked, on the grid's times (scaled signals)
    pub y: Vec<Vec<f64>>,
    /// each output's final value y(∞) = D_y − C_y A_cl⁻¹ b
    pub final_value: Vec<f64>,
}

/// What a closed loop at one δ gives a time-domain requirement.
#[derive(Debug, Clone)]
pub enum StepOutcome {
    /// I − D_k D(δ) is singular: no proper closed loop
    IllPosed,
    /// a closed-loop pole with Re ≥ 0: the response grows without bound
    Unstable,
    Stable(StepRun),
}

/// S(jω) = C (jωI − A)⁻¹ B + D at the loops broken in turn (k × k, scaled signals).
#[derive(Debug, Clone)]
pub struct Sensitivity {
    A: RMat,
    B: RMat,
    C: RMat,
    D: RMat,
    /// the loops' names: the plant inputs or outputs where each is broken
    pub loops: Vec<String>,
    /// the closed loop is stable (S is the sensitivity of a stable loop)
    pub stable: bool,
}

impl Sensitivity {
    /// S(jω).
    pub fn at(&self, omega_rad_s: f64) -> CMat {
        let n = self.A.nrows();
        let k = self.B.ncols();
        let M = Mat::from_fn(n, n, |i, j| {
            c64::new(-self.A[(i, j)], if i == j { omega_rad_s } else { 0.0 })
        });
        let B = Mat::from_fn(n, k, |i, j| c64::new(self.B[(i, j)], 0.0));
        let X = M.partial_piv_lu().solve(&B);
        Mat::from_fn(k, k, |i, j| {
            let mut s = c64::new(self.D[(i, j)], 0.0);
            for l in 0..n {
                s += X[(l, j)] * self.C[(i, l)];
            }
            s
        })
    }
}

/// The structure at x as the feedback law every stated requirement's responses are
/// computed with (the realization is computed once), closed around any plant G_s(δ) in
/// the controller's signals; with [`Loops::with_derivatives`] also the derivatives of the
/// law along every tuning coordinate, for the responses' gradients (the tuner's).
pub struct Loops<'a> {
    pub structure: &'a TunableStructure,
    /// K_v: inputs [y; e_tracked]
    realization: ControllerRealization,
    /// the feedback law y → u (the references at 0)
    feedback: ControllerRealization,
    /// ∂K_v/∂x_i and the feedback law's ∂/∂x_i, per coordinate (empty without derivatives)
    derivatives: Vec<(ControllerRealization, ControllerRealization)>,
}

/// A step response with its derivative along every tuning coordinate.
#[derive(Debug, Clone)]
pub struct SensitiveRun {
    pub run: StepRun,
    /// ∂y/∂x_i, indexed by coordinate, then output, then time sample
    pub dy: Vec<Vec<Vec<f64>>>,
}

/// A closed-loop pole with the derivative of its real and imaginary parts along every
/// tuning coordinate (∂λ = w ∂A_cl v, v its right eigenvector, w the row of V⁻¹).
#[derive(Debug, Clone)]
pub struct SensitivePole {
    pub pole: c64,
    pub d_re: Vec<f64>,
    pub d_im: Vec<f64>,
}

/// The derivative of a [`Sensitivity`]'s realization along one coordinate.
#[derive(Debug, Clone)]
pub struct SensitivityDerivative {
    A: RMat,
    B: RMat,
    C: RMat,
    D: RMat,
}

impl Sensitivity {
    /// ∂S_ii(jω) along each derivative, for loop i:
    /// ∂S = ∂C X + C (jωI − A)⁻¹ (∂A X + ∂B) + ∂D, X = (jωI − A)⁻¹ B.
    pub fn diagonal_derivatives(
        &self,
        omega_rad_s: f64,
        i: usize,
        d: &[SensitivityDerivative],
    ) -> (c64, Vec<c64>) {
        let n = self.A.nrows();
        let M = Mat::from_fn(n, n, |a, b| {
            c64::new(-self.A[(a, b)], if a == b { omega_rad_s } else { 0.0 })
        });
        let lu = M.partial_piv_lu();
        let b = Mat::from_fn(n, 1, |a, _| c64::new(self.B[(a, i)], 0.0));
        let x = lu.solve(&b);
        let ct = Mat::from_fn(n, 1, |a, _| c64::new(self.C[(i, a)], 0.0));
        // row C_i (jωI − A)⁻¹ as a column: (jωI − A)⁻ᵀ C_iᵀ
        let y = lu.solve_transpose(&ct);
        let s =
            c64::new(self.D[(i, i)], 0.0) + (0..n).map(|a| x[(a, 0)] * self.C[(i, a)]).sum::<c64>();
        let ds = d
            .iter()
            .map(|d| {
                let mut v = c64::new(d.D[(i, i)], 0.0);
                for a in 0..n {
                    v += x[(a, 0)] * d.C[(i, a)];
                    let mut ax = c64::new(d.B[(a, i)], 0.0);
                    for c in 0..n {
                        if d.A[(a, c)] != 0.0 {
                            ax += x[(c, 0)] * d.A[(a, c)];
                        }
                    }
                    v += y[(a, 0)] * ax;
                }
                v
            })
            .collect();
        (s, ds)
    }
}

impl<'a> Loops<'a> {
    pub fn new(structure: &'a TunableStructure, x: &[f64]) -> Result<Self, SynthesisError> {
        let realization = structure.realization(x)?;
        let feedback = structure.feedback_of(&realization);
        Ok(Self {
            structure,
            realization,
            feedback,
            derivatives: Vec::new(),
        })
    }

    /// [`Self::new`] with the law's derivatives along every coordinate.
    pub fn with_derivatives(
        structure: &'a TunableStructure,
        x: &[f64],
    ) -> Result<Self, SynthesisError> {
        let mut out = Self::new(structure, x)?;
        out.derivatives = structure
            .realization_derivatives(x)?
            .into_iter()
            .map(|d| {
                let f = structure.feedback_of(&d);
                (d, f)
            })
            .collect();
        Ok(out)
    }

    /// The responses of `outputs` (plant output indices) of `g` to a unit step of the
    /// reference of tracked output `tracked` (its index in the structure's `tracked`).
    pub fn step(
        &self,
        g: &StateSpace,
        tracked: usize,
        outputs: &[usize],
        grid: &TimeGrid,
    ) -> Result<StepOutcome, SynthesisError> {
        Ok(match self.step_run(g, tracked, outputs, grid, false)? {
            Ok(s) => StepOutcome::Stable(s.run),
            Err(o) => o,
        })
    }

    /// [`Self::step`] with ∂y/∂x_i (needs [`Self::with_derivatives`]); the outcome where
    /// there is no stable response.
    pub fn step_sensitive(
        &self,
        g: &StateSpace,
        tracked: usize,
        outputs: &[usize],
        grid: &TimeGrid,
    ) -> Result<Result<SensitiveRun, StepOutcome>, SynthesisError> {
        self.step_run(g, tracked, outputs, grid, true)
    }

    /// The step response, and with `sensitive` its derivatives: per coordinate the loop
    /// [x̄; ∂x̄]' = [A 0; ∂A A][x̄; ∂x̄] + [b; ∂b], y' = C x̄ + d, ∂y = ∂C x̄ + C ∂x̄ + ∂d,
    /// sampled exactly like the response itself.
    fn step_run(
        &self,
        g: &StateSpace,
        tracked: usize,
        outputs: &[usize],
        grid: &TimeGrid,
        sensitive: bool,
    ) -> Result<Result<SensitiveRun, StepOutcome>, SynthesisError> {
        let Some(cl) = reference_loop(g, self.structure, &self.realization)? else {
            return Ok(Err(StepOutcome::IllPosed));
        };
        let A = &cl.matrix.A;
        let n = A.nrows();
        if eigenvalues_real(A.as_ref())?.iter().any(|l| l.re >= 0.0) {
            return Ok(Err(StepOutcome::Unstable));
        }
        let b: Vec<f64> = (0..n).map(|i| cl.B[(i, tracked)]).collect();
        // y(∞) = D_y − C_y A⁻¹ b
        let bm = Mat::from_fn(n, 1, |i, _| b[i]);
        let xinf = A.partial_piv_lu().solve(&bm);
        let final_value = outputs
            .iter()
            .map(|&o| {
                cl.D_y[(o, tracked)] - (0..n).map(|c| cl.C_y[(o, c)] * xinf[(c, 0)]).sum::<f64>()
            })
            .collect();
        let y = simulate(A, &b, &cl.C_y, &cl.D_y, tracked, outputs, grid);
        let mut dy = Vec::new();
        if sensitive {
            let m = g.n_inputs();
            for (dk, df) in &self.derivatives {
                let dE = reference_map(self.structure, dk, m);
                let d = cl.derivative(df, &dE);
                dy.push(simulate_derivative(
                    A, &b, &cl.C_y, &d, tracked, outputs, grid,
                ));
            }
        }
        Ok(Ok(SensitiveRun {
            run: StepRun { y, final_value },
            dy,
        }))
    }

    /// The loops broken at `at`, as indices of the plant's inputs (`Inputs`: all) or of
    /// its outputs (`Outputs`: those some element reads), with their names.
    pub fn loop_signals(&self, at: LoopPoint) -> (Vec<usize>, Vec<String>) {
        let k = &self.feedback;
        match at {
            LoopPoint::Inputs => (
                (0..k.D.nrows()).collect(),
                self.structure.input_names.clone(),
            ),
            LoopPoint::Outputs => {
                let read: Vec<usize> = (0..k.D.ncols())
                    .filter(|&j| {
                        (0..k.D.nrows()).any(|i| k.D[(i, j)] != 0.0)
                            || (0..k.A.nrows()).any(|i| k.B[(i, j)] != 0.0)
                    })
                    .collect();
                let names = read
                    .iter()
                    .map(|&j| self.structure.output_names[j].clone())
                    .collect();
                (read, names)
            }
        }
    }

    /// The sensitivity of `g`'s loop at `at`, one loop per plant input, or per plant
    /// output the controller reads; None where the loop is ill posed.
    pub fn sensitivity(
        &self,
        g: &StateSpace,
        at: LoopPoint,
    ) -> Result<Option<Sensitivity>, SynthesisError> {
        Ok(self.sensitivity_loop(g, at, false)?.map(|s| s.0))
    }

    /// [`Self::sensitivity`] with the derivatives of its realization along every
    /// coordinate (needs [`Self::with_derivatives`]).
    pub fn sensitivity_sensitive(
        &self,
        g: &StateSpace,
        at: LoopPoint,
    ) -> Result<Option<(Sensitivity, Vec<SensitivityDerivative>)>, SynthesisError> {
        self.sensitivity_loop(g, at, true)
    }

    fn sensitivity_loop(
        &self,
        g: &StateSpace,
        at: LoopPoint,
        sensitive: bool,
    ) -> Result<Option<(Sensitivity, Vec<SensitivityDerivative>)>, SynthesisError> {
        let (n, m, p) = (g.n_states(), g.n_inputs(), g.n_outputs());
        let k = &self.feedback;
        let nk = k.A.nrows();
        // the plant with inputs [u; d_y] and outputs [y + d_y; u]
        let padded = StateSpace::new(
            g.a().clone(),
            Mat::from_fn(n, m + p, |i, j| if j < m { g.b()[(i, j)] } else { 0.0 }),
            Mat::from_fn(p + m, n, |i, j| if i < p { g.c()[(i, j)] } else { 0.0 }),
            Mat::from_fn(p + m, m + p, |i, j| match (i < p, j < m) {
                (true, true) => g.d()[(i, j)],
                (true, false) => f64::from(j - m == i),
                (false, true) => f64::from(i - p == j),
                (false, false) => 0.0,
            }),
        )?;
        let law = pad_law(k, m, p);
        // the loops: each plant input, or each output some element reads
        let (signals, loops) = self.loop_signals(at);
        let (inject, read): (Vec<usize>, Vec<usize>) = match at {
            LoopPoint::Inputs => (signals.clone(), signals.iter().map(|i| p + i).collect()),
            LoopPoint::Outputs => (signals.iter().map(|j| m + j).collect(), signals.clone()),
        };
        let E = Mat::from_fn(nk + m + p, inject.len(), |i, j| {
            f64::from(i == nk + inject[j])
        });
        let cl = match closed_loop_with_inputs(&padded, &law, &E) {
            Ok(cl) => cl,
            Err(SynthesisError::IllPosedLoop) => return Ok(None),
            Err(e) => return Err(e),
        };
        let stable = eigenvalues_real(cl.matrix.A.as_ref())?
            .iter()
            .all(|l| l.re < 0.0);
        let N = cl.matrix.A.nrows();
        let restrict = |C: &RMat, D: &RMat| {
            (
                Mat::from_fn(read.len(), N, |i, j| C[(read[i], j)]),
                Mat::from_fn(read.len(), inject.len(), |i, j| D[(read[i], j)]),
            )
        };
        let derivatives = if sensitive {
            let zero = Mat::<f64>::zeros(E.nrows(), E.ncols());
            self.derivatives
                .iter()
                .map(|(_, df)| {
                    let d = cl.derivative(&pad_law(df, m, p), &zero);
                    let (C, D) = restrict(&d.C_y, &d.D_y);
                    SensitivityDerivative {
                        A: d.A,
                        B: d.B,
                        C,
                        D,
                    }
                })
                .collect()
        } else {
            Vec::new()
        };
        let (C, D) = restrict(&cl.C_y, &cl.D_y);
        Ok(Some((
            Sensitivity {
                C,
                D,
                A: cl.matrix.A,
                B: cl.B,
                loops,
                stable,
            },
            derivatives,
        )))
    }

    /// The closed-loop poles of `g` with the law, with their derivatives along every
    /// coordinate (needs [`Self::with_derivatives`]); None where the loop is ill posed.
    pub fn poles_sensitive(
        &self,
        g: &StateSpace,
    ) -> Result<Option<Vec<SensitivePole>>, SynthesisError> {
        let cl = match closed_loop_matrix(g, &self.feedback) {
            Ok(cl) => cl,
            Err(SynthesisError::IllPosedLoop) => return Ok(None),
            Err(e) => return Err(e),
        };
        let N = cl.A.nrows();
        if N == 0 {
            return Ok(Some(Vec::new()));
        }
        let eig = Eigen::of(&cl.A)?;
        let laws: Vec<ControllerRealization> =
            self.derivatives.iter().map(|(_, df)| df.clone()).collect();
        Ok(Some(
            eig.all_derivatives(&cl, &laws)
                .into_iter()
                .zip(&eig.lambda)
                .map(|(d, &pole)| SensitivePole {
                    pole,
                    d_re: d.iter().map(|d| d.re).collect(),
                    d_im: d.iter().map(|d| d.im).collect(),
                })
                .collect(),
        ))
    }
}

/// The feedback law `k` (y → u) on the padded plant of [`Loops::sensitivity`]: it reads
/// y + d_y and drives u (nothing into d_y). Linear in `k`, so also of its derivatives.
fn pad_law(k: &ControllerRealization, m: usize, p: usize) -> ControllerRealization {
    let nk = k.A.nrows();
    ControllerRealization {
        A: k.A.clone(),
        B: Mat::from_fn(nk, p + m, |i, j| if j < p { k.B[(i, j)] } else { 0.0 }),
        C: Mat::from_fn(m + p, nk, |i, j| if i < m { k.C[(i, j)] } else { 0.0 }),
        D: Mat::from_fn(
            m + p,
            p + m,
            |i, j| {
                if i < m && j < p {
                    k.D[(i, j)]
                } else {
                    0.0
                }
            },
        ),
    }
}

/// The rows `outputs` of C_y, D_y's column `tracked`.
fn readout(C: &RMat, D: &RMat, tracked: usize, outputs: &[usize]) -> (Vec<Vec<f64>>, Vec<f64>) {
    let n = C.ncols();
    (
        outputs
            .iter()
            .map(|&o| (0..n).map(|c| C[(o, c)]).collect())
            .collect(),
        outputs.iter().map(|&o| D[(o, tracked)]).collect(),
    )
}

/// x_{k+1} = Φ x_k + Γ on the grid for x' = A x + b (constant input), one exponential
/// of [A b; 0 0]·Δt per phase; `read` is called at every sample.
fn march(A: &RMat, b: &[f64], grid: &TimeGrid, mut read: impl FnMut(&[f64])) {
    let n = A.nrows();
    let mut x = vec![0.0; n];
    let mut next = vec![0.0; n];
    read(&x);
    for &(dt, steps) in &grid.phases {
        // [Φ Γ; 0 1] = exp([A b; 0 0] dt), row-major
        let M = Mat::from_fn(n + 1, n + 1, |i, j| match (i < n, j < n) {
            (true, true) => A[(i, j)] * dt,
            (true, false) => b[i] * dt,
            _ => 0.0,
        });
        let E = expm(&M);
        let phi: Vec<f64> = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|(i, j)| E[(i, j)])
            .collect();
        let gamma: Vec<f64> = (0..n).map(|i| E[(i, n)]).collect();
        for _ in 0..steps {
            for i in 0..n {
                let row = &phi[i * n..(i + 1) * n];
                next[i] = row.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>() + gamma[i];
            }
            std::mem::swap(&mut x, &mut next);
            read(&x);
        }
    }
}

/// The responses of `outputs` to the constant input b: y = C_y x + D_y[:, tracked].
fn simulate(
    A: &RMat,
    b: &[f64],
    C: &RMat,
    D: &RMat,
    tracked: usize,
    outputs: &[usize],
    grid: &TimeGrid,
) -> Vec<Vec<f64>> {
    let (rows, direct) = readout(C, D, tracked, outputs);
    let mut y: Vec<Vec<f64>> = outputs
        .iter()
        .map(|_| Vec::with_capacity(grid.t_s.len()))
        .collect();
    march(A, b, grid, |x| {
        for (k, row) in rows.iter().enumerate() {
            y[k].push(row.iter().zip(x).map(|(a, b)| a * b).sum::<f64>() + direct[k]);
        }
    });
    y
}

/// ∂y along one derivative `d` of the loop: the response of [x̄; ∂x̄] (module doc of
/// [`Loops::step_run`]) read as ∂C x̄ + C ∂x̄ + ∂d.
fn simulate_derivative(
    A: &RMat,
    b: &[f64],
    C: &RMat,
    d: &crate::synthesis::plant::poles::LoopDerivative,
    tracked: usize,
    outputs: &[usize],
    grid: &TimeGrid,
) -> Vec<Vec<f64>> {
    let n = A.nrows();
    let big = Mat::from_fn(2 * n, 2 * n, |i, j| match (i < n, j < n) {
        (true, true) => A[(i, j)],
        (true, false) => 0.0,
        (false, true) => d.A[(i - n, j)],
        (false, false) => A[(i - n, j - n)],
    });
    let bb: Vec<f64> = (0..2 * n)
        .map(|i| if i < n { b[i] } else { d.B[(i - n, tracked)] })
        .collect();
    let (rows, _) = readout(C, &d.D_y, tracked, outputs);
    let (drows, ddirect) = readout(&d.C_y, &d.D_y, tracked, outputs);
    let mut dy: Vec<Vec<f64>> = outputs
        .iter()
        .map(|_| Vec::with_capacity(grid.t_s.len()))
        .collect();
    march(&big, &bb, grid, |z| {
        let (x, dx) = z.split_at(n);
        for k in 0..rows.len() {
            let v = drows[k].iter().zip(x).map(|(a, b)| a * b).sum::<f64>()
                + rows[k].iter().zip(dx).map(|(a, b)| a * b).sum::<f64>()
                + ddirect[k];
            dy[k].push(v);
        }
    });
    dy
}
