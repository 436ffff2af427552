//! The unstructured additive uncertainty set of the seed (section "Unstructured Form of
//! Uncertainty"): for random parameter values p^i, uniform in their box, the exact plant
//! G^i = G(δ^i) gives Δa = G^i − Ḡ, the set Δa* = {Δa^i}, and its bound
//!
//!   σ̄(Δa*)(ω) ≡ sup_{p^i} σ̄(G^i(jω) − Ḡ(jω))                     (seed Eq. (5))
//!
//! estimated on a frequency grid (seed Fig. 5: 200 samples of p = {p1, p2}, and the same
//! bound for each source of uncertainty alone). Each source is sampled separately: all
//! parameters together (the total), each parameter alone (others at nominal), and each
//! group (p1, p2) alone. A sampled sup underestimates the true sup over the box; the
//! optional refinement maximizes σ̄ locally over the box at the peak frequencies (projected
//! pattern search started from the best samples), adds the maximizers as samples and
//! reports how much that raised the bound.
//!
//! Samples are drawn sequentially from a seeded ChaCha8 stream per source, and plants are
//! evaluated in parallel; the sup is an exact max, so results do not depend on the number
//! of threads. Each sample costs one Hessenberg reduction, then O(n²) per frequency; σ̄ of
//! the p×m difference comes from the eigenvalues of its min(p,m)×min(p,m) Gram matrix.

use super::small::{sigma_max_gram, sub, sub_into};
use super::{SignalScaling, UncertaintyError, UncertaintyWarning};
use crate::linalg::CMat;
use crate::model::{FrequencyResponder, ParametricPlant, ResolventWork, StateSpace};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Called with the number of samples just finished, from any thread.
pub type Progress<'a> = &'a (dyn Fn(u64) + Sync);
use serde::Serialize;

/// Settings of [`additive_bounds`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AdditiveSettings {
    /// random samples per source (default 200, as the seed)
    pub samples: usize,
    /// seed of the sample streams (default 0)
    pub seed: u64,
    /// also bound each parameter alone (default true)
    pub per_parameter: bool,
    /// also bound each group (p1, p2, ...) alone (default true)
    pub per_group: bool,
    /// local maximization of the total bound at its peaks (default None: sampling only)
    pub refine: Option<RefineSettings>,
}

impl Default for AdditiveSettings {
    fn default() -> Self {
        Self {
            samples: 200,
            seed: 0,
            per_parameter: true,
            per_group: true,
            refine: None,
        }
    }
}

/// Settings of the local maximization of σ̄(G(δ)(jω) − Ḡ(jω)) over the parameter box.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RefineSettings {
    /// number of peak frequencies (local maxima of the sampled bound, largest first; default 3)
    pub peak_frequencies: usize,
    /// starts per peak frequency: the best samples there (default 3)
    pub starts: usize,
    /// first pattern step, as a fraction of each parameter's range (default 0.25)
    pub initial_step: f64,
    /// the search stops when every step is below this fraction of the range (default 1e-3)
    pub min_step: f64,
    /// objective evaluations per start at most (default 2000)
    pub max_evaluations: usize,
}

impl Default for RefineSettings {
    fn default() -> Self {
        Self {
            peak_frequencies: 3,
            starts: 3,
            initial_step: 0.25,
            min_step: 1e-3,
            max_evaluations: 2000,
        }
    }
}

/// Which parameters a source varies.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SourceKind {
    /// all parameters together (the seed's total, p = {p1, p2})
    Total,
    /// one group (the seed's p1 or p2)
    Group,
    /// one parameter, the others at nominal
    Parameter,
}

/// One parameter sample with what a caller needs to check assumptions on it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sample {
    /// δ, one value per parameter (0 for parameters this source does not vary)
    pub delta: Vec<f64>,
    /// number of poles of G(δ) with Re λ > 0
    pub unstable_poles: usize,
    /// max over the grid of σ̄(G(δ) − Ḡ)
    pub peak_sigma: f64,
    /// where that max is
    pub peak_omega_rad_s: f64,
    /// true for a maximizer added by the refinement, false for a random sample
    pub refined: bool,
}

