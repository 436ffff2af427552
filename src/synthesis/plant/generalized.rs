//! Closed loops of the uncertainty channels with the tunable controller, per frequency.
//! The generalized plant maps [w; u] to [z; v], with w the uncertainty inputs (and r),
//! z the uncertainty outputs (and the weighted performance outputs), u the plant inputs
//! and v = [y; e_t] what the controller reads. Closing u = K_v(jω, x) v gives
//!
//!   N = P_zw + P_zu K_v (I − P_vu K_v)⁻¹ P_vw,
//!   ∂N/∂x_i = L (∂K_v/∂x_i) R,  L = P_zu (I − K_v P_vu)⁻¹,  R = (I − P_vu K_v)⁻¹ P_vw.
//!
//! For the structured LFT of seed Eq. (8) ([`crate::uncertainty::LftModel`]: y = P11 u +
//! P12 d, z = P21 u + P22 d) this N is
//!
//!   Q22 = P22 − P21 [I + K P11]⁻¹ K P12,   K = K1 + K2 E (the feedback law u = −K y);
//!
//! for the additive model y = Ḡ u + d, z = u it is the unstructured Q22 = −[I + K Ḡ]⁻¹ K.
//! With performance channels (seed "Performance Robustness"), r enters w and the weighted
//! tracking errors z_e = W_e e and controls z_u = W_u u join z; the fictitious full
//! complex block that closes them is the μ structure's concern, not this module's.

#![allow(non_snake_case)]

use crate::linalg::{c64, CMat};
use crate::problem::design::{PerformanceSpec, WeightSpec};
use crate::synthesis::controller::structure::{ResponsePart, TunableStructure};
use crate::synthesis::plant::poles::singular_pivot;
use crate::synthesis::SynthesisError;
use crate::uncertainty::LftResponse;
use faer::prelude::Solve;
use faer::Mat;

/// Relative pivot size below which I − K_v P_vu counts as singular (tested as the nominal
/// loop's I − D_k D is, [`singular_pivot`], on the complex frequency response: a pole on
/// the axis at that frequency).
const SINGULAR: f64 = 1e-13;

/// The performance weights of a structure: W_e on tracked outputs, W_u on plant inputs,
/// each W(s) = (s/M + ω_B)/(s + ω_B A) on the scaled signal.
#[derive(Debug, Clone, Default)]
pub struct PerformanceWeights {
    /// (position in the structure's tracked outputs, weight)
    pub tracking_error: Vec<(usize, WeightSpec)>,
    /// (plant input, weight)
    pub control: Vec<(usize, WeightSpec)>,
}

impl PerformanceWeights {
    /// The weights of `spec` for `structure`; a tracking-error weight on an output the
    /// structure does not track is an error.
    pub fn new(
        spec: &PerformanceSpec,
        structure: &TunableStructure,
    ) -> Result<Self, SynthesisError> {
        let tracking_error = spec
            .tracking_error
            .iter()
            .map(|w| {
                structure
                    .tracked
                    .iter()
                    .position(|&t| t == w.signal)
                    .map(|t| (t, *w))
                    .ok_or_else(|| SynthesisError::UntrackedWeight {
                        signal: structure.output_names[w.signal].clone(),
                        structure: structure.name.clone(),
                    })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            tracking_error,
            control: spec.control.iter().map(|w| (w.signal, *w)).collect(),
        })
    }
    pub fn is_empty(&self) -> bool {
        self.tracking_error.is_empty() && self.control.is_empty()
    }
    /// W(jω) of one weight.
    pub fn eval(w: &WeightSpec, omega_rad_s: f64) -> c64 {
        let s = c64::new(0.0, omega_rad_s);
        (s / w.m + w.omega_b_rad_s) / (s + w.omega_b_rad_s * w.a)
    }
}

/// The generalized plant on a frequency grid.
#[derive(Debug, Clone)]
pub struct GeneralizedPlant {
    pub omega_rad_s: Vec<f64>,
    pub P_zw: Vec<CMat>,
    pub P_zu: Vec<CMat>,
    pub P_vw: Vec<CMat>,
    pub P_vu: Vec<CMat>,
    /// size of the uncertainty channel (the leading rows of z, columns of w)
    pub uncertainty_size: usize,
    /// number of weighted performance outputs (trailing rows of z)
    pub performance_outputs: usize,
    /// number of performance inputs r (trailing columns of w; 0 without performance)
    pub performance_inputs: usize,
}

