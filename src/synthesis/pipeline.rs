//! One design, start to end, and the seed's comparison of design models: the same method
//! (stabilization, then the D–K iteration) on the flexible model (Eq. (8) structure,
//! every parameter, on the LFT `[analysis] lft` names: by default the exact one, so that
//! the bound the K step lowers is the one the certificate states) and on the rigid model
//! (G_rigid, control powers only: the Δ_cs case), both certified on the FLEXIBLE
//! uncertain plant, beside the file's `[controller]`.

use crate::problem::design::{
    ElementKindSpec, ElementSpec, LoopKind, ParamSpec, StructureSpec, DEFAULT_START_DAMPING_RAD_S,
};
use crate::problem::{Controller, LftChoice, Problem};
use crate::synthesis::certify::exact_plant::{closed_loop_at, ExactLoop};
use crate::synthesis::certify::{certify, Certificate, CertifySettings};
use crate::synthesis::controller::structure::{PhysicalController, TunableStructure};
use crate::synthesis::dk::stabilize::{stabilize, Stabilization, StabilizeSettings};
use crate::synthesis::dk::{dk_iteration, DkIteration, DkResult, DkSettings, DkStatus};
use crate::synthesis::plant::design_model::{DesignModel, ModelKind};
use crate::synthesis::plant::generalized::PerformanceWeights;
use crate::synthesis::plant::step::{step_responses, StepResponses};
use crate::synthesis::requirement::robust_performance::certify_performance;
use crate::synthesis::SynthesisError;
use crate::uncertainty::{Factorization, SignalScaling};
use serde::Serialize;

/// Settings of a design (the D–K starts are the structure's: `StructureSpec::start_damping_rad_s`).
#[derive(Debug, Clone, Default)]
pub struct DesignSettings {
    /// the stabilization step; its `margin_rad_s` is what a structure must reach
    pub stabilize: StabilizeSettings,
    pub dk: DkSettings,
    pub certify: CertifySettings,
}

/// The blend gains of a structure placed in m×p matrices, physical units, with the law's
/// signs (u = −K1 y + K2 e): a gain element's gains, a PI's kp, a filter's gain (every
/// filter kind has unit DC gain), and a state-space element's D.
#[derive(Debug, Clone, Serialize)]
#[allow(non_snake_case)]
pub struct Gains {
    pub K1: Vec<Vec<f64>>,
    pub K2: Vec<Vec<f64>>,
}

/// What a D–K iteration minimizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// μ of the uncertainty channels
    RobustStability,
    /// μ with the performance channels and their full block Δ_p
    RobustPerformance,
}

/// One finished design.
#[derive(Debug, Clone, Serialize)]
pub struct Design {
    pub model: ModelKind,
    /// what the D–K iteration's peaks (`iterations`, `design_peak`) are μ of
    pub objective: Objective,
    pub structure: String,
    pub gains: Gains,
    /// every tuned parameter in physical units
    pub parameters: Vec<(String, f64)>,
    pub controller: PhysicalController,
    /// the nominal stabilization on the design model (absent for the file's `[controller]`)
    pub stabilization: Option<Stabilization>,
    /// the kept start's D–K log
    pub iterations: Vec<DkIteration>,
    pub dk_status: Option<DkStatus>,
    /// the design model's own peak on its design grid (the rigid design: on the rigid model)
    pub design_peak: Option<f64>,
    /// every D–K start of the structure, in the file's order (empty for the file's
    /// `[controller]`)
    pub starts: Vec<DkStart>,
    /// the exact flexible plant's nominal closed loop with this controller is stable
    pub nominally_stable_on_flexible: bool,
    /// that closed loop (poles of the physical plant with the reported realization)
    pub nominal_flexible: Option<ExactLoop>,
    /// certification on the flexible uncertain plant (absent when the nominal flexible
    /// loop is unstable: μ then certifies nothing)
    pub certificate: Option<Certificate>,
    /// step responses of the tracked outputs on the nominal flexible plant and on
    /// sampled exact plants inside the margin box (absent without tracked outputs)
    pub steps: Option<StepSet>,
}

