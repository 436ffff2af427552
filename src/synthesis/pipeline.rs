//! The design run, start to end, and the seed's comparison of design models: the same
//! method (stabilization, then the D–K iteration) on the flexible model (every parameter,
//! on the LFT `[analysis] lft` names: by default the exact one, so that the bound the K
//! step lowers is the one the certificate states) and on the rigid model (G_rigid,
//! control powers only: the Δ_cs case), both certified on the FLEXIBLE uncertain plant,
//! beside the file's `[controller]`.
//!
//! - [`DesignSettings::from_problem`]: the settings the problem file asks for;
//! - [`Pipeline::new`]: what every design of the run shares, built once: the scaled
//!   signals and the flexible model's LFT (the analysis's, where it has one);
//! - [`Pipeline::design`], in steps: the structure's requirements and the design model
//!   with their channels ([`Requirements`]), the D–K starts, and the kept start judged on
//!   the flexible plant (its nominal exact loop, the certificate of every requirement,
//!   the step responses inside the certified box);
//! - [`Pipeline::baseline`]: the file's `[controller]` judged the same way;
//! - [`Pipeline::run`]: every structure asked, on both models, beside the baseline.

use crate::model::StateSpace;
use crate::problem::design::{
    ElementKindSpec, ElementSpec, LoopKind, ParamSpec, StructureSpec, DEFAULT_START_DAMPING_RAD_S,
};
use crate::problem::{CertifyOn, Controller, LftChoice, Problem};
use crate::synthesis::certify::certificate::Failure;
use crate::synthesis::certify::exact_plant::{
    uniform_in_box, ExactClosedLoop, ExactLoop, STREAM_SAMPLES,
};
use crate::synthesis::certify::{certify, Certificate, CertifySettings};
use crate::synthesis::controller::structure::{PhysicalController, TunableStructure};
use crate::synthesis::dk::stabilize::{stabilize, Stabilization, StabilizeSettings};
use crate::synthesis::dk::{dk_iteration, DkIteration, DkResult, DkSettings, DkStatus};
use crate::synthesis::plant::design_model::{DesignModel, ModelKind};
use crate::synthesis::plant::step::{step_responses, StepResponses};
use crate::synthesis::requirement::{Certification, Objective, Requirements};
use crate::synthesis::tuning::{tunable, tune, ExactSearch, Plants, Tuning, TuningSettings};
use crate::synthesis::SynthesisError;
use crate::uncertainty::{Analysis, Factorization, LftModel, SignalScaling};
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;

/// Settings of a design (the D–K starts are the structure's: `StructureSpec::start_damping_rad_s`).
#[derive(Debug, Clone, Default)]
pub struct DesignSettings {
    /// the stabilization step; its `margin_rad_s` is what a structure must reach
    pub stabilize: StabilizeSettings,
    pub dk: DkSettings,
    pub certify: CertifySettings,
    /// the tuning to `[[design.requirements]]` after the D–K iteration
    pub tuning: TuningSettings,
}

impl DesignSettings {
    /// The settings the problem file asks for: `[design.settings]` (the stabilization
    /// margin, the random starts), the frequency range of `[analysis]` for the design and
    /// certification grids, the certification grid `dense_factor` times the design grid,
    /// and `seed` (the command line's, or the file's) for every random stream. Validated.
    pub fn from_problem(problem: &Problem, seed: u64) -> Result<Self, SynthesisError> {
        let spec = problem.design.as_ref().ok_or(SynthesisError::NoDesign)?;
        let a = &problem.analysis;
        let mut ds = DesignSettings::default();
        ds.stabilize.margin_rad_s = spec.settings.stabilization_margin_rad_s;
        ds.stabilize.random_starts = spec.settings.random_starts;
        ds.stabilize.seed = seed;
        ds.dk.omega_min_rad_s = a.omega_min_rad_s;
        ds.dk.omega_max_rad_s = a.omega_max_rad_s;
        ds.certify.omega_min_rad_s = a.omega_min_rad_s;
        ds.certify.omega_max_rad_s = a.omega_max_rad_s;
        // a grid certificate is as good as its grid: ten times the design grid; the axis
        // certificate covers every frequency and only starts from a sweep's scalings, so
        // the design grid's density is enough (and the dense sweep's cost is saved)
        ds.certify.points = match a.certify {
            CertifyOn::Grid => ds.dk.grid_points * ds.dk.dense_factor,
            CertifyOn::Axis => ds.dk.grid_points,
        };
        ds.certify.exact.seed = seed;
        ds.certify.over = a.certify;
        ds.validate()?;
        Ok(ds)
    }

