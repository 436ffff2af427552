//! The structured (LFT) uncertainty model of the seed (section "Structured Form of
//! Uncertainty"). To first order in δ (seed Eq. (6)),
//!
//!   A = Ā + Σ_i δ_i A_i,  B = B̄ + Σ_i δ_i B_i,  C = C̄ + Σ_i δ_i C_i,  D = D̄ + Σ_i δ_i D_i,
//!
//! with the exact Jacobians A_i = ∂A/∂δ_i (forward-mode AD). Each Jacobian is factored
//! rank-minimally (Fig. 4, [`super::factor`]); with the factors arranged as in Eq. (7),
//!
//!   ẋ = Ā x + B̄ u + U1 d,  y = C̄ x + D̄ u + U2 d,  z = V1ᵀ x + V2ᵀ u,  d = Δ z,
//!
//! where for parameter i the columns of U1, U2, V1, V2 are (seed Eq. (7): U from the left
//! factor, V Σ from the right one)
//!
//!   U1_i = [a_L  b_L  0    0  ],  U2_i = [0    0    c_L  d_L],
//!   V1_i = [a_Rᵀ 0    c_Rᵀ 0  ],  V2_i = [0    b_Rᵀ 0    d_Rᵀ],
//!
//! for A_i = a_L a_R, B_i = b_L b_R, C_i = c_L c_R, D_i = d_L d_R, so that
//! [U1_i; U2_i][V1_iᵀ V2_iᵀ] = [A_i B_i; C_i D_i]. The block structure is
//!
//!   Δ = diag{δ_1 I_{k_1}, …, δ_N I_{k_N}}                                  (seed Eq. (8))
//!
//! with k_i = rank A_i + rank B_i + rank C_i + rank D_i ([`Factorization::Separate`], the
//! seed's choice) or k_i = rank [A_i B_i; C_i D_i] ([`Factorization::Joint`], never larger).
//! The interconnection [y; z] = P [u; d] has
//!
//!   P11 = Ḡ,  P12 = C̄(sI − Ā)⁻¹U1 + U2,  P21 = V1ᵀ(sI − Ā)⁻¹B̄ + V2ᵀ,  P22 = V1ᵀ(sI − Ā)⁻¹U1,
//!
//! and closing d = Δ z gives the upper LFT F_u(P, Δ) = P11 + P12 Δ (I − P22 Δ)⁻¹ P21,
//! which is exactly the first-order model (Ā + Σ δ_i A_i, …): a first-order model of the
//! exact plant, whose error against G(δ) is reported as the linearization error.
//! In scaled signals only u and y are scaled (B_i S_in, S_out⁻¹ C_i, S_out⁻¹ D_i S_in).
//!
//! [`LftModel`] is also the form of the exact LFT ([`super::exact_lft`], with a feedthrough
//! D22 on the uncertainty channels); [`LftModel::build`] chooses between the two.

#![allow(non_snake_case)]

use super::additive::{plant_at, response};
use super::factor::{factor_equilibrated, LowRank};
use super::small::{matmul, sigma_max_gram, solve_small, sub_into};
use super::{SignalScaling, UncertaintyError, UncertaintyWarning};
use crate::linalg::{c64, CMat, RMat};
use crate::model::{FrequencyResponder, Jacobian, ParametricPlant, ResolventWork, StateSpace};
use faer::Mat;
use rayon::prelude::*;
use serde::Serialize;

/// How each parameter's Jacobians are factored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Factorization {
    /// A_i, B_i, C_i, D_i one by one (seed Fig. 4 and Eq. (7))
    Separate,
    /// the stacked [A_i B_i; C_i D_i] at once (smaller blocks)
    Joint,
    /// not a factorization of Jacobians: the exact LFT of the rational dependence
    /// ([`super::exact_lft`]), whose F_u equals the plant at every δ
    Exact,
}

impl Factorization {
    pub fn as_str(self) -> &'static str {
        match self {
            Factorization::Separate => "separate",
            Factorization::Joint => "joint",
            Factorization::Exact => "exact",
        }
    }
}