/// One D–K start: the stabilized loop it began from and the design-grid peak it ended at.
/// Of several starts, the one with the lowest peak is kept.
#[derive(Debug, Clone, Serialize)]
pub struct DkStart {
    /// the stabilization's aim: spectral abscissa below −this (rad/s)
    pub start_damping_rad_s: f64,
    /// the spectral abscissa the stabilization reached (rad/s)
    pub abscissa: f64,
    /// the stabilization reached its margin (otherwise no D–K ran from it)
    pub stable: bool,
    pub design_peak: Option<f64>,
    pub iterations: usize,
    pub dk_status: Option<DkStatus>,
    /// this start's design is the one reported
    pub kept: bool,
}

impl Design {
    /// A design of `structure` at `x` (the stabilization's point, or where the D–K
    /// iteration ended), not yet certified.
    fn at(
        spec: &StructureSpec,
        kind: ModelKind,
        objective: Objective,
        structure: &TunableStructure,
        x: &[f64],
        stabilization: Stabilization,
        starts: Vec<DkStart>,
    ) -> Result<Self, SynthesisError> {
        Ok(Design {
            model: kind,
            objective,
            structure: spec.name.clone(),
            gains: gains(structure, x),
            parameters: structure.physical_parameters(x),
            controller: structure.physical(x)?,
            stabilization: Some(stabilization),
            iterations: Vec::new(),
            dk_status: None,
            design_peak: None,
            starts,
            nominally_stable_on_flexible: false,
            nominal_flexible: None,
            certificate: None,
            steps: None,
        })
    }
}

/// Step responses, nominal and sampled.
#[derive(Debug, Clone, Serialize)]
pub struct StepSet {
    pub nominal: StepResponses,
    /// (δ, responses) for each sampled exact plant
    pub sampled: Vec<(Vec<f64>, StepResponses)>,
}

/// Sampled exact plants shown in the step-response figure.
pub const STEP_SAMPLES: usize = 20;