    /// Every setting in its valid range: the stabilization, the D–K iteration and the
    /// certification ([`CertifySettings::validate`]).
    pub fn validate(&self) -> Result<(), SynthesisError> {
        self.stabilize.validate()?;
        self.dk.validate()?;
        self.certify.validate()
    }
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
    /// the tuning to the stated requirements from the D–K design (absent when the
    /// structure has none the tuner holds: the design is the D–K iteration's)
    pub tuning: Option<Tuning>,
    /// the wall-clock seconds of each stage
    pub stage_time_s: StageTimes,
}

/// Wall-clock seconds of the stages of one design: the stabilization with the D–K starts,
/// the tuning to the requirements, and the judgement on the flexible plant (the
/// certificate with every requirement's check, and the step responses). 0 for a stage
/// that did not run.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct StageTimes {
    pub dk: f64,
    pub tuning: f64,
    pub judge: f64,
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
            tuning: None,
            stage_time_s: StageTimes::default(),
        })
    }
}

impl Design {
    /// The rule of the design step itself that this design broke: its structure could not
    /// stabilize the design model (no D–K iteration ran, nothing was certified). The
    /// requirements' rules are the certificate's ([`Certificate::verdict`]).
    pub fn stabilization_failure(&self) -> Option<Failure> {
        let st = self.stabilization.as_ref().filter(|st| !st.stable)?;
        Some(Failure {
            requirement: "stabilization",
            finding: format!("cannot stabilize the {} model", self.model.as_str()),
            consequence: format!(
                "best nominal spectral abscissa {:.4} rad/s after {} starts (needed < −{})",
                st.abscissa,
                st.starts.len(),
                st.margin_rad_s
            ),
        })
    }

    /// The D–K iteration's start peak, when no later iteration went below it.
    pub fn dk_stalled_at(&self) -> Option<f64> {
        let first = self.iterations.first()?.mu_peak;
        (self.iterations.len() > 1 && self.iterations.iter().skip(1).all(|i| i.mu_peak >= first))
            .then_some(first)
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

/// The step responses' horizon (s): the slowest tracked mode of the Mach 8 designs
/// settles within it.
pub const STEP_HORIZON_S: f64 = 20.0;

/// Samples of each step response over the horizon (every 0.05 s).
pub const STEP_POINTS: usize = 401;

/// One run's designs and what they share, built once: the scaled signals and the flexible
/// uncertain plant on the LFT `[analysis] lft` names, on which every design, the rigid
/// one too, is certified.
pub struct Pipeline<'a> {
    pub problem: &'a Problem,
    pub settings: DesignSettings,
    /// S_out⁻¹ G S_in's scales ([`SignalScaling::scaled`]): the design models, the
    /// controller realizations and the exact plants are all in these signals
    pub scaling: SignalScaling,
    /// the flexible model without any requirement's channels
    pub flexible: DesignModel,
}

impl<'a> Pipeline<'a> {
    /// The run of `problem` with `settings` (validated). The flexible model's LFT is the
    /// analysis's when one is given in the same signals (`analyze` without `--unscaled`),
    /// else built here.
    pub fn new(
        problem: &'a Problem,
        settings: DesignSettings,
        analysis: Option<&Analysis>,
    ) -> Result<Self, SynthesisError> {
        settings.validate()?;
        let scaling = SignalScaling::scaled(problem);
        let lft = match analysis.filter(|a| a.scaling == scaling) {
            Some(a) => analysis_lft(problem, a),
            None => None,
        };
        let lft = match lft {
            Some(lft) => lft,
            None => Arc::new(LftModel::build(&problem.plant, &scaling, lft_of(problem))?),
        };
        let flexible = DesignModel::flexible_on(problem, lft)?;
        Ok(Self {
            problem,
            settings,
            scaling,
            flexible,
        })
    }