/// How well one factorization reproduces its Jacobian.
#[derive(Debug, Clone, Serialize)]
pub struct ReconstructionError {
    /// "A", "B", "C", "D" (separate) or "ABCD" (joint)
    pub matrix: &'static str,
    pub rank: usize,
    /// ‖J − L R‖_F / ‖J‖_F
    pub relative_error: f64,
    /// the same in equilibrated coordinates
    pub equilibrated_error: f64,
}

/// One parameter's repeated real scalar block δ_i I_k and its factors.
#[derive(Debug, Clone)]
pub struct ParameterBlock {
    pub parameter: usize,
    pub name: String,
    /// k (0 if nothing depends on the parameter)
    pub size: usize,
    /// n×k
    pub U1: RMat,
    /// p×k
    pub U2: RMat,
    /// n×k
    pub V1: RMat,
    /// m×k
    pub V2: RMat,
    pub reconstruction: Vec<ReconstructionError>,
}

/// One entry of the block structure, as report.json writes it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct UncertaintyBlock {
    pub parameter: String,
    /// always "real": a repeated real scalar δ_i I_size
    pub kind: &'static str,
    pub size: usize,
}

/// The structured uncertainty model: nominal plant, factors and block structure.
#[derive(Debug, Clone)]
pub struct LftModel {
    pub factorization: Factorization,
    pub scaling: SignalScaling,
    /// Ḡ in `scaling`'s signals
    pub nominal: StateSpace,
    /// the Jacobians in `scaling`'s signals (seed Eq. (6))
    pub jacobians: Vec<Jacobian>,
    /// one per parameter, in parameter order (seed order: P_inf, omega, zeta, dtau1,
    /// dtau2, then the control powers), including empty ones
    pub blocks: Vec<ParameterBlock>,
    /// assembled over all blocks (seed Eq. (7)): n×K, p×K, n×K, m×K
    pub U1: RMat,
    pub U2: RMat,
    pub V1: RMat,
    pub V2: RMat,
    /// K×K feedthrough of the uncertainty channels, z = V1ᵀ x + V2ᵀ u + D22 d: zero for
    /// the first-order model, the M22 of the exact LFT ([`super::exact_lft`])
    pub D22: RMat,
    pub warnings: Vec<UncertaintyWarning>,
}

/// P(jω) on a grid, split into its four blocks.
#[derive(Debug, Clone)]
pub struct LftResponse {
    pub omega_rad_s: Vec<f64>,
    /// p×m: Ḡ
    pub P11: Vec<CMat>,
    /// p×K
    pub P12: Vec<CMat>,
    /// K×m
    pub P21: Vec<CMat>,
    /// K×K
    pub P22: Vec<CMat>,
}

/// max over samples and grid of σ̄(F_u(P, δ) − G(δ)) / σ̄(G(δ)).
#[derive(Debug, Clone, Serialize)]
pub struct LinearizationError {
    pub max_relative: f64,
    pub at_sample: usize,
    pub at_omega_rad_s: f64,
    /// per sample, max over the grid
    pub per_sample: Vec<f64>,
}

fn scale_jacobian(j: &Jacobian, s: &SignalScaling) -> Jacobian {
    let (n, m, p) = (j.A.nrows(), j.B.ncols(), j.C.nrows());
    Jacobian {
        parameter: j.parameter,
        A: j.A.clone(),
        B: Mat::from_fn(n, m, |r, c| j.B[(r, c)] * s.input[c]),
        C: Mat::from_fn(p, n, |r, c| j.C[(r, c)] / s.output[r]),
        D: Mat::from_fn(p, m, |r, c| j.D[(r, c)] * s.input[c] / s.output[r]),
    }
}

fn hcat(blocks: &[&RMat], rows: usize) -> RMat {
    let cols: usize = blocks.iter().map(|b| b.ncols()).sum();
    let mut out = Mat::zeros(rows, cols);
    let mut off = 0;
    for b in blocks {
        for c in 0..b.ncols() {
            for r in 0..rows {
                out[(r, off + c)] = b[(r, c)];
            }
        }
        off += b.ncols();
    }
    out
}

fn recon(matrix: &'static str, f: &LowRank) -> ReconstructionError {
    ReconstructionError {
        matrix,
        rank: f.rank,
        relative_error: f.relative_error,
        equilibrated_error: f.equilibrated_error,
    }
}

