//! The assumptions the seed's robustness criteria rest on (section "Stability Robustness":
//! the Nyquist theory needs a stable nominal closed loop and an invariant number of
//! unstable plant poles over the uncertainty, often guaranteed by the stronger assumption
//! of a stable Δ; the structured model also assumes independent sources and small δ), as
//! data: each check says Pass, Violated or NotChecked, with its numbers and an
//! explanation. A violation is reported, never an error and never hidden.
//!
//! Whether Δa = G^i − Ḡ is unstable is decided from residues, not from a realization's
//! eigenvalues (the parallel realization [A^i 0; 0 Ā] always contains Ā's unstable
//! modes, but they could cancel). For a simple pole λ of a model (A, B, C, D) with right
//! and left null vectors v, w of A − λI, the residue is R = C v wᴴ B / (wᴴ v), and λ is a
//! pole of the transfer function iff R ≠ 0. For each unstable pole λ̄ of Ḡ: if G^i has a
//! pole λ^i with |λ^i − λ̄| ≤ 1e-9·max(1, |λ̄|) the two coincide and Δa's residue there
//! is R^i − R̄, otherwise it is −R̄ (and λ^i is a further pole of Δa with residue R^i).
//! λ̄ counts as a pole of Δa when ‖residue‖ > 1e-6·‖R̄‖.

use super::additive::plant_at;
use super::{ClosedLoopPoles, LinearizationError, SignalScaling, UncertaintyError};
use crate::linalg::{c64, CMat};
use crate::model::{ParametricPlant, Stability, StateSpace};
use faer::Mat;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// Poles closer than this (relative) are one pole.
const COINCIDE: f64 = 1e-9;
/// A residue below this fraction of the nominal one is zero.
const RESIDUE_ZERO: f64 = 1e-6;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CheckStatus {
    Pass,
    Violated,
    NotChecked,
}

/// One assumption, checked.
#[derive(Debug, Clone, Serialize)]
pub struct AssumptionCheck {
    pub name: &'static str,
    pub status: CheckStatus,
    pub numbers: BTreeMap<String, f64>,
    /// itemized findings (e.g. samples whose pole count differs)
    pub details: Vec<String>,
    pub explanation: String,
}

/// What [`check_assumptions`] looks at; `None` parts are reported as NotChecked.
pub struct AssumptionInputs<'a> {
    pub plant: &'a ParametricPlant,
    pub scaling: &'a SignalScaling,
    /// sampled δ's with their unstable-pole counts (e.g. all samples of the additive bounds)
    pub samples: &'a [(Vec<f64>, usize)],
    pub nominal_unstable_poles: usize,
    /// nominal closed loop for a given controller
    pub closed_loop: Option<&'a ClosedLoopPoles>,
    pub linearization: Option<&'a LinearizationError>,
    /// largest acceptable relative linearization error (e.g. 0.1)
    pub linearization_limit: f64,
    /// whether to run the residue test for Δa (costs one SVD per unstable pole per sample)
    pub check_delta_a: bool,
}

/// Residues at the unstable poles of one model.
fn unstable_residues(sys: &StateSpace) -> Result<Vec<(c64, CMat)>, UncertaintyError> {
    let mut out = Vec::new();
    for p in sys.poles()? {
        if p.stability != Stability::Unstable {
            continue;
        }
        out.push((p.value(), residue(sys, p.value())?));
    }
    Ok(out)
}

fn residue(sys: &StateSpace, lambda: c64) -> Result<CMat, UncertaintyError> {
    let n = sys.n_states();
    let a = sys.a();
    let m = Mat::from_fn(n, n, |i, j| {
        c64::new(a[(i, j)], 0.0) - if i == j { lambda } else { c64::new(0.0, 0.0) }
    });
    let svd = m.svd().map_err(|_| {
        UncertaintyError::Model(crate::model::ModelError::Linalg(
            crate::linalg::LinalgError::NoConvergence {
                what: "SVD",
                rows: n,
                cols: n,
            },
        ))
    })?;
    let v: Vec<c64> = (0..n).map(|i| svd.V()[(i, n - 1)]).collect();
    let w: Vec<c64> = (0..n).map(|i| svd.U()[(i, n - 1)]).collect();
    let wv: c64 = (0..n).map(|i| w[i].conj() * v[i]).sum();
    let (b, c) = (sys.b(), sys.c());
    let cv: Vec<c64> = (0..sys.n_outputs())
        .map(|i| (0..n).map(|k| v[k] * c[(i, k)]).sum())
        .collect();
    let wb: Vec<c64> = (0..sys.n_inputs())
        .map(|j| (0..n).map(|k| w[k].conj() * b[(k, j)]).sum())
        .collect();
    Ok(Mat::from_fn(cv.len(), wb.len(), |i, j| cv[i] * wb[j] / wv))
}