    /// Designs `spec` on the model `kind` and certifies it on the flexible plant: the
    /// structure's requirements, the design model with their channels, the D–K starts,
    /// and the kept start judged on the flexible plant.
    pub fn design(
        &self,
        spec: &StructureSpec,
        kind: ModelKind,
        progress: &(dyn Fn(&str) + Sync),
    ) -> Result<Design, SynthesisError> {
        let problem = self.problem;
        let structure = TunableStructure::from_spec(spec, &problem.inputs, &problem.outputs)?;
        let requirements = Requirements::stated(problem, &structure)?;
        let model = requirements.design_model(self.model(kind)?, &structure)?;
        let objective = requirements.objective();
        let t0 = Instant::now();
        let starts = self.dk_starts(spec, kind, &model, &structure, progress)?;
        let dk = t0.elapsed().as_secs_f64();
        let Some((kept, st, r)) = starts.best else {
            let st = starts.first_unstable.expect("at least one start");
            let x = st.x.clone();
            let mut out = Design::at(spec, kind, objective, &structure, &x, st, starts.log)?;
            out.stage_time_s.dk = dk;
            return Ok(out);
        };
        let mut log = starts.log;
        log[kept].kept = true;
        let t1 = Instant::now();
        let tuning = self.tune(kind, &model, &structure, &requirements, &r.x, &|m| {
            progress(&format!(
                "{} on the {} model: {m}",
                spec.name,
                kind.as_str()
            ))
        })?;
        let tuned = t1.elapsed().as_secs_f64();
        let x = tuning.as_ref().map_or(r.x.clone(), |t| t.x.clone());
        let mut out = Design::at(spec, kind, objective, &structure, &x, st, log)?;
        out.iterations = r.iterations;
        out.dk_status = Some(r.status);
        out.design_peak = Some(r.mu_peak);
        out.tuning = tuning;
        progress(&format!(
            "{} on the {} model: certifying",
            spec.name,
            kind.as_str()
        ));
        let t2 = Instant::now();
        let mut out = self.judge(out, &structure, &x, &requirements)?;
        out.stage_time_s = StageTimes {
            dk,
            tuning: if out.tuning.is_some() { tuned } else { 0.0 },
            judge: t2.elapsed().as_secs_f64(),
        };
        Ok(out)
    }

    /// The D–K design `x0` tuned to the structure's requirements ([`tune`]): on the
    /// flexible model with the worst-plant set searched on the exact plant, on the rigid
    /// model on its nominal plant alone (the rigid model has no exact plant family). None
    /// unless `[design] tune_to_requirements`, or when no stated requirement has figures
    /// the tuner holds.
    fn tune(
        &self,
        kind: ModelKind,
        model: &DesignModel,
        structure: &TunableStructure,
        requirements: &Requirements,
        x0: &[f64],
        progress: &(dyn Fn(&str) + Sync),
    ) -> Result<Option<Tuning>, SynthesisError> {
        let problem = self.problem;
        if !problem
            .design
            .as_ref()
            .is_some_and(|d| d.settings.tune_to_requirements)
        {
            return Ok(None);
        }
        let c = &self.settings.certify;
        let omega = [c.omega_min_rad_s, c.omega_max_rad_s];
        let nominal = match kind {
            ModelKind::Flexible => self.scaling.apply(problem.plant.nominal())?,
            ModelKind::Rigid => model.nominal.clone(),
        };
        let held = tunable(requirements, structure, x0, &nominal, problem, omega)?;
        if held.is_empty() {
            return Ok(None);
        }
        let mut settings = c.clone();
        settings.exact.samples = self.settings.tuning.search_samples;
        let plants = Plants {
            nominal,
            exact: (kind == ModelKind::Flexible).then_some(ExactSearch {
                problem,
                model: &self.flexible,
                scaling: &self.scaling,
                settings,
            }),
        };
        Ok(Some(tune(
            problem,
            &held,
            model,
            structure,
            &self.settings.dk,
            &plants,
            x0,
            omega,
            &self.settings.tuning,
            progress,
        )?))
    }

    /// The base design model of `kind`: the run's flexible model, or the rigid one.
    fn model(&self, kind: ModelKind) -> Result<DesignModel, SynthesisError> {
        match kind {
            ModelKind::Flexible => Ok(self.flexible.clone()),
            ModelKind::Rigid => DesignModel::rigid(
                self.problem,
                self.problem.analysis.control_power_uncertainty,
            ),
        }
    }