/// The bound σ̄(Δa*)(ω) of one source.
#[derive(Debug, Clone, Serialize)]
pub struct SourceBound {
    /// "total", a group name or a parameter name
    pub name: String,
    pub kind: SourceKind,
    /// indices of the varied parameters
    pub parameters: Vec<usize>,
    /// sup over samples of σ̄(G^i(jω) − Ḡ(jω)), one per grid frequency
    pub sigma: Vec<f64>,
    /// index into `samples` of the sample attaining `sigma[k]`
    pub argmax: Vec<usize>,
    pub samples: Vec<Sample>,
}

impl SourceBound {
    /// Grid index and value of the largest bound.
    pub fn peak(&self, omega_rad_s: &[f64]) -> (f64, f64) {
        let k = argmax(&self.sigma);
        (omega_rad_s[k], self.sigma[k])
    }
}

/// What the refinement found at one peak frequency.
#[derive(Debug, Clone, Serialize)]
pub struct Refinement {
    pub omega_rad_s: f64,
    /// the sampled bound there
    pub sampled: f64,
    /// the best local maximum found there
    pub refined: f64,
    /// 20·log10(refined / sampled) ≥ 0
    pub raise_db: f64,
    pub delta: Vec<f64>,
    pub evaluations: usize,
}

/// The refinement's effect on the total bound.
#[derive(Debug, Clone, Serialize)]
pub struct RefinementReport {
    pub points: Vec<Refinement>,
    /// the total bound before refinement (sampling only)
    pub sigma_sampled: Vec<f64>,
    /// max over the grid of 20·log10(refined bound / sampled bound)
    pub max_raise_db: f64,
}

/// Additive uncertainty bounds of all sources on one grid.
#[derive(Debug, Clone, Serialize)]
pub struct AdditiveBounds {
    pub omega_rad_s: Vec<f64>,
    pub scaling: SignalScaling,
    /// σ̄(Ḡ(jω)) for comparison (the seed plots it beside the bound)
    pub sigma_nominal: Vec<f64>,
    pub nominal_unstable_poles: usize,
    pub total: SourceBound,
    /// one per parameter, in parameter order (empty unless `per_parameter`)
    pub per_parameter: Vec<SourceBound>,
    /// one per group, in order of first appearance (empty unless `per_group`)
    pub per_group: Vec<SourceBound>,
    pub refinement: Option<RefinementReport>,
    pub warnings: Vec<UncertaintyWarning>,
}

impl AdditiveBounds {
    /// Frequency of the largest total bound.
    pub fn peak_omega_rad_s(&self) -> f64 {
        self.total.peak(&self.omega_rad_s).0
    }
    /// All sources, total first.
    pub fn sources(&self) -> impl Iterator<Item = &SourceBound> {
        std::iter::once(&self.total)
            .chain(self.per_parameter.iter())
            .chain(self.per_group.iter())
    }
    /// Every sample of every source, for assumption checks.
    pub fn all_samples(&self) -> impl Iterator<Item = &Sample> {
        self.sources().flat_map(|s| s.samples.iter())
    }
}

pub(crate) fn argmax(v: &[f64]) -> usize {
    let mut k = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[k] {
            k = i;
        }
    }
    k
}

/// The plant at δ in the requested signals.
pub(crate) fn plant_at(
    plant: &ParametricPlant,
    scaling: &SignalScaling,
    delta: &[f64],
) -> Result<StateSpace, UncertaintyError> {
    if delta.len() != plant.parameters().len() {
        return Err(UncertaintyError::DeltaLength {
            given: delta.len(),
            expected: plant.parameters().len(),
        });
    }
    Ok(scaling.apply(&plant.at(delta)?)?)
}

