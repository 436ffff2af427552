//! `disk_margin` requirements: the balanced disk margin (skew 0, MATLAB's `diskmargin`) of
//! the loops at the plant inputs (or at the measured outputs the controller reads).
//!
//! Loop at a time: with every other loop closed, the loop broken at point i has
//! sensitivity S_ii = 1/(1 + L_i) ([`Loops::sensitivity`]), and its disk margin is
//!
//!   α_i = 2 / max_ω |S_ii(jω) − T_ii(jω)| = 2 / max_ω |2 S_ii(jω) − 1|,
//!
//! the largest α such that every gain and phase f = (1 + α/2 · e)/(1 − α/2 · e), |e| ≤ 1,
//! inserted in that loop keeps it stable: gain margin (2 + α)/(2 − α) (∞ for α ≥ 2) and
//! phase margin 2·atan(α/2), together (6 dB ↔ ±36.9°, 3 dB ↔ ±19.4°). Closed forms: L = k
//! gives α = 2(1 + k)/|1 − k|; L = k/s an infinite gain margin and 90° of phase.
//!
//! `loops = "all"`: every loop at that point at once, α = 1/max_ω μ(S(jω) − I/2) with a
//! complex scalar per loop; μ is bounded above (optimal diagonal scaling,
//! [`upper_complex`]), so the α reported is a lower bound of the multiloop margin.
//!
//! Over the box the worst-case disk margin is certified by μ
//! ([`crate::synthesis::plant::disk_channel`], MATLAB's `wcdiskmargin`): the disk's complex
//! scalar beside the parameters' real blocks, sup over the whole frequency axis of μ ≤ m
//! at the required size α_req (the axis cover of [`crate::mu::axis`]), proves α_req/m
//! when m < 1 ([`certified_disk`]). It is computed where the sampled exact plants meet the
//! target (it can never exceed their worst), and the verdict then reads it; a certificate
//! above a sampled plant's margin is reported as a broken rule.
//!
//! The figure is the gain margin in dB of the worst loop (each loop's in its note); its
//! normalized value is α_required / α. Frequencies: [`GRID_POINTS`] log-spaced over the
//! analysis range and ω = 0, the peak of each loop refined by golden-section search
//! between the neighbours of the grid's highest point. An unstable loop has α = 0.

use crate::linalg::CMat;
use crate::mu::dscale::upper_complex;
use crate::mu::structure::{Block, BlockStructure};
use crate::mu::MuSettings;
use crate::model::{log_grid, FrequencyResponder};
use crate::mu::axis::{axis_certificate, AxisCertificate, AxisSettings, AxisSystem};
use crate::mu::{refine_peaks, LOCAL_PEAK_SHARE, MAX_LOCAL_PEAKS};
use crate::problem::requirements::{LoopPoint, Over, RequirementKind, RequirementSpec};
use crate::problem::Problem;
use crate::synthesis::certify::certificate::{Certified, Failure};
use crate::synthesis::controller::structure::TunableStructure;
use crate::synthesis::plant::q::sweep_q;
use crate::synthesis::requirement::check::{
    check, CertifiedBound, Curves, Figure, Figures, LoopCover, TargetCheck,
};
use crate::synthesis::requirement::contract::{Certification, Requirement, Tuned, TuningPoint};
use crate::synthesis::requirement::response::{Loops, Sensitivity};
use crate::synthesis::requirement::step::{certified, stated_of};
use crate::synthesis::SynthesisError;

/// The name of this requirement kind.
pub const NAME: &str = "disk_margin";

/// Log-spaced frequencies of the peak search (ω = 0 besides).
pub const GRID_POINTS: usize = 80;
/// Golden-section steps refining each peak.
const REFINE_STEPS: usize = 20;
/// Gain margins are drawn up to this (dB).
const DRAWN_MAX_DB: f64 = 40.0;

/// Disk size α of a gain margin g (ratio, > 1): α = 2(g − 1)/(g + 1).
pub fn alpha_of_gain_margin_db(db: f64) -> f64 {
    let g = 10f64.powf(db / 20.0);
    2.0 * (g - 1.0) / (g + 1.0)
}