fn block_of(
    j: &Jacobian,
    name: &str,
    how: Factorization,
) -> Result<ParameterBlock, UncertaintyError> {
    let (n, m, p) = (j.A.nrows(), j.B.ncols(), j.C.nrows());
    let fail = |e| UncertaintyError::Model(crate::model::ModelError::Linalg(e));
    match how {
        Factorization::Separate => {
            let fa = factor_equilibrated(j.A.as_ref()).map_err(fail)?;
            let fb = factor_equilibrated(j.B.as_ref()).map_err(fail)?;
            let fc = factor_equilibrated(j.C.as_ref()).map_err(fail)?;
            let fd = factor_equilibrated(j.D.as_ref()).map_err(fail)?;
            let (ka, kb, kc, kd) = (fa.rank, fb.rank, fc.rank, fd.rank);
            let z = |r, c| Mat::<f64>::zeros(r, c);
            let aRt = fa.right.transpose().to_owned();
            let bRt = fb.right.transpose().to_owned();
            let cRt = fc.right.transpose().to_owned();
            let dRt = fd.right.transpose().to_owned();
            let U1 = hcat(&[&fa.left, &fb.left, &z(n, kc), &z(n, kd)], n);
            let U2 = hcat(&[&z(p, ka), &z(p, kb), &fc.left, &fd.left], p);
            let V1 = hcat(&[&aRt, &z(n, kb), &cRt, &z(n, kd)], n);
            let V2 = hcat(&[&z(m, ka), &bRt, &z(m, kc), &dRt], m);
            Ok(ParameterBlock {
                parameter: j.parameter,
                name: name.to_string(),
                size: ka + kb + kc + kd,
                U1,
                U2,
                V1,
                V2,
                reconstruction: vec![
                    recon("A", &fa),
                    recon("B", &fb),
                    recon("C", &fc),
                    recon("D", &fd),
                ],
            })
        }
        // Exact never reaches here (LftModel::build hands it to exact_lft)
        Factorization::Joint | Factorization::Exact => {
            let s = Mat::from_fn(n + p, n + m, |r, c| match (r < n, c < n) {
                (true, true) => j.A[(r, c)],
                (true, false) => j.B[(r, c - n)],
                (false, true) => j.C[(r - n, c)],
                (false, false) => j.D[(r - n, c - n)],
            });
            let f = factor_equilibrated(s.as_ref()).map_err(fail)?;
            let k = f.rank;
            Ok(ParameterBlock {
                parameter: j.parameter,
                name: name.to_string(),
                size: k,
                U1: Mat::from_fn(n, k, |r, c| f.left[(r, c)]),
                U2: Mat::from_fn(p, k, |r, c| f.left[(n + r, c)]),
                V1: Mat::from_fn(n, k, |r, c| f.right[(c, r)]),
                V2: Mat::from_fn(m, k, |r, c| f.right[(c, n + r)]),
                reconstruction: vec![recon("ABCD", &f)],
            })
        }
    }
}

/// The first-order LFT of `plant` at δ = 0 in `scaling`'s signals, each Jacobian factored
/// as `factorization` says (`Separate` or `Joint`). Callers go through [`LftModel::build`],
/// which hands `Exact` to [`super::exact_lft`] instead.
pub(super) fn first_order_lft(
    plant: &ParametricPlant,
    scaling: &SignalScaling,
    factorization: Factorization,
) -> Result<LftModel, UncertaintyError> {
    let nominal = scaling.apply(plant.nominal())?;
    let jacobians: Vec<Jacobian> = plant
        .jacobians()?
        .iter()
        .map(|j| scale_jacobian(j, scaling))
        .collect();
    let mut warnings = Vec::new();
    let mut blocks = Vec::with_capacity(jacobians.len());
    for j in &jacobians {
        let name = &plant.parameters()[j.parameter].name;
        if j.is_zero() {
            warnings.push(UncertaintyWarning::ParameterWithoutEffect {
                parameter: name.clone(),
            });
        }
        blocks.push(block_of(j, name, factorization)?);
    }
    let (n, m, p) = (nominal.n_states(), nominal.n_inputs(), nominal.n_outputs());
    let U1 = hcat(&blocks.iter().map(|b| &b.U1).collect::<Vec<_>>(), n);
    let U2 = hcat(&blocks.iter().map(|b| &b.U2).collect::<Vec<_>>(), p);
    let V1 = hcat(&blocks.iter().map(|b| &b.V1).collect::<Vec<_>>(), n);
    let V2 = hcat(&blocks.iter().map(|b| &b.V2).collect::<Vec<_>>(), m);
    let D22 = Mat::zeros(U1.ncols(), U1.ncols());
    Ok(LftModel {
        factorization,
        scaling: scaling.clone(),
        nominal,
        jacobians,
        blocks,
        U1,
        U2,
        V1,
        V2,
        D22,
        warnings,
    })
}

