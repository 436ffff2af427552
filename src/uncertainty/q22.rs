//! The matrix Q22 that closes the uncertainty loop for a controller
//! u = −K1(s) y + K2(s) e, e = r − y, i.e. u = −(K1 + K2) y + K2 r (seed section
//! "Constructing the Linear Fractional Transformation and Scaling"). With K = K1 + K2:
//!
//!   unstructured (additive Δa):  Q22 = −[I + K Ḡ]⁻¹ K
//!   structured (LFT P, Eq. (8)): Q22 = P22 − P21 [I + K P11]⁻¹ K P12
//!
//! per frequency, as `Vec<CMat>` for a μ sweep. P is computed once per grid
//! ([`super::LftModel::response`]) and kept in [`Q22Structured`]; a new K then costs one
//! m×m solve and two small products per frequency.
//!
//! Nominal closed-loop stability (the first Nyquist assumption) for u = −K(s) y with a
//! state-space K = (A_k, B_k, C_k, D_k): y = C x + D u and u = −C_k x_k − D_k y give
//! y = E (C x − D C_k x_k) with E = (I + D D_k)⁻¹, so
//!
//!   A_cl = [A − B D_k E C,  −B (I − D_k E D) C_k;  B_k E C,  A_k − B_k E D C_k],
//!
//! which for a constant gain (no controller states) is A − B (I + K D)⁻¹ K C.

#![allow(non_snake_case)]

use super::small::{matmul, solve_small};
use super::{LftResponse, UncertaintyError};
use crate::linalg::{c64, to_complex, CMat, RMat};
use crate::model::{Pole, Stability, StateSpace};
use faer::Mat;
use serde::Serialize;

/// Relative pivot size below which I + K G is taken as singular.
const SINGULAR: f64 = 1e-13;

/// K1(jω) and K2(jω) on a grid (each m×p: plant inputs × plant outputs).
#[derive(Debug, Clone)]
pub struct ControllerResponse {
    pub omega_rad_s: Vec<f64>,
    pub K1: Vec<CMat>,
    pub K2: Vec<CMat>,
}

impl ControllerResponse {
    /// Constant gains.
    pub fn constant(K1: &RMat, K2: &RMat, omega_rad_s: &[f64]) -> Self {
        let (k1, k2) = (to_complex(K1.as_ref()), to_complex(K2.as_ref()));
        Self {
            omega_rad_s: omega_rad_s.to_vec(),
            K1: vec![k1; omega_rad_s.len()],
            K2: vec![k2; omega_rad_s.len()],
        }
    }
    /// Frequency-dependent gains from a closure ω ↦ (K1(jω), K2(jω)).
    pub fn from_fn(omega_rad_s: &[f64], f: impl Fn(f64) -> (CMat, CMat)) -> Self {
        let (K1, K2) = omega_rad_s.iter().map(|&w| f(w)).unzip();
        Self {
            omega_rad_s: omega_rad_s.to_vec(),
            K1,
            K2,
        }
    }
    /// K1 + K2 at grid point k.
    pub fn feedback(&self, k: usize) -> CMat {
        let (a, b) = (&self.K1[k], &self.K2[k]);
        Mat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)] + b[(i, j)])
    }

    /// Checks the grid length and that every K is m×p.
    pub fn check(&self, m: usize, p: usize, grid: usize) -> Result<(), UncertaintyError> {
        for (which, ks) in [("K1", &self.K1), ("K2", &self.K2)] {
            if ks.len() != grid {
                return Err(UncertaintyError::GainGridLength {
                    which,
                    given: ks.len(),
                    expected: grid,
                });
            }
            for (k, g) in ks.iter().enumerate() {
                if g.nrows() != m || g.ncols() != p {
                    return Err(UncertaintyError::GainDimension {
                        which,
                        rows: g.nrows(),
                        cols: g.ncols(),
                        expected_rows: m,
                        expected_cols: p,
                        omega_rad_s: self.omega_rad_s.get(k).copied().unwrap_or(f64::NAN),
                    });
                }
            }
        }
        Ok(())
    }
}