/// Frequency response of a model on a grid (one Hessenberg reduction).
pub(crate) fn response(sys: &StateSpace, omega: &[f64]) -> Result<Vec<CMat>, UncertaintyError> {
    let r = FrequencyResponder::new(sys)?;
    let mut work = ResolventWork::default();
    omega
        .iter()
        .map(|&w| {
            let mut g = CMat::new();
            r.eval_into(w, &mut work, &mut g)?;
            Ok(g)
        })
        .collect()
}

/// One sample's σ̄(G(δ) − reference) per grid frequency, for each reference, and its
/// unstable-pole count.
pub(crate) struct SampleSweep {
    pub sigma: Vec<Vec<f64>>,
    pub unstable_poles: usize,
}

pub(crate) fn sweep_samples(
    plant: &ParametricPlant,
    scaling: &SignalScaling,
    deltas: &[Vec<f64>],
    omega: &[f64],
    references: &[&[CMat]],
    progress: Progress<'_>,
) -> Result<Vec<SampleSweep>, UncertaintyError> {
    deltas
        .par_iter()
        .map(|d| {
            progress(1);
            crate::interrupt::checkpoint().map_err(crate::mu::MuError::from)?;
            let sys = plant_at(plant, scaling, d)?;
            let unstable_poles = sys.unstable_pole_count()?;
            let r = FrequencyResponder::new(&sys)?;
            let mut sigma = vec![Vec::with_capacity(omega.len()); references.len()];
            let (mut work, mut g, mut diff) = (ResolventWork::default(), CMat::new(), CMat::new());
            for (k, &w) in omega.iter().enumerate() {
                r.eval_into(w, &mut work, &mut g)?;
                for (s, reference) in sigma.iter_mut().zip(references) {
                    sub_into(&g, &reference[k], &mut diff);
                    s.push(sigma_max_gram(&diff));
                }
            }
            Ok(SampleSweep {
                sigma,
                unstable_poles,
            })
        })
        .collect()
}

/// sup over samples per frequency, with the attaining sample (first one on ties).
pub(crate) fn sup_over(per_sample: &[&[f64]], n_omega: usize) -> (Vec<f64>, Vec<usize>) {
    let mut sup = vec![f64::NEG_INFINITY; n_omega];
    let mut arg = vec![0; n_omega];
    for (i, s) in per_sample.iter().enumerate() {
        for k in 0..n_omega {
            if s[k] > sup[k] {
                sup[k] = s[k];
                arg[k] = i;
            }
        }
    }
    (sup, arg)
}

fn draw(rng: &mut ChaCha8Rng, plant: &ParametricPlant, which: &[usize]) -> Vec<f64> {
    let mut d = vec![0.0; plant.parameters().len()];
    for &i in which {
        let r = plant.parameters()[i].range;
        d[i] = rng.gen_range(-r..=r);
    }
    d
}

/// The δ's of one source: `settings.samples` draws from ChaCha8(seed) on `stream`.
fn source_deltas(
    plant: &ParametricPlant,
    which: &[usize],
    settings: &AdditiveSettings,
    stream: u64,
) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    rng.set_stream(stream);
    (0..settings.samples)
        .map(|_| draw(&mut rng, plant, which))
        .collect()
}

/// The δ's of the total source (all parameters together) exactly as [`additive_bounds`]
/// draws them, without the sweep: the sampled set Δa* of the closed-loop criteria.
pub fn total_sample_deltas(plant: &ParametricPlant, settings: &AdditiveSettings) -> Vec<Vec<f64>> {
    let all: Vec<usize> = (0..plant.parameters().len()).collect();
    source_deltas(plant, &all, settings, 0)
}

struct Source {
    name: String,
    kind: SourceKind,
    parameters: Vec<usize>,
}

