//! A `[design]` structure as one tunable controller for u = −K1(s) y + K2(s) e,
//! e = r − y. The controller reads v = [y; e_t] (all p plant outputs, then the n_t
//! tracked outputs' errors) and drives u:
//!
//!   u = K_v(s, x) v,   K_v = [−K1(s) | K2(s)]   (m × (p + n_t), scaled signals),
//!
//! each element adding its H_e(s) (with the sign of its loop) into the rows of the
//! inputs it drives and the columns of the signals it reads. With r = 0, e_t = −E y (E
//! selects the tracked outputs), so the feedback law is u = −K(s) y with
//! K = K1 + K2 E, realized as ẋ_k = A_k x_k + B_k y, u = C_k x_k + D_k y (D_k = −K for a
//! static gain); the tracking path is r → u through K2.
//!
//! The tuning coordinates x are those of the elements, concatenated in file order
//! ([`crate::synthesis::controller::elements::Coordinate`]: scaled gains, logarithms of rates).

#![allow(non_snake_case)]

use crate::linalg::{c64, CMat, RMat};
use crate::model::StateSpace;
use crate::problem::design::{LoopKind, StructureSpec};
use crate::problem::Signal;
use crate::synthesis::controller::elements::{Coordinate, Element, Realization};
use crate::synthesis::SynthesisError;
use faer::Mat;
use serde::Serialize;

/// Where an element sits in K_v.
#[derive(Debug, Clone)]
struct Placement {
    /// first tuning coordinate of the element
    offset: usize,
    /// rows of K_v (plant inputs)
    rows: Vec<usize>,
    /// columns of K_v (y or e_t entries)
    cols: Vec<usize>,
    /// −1 for K1 (u = −K1 y), +1 for K2
    sign: f64,
    /// first controller state of the element
    state: usize,
}

/// A tunable fixed-structure controller.
#[derive(Debug, Clone)]
pub struct TunableStructure {
    pub name: String,
    pub description: String,
    pub elements: Vec<Element>,
    placements: Vec<Placement>,
    /// m: plant inputs
    pub n_inputs: usize,
    /// p: plant outputs
    pub n_outputs: usize,
    /// plant outputs tracked by K2 (the entries of r), in plant order
    pub tracked: Vec<usize>,
    pub input_scales: Vec<f64>,
    pub output_scales: Vec<f64>,
    pub input_names: Vec<String>,
    pub output_names: Vec<String>,
}

/// ∂K_v/∂x_i as a dense block at the element's rows and columns.
#[derive(Debug, Clone)]
pub struct ResponsePart {
    pub coordinate: usize,
    pub rows: Vec<usize>,
    pub cols: Vec<usize>,
    /// signed, rows.len() × cols.len()
    pub block: CMat,
}

/// The controller K_v(s, x) as one state space in scaled signals: inputs v = [y; e_t].
#[derive(Debug, Clone)]
pub struct ControllerRealization {
    pub A: RMat,
    /// n_k × (p + n_t)
    pub B: RMat,
    /// m × n_k
    pub C: RMat,
    /// m × (p + n_t)
    pub D: RMat,
}

/// The feedback law y → u and the tracking path r → u in physical units, as the report
/// writes them.
#[derive(Debug, Clone, Serialize)]
pub struct PhysicalController {
    /// ẋ_k = A x_k + B y, u = C x_k + D y (r = 0)
    pub feedback: StateSpaceRows,
    /// ẋ_k = A x_k + B r, u = C x_k + D r (y = 0)
    pub tracking: StateSpaceRows,
    /// names of r's entries (the tracked outputs)
    pub tracked: Vec<String>,
}

/// A, B, C, D as row-major arrays.
#[derive(Debug, Clone, Serialize)]
#[allow(non_snake_case)]
pub struct StateSpaceRows {
    pub A: Vec<Vec<f64>>,
    pub B: Vec<Vec<f64>>,
    pub C: Vec<Vec<f64>>,
    pub D: Vec<Vec<f64>>,
}