fn frob(m: &CMat) -> f64 {
    let mut s = 0.0;
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            s += m[(i, j)].norm_sqr();
        }
    }
    s.sqrt()
}

/// Result of the residue test over the samples.
#[derive(Debug, Clone, Serialize)]
pub struct DeltaAStability {
    pub samples: usize,
    /// samples whose Δa has at least one unstable pole
    pub unstable: usize,
    /// samples whose Δa has every unstable pole of Ḡ among its poles
    pub with_all_nominal_unstable_poles: usize,
    /// min over samples and nominal unstable poles of ‖residue of Δa‖ / ‖R̄‖
    pub min_relative_residue: f64,
}

/// Decides for each δ whether Δa = G(δ) − Ḡ is unstable (see the module doc).
pub fn delta_a_stability(
    plant: &ParametricPlant,
    scaling: &SignalScaling,
    deltas: &[Vec<f64>],
) -> Result<DeltaAStability, UncertaintyError> {
    let nominal = scaling.apply(plant.nominal())?;
    let nom = unstable_residues(&nominal)?;
    let per: Vec<(bool, bool, f64)> = deltas
        .par_iter()
        .map(|d| {
            let sys = plant_at(plant, scaling, d)?;
            let own = unstable_residues(&sys)?;
            let mut all_nominal = true;
            let mut any = false;
            let mut min_rel = f64::INFINITY;
            let mut matched = vec![false; own.len()];
            for (lam, rbar) in &nom {
                let tol = COINCIDE * lam.norm().max(1.0);
                let near = own
                    .iter()
                    .enumerate()
                    .find(|(_, (l, _))| (l - lam).norm() <= tol)
                    .map(|(k, _)| k);
                let res = match near {
                    Some(k) => {
                        matched[k] = true;
                        let ri = &own[k].1;
                        Mat::from_fn(ri.nrows(), ri.ncols(), |i, j| ri[(i, j)] - rbar[(i, j)])
                    }
                    None => rbar.clone(),
                };
                let rel = frob(&res) / frob(rbar).max(f64::MIN_POSITIVE);
                min_rel = min_rel.min(rel);
                if rel > RESIDUE_ZERO {
                    any = true;
                } else {
                    all_nominal = false;
                }
            }
            let scale = nom.iter().map(|(_, r)| frob(r)).fold(0.0, f64::max);
            for (k, (_, r)) in own.iter().enumerate() {
                if !matched[k] && frob(r) > RESIDUE_ZERO * scale.max(f64::MIN_POSITIVE) {
                    any = true;
                }
            }
            Ok((any, all_nominal, min_rel))
        })
        .collect::<Result<Vec<_>, UncertaintyError>>()?;
    Ok(DeltaAStability {
        samples: deltas.len(),
        unstable: per.iter().filter(|p| p.0).count(),
        with_all_nominal_unstable_poles: per.iter().filter(|p| p.1).count(),
        min_relative_residue: per.iter().map(|p| p.2).fold(f64::INFINITY, f64::min),
    })
}

fn numbers(items: &[(&str, f64)]) -> BTreeMap<String, f64> {
    items.iter().map(|(k, v)| (k.to_string(), *v)).collect()
}

/// Nyquist requirement: every sampled G^i has as many unstable poles as Ḡ.
pub fn check_pole_count(nominal: usize, samples: &[(Vec<f64>, usize)]) -> AssumptionCheck {
    let differ: Vec<String> = samples
        .iter()
        .enumerate()
        .filter(|(_, s)| s.1 != nominal)
        .map(|(i, s)| format!("sample {i}: {} unstable poles at δ = {:?}", s.1, s.0))
        .collect();
    AssumptionCheck {
        name: "unstable_pole_count_invariant",
        status: if samples.is_empty() {
            CheckStatus::NotChecked
        } else if differ.is_empty() {
            CheckStatus::Pass
        } else {
            CheckStatus::Violated
        },
        numbers: numbers(&[
            ("nominal_unstable_poles", nominal as f64),
            ("samples", samples.len() as f64),
            ("differing_samples", differ.len() as f64),
        ]),
        details: differ,
        explanation: "The Nyquist theory needs the number of unstable poles of G to stay that \
                      of Ḡ over the uncertainty; checked by an eigenanalysis of every sampled \
                      G^i (as the seed does), which needs all G^i and covers only the samples."
            .into(),
    }
}