impl LftModel {
    /// The block structure of Eq. (8), nonempty blocks only, in parameter order.
    pub fn structure(&self) -> Vec<UncertaintyBlock> {
        self.blocks
            .iter()
            .filter(|b| b.size > 0)
            .map(|b| UncertaintyBlock {
                parameter: b.name.clone(),
                kind: "real",
                size: b.size,
            })
            .collect()
    }

    /// K = Σ k_i, the size of Δ.
    pub fn total_size(&self) -> usize {
        self.U1.ncols()
    }

    /// The largest reconstruction error (raw or equilibrated) over all factorizations.
    pub fn max_reconstruction_error(&self) -> f64 {
        self.blocks
            .iter()
            .flat_map(|b| b.reconstruction.iter())
            .map(|r| r.relative_error.max(r.equilibrated_error))
            .fold(0.0, f64::max)
    }

    /// diag(Δ) for parameter values δ: δ_i repeated k_i times (length K).
    pub fn delta_diagonal(&self, delta: &[f64]) -> Result<Vec<f64>, UncertaintyError> {
        if delta.len() != self.blocks.len() {
            return Err(UncertaintyError::DeltaLength {
                given: delta.len(),
                expected: self.blocks.len(),
            });
        }
        Ok(self
            .blocks
            .iter()
            .flat_map(|b| std::iter::repeat_n(delta[b.parameter], b.size))
            .collect())
    }

    /// The interconnection P as one state-space model: inputs [u, d], outputs [y, z].
    pub fn interconnection(&self) -> Result<StateSpace, UncertaintyError> {
        let g = &self.nominal;
        let (n, m, p, k) = (g.n_states(), g.n_inputs(), g.n_outputs(), self.total_size());
        let B = hcat(&[g.b(), &self.U1], n);
        let C = Mat::from_fn(p + k, n, |r, c| {
            if r < p {
                g.c()[(r, c)]
            } else {
                self.V1[(c, r - p)]
            }
        });
        let D = Mat::from_fn(p + k, m + k, |r, c| match (r < p, c < m) {
            (true, true) => g.d()[(r, c)],
            (true, false) => self.U2[(r, c - m)],
            (false, true) => self.V2[(c, r - p)],
            (false, false) => self.D22[(r - p, c - m)],
        });
        let mut channel = Vec::with_capacity(k);
        for b in &self.blocks {
            for l in 0..b.size {
                channel.push(format!("{}#{}", b.name, l + 1));
            }
        }
        let inputs = g
            .inputs()
            .iter()
            .cloned()
            .chain(channel.iter().map(|c| format!("d:{c}")))
            .collect();
        let outputs = g
            .outputs()
            .iter()
            .cloned()
            .chain(channel.iter().map(|c| format!("z:{c}")))
            .collect();
        Ok(StateSpace::with_names(
            g.a().clone(),
            B,
            C,
            D,
            g.states().to_vec(),
            inputs,
            outputs,
        )?)
    }

    /// P(jω) on a grid: one Hessenberg reduction of the interconnection, O(n²) per ω.
    pub fn response(&self, omega_rad_s: &[f64]) -> Result<LftResponse, UncertaintyError> {
        let sys = self.interconnection()?;
        let r = FrequencyResponder::new(&sys)?;
        let (m, p, k) = (
            self.nominal.n_inputs(),
            self.nominal.n_outputs(),
            self.total_size(),
        );
        let all = omega_rad_s
            .par_iter()
            .map(|&w| r.eval(w))
            .collect::<Result<Vec<_>, _>>()?;
        let blk = |v: &CMat, r0: usize, c0: usize, nr: usize, nc: usize| -> CMat {
            Mat::from_fn(nr, nc, |i, j| v[(r0 + i, c0 + j)])
        };
        Ok(LftResponse {
            omega_rad_s: omega_rad_s.to_vec(),
            P11: all.iter().map(|v| blk(v, 0, 0, p, m)).collect(),
            P12: all.iter().map(|v| blk(v, 0, m, p, k)).collect(),
            P21: all.iter().map(|v| blk(v, p, 0, k, m)).collect(),
            P22: all.iter().map(|v| blk(v, p, m, k, k)).collect(),
        })
    }