/// The groups in order of first appearance, each with its parameter indices.
pub fn groups(plant: &ParametricPlant) -> Vec<(String, Vec<usize>)> {
    let mut out: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, p) in plant.parameters().iter().enumerate() {
        match out.iter_mut().find(|(g, _)| *g == p.group) {
            Some((_, v)) => v.push(i),
            None => out.push((p.group.clone(), vec![i])),
        }
    }
    out
}

/// Parameters on which no entry of A, B, C, D depends.
pub fn parameters_without_effect(
    plant: &ParametricPlant,
) -> Result<Vec<UncertaintyWarning>, UncertaintyError> {
    Ok(plant
        .jacobians()?
        .iter()
        .filter(|j| j.is_zero())
        .map(|j| UncertaintyWarning::ParameterWithoutEffect {
            parameter: plant.parameters()[j.parameter].name.clone(),
        })
        .collect())
}

/// The seed's Eq. (5) bound for all sources on `omega_rad_s`, in `scaling`'s signals.
pub fn additive_bounds(
    plant: &ParametricPlant,
    scaling: &SignalScaling,
    omega_rad_s: &[f64],
    settings: &AdditiveSettings,
) -> Result<AdditiveBounds, UncertaintyError> {
    additive_bounds_with_progress(plant, scaling, omega_rad_s, settings, &|_| {})
}

/// Number of sample sweeps [`additive_bounds`] runs with these settings (for a progress bar).
pub fn additive_sample_count(plant: &ParametricPlant, settings: &AdditiveSettings) -> u64 {
    let mut sources = 1;
    if settings.per_parameter {
        sources += plant.parameters().len();
    }
    if settings.per_group {
        sources += groups(plant).len();
    }
    (sources * settings.samples) as u64
}

/// [`additive_bounds`], calling `progress(n)` as n more samples are done (from any thread).
pub fn additive_bounds_with_progress(
    plant: &ParametricPlant,
    scaling: &SignalScaling,
    omega_rad_s: &[f64],
    settings: &AdditiveSettings,
    progress: Progress<'_>,
) -> Result<AdditiveBounds, UncertaintyError> {
    if settings.samples == 0 {
        return Err(UncertaintyError::ZeroSamples);
    }
    if omega_rad_s.is_empty() {
        return Err(UncertaintyError::EmptyGrid);
    }
    let nominal = scaling.apply(plant.nominal())?;
    let g_nom = response(&nominal, omega_rad_s)?;
    let sigma_nominal: Vec<f64> = g_nom.iter().map(sigma_max_gram).collect();
    let nominal_unstable_poles = nominal.unstable_pole_count()?;
    let np = plant.parameters().len();

    let mut sources = vec![Source {
        name: "total".into(),
        kind: SourceKind::Total,
        parameters: (0..np).collect(),
    }];
    if settings.per_parameter {
        for (i, p) in plant.parameters().iter().enumerate() {
            sources.push(Source {
                name: p.name.clone(),
                kind: SourceKind::Parameter,
                parameters: vec![i],
            });
        }
    }
    if settings.per_group {
        for (g, idx) in groups(plant) {
            sources.push(Source {
                name: g,
                kind: SourceKind::Group,
                parameters: idx,
            });
        }
    }

    let mut bounds = Vec::with_capacity(sources.len());
    let mut total_sigma_matrix = Vec::new();
    for (stream, src) in sources.into_iter().enumerate() {
        let deltas = source_deltas(plant, &src.parameters, settings, stream as u64);
        let sweeps = sweep_samples(plant, scaling, &deltas, omega_rad_s, &[&g_nom], progress)?;
        let rows: Vec<&[f64]> = sweeps.iter().map(|s| s.sigma[0].as_slice()).collect();
        let (sigma, arg) = sup_over(&rows, omega_rad_s.len());
        let samples = deltas
            .into_iter()
            .zip(&sweeps)
            .map(|(delta, s)| {
                let k = argmax(&s.sigma[0]);
                Sample {
                    delta,
                    unstable_poles: s.unstable_poles,
                    peak_sigma: s.sigma[0][k],
                    peak_omega_rad_s: omega_rad_s[k],
                    refined: false,
                }
            })
            .collect();
        if src.kind == SourceKind::Total {
            total_sigma_matrix = sweeps.into_iter().map(|mut s| s.sigma.remove(0)).collect();
        }
        bounds.push(SourceBound {
            name: src.name,
            kind: src.kind,
            parameters: src.parameters,
            sigma,
            argmax: arg,
            samples,
        });
    }

    let mut total = bounds.remove(0);
    let (per_parameter, per_group): (Vec<_>, Vec<_>) = bounds
        .into_iter()
        .partition(|b| b.kind == SourceKind::Parameter);

    let refinement = match &settings.refine {
        None => None,
        Some(rs) => Some(refine(
            plant,
            scaling,
            omega_rad_s,
            &g_nom,
            &mut total,
            &total_sigma_matrix,
            rs,
        )?),
    };

    let mut warnings = parameters_without_effect(plant)?;
    let all: Vec<&Sample> = std::iter::once(&total)
        .chain(&per_parameter)
        .chain(&per_group)
        .flat_map(|s| s.samples.iter())
        .collect();
    let differing = all
        .iter()
        .filter(|s| s.unstable_poles != nominal_unstable_poles)
        .count();
    if differing > 0 {
        warnings.push(UncertaintyWarning::UnstablePoleCountChanges {
            nominal: nominal_unstable_poles,
            differing_samples: differing,
            samples: all.len(),
        });
    }

    Ok(AdditiveBounds {
        omega_rad_s: omega_rad_s.to_vec(),
        scaling: scaling.clone(),
        sigma_nominal,
        nominal_unstable_poles,
        total,
        per_parameter,
        per_group,
        refinement,
        warnings,
    })
}