    /// Every D–K start of the structure: stabilized toward its damping, then iterated
    /// where the stabilization reached its margin; the lowest design-grid peak is kept
    /// (the first of equal ones).
    fn dk_starts(
        &self,
        spec: &StructureSpec,
        kind: ModelKind,
        model: &DesignModel,
        structure: &TunableStructure,
        progress: &(dyn Fn(&str) + Sync),
    ) -> Result<Starts, SynthesisError> {
        let dampings: &[f64] = match spec.start_damping_rad_s.as_slice() {
            [] => &[DEFAULT_START_DAMPING_RAD_S],
            d => d,
        };
        let mut starts = Starts {
            log: Vec::with_capacity(dampings.len()),
            first_unstable: None,
            best: None,
        };
        for (i, &damping) in dampings.iter().enumerate() {
            let stage = stage(spec, kind, i, dampings.len());
            progress(&format!("{stage}: stabilizing"));
            let st = stabilize(
                &model.nominal,
                structure,
                &structure.initial(),
                &StabilizeSettings {
                    aim_rad_s: Some(damping),
                    ..self.settings.stabilize.clone()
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
                starts.log.push(start);
                starts.first_unstable.get_or_insert(st);
                continue;
            }
            let r = dk_iteration(model, structure, &st.x, &self.settings.dk, |it| {
                progress(&format!(
                    "{stage}: D–K {} peak {:.4} at {:.3} rad/s",
                    it.k, it.mu_peak, it.omega_peak
                ))
            })?;
            start.design_peak = Some(r.mu_peak);
            start.iterations = r.iterations.len();
            start.dk_status = Some(r.status);
            starts.log.push(start);
            if starts
                .best
                .as_ref()
                .is_none_or(|(_, _, b)| r.mu_peak < b.mu_peak)
            {
                starts.best = Some((i, st, r));
            }
        }
        Ok(starts)
    }

    /// A design judged on the flexible plant: its nominal exact loop, its certificate
    /// where that loop is stable, and the step responses inside the certified box.
    fn judge(
        &self,
        mut out: Design,
        structure: &TunableStructure,
        x: &[f64],
        requirements: &Requirements,
    ) -> Result<Design, SynthesisError> {
        let (nominal, cert) = self.evaluate_on_flexible(structure, x, requirements)?;
        out.nominally_stable_on_flexible = nominal.stable;
        out.nominal_flexible = Some(nominal);
        let box_scale = cert
            .as_ref()
            .and_then(|c| c.stability_margin)
            .unwrap_or(1.0)
            .min(1.0);
        out.certificate = cert;
        if out.nominally_stable_on_flexible {
            out.steps = self.step_set(structure, x, box_scale)?;
        }
        Ok(out)
    }

    /// The nominal flexible loop and, where it is stable, the certificate of every
    /// requirement.
    pub fn evaluate_on_flexible(
        &self,
        structure: &TunableStructure,
        x: &[f64],
        requirements: &Requirements,
    ) -> Result<(ExactLoop, Option<Certificate>), SynthesisError> {
        let exact = ExactClosedLoop::new(&self.problem.plant, &self.scaling, structure, x)?;
        let nominal = exact.at(&vec![0.0; self.problem.plant.parameters().len()])?;
        if !nominal.stable {
            return Ok((nominal, None));
        }
        let on = Certification::new(
            self.problem,
            &self.flexible,
            structure,
            x,
            &self.settings.certify,
            &exact,
            &nominal,
        );
        let cert = certify(&on, requirements)?;
        Ok((nominal, Some(cert)))
    }

    /// Nominal and sampled step responses of the flexible plant with the structure at x,
    /// over [`STEP_HORIZON_S`]; the [`STEP_SAMPLES`] samples are uniform in the box scaled
    /// by `box_scale`, from the start of the certificate's sample stream.
    pub fn step_set(
        &self,
        structure: &TunableStructure,
        x: &[f64],
        box_scale: f64,
    ) -> Result<Option<StepSet>, SynthesisError> {
        if structure.tracked.is_empty() {
            return Ok(None);
        }
        let plant = &self.problem.plant;
        let responses =
            |g: &StateSpace| step_responses(g, structure, x, STEP_HORIZON_S, STEP_POINTS);
        let Some(nominal) = responses(&self.scaling.apply(plant.nominal())?)? else {
            return Ok(None);
        };
        let ranges: Vec<f64> = plant.parameters().iter().map(|p| p.range).collect();
        let seed = self.settings.certify.exact.seed;
        let mut sampled = Vec::new();
        for delta in uniform_in_box(&ranges, box_scale, STEP_SAMPLES, seed, STREAM_SAMPLES) {
            if let Some(s) = responses(&self.scaling.apply(&plant.at(&delta)?)?)? {
                sampled.push((delta, s));
            }
        }
        Ok(Some(StepSet { nominal, sampled }))
    }

    /// The file's `[controller]` certified on the flexible plant like a design, for the
    /// comparison.
    pub fn baseline(&self, c: &Controller) -> Result<Design, SynthesisError> {
        let problem = self.problem;
        let spec = baseline_structure(problem, c);
        let st = TunableStructure::from_spec(&spec, &problem.inputs, &problem.outputs)?;
        let x = st.initial();
        let requirements = Requirements::stated(problem, &st)?;
        let t0 = Instant::now();
        let (nominal, certificate) = self.evaluate_on_flexible(&st, &x, &requirements)?;
        Ok(Design {
            model: ModelKind::Flexible,
            objective: requirements.objective(),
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
            tuning: None,
            stage_time_s: StageTimes {
                judge: t0.elapsed().as_secs_f64(),
                ..StageTimes::default()
            },
        })
    }
}

/// The designs of one structure.
#[derive(Debug, Clone)]
pub struct StructureDesigns {
    pub name: String,
    pub flexible: Design,
    pub rigid: Design,
}

impl Pipeline<'_> {
    /// Every structure of `specs` designed on both models, in order, and the file's
    /// `[controller]` certified beside them. `progress` is told each stage, `done` is
    /// called after each design and the baseline.
    pub fn run(
        &self,
        specs: &[&StructureSpec],
        progress: &(dyn Fn(&str) + Sync),
        done: &(dyn Fn() + Sync),
    ) -> Result<(Vec<StructureDesigns>, Option<Design>), SynthesisError> {
        // the designs on the two models and the baseline's certification share nothing
        // and each has stretches that keep one core only: run them side by side (the
        // results do not depend on it)
        let one = |s: &StructureSpec, kind| {
            let d = self.design(s, kind, progress);
            done();
            d
        };
        let (designs, baseline) = rayon::join(
            || {
                specs
                    .iter()
                    .map(|s| {
                        let (flexible, rigid) = rayon::join(
                            || one(s, ModelKind::Flexible),
                            || one(s, ModelKind::Rigid),
                        );
                        Ok(StructureDesigns {
                            name: s.name.clone(),
                            flexible: flexible?,
                            rigid: rigid?,
                        })
                    })
                    .collect::<Result<Vec<_>, SynthesisError>>()
            },
            || {
                self.problem.controller.as_ref().map(|c| {
                    progress("[controller]: certifying");
                    let b = self.baseline(c);
                    done();
                    b
                })
            },
        );
        let baseline = baseline.transpose()?;
        Ok((designs?, baseline))
    }
}

/// The D–K starts of one structure: their log, the first that could not be stabilized,
/// and the best iterated one (its index, stabilization and D–K result).
struct Starts {
    log: Vec<DkStart>,
    first_unstable: Option<Stabilization>,
    best: Option<(usize, Stabilization, DkResult)>,
}

/// The progress label of start `start` of `n`.
fn stage(spec: &StructureSpec, kind: ModelKind, start: usize, n: usize) -> String {
    match n {
        1 => format!("{} on the {} model", spec.name, kind.as_str()),
        n => format!(
            "{} on the {} model, start {}/{n}",
            spec.name,
            kind.as_str(),
            start + 1
        ),
    }
}

/// The LFT the file asks for (`[analysis] lft`, default exact): the exact LFT's bounds
/// hold for the parametric plant itself, the first-order one's for its linearization.
fn lft_of(problem: &Problem) -> Factorization {
    match problem.analysis.lft {
        LftChoice::Exact => Factorization::Exact,
        LftChoice::FirstOrder => Factorization::Joint,
    }
}

/// The analysis's LFT of the kind [`lft_of`] names, when it built one.
fn analysis_lft(problem: &Problem, analysis: &Analysis) -> Option<Arc<LftModel>> {
    let lft = match lft_of(problem) {
        Factorization::Exact => &analysis.lft_exact.as_ref()?.0,
        _ => &analysis.lft_joint,
    };
    Some(Arc::new(lft.clone()))
}

/// Designs `spec` on the model `kind` in a run of its own (its LFT built here); several
/// designs of one problem share a [`Pipeline`].
pub fn design(
    problem: &Problem,
    spec: &StructureSpec,
    kind: ModelKind,
    settings: &DesignSettings,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Design, SynthesisError> {
    Pipeline::new(problem, settings.clone(), None)?.design(spec, kind, progress)
}

/// The nominal flexible loop of the structure at x and, where it is stable, its
/// certificate, in a run of its own.
pub fn evaluate_on_flexible(
    problem: &Problem,
    structure: &TunableStructure,
    x: &[f64],
    settings: &CertifySettings,
) -> Result<(ExactLoop, Option<Certificate>), SynthesisError> {
    let settings = DesignSettings {
        certify: settings.clone(),
        ..DesignSettings::default()
    };
    let requirements = Requirements::stated(problem, structure)?;
    Pipeline::new(problem, settings, None)?.evaluate_on_flexible(structure, x, &requirements)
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