    /// The first-order model (Ā + Σ δ_i A_i, B̄ + Σ δ_i B_i, …) of seed Eq. (6).
    pub fn first_order(&self, delta: &[f64]) -> Result<StateSpace, UncertaintyError> {
        if delta.len() != self.jacobians.len() {
            return Err(UncertaintyError::DeltaLength {
                given: delta.len(),
                expected: self.jacobians.len(),
            });
        }
        let g = &self.nominal;
        let mut m = [g.a().clone(), g.b().clone(), g.c().clone(), g.d().clone()];
        for (j, &d) in self.jacobians.iter().zip(delta) {
            for (target, src) in m.iter_mut().zip([&j.A, &j.B, &j.C, &j.D]) {
                for c in 0..src.ncols() {
                    for r in 0..src.nrows() {
                        target[(r, c)] += d * src[(r, c)];
                    }
                }
            }
        }
        let [A, B, C, D] = m;
        Ok(StateSpace::with_names(
            A,
            B,
            C,
            D,
            g.states().to_vec(),
            g.inputs().to_vec(),
            g.outputs().to_vec(),
        )?)
    }

    /// F_u(P, Δ(δ)) as a state-space model: A = Ā + U1 Δ (I − D22 Δ)⁻¹ V1ᵀ and likewise
    /// B, C, D (for the first-order model, D22 = 0, this is [`LftModel::first_order`]);
    /// an error if I − D22 Δ is singular (the LFT is not well posed at δ).
    pub fn at(&self, delta: &[f64]) -> Result<StateSpace, UncertaintyError> {
        let d = self.delta_diagonal(delta)?;
        let g = &self.nominal;
        let (n, m, p, k) = (g.n_states(), g.n_inputs(), g.n_outputs(), self.total_size());
        if k == 0 {
            return Ok(g.clone());
        }
        let lhs = Mat::from_fn(k, k, |i, j| {
            (if i == j { 1.0 } else { 0.0 }) - self.D22[(i, j)] * d[j]
        });
        // X = (I − D22 Δ)⁻¹ [V1ᵀ V2ᵀ]; [A B; C D] = M11 + [U1; U2] Δ X
        let rhs = Mat::from_fn(k, n + m, |i, j| {
            if j < n {
                self.V1[(j, i)]
            } else {
                self.V2[(j - n, i)]
            }
        });
        let x = crate::linalg::solve_real(&lhs, &rhs).ok_or(UncertaintyError::ExactLftIllPosed)?;
        let corr = |r: usize, c: usize| -> f64 {
            (0..k)
                .map(|l| {
                    let u = if r < n {
                        self.U1[(r, l)]
                    } else {
                        self.U2[(r - n, l)]
                    };
                    u * d[l] * x[(l, c)]
                })
                .sum()
        };
        Ok(StateSpace::with_names(
            Mat::from_fn(n, n, |r, c| g.a()[(r, c)] + corr(r, c)),
            Mat::from_fn(n, m, |r, c| g.b()[(r, c)] + corr(r, n + c)),
            Mat::from_fn(p, n, |r, c| g.c()[(r, c)] + corr(n + r, c)),
            Mat::from_fn(p, m, |r, c| g.d()[(r, c)] + corr(n + r, n + c)),
            g.states().to_vec(),
            g.inputs().to_vec(),
            g.outputs().to_vec(),
        )?)
    }

    /// max over `deltas` and the grid of σ̄(F_u(P, δ) − G(δ)) / σ̄(G(δ)), with
    /// F_u(P, δ) evaluated as the state-space model it equals ([`LftModel::at`]).
    pub fn linearization_error(
        &self,
        plant: &ParametricPlant,
        deltas: &[Vec<f64>],
        omega_rad_s: &[f64],
    ) -> Result<LinearizationError, UncertaintyError> {
        let mut out = linearization_errors(&[self], plant, deltas, omega_rad_s)?;
        Ok(out.remove(0))
    }
}