/// Grid indices of the local maxima of `v`, largest first.
fn local_maxima(v: &[f64]) -> Vec<usize> {
    let n = v.len();
    let mut idx: Vec<usize> = (0..n)
        .filter(|&k| (k == 0 || v[k] >= v[k - 1]) && (k + 1 == n || v[k] > v[k + 1]))
        .collect();
    idx.sort_by(|&a, &b| v[b].total_cmp(&v[a]).then(a.cmp(&b)));
    idx
}

/// σ̄(G(δ)(jω) − Ḡ(jω)) at one frequency.
fn objective(
    plant: &ParametricPlant,
    scaling: &SignalScaling,
    delta: &[f64],
    omega: f64,
    g_nom: &CMat,
) -> Result<f64, UncertaintyError> {
    let sys = plant_at(plant, scaling, delta)?;
    let g = FrequencyResponder::new(&sys)?.eval(omega)?;
    Ok(sigma_max_gram(&sub(&g, g_nom)))
}

/// Projected coordinate pattern search for a local max of σ̄ over the box at one ω.
fn pattern_search(
    plant: &ParametricPlant,
    scaling: &SignalScaling,
    start: &[f64],
    omega: f64,
    g_nom: &CMat,
    rs: &RefineSettings,
) -> Result<(Vec<f64>, f64, usize), UncertaintyError> {
    let ranges: Vec<f64> = plant.parameters().iter().map(|p| p.range).collect();
    let mut x = start.to_vec();
    let mut fx = objective(plant, scaling, &x, omega, g_nom)?;
    let mut evals = 1;
    let mut step: Vec<f64> = ranges.iter().map(|r| r * rs.initial_step).collect();
    while evals < rs.max_evaluations && step.iter().zip(&ranges).any(|(s, r)| *s > rs.min_step * r)
    {
        let mut improved = false;
        'coords: for i in 0..x.len() {
            if ranges[i] == 0.0 {
                continue;
            }
            for sign in [1.0, -1.0] {
                let yi = (x[i] + sign * step[i]).clamp(-ranges[i], ranges[i]);
                if yi == x[i] {
                    continue;
                }
                let mut y = x.clone();
                y[i] = yi;
                let fy = objective(plant, scaling, &y, omega, g_nom)?;
                evals += 1;
                if fy > fx {
                    x = y;
                    fx = fy;
                    improved = true;
                    continue 'coords;
                }
                if evals >= rs.max_evaluations {
                    break 'coords;
                }
            }
        }
        if !improved {
            for s in step.iter_mut() {
                *s *= 0.5;
            }
        }
    }
    Ok((x, fx, evals))
}