/// The gain margin (dB) of a disk of size α: 20 log10((2 + α)/(2 − α)), ∞ for α ≥ 2.
pub fn gain_margin_db(alpha: f64) -> f64 {
    if alpha >= 2.0 {
        f64::INFINITY
    } else {
        20.0 * ((2.0 + alpha) / (2.0 - alpha)).log10()
    }
}

/// The phase margin (degrees) of a disk of size α: 2 atan(α/2).
pub fn phase_margin_deg(alpha: f64) -> f64 {
    2.0 * (alpha / 2.0).atan().to_degrees()
}

/// The frequencies of the peak search.
pub fn grid(omega_min: f64, omega_max: f64) -> Vec<f64> {
    let (a, b) = (omega_min.ln(), omega_max.ln());
    std::iter::once(0.0)
        .chain((0..GRID_POINTS).map(|k| (a + (b - a) * k as f64 / (GRID_POINTS - 1) as f64).exp()))
        .collect()
}

/// max over ω of `f(ω)`, whose values on `grid` are `v`: the grid's highest point,
/// refined by golden section in ln ω between its neighbours (ω = 0 is not refined), with
/// the frequency where it is reached.
fn peak(
    grid: &[f64],
    v: &[f64],
    f: &dyn Fn(f64) -> Result<f64, SynthesisError>,
) -> Result<(f64, f64), SynthesisError> {
    let (k, &best) = v
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .expect("a grid");
    if grid[k] == 0.0 || !best.is_finite() {
        return Ok((best, grid[k]));
    }
    let lo = grid[k - 1].max(grid[1] * 0.5).ln();
    let hi = grid.get(k + 1).copied().unwrap_or(grid[k] * 1.1).ln();
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (lo, hi);
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    let (mut fc, mut fd) = (f(c.exp())?, f(d.exp())?);
    for _ in 0..REFINE_STEPS {
        if fc > fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c.exp())?;
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d.exp())?;
        }
    }
    Ok([(best, grid[k]), (fc, c.exp()), (fd, d.exp())]
        .into_iter()
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .expect("three candidates"))
}

/// |2 S_ii − 1| of loop i.
fn loop_peak_value(s: &CMat, i: usize) -> f64 {
    (s[(i, i)] * 2.0 - faer::c64::new(1.0, 0.0)).norm()
}

/// μ upper bound of S − I/2 with one complex scalar per loop.
fn all_loops_value(s: &CMat) -> Result<f64, SynthesisError> {
    let k = s.nrows();
    let m = CMat::from_fn(k, k, |i, j| {
        s[(i, j)] - if i == j { faer::c64::new(0.5, 0.0) } else { faer::c64::new(0.0, 0.0) }
    });
    let st = BlockStructure::new(vec![Block::ComplexScalar { repeat: 1 }; k])?;
    Ok(upper_complex(m.as_ref(), &st, &MuSettings::default(), None)?.bound)
}

/// The disk sizes α of each loop (or, with `all_loops`, the one multiloop α), 0 where the
/// loop is unstable.
pub fn disk_sizes(s: &Sensitivity, grid: &[f64], all_loops: bool) -> Result<Vec<f64>, SynthesisError> {
    if !s.stable {
        return Ok(vec![0.0; if all_loops { 1 } else { s.loops.len() }]);
    }
    let on_grid: Vec<CMat> = grid.iter().map(|&w| s.at(w)).collect();
    if all_loops {
        let v = on_grid
            .iter()
            .map(all_loops_value)
            .collect::<Result<Vec<_>, _>>()?;
        let p = peak(grid, &v, &|w| all_loops_value(&s.at(w)))?.0;
        return Ok(vec![if p > 0.0 { 1.0 / p } else { f64::INFINITY }]);
    }
    (0..s.loops.len())
        .map(|i| {
            let v: Vec<f64> = on_grid.iter().map(|m| loop_peak_value(m, i)).collect();
            let p = peak(grid, &v, &|w| Ok(loop_peak_value(&s.at(w), i)))?.0;
            Ok(if p > 0.0 { 2.0 / p } else { f64::INFINITY })
        })
        .collect()
}

