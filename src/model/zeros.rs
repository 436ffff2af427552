//! Transmission zeros and pole directions of a square channel G(s) = C(sI − A)⁻¹B + D
//! (m inputs, m outputs), the facts that limit what any controller can do with it
//! (Skogestad & Postlethwaite, Multivariable Feedback Control, 2nd ed., §4.5–4.6):
//!
//! - z is a transmission zero where the Rosenbrock system matrix
//!   P(z) = [A − zI, B; C, D] loses rank: the finite generalized eigenvalues of the pencil
//!   ([A B; C D], [I 0; 0 0]). Its input direction u_z and output direction y_z
//!   (unit vectors) satisfy G(z) u_z = 0 and y_zᴴ G(z) = 0, taken here as the singular
//!   vectors of the smallest singular value of G(z), which is computed independently of the
//!   pencil (so the two checks of a zero, σ_min(G(z)) ≈ 0 and the pencil, come from
//!   different computations).
//! - p is a pole where A − pI is singular; with A t = p t and qᴴ A = p qᴴ its output
//!   direction is y_p = C t / ‖C t‖ and its input direction u_p = Bᴴ q / ‖Bᴴ q‖.
//!
//! A zero or pole with Re > 0 is in the right half-plane (RHP). Zeros and directions do
//! not depend on how the states are written, but directions do depend on the signals'
//! scaling: take them on the scaled plant G_s = S_out⁻¹ G S_in, where a unit of every
//! signal weighs the same.

use super::{ModelError, StateSpace};
use crate::linalg::{c64, CMat};
use faer::prelude::Solve;
use faer::Mat;

/// A generalized eigenvalue α/β of the pencil counts as infinite when |β| ≤ this × |α|.
/// The pencil's B-matrix [I 0; 0 0] has entries 0 and 1, so β of a finite zero of a
/// reasonably scaled plant is of order one, and one of an infinite zero is of the order of
/// round-off relative to α.
pub const INFINITE_EIGENVALUE_RATIO: f64 = 1e-10;

/// A zero whose |Re z| ≤ this × max(1, |z|) is on the imaginary axis: neither in the
/// left nor in the right half-plane.
pub const AXIS_TOLERANCE: f64 = 1e-9;

/// One transmission zero with its directions.
#[derive(Debug, Clone)]
pub struct Zero {
    pub re: f64,
    pub im: f64,
    /// unit input direction u_z: G(z) u_z = 0 (to the size of `residual`)
    pub input_direction: Vec<c64>,
    /// unit output direction y_z: y_zᴴ G(z) = 0
    pub output_direction: Vec<c64>,
    /// σ_min(G(z)) / max(1, σ̄(G(z))): how nearly G(z) is singular where the pencil says it
    /// is (round-off small for a true zero)
    pub residual: f64,
}

/// One pole with its directions.
#[derive(Debug, Clone)]
pub struct PoleDirection {
    pub re: f64,
    pub im: f64,
    /// unit output direction y_p = C t / ‖C t‖ (None where C t = 0: the pole is not
    /// observable at these outputs)
    pub output_direction: Option<Vec<c64>>,
    /// unit input direction u_p = Bᴴ q / ‖Bᴴ q‖ (None where the pole is not controllable
    /// from these inputs)
    pub input_direction: Option<Vec<c64>>,
}

impl Zero {
    pub fn value(&self) -> c64 {
        c64::new(self.re, self.im)
    }
    /// Re z > 0, off the axis.
    pub fn is_rhp(&self) -> bool {
        self.re > AXIS_TOLERANCE * self.value().norm().max(1.0)
    }
}

impl PoleDirection {
    pub fn value(&self) -> c64 {
        c64::new(self.re, self.im)
    }
}