/// N, L and R at one frequency.
#[derive(Debug, Clone)]
pub struct ClosedLoopPoint {
    pub N: CMat,
    /// n_z × m
    pub L: CMat,
    /// (p + n_t) × n_w
    pub R: CMat,
}

impl ClosedLoopPoint {
    /// ∂N for one coordinate: L[:, rows] · block · R[cols, :], formed column by column
    /// (an element drives one or a few plant inputs, so this is a sum of a few outer
    /// products).
    pub fn derivative(&self, part: &ResponsePart) -> CMat {
        let mut d = Mat::zeros(self.L.nrows(), self.R.ncols());
        self.derivative_into(part, &mut d);
        d
    }

    /// [`Self::derivative`] into `d` (n_z × n_w), whose storage is reused.
    pub fn derivative_into(&self, part: &ResponsePart, d: &mut CMat) {
        let (nz, nw, na) = (self.L.nrows(), self.R.ncols(), part.rows.len());
        let zero = c64::new(0.0, 0.0);
        if d.nrows() != nz || d.ncols() != nw {
            *d = Mat::zeros(nz, nw);
        } else {
            d.fill(zero);
        }
        let mut t = [zero; 4];
        let mut tv;
        let t: &mut [c64] = if na <= 4 {
            &mut t[..na]
        } else {
            tv = vec![zero; na];
            &mut tv
        };
        for c in 0..nw {
            let rc = self.R.col_as_slice(c);
            for (a, ta) in t.iter_mut().enumerate() {
                *ta = part
                    .cols
                    .iter()
                    .enumerate()
                    .map(|(b, &j)| part.block[(a, b)] * rc[j])
                    .sum();
            }
            let dc = d.col_as_slice_mut(c);
            for (&i, &ta) in part.rows.iter().zip(t.iter()) {
                if ta == zero {
                    continue;
                }
                for (x, &l) in dc.iter_mut().zip(self.L.col_as_slice(i)) {
                    *x += l * ta;
                }
            }
        }
    }
}

fn zeros(r: usize, c: usize) -> CMat {
    Mat::zeros(r, c)
}

impl GeneralizedPlant {
    /// From the blocks of y = P11 u + P12 d, z = P21 u + P22 d on a grid.
    pub fn from_blocks(
        omega_rad_s: &[f64],
        P11: &[CMat],
        P12: &[CMat],
        P21: &[CMat],
        P22: &[CMat],
        structure: &TunableStructure,
        weights: Option<&PerformanceWeights>,
    ) -> Result<Self, SynthesisError> {
        let g = omega_rad_s.len();
        for len in [P11.len(), P12.len(), P21.len(), P22.len()] {
            if len != g {
                return Err(SynthesisError::GridMismatch {
                    given: len,
                    expected: g,
                });
            }
        }
        let (p, m) = (structure.n_outputs, structure.n_inputs);
        let nt = structure.tracked.len();
        let kd = P22.first().map(|x| x.nrows()).unwrap_or(0);
        let empty = PerformanceWeights::default();
        let w = weights.unwrap_or(&empty);
        let perf = !w.is_empty();
        let (ne, nu) = (w.tracking_error.len(), w.control.len());
        let nr = if perf { nt } else { 0 };
        let (nz, nw) = (kd + ne + nu, kd + nr);
        let tr = &structure.tracked;
        let mut out = Self {
            omega_rad_s: omega_rad_s.to_vec(),
            P_zw: Vec::with_capacity(g),
            P_zu: Vec::with_capacity(g),
            P_vw: Vec::with_capacity(g),
            P_vu: Vec::with_capacity(g),
            uncertainty_size: kd,
            performance_outputs: ne + nu,
            performance_inputs: nr,
        };
        for k in 0..g {
            let (p11, p12, p21, p22) = (&P11[k], &P12[k], &P21[k], &P22[k]);
            let we: Vec<c64> = w
                .tracking_error
                .iter()
                .map(|(_, ws)| PerformanceWeights::eval(ws, omega_rad_s[k]))
                .collect();
            let wu: Vec<c64> = w
                .control
                .iter()
                .map(|(_, ws)| PerformanceWeights::eval(ws, omega_rad_s[k]))
                .collect();
            // v = [y; e_t], y = P11 u + P12 d, e_t = r − E y
            out.P_vu.push(Mat::from_fn(p + nt, m, |i, j| {
                if i < p {
                    p11[(i, j)]
                } else {
                    -p11[(tr[i - p], j)]
                }
            }));
            out.P_vw
                .push(Mat::from_fn(p + nt, nw, |i, j| match (i < p, j < kd) {
                    (true, true) => p12[(i, j)],
                    (true, false) => c64::new(0.0, 0.0),
                    (false, true) => -p12[(tr[i - p], j)],
                    (false, false) => c64::new(if i - p == j - kd { 1.0 } else { 0.0 }, 0.0),
                }));
            let mut pzu = zeros(nz, m);
            let mut pzw = zeros(nz, nw);
            for i in 0..kd {
                for j in 0..m {
                    pzu[(i, j)] = p21[(i, j)];
                }
                for j in 0..kd {
                    pzw[(i, j)] = p22[(i, j)];
                }
            }
            // z_e = W_e (r_t − y_t)
            for (a, ((t, _), wa)) in w.tracking_error.iter().zip(&we).enumerate() {
                let row = kd + a;
                let y = tr[*t];
                for j in 0..m {
                    pzu[(row, j)] = -*wa * p11[(y, j)];
                }
                for j in 0..kd {
                    pzw[(row, j)] = -*wa * p12[(y, j)];
                }
                pzw[(row, kd + t)] = *wa;
            }
            // z_u = W_u u
            for (a, ((i, _), wa)) in w.control.iter().zip(&wu).enumerate() {
                pzu[(kd + ne + a, *i)] = *wa;
            }
            out.P_zu.push(pzu);
            out.P_zw.push(pzw);
        }
        Ok(out)
    }