/// The figures of disk sizes `alpha` (one per loop named in `loops`) against
/// `required_db`: the worst loop's gain margin first, then every loop's.
pub fn margin_figures(alpha: &[f64], loops: &[String], required_db: f64, stable: bool) -> Figures {
    let need = alpha_of_gain_margin_db(required_db);
    alpha
        .iter()
        .zip(loops)
        .map(|(&a, name)| {
            let f = Figure::at_least("gain_margin_db", gain_margin_db(a), required_db)
                .normalized_as(if a > 0.0 { need / a } else { f64::INFINITY });
            if stable {
                f.with_note(format!(
                    "{name}: α = {a:.4}, ±{:.1}° with it",
                    phase_margin_deg(a)
                ))
            } else {
                f.with_note(format!("{name}: unstable closed loop"))
            }
        })
        .collect()
}

/// The disk-margin requirements of the file.
pub struct DiskMargins {
    specs: Vec<(usize, RequirementSpec)>,
}

/// Stated for every structure.
pub fn stated(
    problem: &Problem,
    _structure: &TunableStructure,
) -> Result<Option<Box<dyn Requirement>>, SynthesisError> {
    let specs: Vec<(usize, RequirementSpec)> = stated_of(problem)
        .into_iter()
        .filter(|(_, s)| matches!(s.kind, RequirementKind::DiskMargin { .. }))
        .map(|(i, s)| (i, s.clone()))
        .collect();
    Ok((!specs.is_empty()).then(|| Box::new(DiskMargins { specs }) as Box<dyn Requirement>))
}

/// The tuner holds a loop's disk at every local peak of |2 S_ii − 1| on the grid that is
/// at least this fraction of the largest, each refined.
const TUNED_FRACTION: f64 = 0.5;

/// The frequencies of the local maxima of `f` on `grid` (values `v`) at least
/// [`TUNED_FRACTION`] of the largest, each refined by [`peak`] between its neighbours:
/// one figure per resonance. A grid point beside a sharp peak is no figure of its own:
/// its gradient mostly says where the peak moves, and beside the peak's own it can make
/// the minimax see a stationary point that is none.
fn local_peaks(
    grid: &[f64],
    v: &[f64],
    f: &dyn Fn(f64) -> Result<f64, SynthesisError>,
) -> Result<Vec<f64>, SynthesisError> {
    let top = v.iter().copied().fold(0.0, f64::max);
    let mut out = Vec::new();
    for k in 0..v.len() {
        let left = k == 0 || v[k] >= v[k - 1];
        let right = k + 1 == v.len() || v[k] >= v[k + 1];
        if !(left && right && v[k] >= TUNED_FRACTION * top) {
            continue;
        }
        out.push(if k == 0 || grid[k] == 0.0 {
            grid[k]
        } else {
            let hi = (k + 1).min(v.len() - 1);
            peak(&grid[k - 1..=hi], &v[k - 1..=hi], f)?.1
        });
    }
    Ok(out)
}