fn refine(
    plant: &ParametricPlant,
    scaling: &SignalScaling,
    omega: &[f64],
    g_nom: &[CMat],
    total: &mut SourceBound,
    sigma_matrix: &[Vec<f64>],
    rs: &RefineSettings,
) -> Result<RefinementReport, UncertaintyError> {
    let sigma_sampled = total.sigma.clone();
    let peaks: Vec<usize> = local_maxima(&total.sigma)
        .into_iter()
        .take(rs.peak_frequencies)
        .collect();
    // (peak grid index, start sample) pairs, searched in parallel, collected in order
    let mut jobs = Vec::new();
    for &k in &peaks {
        let mut order: Vec<usize> = (0..sigma_matrix.len()).collect();
        order.sort_by(|&a, &b| {
            sigma_matrix[b][k]
                .total_cmp(&sigma_matrix[a][k])
                .then(a.cmp(&b))
        });
        for &i in order.iter().take(rs.starts) {
            jobs.push((k, i));
        }
    }
    let found = jobs
        .par_iter()
        .map(|&(k, i)| {
            pattern_search(
                plant,
                scaling,
                &total.samples[i].delta,
                omega[k],
                &g_nom[k],
                rs,
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut points = Vec::new();
    let mut new_deltas = Vec::new();
    for &k in &peaks {
        let mut best: Option<(Vec<f64>, f64)> = None;
        let mut evaluations = 0;
        for ((kk, _), (x, fx, ev)) in jobs.iter().zip(&found) {
            if *kk != k {
                continue;
            }
            evaluations += ev;
            if best.as_ref().is_none_or(|(_, b)| fx > b) {
                best = Some((x.clone(), *fx));
            }
        }
        let (delta, refined) = best.unwrap_or_else(|| (vec![0.0; plant.parameters().len()], 0.0));
        let sampled = sigma_sampled[k];
        let refined = refined.max(sampled);
        points.push(Refinement {
            omega_rad_s: omega[k],
            sampled,
            refined,
            raise_db: crate::units::to_db(refined) - crate::units::to_db(sampled),
            delta: delta.clone(),
            evaluations,
        });
        new_deltas.push(delta);
    }
    // the maximizers join the sample set and may raise the bound elsewhere too
    let sweeps = sweep_samples(plant, scaling, &new_deltas, omega, &[g_nom], &|_| {})?;
    for (delta, s) in new_deltas.into_iter().zip(sweeps) {
        let idx = total.samples.len();
        let k = argmax(&s.sigma[0]);
        for (j, &v) in s.sigma[0].iter().enumerate() {
            if v > total.sigma[j] {
                total.sigma[j] = v;
                total.argmax[j] = idx;
            }
        }
        total.samples.push(Sample {
            delta,
            unstable_poles: s.unstable_poles,
            peak_sigma: s.sigma[0][k],
            peak_omega_rad_s: omega[k],
            refined: true,
        });
    }
    let max_raise_db = total
        .sigma
        .iter()
        .zip(&sigma_sampled)
        .map(|(a, b)| crate::units::to_db(*a) - crate::units::to_db(*b))
        .fold(0.0, f64::max);
    Ok(RefinementReport {
        points,
        sigma_sampled,
        max_raise_db,
    })
}