    /// The structured interconnection of seed Eq. (8) (P from [`crate::uncertainty::LftModel`]).
    pub fn structured(
        response: &LftResponse,
        structure: &TunableStructure,
        weights: Option<&PerformanceWeights>,
    ) -> Result<Self, SynthesisError> {
        Self::from_blocks(
            &response.omega_rad_s,
            &response.P11,
            &response.P12,
            &response.P21,
            &response.P22,
            structure,
            weights,
        )
    }

    /// The additive interconnection y = Ḡ u + d, z = u (unstructured Δa).
    pub fn unstructured(
        omega_rad_s: &[f64],
        g: &[CMat],
        structure: &TunableStructure,
        weights: Option<&PerformanceWeights>,
    ) -> Result<Self, SynthesisError> {
        let (p, m) = (structure.n_outputs, structure.n_inputs);
        let eye =
            |n: usize| Mat::from_fn(n, n, |i, j| c64::new(if i == j { 1.0 } else { 0.0 }, 0.0));
        let n = omega_rad_s.len();
        Self::from_blocks(
            omega_rad_s,
            g,
            &vec![eye(p); n],
            &vec![eye(m); n],
            &vec![zeros(m, p); n],
            structure,
            weights,
        )
    }

    /// The plant with its performance channels padded square by zeros: zero columns of w
    /// (inputs that drive nothing) or zero rows of z (outputs that read nothing) until
    /// there are as many performance inputs as outputs. The fictitious full block Δ_p
    /// that closes them is then square; μ does not change (the padded entries of Δ_p
    /// multiply zeros) and neither do its D–G bounds (d_p I scales zeros).
    pub fn with_square_performance(mut self) -> Self {
        let (nr, nz) = (self.performance_inputs, self.performance_outputs);
        let n = nr.max(nz);
        if n == nr && n == nz {
            return self;
        }
        let pad_cols = |m: &CMat, extra: usize| {
            Mat::from_fn(m.nrows(), m.ncols() + extra, |i, j| {
                if j < m.ncols() {
                    m[(i, j)]
                } else {
                    c64::new(0.0, 0.0)
                }
            })
        };
        let pad_rows = |m: &CMat, extra: usize| {
            Mat::from_fn(m.nrows() + extra, m.ncols(), |i, j| {
                if i < m.nrows() {
                    m[(i, j)]
                } else {
                    c64::new(0.0, 0.0)
                }
            })
        };
        let (dc, dr) = (n - nr, n - nz);
        for k in 0..self.len() {
            self.P_zw[k] = pad_rows(&pad_cols(&self.P_zw[k], dc), dr);
            self.P_vw[k] = pad_cols(&self.P_vw[k], dc);
            self.P_zu[k] = pad_rows(&self.P_zu[k], dr);
        }
        self.performance_inputs = n;
        self.performance_outputs = n;
        self
    }