impl Requirement for DiskMargins {
    fn name(&self) -> &'static str {
        NAME
    }

    /// Loop at a time: α_req/α_i = α_req·|2 S_ii(jω) − 1|/2 at the frequencies near each
    /// loop's peak, with ∂ = α_req·Re(conj(2 S_ii − 1) ∂S_ii)/|2 S_ii − 1|. The multiloop
    /// margin (`loops = "all"`) is not tuned, only checked.
    fn tuned(&self, at: &TuningPoint<'_>) -> Result<Vec<Tuned>, SynthesisError> {
        let n = at.loops.structure.n_coordinates();
        let w = grid(at.omega_rad_s[0], at.omega_rad_s[1]);
        let mut out = Vec::new();
        for (index, spec) in &self.specs {
            let RequirementKind::DiskMargin {
                at: point,
                all_loops,
                gain_margin_db: db,
            } = spec.kind
            else {
                unreachable!("filtered by kind")
            };
            if all_loops {
                continue;
            }
            let need = alpha_of_gain_margin_db(db);
            for g in at.plants_for(spec.over) {
                let Some((s, d)) = at.loops.sensitivity_sensitive(g, point)?.filter(|s| s.0.stable)
                else {
                    out.push(Tuned::missing(spec, *index, n));
                    continue;
                };
                let on_grid: Vec<CMat> = w.iter().map(|&x| s.at(x)).collect();
                for i in 0..s.loops.len() {
                    let v: Vec<f64> = on_grid.iter().map(|m| loop_peak_value(m, i)).collect();
                    let at_w = local_peaks(&w, &v, &|x| Ok(loop_peak_value(&s.at(x), i)))?;
                    for x in at_w {
                        let (sii, ds) = s.diagonal_derivatives(x, i, &d);
                        let z = sii * 2.0 - faer::c64::new(1.0, 0.0);
                        let a = z.norm();
                        let grad = ds
                            .iter()
                            .map(|dsi| if a > 0.0 { need * (z.conj() * dsi).re / a } else { 0.0 })
                            .collect();
                        out.push(Tuned {
                            index: *index,
                            hard: spec.hard,
                            value: need * a / 2.0,
                            gradient: grad,
                        });
                    }
                }
            }
        }
        Ok(out)
    }

    fn certify(&self, on: &Certification<'_>) -> Result<Certified, SynthesisError> {
        let loops = Loops::new(on.structure, on.x)?;
        let w = grid(on.settings.omega_min_rad_s, on.settings.omega_max_rad_s);
        let mut targets = Vec::new();
        for (index, spec) in &self.specs {
            let RequirementKind::DiskMargin {
                at,
                all_loops,
                gain_margin_db: db,
            } = spec.kind
            else {
                unreachable!("filtered by kind")
            };
            let sens = |delta: &[f64]| loops.sensitivity(&on.exact.plant_at(delta)?, at);
            let figures = |delta: &[f64]| -> Result<Figures, SynthesisError> {
                Ok(match sens(delta)? {
                    None => vec![Figure::at_least("gain_margin_db", 0.0, db)
                        .normalized_as(f64::INFINITY)
                        .with_note("ill-posed closed loop")],
                    Some(s) => {
                        let a = disk_sizes(&s, &w, all_loops)?;
                        let names = if all_loops {
                            vec![format!("all {} loops at the {}", s.loops.len(), at.as_str())]
                        } else {
                            s.loops.clone()
                        };
                        let mut f = margin_figures(&a, &names, db, s.stable);
                        // the worst loop first: the requirement's figure
                        f.sort_by(|a, b| b.normalized.total_cmp(&a.normalized));
                        f
                    }
                })
            };
            let mut out = check(spec, *index, on, &figures)?;
            out.curves = curves(&sens, on, &out, at, all_loops)?;
            // a certificate is never above the worst sample: where the samples already
            // miss, it cannot change the verdict, and is not computed
            if spec.over == Over::Box && out.met {
                if let Some(c) = certified_bound(on, &loops, at, all_loops, db)? {
                    out.normalized = out.normalized.max(c.figure.normalized);
                    out.met = out.normalized <= 1.0;
                    out.certified = Some(c);
                }
            }
            targets.push(out);
        }
        let mut found = certified(NAME, targets);
        let contradictions: Vec<Failure> =
            found.targets.iter().filter_map(contradiction).collect();
        found.check.failures.extend(contradictions);
        Ok(found)
    }
}

/// Frequencies of the sweep whose scalings start the worst-case disk's axis cover (the
/// cover proves every frequency between them).
pub const CERTIFY_POINTS: usize = 50;

/// The μ-certified worst-case disk over the box of a loop (or of all loops at once): the
/// cover of the whole axis at the disk size tried.
#[derive(Debug, Clone)]
pub struct CertifiedDisk {
    /// the disk size μ was computed at
    pub alpha_tried: f64,
    /// the cover of [0, ∞] at that size, or why none was given
    pub cover: Result<AxisCertificate, String>,
}