fn rows(m: &RMat) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

impl StateSpaceRows {
    fn of(A: &RMat, B: &RMat, C: &RMat, D: &RMat) -> Self {
        Self {
            A: rows(A),
            B: rows(B),
            C: rows(C),
            D: rows(D),
        }
    }
}

impl TunableStructure {
    /// The structure of `spec` for a plant with these input and output signals.
    pub fn from_spec(
        spec: &StructureSpec,
        inputs: &[Signal],
        outputs: &[Signal],
    ) -> Result<Self, SynthesisError> {
        let input_scales: Vec<f64> = inputs.iter().map(|s| s.scale).collect();
        let output_scales: Vec<f64> = outputs.iter().map(|s| s.scale).collect();
        let output_names: Vec<String> = outputs.iter().map(|s| s.name.clone()).collect();
        let tracked = spec.tracked_outputs();
        let p = outputs.len();
        let (mut elements, mut placements) = (Vec::new(), Vec::new());
        let (mut offset, mut state) = (0, 0);
        for e in &spec.elements {
            let el = Element::from_spec(e, &input_scales, &output_scales, &output_names)?;
            let cols = e
                .inputs
                .iter()
                .map(|&j| match e.loop_kind {
                    LoopKind::Feedback => j,
                    LoopKind::Tracking => p + tracked.iter().position(|&t| t == j).unwrap(),
                })
                .collect();
            placements.push(Placement {
                offset,
                rows: e.outputs.clone(),
                cols,
                sign: match e.loop_kind {
                    LoopKind::Feedback => -1.0,
                    LoopKind::Tracking => 1.0,
                },
                state,
            });
            offset += el.n_coordinates();
            state += el.order();
            elements.push(el);
        }
        Ok(Self {
            name: spec.name.clone(),
            description: spec.description.clone(),
            elements,
            placements,
            n_inputs: inputs.len(),
            n_outputs: p,
            tracked,
            input_scales,
            output_scales,
            input_names: inputs.iter().map(|s| s.name.clone()).collect(),
            output_names,
        })
    }

    /// All tuning coordinates, in order.
    pub fn coordinates(&self) -> Vec<&Coordinate> {
        self.elements
            .iter()
            .flat_map(|e| e.coordinates.iter())
            .collect()
    }
    pub fn n_coordinates(&self) -> usize {
        self.elements.iter().map(|e| e.n_coordinates()).sum()
    }
    /// Coordinates that are tuned (not fixed).
    pub fn n_free(&self) -> usize {
        self.coordinates().iter().filter(|c| !c.fixed).count()
    }
    /// The initial coordinates.
    pub fn initial(&self) -> Vec<f64> {
        self.coordinates().iter().map(|c| c.initial).collect()
    }
    /// Whether an element integrates (a PI): K(s) is then unbounded at s = 0.
    pub fn has_integrator(&self) -> bool {
        self.elements
            .iter()
            .any(|e| matches!(e.kind, crate::synthesis::controller::elements::Kind::Pi))
    }

    /// Controller states n_k.
    pub fn order(&self) -> usize {
        self.elements.iter().map(|e| e.order()).sum()
    }
    /// p + n_t: the length of v = [y; e_t].
    pub fn n_signals(&self) -> usize {
        self.n_outputs + self.tracked.len()
    }

    fn check(&self, x: &[f64]) -> Result<(), SynthesisError> {
        if x.len() != self.n_coordinates() {
            return Err(SynthesisError::CoordinateLength {
                given: x.len(),
                expected: self.n_coordinates(),
            });
        }
        Ok(())
    }