fn identity_plus(a: &CMat) -> CMat {
    Mat::from_fn(a.nrows(), a.ncols(), |i, j| {
        a[(i, j)]
            + if i == j {
                c64::new(1.0, 0.0)
            } else {
                c64::new(0.0, 0.0)
            }
    })
}

/// Unstructured Q22 = −[I + K Ḡ]⁻¹ K on the grid of `g` (Ḡ(jω), p×m each).
pub fn q22_unstructured(
    g: &[CMat],
    omega_rad_s: &[f64],
    k: &ControllerResponse,
) -> Result<Vec<CMat>, UncertaintyError> {
    if g.len() != omega_rad_s.len() {
        return Err(UncertaintyError::GridMismatch {
            given: g.len(),
            expected: omega_rad_s.len(),
        });
    }
    let (p, m) = g.first().map(|x| (x.nrows(), x.ncols())).unwrap_or((0, 0));
    k.check(m, p, g.len())?;
    g.iter()
        .enumerate()
        .map(|(i, gi)| {
            let kk = k.feedback(i);
            let x = solve_small(&identity_plus(&matmul(&kk, gi)), &kk, SINGULAR).ok_or(
                UncertaintyError::SingularReturnDifference {
                    omega_rad_s: omega_rad_s[i],
                },
            )?;
            Ok(Mat::from_fn(x.nrows(), x.ncols(), |r, c| -x[(r, c)]))
        })
        .collect()
}

/// P on a grid, kept for repeated Q22 evaluation in a D–K loop.
#[derive(Debug, Clone)]
pub struct Q22Structured {
    pub response: LftResponse,
}

impl Q22Structured {
    pub fn new(response: LftResponse) -> Self {
        Self { response }
    }

    /// Structured Q22 = P22 − P21 [I + K P11]⁻¹ K P12 per grid frequency.
    pub fn q22(&self, k: &ControllerResponse) -> Result<Vec<CMat>, UncertaintyError> {
        let r = &self.response;
        let (p, m) = r
            .P11
            .first()
            .map(|x| (x.nrows(), x.ncols()))
            .unwrap_or((0, 0));
        k.check(m, p, r.len())?;
        (0..r.len())
            .map(|i| {
                let kk = k.feedback(i);
                let rhs = matmul(&kk, &r.P12[i]);
                let x = solve_small(&identity_plus(&matmul(&kk, &r.P11[i])), &rhs, SINGULAR)
                    .ok_or(UncertaintyError::SingularReturnDifference {
                        omega_rad_s: r.omega_rad_s[i],
                    })?;
                let px = matmul(&r.P21[i], &x);
                Ok(Mat::from_fn(px.nrows(), px.ncols(), |a, b| {
                    r.P22[i][(a, b)] - px[(a, b)]
                }))
            })
            .collect()
    }

    /// Unstructured Q22 = −[I + K P11]⁻¹ K from the same P (P11 = Ḡ).
    pub fn q22_unstructured(&self, k: &ControllerResponse) -> Result<Vec<CMat>, UncertaintyError> {
        q22_unstructured(&self.response.P11, &self.response.omega_rad_s, k)
    }
}

/// Poles of the nominal closed loop and whether all are in the open left half-plane.
#[derive(Debug, Clone, Serialize)]
pub struct ClosedLoopPoles {
    pub poles: Vec<Pole>,
    pub unstable: usize,
    pub marginal: usize,
    pub stable: bool,
}

fn real_solve(a: &RMat, b: &RMat) -> Result<RMat, UncertaintyError> {
    let x = solve_small(&to_complex(a.as_ref()), &to_complex(b.as_ref()), SINGULAR)
        .ok_or(UncertaintyError::IllPosedLoop)?;
    Ok(Mat::from_fn(x.nrows(), x.ncols(), |i, j| x[(i, j)].re))
}