impl CertifiedDisk {
    /// sup_ω μ ≤ this (∞ without a cover).
    pub fn mu_upper(&self) -> f64 {
        self.cover.as_ref().map_or(f64::INFINITY, |c| c.upper)
    }

    /// The largest disk proved on the box: α_tried/μ̄ where μ̄ < 1, else 0.
    pub fn alpha(&self) -> f64 {
        let m = self.mu_upper();
        if m < 1.0 {
            self.alpha_tried / m
        } else {
            0.0
        }
    }
}

/// The worst-case disk over the box of `signals`: μ of Q(s) with their disks at the
/// required size α_req ([`crate::synthesis::plant::disk_channel`]) bounded over the whole
/// axis by a cover started from a sweep of [`CERTIFY_POINTS`] frequencies and its refined
/// peaks, sup_ω μ ≤ m; m < 1 proves the disk α_req/m on the whole box (the box scaled by
/// 1/m contains it), m ≥ 1 proves no disk of the required size. None for a model
/// without an LFT state space.
pub fn certified_disk(
    on: &Certification<'_>,
    at: LoopPoint,
    signals: &[usize],
    required: f64,
) -> Result<Option<CertifiedDisk>, SynthesisError> {
    let Some((q, blocks)) = on
        .model
        .disk_state_space(on.structure, on.x, at, signals, required)?
    else {
        return Ok(None);
    };
    let fr = FrequencyResponder::new(&q)?;
    let q_of = |w: f64| fr.eval(w).unwrap_or_else(|_| CMat::zeros(q.n_outputs(), q.n_inputs()));
    let w: Vec<f64> = std::iter::once(0.0)
        .chain(log_grid(
            on.settings.omega_min_rad_s * 1e-2,
            on.settings.omega_max_rad_s,
            CERTIFY_POINTS,
        ))
        .collect();
    let on_grid: Vec<CMat> = w.iter().map(|&x| q_of(x)).collect();
    let mu = MuSettings {
        skip_lower: true,
        skip_complex: true,
        ..MuSettings::default()
    };
    let mut sweep = sweep_q(&w, &on_grid, &blocks, &mu, None)?;
    refine_peaks(&mut sweep, q_of, &blocks, &mu, LOCAL_PEAK_SHARE, MAX_LOCAL_PEAKS)?;
    Ok(Some(CertifiedDisk {
        alpha_tried: required,
        cover: AxisSystem::new(&q, &blocks)
            .and_then(|system| axis_certificate(&system, &sweep, &AxisSettings::default()))
            .map_err(|e| e.to_string()),
    }))
}

/// The certified row of a disk-margin requirement over the box: the worst loop's certified
/// gain margin, each loop's in the note.
fn certified_bound(
    on: &Certification<'_>,
    loops: &Loops<'_>,
    at: LoopPoint,
    all_loops: bool,
    db: f64,
) -> Result<Option<CertifiedBound>, SynthesisError> {
    let (signals, names) = loops.loop_signals(at);
    let need = alpha_of_gain_margin_db(db);
    let sets: Vec<(Vec<usize>, String)> = if all_loops {
        vec![(signals, format!("all {} loops at the {}", names.len(), at.as_str()))]
    } else {
        signals.into_iter().map(|s| vec![s]).zip(names).collect()
    };
    let mut found = Vec::new();
    for (set, name) in sets {
        let Some(c) = certified_disk(on, at, &set, need)? else {
            return Ok(None);
        };
        found.push((name, c));
    }
    let Some((worst_name, worst)) = found
        .iter()
        .min_by(|a, b| a.1.alpha().total_cmp(&b.1.alpha()))
    else {
        return Ok(None);
    };
    let notes: Vec<String> = found
        .iter()
        .map(|(name, c)| match &c.cover {
            Err(why) => format!("{name}: no cover of the axis ({why})"),
            Ok(_) if c.alpha() > 0.0 => format!(
                "{name}: α ≥ {:.4} (μ ≤ {:.4} at α = {:.4})",
                c.alpha(),
                c.mu_upper(),
                c.alpha_tried
            ),
            Ok(_) => format!(
                "{name}: the target's disk not proved (μ ≤ {:.4} at α = {:.4}, not below 1)",
                c.mu_upper(),
                c.alpha_tried
            ),
        })
        .collect();
    let a = worst.alpha();
    let figure = Figure::at_least("gain_margin_db", gain_margin_db(a), db)
        .normalized_as(if a > 0.0 { need / a } else { f64::INFINITY })
        .with_note(format!("worst {worst_name}; {}", notes.join("; ")));
    let covers = found
        .iter()
        .filter_map(|(name, c)| {
            c.cover.as_ref().ok().map(|cover| LoopCover {
                loops: name.clone(),
                alpha: c.alpha_tried,
                axis_certificate: cover.clone(),
            })
        })
        .collect();
    Ok(Some(CertifiedBound {
        figure,
        covers,
        by: "μ over the whole frequency axis with each disk's complex scalar beside the parameters' blocks, on the exact LFT".into(),
    }))
}