impl StateSpace {
    /// G(s) at a complex s (not a pole).
    pub fn response_at(&self, s: c64) -> Result<CMat, ModelError> {
        let n = self.n_states();
        let (a, b, c, d) = (self.a(), self.b(), self.c(), self.d());
        let si_a = Mat::from_fn(n, n, |i, j| {
            let diagonal = if i == j { s } else { c64::new(0.0, 0.0) };
            diagonal - c64::new(a[(i, j)], 0.0)
        });
        let bc = Mat::from_fn(n, self.n_inputs(), |i, j| c64::new(b[(i, j)], 0.0));
        let x = si_a.partial_piv_lu().solve(&bc);
        let cc = Mat::from_fn(self.n_outputs(), n, |i, j| c64::new(c[(i, j)], 0.0));
        let g = &cc * &x;
        let g = Mat::from_fn(g.nrows(), g.ncols(), |i, j| g[(i, j)] + d[(i, j)]);
        if (0..g.nrows())
            .any(|i| (0..g.ncols()).any(|j| !g[(i, j)].re.is_finite() || !g[(i, j)].im.is_finite()))
        {
            return Err(ModelError::SingularAt {
                what: "G(s) = C(sI − A)⁻¹B + D",
                re: s.re,
                im: s.im,
            });
        }
        Ok(g)
    }

    /// The transmission zeros of this square system, in order of increasing |z|, each
    /// with its directions.
    pub fn transmission_zeros(&self) -> Result<Vec<Zero>, ModelError> {
        self.transmission_zero_values()?
            .into_iter()
            .map(|z| self.zero_at(z))
            .collect()
    }

    /// The transmission zeros' values, in order of increasing |z| (the finite generalized
    /// eigenvalues of the Rosenbrock pencil).
    pub fn transmission_zero_values(&self) -> Result<Vec<c64>, ModelError> {
        let (n, m, p) = (self.n_states(), self.n_inputs(), self.n_outputs());
        if m != p {
            return Err(ModelError::NotSquare {
                inputs: m,
                outputs: p,
            });
        }
        let size = n + m;
        let (a, b, c, d) = (self.a(), self.b(), self.c(), self.d());
        let system = Mat::from_fn(size, size, |i, j| match (i < n, j < n) {
            (true, true) => a[(i, j)],
            (true, false) => b[(i, j - n)],
            (false, true) => c[(i - n, j)],
            (false, false) => d[(i - n, j - n)],
        });
        let identity_on_states =
            Mat::from_fn(size, size, |i, j| if i == j && i < n { 1.0 } else { 0.0 });
        let pencil = system.generalized_eigen(&identity_on_states).map_err(|_| {
            ModelError::Linalg(crate::linalg::LinalgError::NoConvergence {
                what: "QZ of the Rosenbrock pencil",
                rows: 0,
                cols: 0,
            })
        })?;
        let (alpha, beta) = (pencil.S_a(), pencil.S_b());
        let mut values: Vec<c64> = (0..size)
            .filter_map(|k| {
                let (al, be) = (alpha[k], beta[k]);
                (be.norm() > INFINITE_EIGENVALUE_RATIO * al.norm()).then(|| al / be)
            })
            .map(|z| {
                // a real zero of a real system is exactly real
                if z.im.abs() <= 1e-12 * z.norm() {
                    c64::new(z.re, 0.0)
                } else {
                    z
                }
            })
            .collect();
        values.sort_by(|a, b| a.norm().total_cmp(&b.norm()).then(b.im.total_cmp(&a.im)));
        Ok(values)
    }

    /// The zero at z with the directions of G(z) from its SVD (z must not be a pole).
    pub fn zero_at(&self, z: c64) -> Result<Zero, ModelError> {
        let g = self.response_at(z)?;
        let svd = g.svd().map_err(|_| {
            ModelError::Linalg(crate::linalg::LinalgError::NoConvergence {
                what: "SVD of G(z)",
                rows: 0,
                cols: 0,
            })
        })?;
        let k = g.ncols() - 1;
        let (largest, smallest) = (svd.S()[0].re, svd.S()[k].re);
        Ok(Zero {
            re: z.re,
            im: z.im,
            input_direction: unit((0..g.ncols()).map(|i| svd.V()[(i, k)]).collect())
                .unwrap_or_default(),
            output_direction: unit((0..g.nrows()).map(|i| svd.U()[(i, k)]).collect())
                .unwrap_or_default(),
            residual: smallest / largest.max(1.0),
        })
    }