    fn slice<'a>(&self, k: usize, x: &'a [f64]) -> &'a [f64] {
        let o = self.placements[k].offset;
        &x[o..o + self.elements[k].n_coordinates()]
    }

    /// K_v(jω, x), m × (p + n_t), scaled signals.
    pub fn response(&self, x: &[f64], omega_rad_s: f64) -> Result<CMat, SynthesisError> {
        self.check(x)?;
        let s = c64::new(0.0, omega_rad_s);
        let mut K = Mat::zeros(self.n_inputs, self.n_signals());
        for (k, (e, pl)) in self.elements.iter().zip(&self.placements).enumerate() {
            let h = e.response(self.slice(k, x), s);
            for (a, &i) in pl.rows.iter().enumerate() {
                for (b, &j) in pl.cols.iter().enumerate() {
                    K[(i, j)] += h[(a, b)] * pl.sign;
                }
            }
        }
        Ok(K)
    }

    /// ∂K_v/∂x_i at jω for every coordinate i (fixed ones included), as blocks.
    pub fn response_derivatives(
        &self,
        x: &[f64],
        omega_rad_s: f64,
    ) -> Result<Vec<ResponsePart>, SynthesisError> {
        self.check(x)?;
        let s = c64::new(0.0, omega_rad_s);
        let mut out = Vec::with_capacity(self.n_coordinates());
        for (k, (e, pl)) in self.elements.iter().zip(&self.placements).enumerate() {
            for (i, d) in e
                .response_derivatives(self.slice(k, x), s)
                .into_iter()
                .enumerate()
            {
                out.push(ResponsePart {
                    coordinate: pl.offset + i,
                    rows: pl.rows.clone(),
                    cols: pl.cols.clone(),
                    block: Mat::from_fn(d.nrows(), d.ncols(), |a, b| d[(a, b)] * pl.sign),
                });
            }
        }
        Ok(out)
    }

    /// ∂K_v/∂x_i as a dense m × (p + n_t) matrix.
    pub fn dense(&self, part: &ResponsePart) -> CMat {
        let mut d = Mat::zeros(self.n_inputs, self.n_signals());
        for (a, &i) in part.rows.iter().enumerate() {
            for (b, &j) in part.cols.iter().enumerate() {
                d[(i, j)] += part.block[(a, b)];
            }
        }
        d
    }

    fn assemble(&self, parts: &[Realization]) -> ControllerRealization {
        let (nk, m, nv) = (self.order(), self.n_inputs, self.n_signals());
        let mut r = ControllerRealization {
            A: Mat::zeros(nk, nk),
            B: Mat::zeros(nk, nv),
            C: Mat::zeros(m, nk),
            D: Mat::zeros(m, nv),
        };
        for (e, pl) in parts.iter().zip(&self.placements) {
            let n = e.A.nrows();
            for i in 0..n {
                for j in 0..n {
                    r.A[(pl.state + i, pl.state + j)] = e.A[(i, j)];
                }
                for (b, &j) in pl.cols.iter().enumerate() {
                    r.B[(pl.state + i, j)] += pl.sign * e.B[(i, b)];
                }
            }
            for (a, &row) in pl.rows.iter().enumerate() {
                for i in 0..n {
                    r.C[(row, pl.state + i)] = e.C[(a, i)];
                }
                for (b, &j) in pl.cols.iter().enumerate() {
                    r.D[(row, j)] += pl.sign * e.D[(a, b)];
                }
            }
        }
        r
    }

    /// K_v as one state space (scaled signals, inputs v = [y; e_t]).
    pub fn realization(&self, x: &[f64]) -> Result<ControllerRealization, SynthesisError> {
        self.check(x)?;
        let parts: Vec<Realization> = (0..self.elements.len())
            .map(|k| self.elements[k].realization(self.slice(k, x)))
            .collect();
        Ok(self.assemble(&parts))
    }

    /// ∂(A_k, B_k, C_k, D_k)/∂x_i of [`Self::realization`] for every coordinate.
    pub fn realization_derivatives(
        &self,
        x: &[f64],
    ) -> Result<Vec<ControllerRealization>, SynthesisError> {
        self.check(x)?;
        let mut out = Vec::with_capacity(self.n_coordinates());
        let zero: Vec<Realization> = self
            .elements
            .iter()
            .map(|e| {
                let no = self.placements_rows(e);
                Realization::zeros(e.order(), e.inputs.len(), no)
            })
            .collect();
        for k in 0..self.elements.len() {
            for d in self.elements[k].realization_derivatives(self.slice(k, x)) {
                let mut parts = zero.clone();
                parts[k] = d;
                out.push(self.assemble(&parts));
            }
        }
        Ok(out)
    }

    fn placements_rows(&self, e: &Element) -> usize {
        e.outputs.len()
    }

    /// The feedback law with r = 0 as y → u: B_y = B [I; −E], D_y = D [I; −E] (scaled).
    pub fn feedback_realization(&self, x: &[f64]) -> Result<ControllerRealization, SynthesisError> {
        Ok(self.feedback_of(&self.realization(x)?))
    }

    /// [`Self::feedback_realization`] of a given K_v realization (also of derivatives:
    /// the map is linear).
    pub fn feedback_of(&self, r: &ControllerRealization) -> ControllerRealization {
        let p = self.n_outputs;
        let fold = |M: &RMat| {
            Mat::from_fn(M.nrows(), p, |i, j| {
                let t = self.tracked.iter().position(|&t| t == j);
                M[(i, j)] - t.map(|t| M[(i, p + t)]).unwrap_or(0.0)
            })
        };
        ControllerRealization {
            A: r.A.clone(),
            B: fold(&r.B),
            C: r.C.clone(),
            D: fold(&r.D),
        }
    }

    /// The feedback law y → u and the tracking path r → u in PHYSICAL units.
    pub fn physical(&self, x: &[f64]) -> Result<PhysicalController, SynthesisError> {
        let r = self.realization(x)?;
        let f = self.feedback_of(&r);
        let (su, sy) = (&self.input_scales, &self.output_scales);
        let p = self.n_outputs;
        let st: Vec<f64> = self.tracked.iter().map(|&t| sy[t]).collect();
        let C = Mat::from_fn(r.C.nrows(), r.C.ncols(), |i, j| su[i] * r.C[(i, j)]);
        let fb = StateSpaceRows::of(
            &f.A,
            &Mat::from_fn(f.B.nrows(), p, |i, j| f.B[(i, j)] / sy[j]),
            &C,
            &Mat::from_fn(f.D.nrows(), p, |i, j| su[i] * f.D[(i, j)] / sy[j]),
        );
        let nt = self.tracked.len();
        let tr = StateSpaceRows::of(
            &r.A,
            &Mat::from_fn(r.B.nrows(), nt, |i, j| r.B[(i, p + j)] / st[j]),
            &C,
            &Mat::from_fn(r.D.nrows(), nt, |i, j| su[i] * r.D[(i, p + j)] / st[j]),
        );
        Ok(PhysicalController {
            feedback: fb,
            tracking: tr,
            tracked: self
                .tracked
                .iter()
                .map(|&t| self.output_names[t].clone())
                .collect(),
        })
    }

    /// The physical feedback law y → u as a [`StateSpace`] (named signals).
    pub fn feedback_state_space(&self, x: &[f64]) -> Result<StateSpace, SynthesisError> {
        let f = self.physical(x)?.feedback;
        let m = |r: &Vec<Vec<f64>>, nr: usize, nc: usize| Mat::from_fn(nr, nc, |i, j| r[i][j]);
        let (nk, mm, p) = (self.order(), self.n_inputs, self.n_outputs);
        Ok(StateSpace::with_names(
            m(&f.A, nk, nk),
            m(&f.B, nk, p),
            m(&f.C, mm, nk),
            m(&f.D, mm, p),
            (1..=nk).map(|i| format!("xk{i}")).collect(),
            self.output_names.clone(),
            self.input_names.clone(),
        )?)
    }

    /// Each coordinate's physical value, with its label.
    pub fn physical_parameters(&self, x: &[f64]) -> Vec<(String, f64)> {
        self.coordinates()
            .iter()
            .zip(x)
            .map(|(c, &v)| (c.label.clone(), c.map.to_physical(v)))
            .collect()
    }
}