/// Relative slack of the certificate against a sampled exact plant (both are computed
/// to their own tolerances).
const CONTRADICTION_SLACK: f64 = 1e-6;

/// A certified worst-case disk larger than a sampled exact plant's: a defect of the
/// certificate (or a first-order LFT's linearization error), never hidden.
fn contradiction(t: &TargetCheck) -> Option<Failure> {
    let c = t.certified.as_ref()?;
    let w = t.worst();
    let sampled = w.figures.first()?;
    (c.figure.normalized.is_finite()
        && c.figure.normalized * (1.0 + CONTRADICTION_SLACK) < w.normalized)
        .then(|| Failure {
            requirement: NAME,
            finding: format!(
                "`{}`: the μ-certified worst-case gain margin {:.3} dB is above the {:.3} dB of the exact plant at δ = ({})",
                t.spec.name,
                c.figure.value,
                sampled.value,
                w.delta.iter().map(|d| format!("{d:.4}")).collect::<Vec<_>>().join(", ")
            ),
            consequence: "the certificate does not hold for the exact plant".into(),
        })
}

/// The loops' sensitivity at a δ (None where the loop is ill posed).
type SensitivityAt<'a> = dyn Fn(&[f64]) -> Result<Option<Sensitivity>, SynthesisError> + 'a;

/// The gain margin (dB) of the disk at each frequency of a log grid, loop by loop, on the
/// nominal plant and at the worst δ found (loop at a time only).
fn curves(
    sens: &SensitivityAt<'_>,
    on: &Certification<'_>,
    out: &crate::synthesis::requirement::check::TargetCheck,
    at: LoopPoint,
    all_loops: bool,
) -> Result<Option<Curves>, SynthesisError> {
    if all_loops {
        return Ok(None);
    }
    let w: Vec<f64> = grid(on.settings.omega_min_rad_s, on.settings.omega_max_rad_s)
        .into_iter()
        .skip(1)
        .collect();
    let lines = |delta: &[f64], tag: &str| -> Result<Vec<(String, Vec<f64>)>, SynthesisError> {
        let Some(s) = sens(delta)?.filter(|s| s.stable) else {
            return Ok(Vec::new());
        };
        let at_w: Vec<CMat> = w.iter().map(|&x| s.at(x)).collect();
        Ok(s.loops
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let db = at_w
                    .iter()
                    .map(|m| gain_margin_db(2.0 / loop_peak_value(m, i)).min(DRAWN_MAX_DB))
                    .collect();
                (format!("{name} ({} {tag})", at.as_str()), db)
            })
            .collect())
    };
    let n = on.exact.ranges().len();
    let nominal = lines(&vec![0.0; n], "nominal")?;
    let worst = out.worst();
    let sampled = if out.sampled.is_some() {
        lines(&worst.delta, "at the worst δ found")?
    } else {
        Vec::new()
    };
    Ok(Some(Curves {
        x: w,
        nominal,
        sampled,
        frequency: true,
    }))
}