/// Nominal and sampled step responses of the flexible plant with the structure at x,
/// 0–20 s; the samples are uniform in the box scaled by `box_scale`.
pub fn step_set(
    problem: &Problem,
    structure: &TunableStructure,
    x: &[f64],
    box_scale: f64,
    seed: u64,
) -> Result<Option<StepSet>, SynthesisError> {
    use rand::{Rng, SeedableRng};
    if structure.tracked.is_empty() {
        return Ok(None);
    }
    let scaling = SignalScaling::scaled(problem);
    let (t_end, points) = (20.0, 401);
    let Some(nominal) = step_responses(&problem.nominal_scaled()?, structure, x, t_end, points)?
    else {
        return Ok(None);
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut sampled = Vec::new();
    for _ in 0..STEP_SAMPLES {
        let delta: Vec<f64> = problem
            .plant
            .parameters()
            .iter()
            .map(|p| box_scale * p.range * (2.0 * rng.gen::<f64>() - 1.0))
            .collect();
        let g = scaling.apply(&problem.plant.at(&delta)?)?;
        if let Some(s) = step_responses(&g, structure, x, t_end, points)? {
            sampled.push((delta, s));
        }
    }
    Ok(Some(StepSet { nominal, sampled }))
}

fn gains(s: &TunableStructure, x: &[f64]) -> Gains {
    let (m, p) = (s.n_inputs, s.n_outputs);
    let mut k1 = vec![vec![0.0; p]; m];
    let mut k2 = vec![vec![0.0; p]; m];
    let mut off = 0;
    for e in &s.elements {
        let c = &e.coordinates;
        let phys = |i: usize| c[i].map.to_physical(x[off + i]);
        let target = match e.loop_kind {
            LoopKind::Feedback => &mut k1,
            LoopKind::Tracking => &mut k2,
        };
        match &e.kind {
            crate::synthesis::controller::elements::Kind::StateSpace(_) => {}
            _ => {
                for (j, &y) in e.inputs.iter().enumerate() {
                    target[e.outputs[0]][y] += phys(j);
                }
            }
        }
        off += e.n_coordinates();
    }
    Gains { K1: k1, K2: k2 }
}

/// Designs `spec` on the model `kind` and certifies it on the flexible plant.
pub fn design(
    problem: &Problem,
    spec: &StructureSpec,
    kind: ModelKind,
    settings: &DesignSettings,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Design, SynthesisError> {
    let structure = TunableStructure::from_spec(spec, &problem.inputs, &problem.outputs)?;
    let model = match kind {
        ModelKind::Flexible => DesignModel::flexible_with(problem, lft_of(problem))?,
        ModelKind::Rigid => {
            DesignModel::rigid(problem, problem.analysis.control_power_uncertainty)?
        }
    };
    let (model, objective) = match performance_weights(problem, &structure)? {
        Some(w) => (
            model.with_performance(w, &structure)?,
            Objective::RobustPerformance,
        ),
        None => (model, Objective::RobustStability),
    };
    let dampings: &[f64] = match spec.start_damping_rad_s.as_slice() {
        [] => &[DEFAULT_START_DAMPING_RAD_S],
        d => d,
    };
    let n_starts = dampings.len();
    let stage = |start: usize| match n_starts {
        1 => format!("{} on the {} model", spec.name, kind.as_str()),
        n => format!(
            "{} on the {} model, start {}/{n}",
            spec.name,
            kind.as_str(),
            start + 1
        ),
    };
    let mut starts: Vec<DkStart> = Vec::with_capacity(n_starts);
    let mut unstable_start: Option<Stabilization> = None;
    let mut best: Option<(usize, Stabilization, DkResult)> = None;
    for (i, &damping) in dampings.iter().enumerate() {
        progress(&format!("{}: stabilizing", stage(i)));
        let st = stabilize(
            &model.nominal,
            &structure,
            &structure.initial(),
            &StabilizeSettings {
                aim_rad_s: Some(damping),
                ..settings.stabilize.clone()
            },
        )?;
        let mut start = DkStart {
            start_damping_rad_s: damping,
            abscissa: st.abscissa,
            stable: st.stable,
            design_peak: None,
            iterations: 0,
            dk_status: None,
            kept: false,
        };
        if !st.stable {
            starts.push(start);
            unstable_start.get_or_insert(st);
            continue;
        }
        let r = dk_iteration(&model, &structure, &st.x, &settings.dk, |it| {
            progress(&format!(
                "{}: D–K {} peak {:.4} at {:.3} rad/s",
                stage(i),
                it.k,
                it.mu_peak,
                it.omega_peak
            ))
        })?;
        start.design_peak = Some(r.mu_peak);
        start.iterations = r.iterations.len();
        start.dk_status = Some(r.status);
        starts.push(start);
        if best.as_ref().is_none_or(|(_, _, b)| r.mu_peak < b.mu_peak) {
            best = Some((i, st, r));
        }
    }
    let Some((kept, st, r)) = best else {
        let st = unstable_start.expect("at least one start");
        let x = st.x.clone();
        return Design::at(spec, kind, objective, &structure, &x, st, starts);
    };
    starts[kept].kept = true;
    let mut out = Design::at(spec, kind, objective, &structure, &r.x, st, starts)?;
    out.iterations = r.iterations.clone();
    out.dk_status = Some(r.status);
    out.design_peak = Some(r.mu_peak);
    progress(&format!(
        "{} on the {} model: certifying",
        spec.name,
        kind.as_str()
    ));
    let (nominal, cert) = evaluate_on_flexible(problem, &structure, &r.x, &settings.certify)?;
    out.nominally_stable_on_flexible = nominal.stable;
    out.nominal_flexible = Some(nominal);
    let box_scale = cert
        .as_ref()
        .and_then(|c| c.stability_margin)
        .unwrap_or(1.0)
        .min(1.0);
    out.certificate = cert;
    if out.nominally_stable_on_flexible {
        out.steps = step_set(
            problem,
            &structure,
            &r.x,
            box_scale,
            settings.certify.exact.seed,
        )?;
    }
    Ok(out)
}

/// The nominal flexible loop and, where it is stable, the certificate.
pub fn evaluate_on_flexible(
    problem: &Problem,
    structure: &TunableStructure,
    x: &[f64],
    settings: &CertifySettings,
) -> Result<(ExactLoop, Option<Certificate>), SynthesisError> {
    let scaling = SignalScaling::scaled(problem);
    let zero = vec![0.0; problem.plant.parameters().len()];
    let nominal = closed_loop_at(&problem.plant, &scaling, structure, x, &zero)?;
    if !nominal.stable {
        return Ok((nominal, None));
    }
    let flexible = DesignModel::flexible_with(problem, lft_of(problem))?;
    let mut cert = certify(problem, &flexible, structure, x, settings)?;
    if let Some(w) = performance_weights(problem, structure)? {
        let with = flexible.with_performance(w, structure)?;
        cert.performance = Some(certify_performance(problem, &with, structure, x, settings)?);
    }
    Ok((nominal, Some(cert)))
}

/// The LFT the file asks for (`[analysis] lft`, default exact): the exact LFT's bounds
/// hold for the parametric plant itself, the first-order one's for its linearization.
fn lft_of(problem: &Problem) -> Factorization {
    match problem.analysis.lft {
        LftChoice::Exact => Factorization::Exact,
        LftChoice::FirstOrder => Factorization::Joint,
    }
}

/// The weights of the file's `[design.performance]` for `structure`: None without the
/// section, or when the structure tracks no output (no reference r for Δ_p to drive).
pub fn performance_weights(
    problem: &Problem,
    structure: &TunableStructure,
) -> Result<Option<PerformanceWeights>, SynthesisError> {
    match problem.design.as_ref().and_then(|d| d.performance.as_ref()) {
        Some(spec) if !structure.tracked.is_empty() => {
            Ok(Some(PerformanceWeights::new(spec, structure)?))
        }
        _ => Ok(None),
    }
}

/// The file's `[controller]` certified on the flexible plant like a design, for the
/// comparison.
pub fn baseline(
    problem: &Problem,
    c: &Controller,
    settings: &CertifySettings,
) -> Result<Design, SynthesisError> {
    let spec = baseline_structure(problem, c);
    let st = TunableStructure::from_spec(&spec, &problem.inputs, &problem.outputs)?;
    let x = st.initial();
    let (nominal, certificate) = evaluate_on_flexible(problem, &st, &x, settings)?;
    Ok(Design {
        model: ModelKind::Flexible,
        objective: Objective::RobustStability,
        structure: "[controller]".into(),
        gains: Gains {
            K1: crate::linalg::to_rows(c.K1.as_ref()),
            K2: crate::linalg::to_rows(c.K2.as_ref()),
        },
        parameters: Vec::new(),
        controller: st.physical(&x)?,
        stabilization: None,
        iterations: Vec::new(),
        dk_status: None,
        design_peak: None,
        starts: Vec::new(),
        nominally_stable_on_flexible: nominal.stable,
        nominal_flexible: Some(nominal),
        certificate,
        steps: None,
    })
}

/// The file's `[controller]` as a fixed structure (u = −(K1 + K2) y), for the comparison.
pub fn baseline_structure(problem: &Problem, c: &Controller) -> StructureSpec {
    let k = c.feedback();
    let p = problem.outputs.len();
    StructureSpec {
        name: "baseline".into(),
        description: c.description.clone(),
        start_damping_rad_s: Vec::new(),
        elements: (0..problem.inputs.len())
            .map(|i| ElementSpec {
                name: format!("row{}", i + 1),
                loop_kind: LoopKind::Feedback,
                inputs: (0..p).collect(),
                outputs: vec![i],
                kind: ElementKindSpec::Gain {
                    gain: (0..p)
                        .map(|j| ParamSpec {
                            fixed: true,
                            ..ParamSpec::free(k[(i, j)])
                        })
                        .collect(),
                },
                line: 0,
            })
            .collect(),
        line: 0,
    }
}