/// The stronger, often made assumption that Δa is stable (the seed finds it violated).
pub fn check_delta_a(d: Option<&DeltaAStability>) -> AssumptionCheck {
    match d {
        None => AssumptionCheck {
            name: "delta_a_stable",
            status: CheckStatus::NotChecked,
            numbers: BTreeMap::new(),
            details: vec![],
            explanation: "residue test not run".into(),
        },
        Some(d) => AssumptionCheck {
            name: "delta_a_stable",
            status: if d.unstable > 0 {
                CheckStatus::Violated
            } else {
                CheckStatus::Pass
            },
            numbers: numbers(&[
                ("samples", d.samples as f64),
                ("unstable", d.unstable as f64),
                (
                    "with_all_nominal_unstable_poles",
                    d.with_all_nominal_unstable_poles as f64,
                ),
                ("min_relative_residue", d.min_relative_residue),
            ]),
            details: vec![],
            explanation: "Δa = G^i − Ḡ is unstable when a right-half-plane pole of Ḡ or of G^i \
                          keeps a nonzero residue in the difference (residues from the null \
                          vectors of A − λI; coinciding poles have their residues subtracted). \
                          Violated means Δa is unstable, as the seed found; the Nyquist criteria \
                          then rest on the pole-count invariance instead."
                .into(),
        },
    }
}

/// Nominal closed-loop stability for a given controller.
pub fn check_closed_loop(cl: Option<&ClosedLoopPoles>) -> AssumptionCheck {
    match cl {
        None => AssumptionCheck {
            name: "nominal_closed_loop_stable",
            status: CheckStatus::NotChecked,
            numbers: BTreeMap::new(),
            details: vec![],
            explanation: "no controller given".into(),
        },
        Some(cl) => AssumptionCheck {
            name: "nominal_closed_loop_stable",
            status: if cl.stable {
                CheckStatus::Pass
            } else {
                CheckStatus::Violated
            },
            numbers: numbers(&[
                ("unstable_poles", cl.unstable as f64),
                ("marginal_poles", cl.marginal as f64),
                (
                    "max_real_part",
                    cl.poles
                        .iter()
                        .map(|p| p.re)
                        .fold(f64::NEG_INFINITY, f64::max),
                ),
            ]),
            details: cl
                .poles
                .iter()
                .filter(|p| p.stability != Stability::Stable)
                .map(|p| format!("{:+.6} {:+.6}j", p.re, p.im))
                .collect(),
            explanation: "The Nyquist criteria need a stable nominal closed loop; eigenvalues of \
                          the closed-loop A."
                .into(),
        },
    }
}

/// The first-order (small δ) assumption of the structured model.
pub fn check_linearization(lin: Option<&LinearizationError>, limit: f64) -> AssumptionCheck {
    match lin {
        None => AssumptionCheck {
            name: "lft_linearization_small",
            status: CheckStatus::NotChecked,
            numbers: BTreeMap::new(),
            details: vec![],
            explanation: "linearization error not computed".into(),
        },
        Some(l) => AssumptionCheck {
            name: "lft_linearization_small",
            status: if l.max_relative <= limit {
                CheckStatus::Pass
            } else {
                CheckStatus::Violated
            },
            numbers: numbers(&[
                ("linearization_error", l.max_relative),
                ("limit", limit),
                ("at_omega_rad_s", l.at_omega_rad_s),
                ("at_sample", l.at_sample as f64),
            ]),
            details: vec![],
            explanation: "The structured model keeps only first-order terms (seed Eq. (6), \
                          δ ≪ 1); max over samples and grid of σ̄(F_u(P,δ) − G(δ)) / σ̄(G(δ))."
                .into(),
        },
    }
}

/// Independence of the sources: an assumption of the model, not checkable from it.
pub fn independence_statement() -> AssumptionCheck {
    AssumptionCheck {
        name: "independent_parameters",
        status: CheckStatus::NotChecked,
        numbers: BTreeMap::new(),
        details: vec![],
        explanation: "The structured model treats each δ_i as an independent real scalar. The \
                      seed notes that the modal parameters (ω, ζ, mode shapes) all depend on the \
                      same mass and stiffness distributions and the stability derivatives on \
                      the same pressure distribution, so independence is assumed for small \
                      variations, not shown; no data here can check it."
            .into(),
    }
}

/// All checks, in a fixed order.
pub fn check_assumptions(
    inp: &AssumptionInputs<'_>,
) -> Result<Vec<AssumptionCheck>, UncertaintyError> {
    let delta_a = if inp.check_delta_a && !inp.samples.is_empty() {
        let deltas: Vec<Vec<f64>> = inp.samples.iter().map(|s| s.0.clone()).collect();
        Some(delta_a_stability(inp.plant, inp.scaling, &deltas)?)
    } else {
        None
    };
    Ok(vec![
        check_closed_loop(inp.closed_loop),
        check_pole_count(inp.nominal_unstable_poles, inp.samples),
        check_delta_a(delta_a.as_ref()),
        check_linearization(inp.linearization, inp.linearization_limit),
        independence_statement(),
    ])
}