/// Closed loop of `plant` with u = −K y for a constant K (m×p), A − B (I + K D)⁻¹ K C.
pub fn closed_loop_poles(
    plant: &StateSpace,
    K: &RMat,
) -> Result<ClosedLoopPoles, UncertaintyError> {
    let (m, p) = (plant.n_inputs(), plant.n_outputs());
    let ctrl = StateSpace::new(
        Mat::zeros(0, 0),
        Mat::zeros(0, p),
        Mat::zeros(m, 0),
        K.clone(),
    )
    .map_err(|_| UncertaintyError::GainDimension {
        which: "K",
        rows: K.nrows(),
        cols: K.ncols(),
        expected_rows: m,
        expected_cols: p,
        omega_rad_s: 0.0,
    })?;
    closed_loop_poles_dynamic(plant, &ctrl)
}

/// Closed loop of `plant` with u = −K(s) y, K(s) a state-space model (inputs y, outputs u).
pub fn closed_loop_poles_dynamic(
    plant: &StateSpace,
    controller: &StateSpace,
) -> Result<ClosedLoopPoles, UncertaintyError> {
    let (n, m, p) = (plant.n_states(), plant.n_inputs(), plant.n_outputs());
    if controller.n_inputs() != p || controller.n_outputs() != m {
        return Err(UncertaintyError::GainDimension {
            which: "K",
            rows: controller.n_outputs(),
            cols: controller.n_inputs(),
            expected_rows: m,
            expected_cols: p,
            omega_rad_s: 0.0,
        });
    }
    let (A, B, C, D) = (plant.a(), plant.b(), plant.c(), plant.d());
    let (Ak, Bk, Ck, Dk) = (
        controller.a(),
        controller.b(),
        controller.c(),
        controller.d(),
    );
    let nk = controller.n_states();
    let ipd = Mat::from_fn(p, p, |i, j| {
        (if i == j { 1.0 } else { 0.0 }) + (0..m).map(|l| D[(i, l)] * Dk[(l, j)]).sum::<f64>()
    });
    // E C and E D C_k with E = (I + D D_k)⁻¹
    let EC = real_solve(&ipd, C)?;
    let DCk: RMat = D * Ck;
    let EDCk = real_solve(&ipd, &DCk)?;
    // y = EC x − EDCk xk;  u = −Ck xk − Dk y
    let ux: RMat = -(Dk * &EC);
    let uxk: RMat = -(Ck + Dk * (-&EDCk));
    let Acl = Mat::from_fn(n + nk, n + nk, |i, j| {
        if i < n {
            if j < n {
                A[(i, j)] + (0..m).map(|l| B[(i, l)] * ux[(l, j)]).sum::<f64>()
            } else {
                (0..m).map(|l| B[(i, l)] * uxk[(l, j - n)]).sum::<f64>()
            }
        } else {
            let ik = i - n;
            if j < n {
                (0..p).map(|l| Bk[(ik, l)] * EC[(l, j)]).sum::<f64>()
            } else {
                Ak[(ik, j - n)] - (0..p).map(|l| Bk[(ik, l)] * EDCk[(l, j - n)]).sum::<f64>()
            }
        }
    });
    let cl = StateSpace::new(
        Acl,
        Mat::zeros(n + nk, 0),
        Mat::zeros(0, n + nk),
        Mat::zeros(0, 0),
    )?;
    let poles = cl.poles()?;
    let unstable = poles
        .iter()
        .filter(|p| p.stability == Stability::Unstable)
        .count();
    let marginal = poles
        .iter()
        .filter(|p| p.stability == Stability::Marginal)
        .count();
    Ok(ClosedLoopPoles {
        stable: unstable == 0 && marginal == 0,
        poles,
        unstable,
        marginal,
    })
}