/// [`LftModel::linearization_error`] of several models at once, the plant's response G(δ)
/// at each sample computed once for all the models in the first one's scaling.
pub fn linearization_errors(
    models: &[&LftModel],
    plant: &ParametricPlant,
    deltas: &[Vec<f64>],
    omega_rad_s: &[f64],
) -> Result<Vec<LinearizationError>, UncertaintyError> {
    if deltas.is_empty() {
        return Err(UncertaintyError::ZeroSamples);
    }
    let Some(first) = models.first() else {
        return Ok(Vec::new());
    };
    // per sample, per model: (max over the grid, where)
    let per: Vec<Vec<(f64, usize)>> = deltas
        .par_iter()
        .map(|d| {
            let exact = response(&plant_at(plant, &first.scaling, d)?, omega_rad_s)?;
            let size: Vec<f64> = exact.iter().map(sigma_max_gram).collect();
            models
                .iter()
                .map(|m| {
                    let own;
                    let (exact, size) = if m.scaling == first.scaling {
                        (&exact, &size)
                    } else {
                        let e = response(&plant_at(plant, &m.scaling, d)?, omega_rad_s)?;
                        let s: Vec<f64> = e.iter().map(sigma_max_gram).collect();
                        own = (e, s);
                        (&own.0, &own.1)
                    };
                    let lin = FrequencyResponder::new(&m.at(d)?)?;
                    let (mut work, mut l, mut diff) =
                        (ResolventWork::default(), CMat::new(), CMat::new());
                    let mut best = (0.0, 0);
                    for (k, (&w, e)) in omega_rad_s.iter().zip(exact).enumerate() {
                        lin.eval_into(w, &mut work, &mut l)?;
                        sub_into(&l, e, &mut diff);
                        let rel = sigma_max_gram(&diff) / size[k];
                        if rel > best.0 {
                            best = (rel, k);
                        }
                    }
                    Ok(best)
                })
                .collect::<Result<Vec<_>, UncertaintyError>>()
        })
        .collect::<Result<Vec<_>, UncertaintyError>>()?;
    Ok((0..models.len())
        .map(|j| {
            let mut at = 0;
            for (i, p) in per.iter().enumerate() {
                if p[j].0 > per[at][j].0 {
                    at = i;
                }
            }
            LinearizationError {
                max_relative: per[at][j].0,
                at_sample: at,
                at_omega_rad_s: omega_rad_s[per[at][j].1],
                per_sample: per.iter().map(|p| p[j].0).collect(),
            }
        })
        .collect())
}

impl LftResponse {
    pub fn len(&self) -> usize {
        self.omega_rad_s.len()
    }
    pub fn is_empty(&self) -> bool {
        self.omega_rad_s.is_empty()
    }

    /// F_u(P, Δ) = P11 + P12 Δ (I − P22 Δ)⁻¹ P21 at grid point `k` for
    /// Δ = diag(`delta_diagonal`); `None` if I − P22 Δ is singular (the loop d = Δ z is
    /// not well posed at this frequency).
    pub fn upper_lft(&self, k: usize, delta_diagonal: &[f64]) -> Option<CMat> {
        let kk = self.P22[k].nrows();
        assert_eq!(delta_diagonal.len(), kk, "Δ has the size of P22");
        let p22d = Mat::from_fn(kk, kk, |i, j| self.P22[k][(i, j)] * delta_diagonal[j]);
        let lhs = Mat::from_fn(kk, kk, |i, j| {
            let id = if i == j { 1.0 } else { 0.0 };
            c64::new(id, 0.0) - p22d[(i, j)]
        });
        let x = solve_small(&lhs, &self.P21[k], 1e-14)?;
        let p12d = Mat::from_fn(self.P12[k].nrows(), kk, |i, j| {
            self.P12[k][(i, j)] * delta_diagonal[j]
        });
        let corr = matmul(&p12d, &x);
        Some(Mat::from_fn(corr.nrows(), corr.ncols(), |i, j| {
            self.P11[k][(i, j)] + corr[(i, j)]
        }))
    }
}