    pub fn len(&self) -> usize {
        self.omega_rad_s.len()
    }

    /// The plant at the grid points `indices` only.
    pub fn select(&self, indices: &[usize]) -> Self {
        let pick = |v: &[CMat]| indices.iter().map(|&k| v[k].clone()).collect();
        Self {
            omega_rad_s: indices.iter().map(|&k| self.omega_rad_s[k]).collect(),
            P_zw: pick(&self.P_zw),
            P_zu: pick(&self.P_zu),
            P_vw: pick(&self.P_vw),
            P_vu: pick(&self.P_vu),
            ..*self
        }
    }
    pub fn is_empty(&self) -> bool {
        self.omega_rad_s.is_empty()
    }

    /// N, L, R at grid point k for the controller response K_v.
    pub fn point(&self, k: usize, K: &CMat) -> Result<ClosedLoopPoint, SynthesisError> {
        let (pvu, pvw, pzu, pzw) = (&self.P_vu[k], &self.P_vw[k], &self.P_zu[k], &self.P_zw[k]);
        let m = K.nrows();
        let KP = K * pvu;
        let W = Mat::from_fn(m, m, |i, j| {
            c64::new(if i == j { 1.0 } else { 0.0 }, 0.0) - KP[(i, j)]
        });
        let lu = W.partial_piv_lu();
        let scale = (0..m)
            .flat_map(|i| (0..m).map(move |j| (i, j)))
            .map(|(i, j)| W[(i, j)].norm())
            .fold(0.0, f64::max);
        let umin = (0..m)
            .map(|i| lu.U()[(i, i)].norm())
            .fold(f64::INFINITY, f64::min);
        if m > 0 && singular_pivot(umin, scale, SINGULAR) {
            return Err(SynthesisError::SingularReturnDifference {
                omega_rad_s: self.omega_rad_s[k],
            });
        }
        let KPw = K * pvw;
        let X = lu.solve(&KPw);
        let N = pzw + pzu * &X;
        let R = pvw + pvu * &X;
        // L = P_zu W⁻¹: Wᵀ Lᵀ = P_zuᵀ
        let L = lu
            .solve_transpose(pzu.transpose().to_owned())
            .transpose()
            .to_owned();
        Ok(ClosedLoopPoint { N, L, R })
    }

    /// N(jω, x) on the grid.
    pub fn closed_loop(
        &self,
        structure: &TunableStructure,
        x: &[f64],
    ) -> Result<Vec<CMat>, SynthesisError> {
        (0..self.len())
            .map(|k| {
                let K = structure.response(x, self.omega_rad_s[k])?;
                Ok(self.point(k, &K)?.N)
            })
            .collect()
    }

    /// N and every ∂N/∂x_i (dense) on the grid: `(N[k], dN[k][i])`.
    #[allow(clippy::type_complexity)]
    pub fn closed_loop_gradient(
        &self,
        structure: &TunableStructure,
        x: &[f64],
    ) -> Result<(Vec<CMat>, Vec<Vec<CMat>>), SynthesisError> {
        let mut out = (Vec::new(), Vec::new());
        self.closed_loop_gradient_into(structure, x, &mut out.0, &mut out.1)?;
        Ok(out)
    }

    /// [`Self::closed_loop_gradient`] into `n` and `dn`, reusing their storage where the
    /// shapes match (a D–K loop evaluates the same grid again and again: 100 frequencies
    /// of a 19×19 Q22 with 9 coordinates are 5 MB of derivatives).
    pub fn closed_loop_gradient_into(
        &self,
        structure: &TunableStructure,
        x: &[f64],
        n: &mut Vec<CMat>,
        dn: &mut Vec<Vec<CMat>>,
    ) -> Result<(), SynthesisError> {
        let g = self.len();
        n.truncate(g);
        dn.truncate(g);
        dn.resize_with(g, Vec::new);
        for k in 0..g {
            let w = self.omega_rad_s[k];
            let K = structure.response(x, w)?;
            let pt = self.point(k, &K)?;
            let parts = structure.response_derivatives(x, w)?;
            let d = &mut dn[k];
            d.truncate(parts.len());
            d.resize_with(parts.len(), || Mat::zeros(0, 0));
            for (di, part) in d.iter_mut().zip(&parts) {
                pt.derivative_into(part, di);
            }
            if k < n.len() {
                n[k] = pt.N;
            } else {
                n.push(pt.N);
            }
        }
        Ok(())
    }
}