    /// Every pole of A with its input and output directions.
    pub fn pole_directions(&self) -> Result<Vec<PoleDirection>, ModelError> {
        let n = self.n_states();
        let a = self.a();
        let right = a.eigen().map_err(|_| {
            ModelError::Linalg(crate::linalg::LinalgError::NoConvergence {
                what: "eigendecomposition of A",
                rows: 0,
                cols: 0,
            })
        })?;
        let at = Mat::from_fn(n, n, |i, j| a[(j, i)]);
        let left = at.eigen().map_err(|_| {
            ModelError::Linalg(crate::linalg::LinalgError::NoConvergence {
                what: "eigendecomposition of Aᵀ",
                rows: 0,
                cols: 0,
            })
        })?;
        let (b, c) = (self.b(), self.c());
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            let p = right.S()[k];
            let t: Vec<c64> = (0..n).map(|i| right.U()[(i, k)]).collect();
            // the left eigenvector: qᴴ A = p qᴴ ⇔ Aᵀ q = p̄ q for a real A, so q is the
            // eigenvector of Aᵀ whose eigenvalue is closest to p̄
            let target = p.conj();
            let j = (0..n)
                .min_by(|&i, &j| {
                    (left.S()[i] - target)
                        .norm()
                        .total_cmp(&(left.S()[j] - target).norm())
                })
                .expect("a nonempty spectrum");
            let q: Vec<c64> = (0..n).map(|i| left.U()[(i, j)]).collect();
            let y: Vec<c64> = (0..self.n_outputs())
                .map(|r| (0..n).map(|i| t[i] * c[(r, i)]).sum())
                .collect();
            // u_p = Bᴴ q = Bᵀ q for a real B
            let u: Vec<c64> = (0..self.n_inputs())
                .map(|r| (0..n).map(|i| q[i] * b[(i, r)]).sum())
                .collect();
            out.push(PoleDirection {
                re: p.re,
                im: if p.im.abs() <= 1e-12 * p.norm() {
                    0.0
                } else {
                    p.im
                },
                output_direction: unit(y),
                input_direction: unit(u),
            });
        }
        out.sort_by(|a, b| {
            a.value()
                .norm()
                .total_cmp(&b.value().norm())
                .then(b.im.total_cmp(&a.im))
        });
        Ok(out)
    }

    /// The subsystem from the inputs `inputs` to the outputs `outputs` (indices).
    pub fn channel(&self, inputs: &[usize], outputs: &[usize]) -> Result<StateSpace, ModelError> {
        let (b, c, d) = (self.b(), self.c(), self.d());
        let n = self.n_states();
        StateSpace::new(
            self.a().clone(),
            Mat::from_fn(n, inputs.len(), |i, j| b[(i, inputs[j])]),
            Mat::from_fn(outputs.len(), n, |i, j| c[(outputs[i], j)]),
            Mat::from_fn(outputs.len(), inputs.len(), |i, j| {
                d[(outputs[i], inputs[j])]
            }),
        )
    }
}

/// v/‖v‖ with the phase turned so that its largest entry is real and positive (a
/// direction is defined up to a unit complex factor; this one makes a real direction
/// read as real), None for a vector that is zero to round-off.
fn unit(v: Vec<c64>) -> Option<Vec<c64>> {
    let norm = v.iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt();
    let largest = v
        .iter()
        .copied()
        .max_by(|a, b| a.norm().total_cmp(&b.norm()))?;
    (norm > 0.0 && norm.is_finite()).then(|| {
        let phase = largest.conj() / largest.norm();
        v.into_iter().map(|x| x * phase / norm).collect()
    })
}
