//! `mu`: μ bounds of given complex matrices for a given block structure, with the input and
//! output contract of architecture.md ([`parse_input`] reads the JSON input, [`solve`]
//! computes, [`MuOutput`] is the JSON output), so that a matrix from MATLAB or Python can
//! be checked against this engine.
//!
//! Input: `{ "blocks": [{"kind": "real"|"complex", "size": r} | {"kind": "full", "rows": m,
//! "cols": n}], "matrices": [{"re": [[..]], "im": [[..]]}], "omega_rad_s": [..] }` (`im`
//! and `omega_rad_s` may be left out), with an optional `"comment"` string that is read and
//! ignored (where the matrices came from, as in tests/data).
//! Output: `{ "results": [{ "lower", "upper", "upper_complex", "upper_osborne",
//! "upper_perron", "sigma_max", "perturbation": {"re", "im"} | null, "d", "g",
//! "solve_time_s", "status" }] }`, and `"peak": { "index", "omega_rad_s", "upper" }` with
//! `omega_rad_s`.
//!
//! Without `omega_rad_s` every matrix is solved on its own (in parallel, cold). With it the
//! matrices are a frequency response Q(jω_k) on that strictly increasing grid, and they are
//! swept as [`crate::mu::sweep::sweep`] does: in chains of neighbouring frequencies, each
//! point warm-started from the ones before, with results that do not depend on the number
//! of threads, and the grid point of the largest upper bound reported as the peak.

use super::Observer;
use crate::error::Error;
use crate::linalg::{c64, CMat};
use crate::mu::lmi::{upper_lmi, upper_mixed_lmi, LmiMuSettings};
use crate::mu::range;
use crate::mu::sweep::sweep_with_progress;
use crate::mu::{
    mu_bounds, Block, BlockStructure, MuBounds, MuError, MuSettings, SolveStatus, WarmStart,
};
use crate::problem::json_path::{locate, JsonStep};
use crate::problem::{InputError, Source};
use faer::Mat;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInput {
    blocks: Vec<RawBlock>,
    matrices: Vec<RawMatrix>,
    omega_rad_s: Option<Vec<f64>>,
    /// Free text for the reader (provenance); not used.
    #[serde(rename = "comment")]
    _comment: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBlock {
    kind: String,
    size: Option<usize>,
    rows: Option<usize>,
    cols: Option<usize>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMatrix {
    re: Vec<Vec<f64>>,
    im: Option<Vec<Vec<f64>>>,
}

/// A validated `mu` input.
pub struct MuInput {
    pub structure: BlockStructure,
    pub matrices: Vec<CMat>,
    /// The frequency of each matrix (rad/s, strictly increasing), when they are a sweep.
    pub omega_rad_s: Option<Vec<f64>>,
}

/// A complex matrix as its real and imaginary parts, row-major.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Complex2 {
    pub re: Vec<Vec<f64>>,
    pub im: Vec<Vec<f64>>,
}

/// How each bound's solve ended (`converged`, `iteration_limit`, `stalled`, `not_run`),
/// and whether the upper bound is the mixed (D–G) one.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Status {
    pub lower: &'static str,
    pub upper: &'static str,
    pub upper_complex: &'static str,
    pub mixed_bound: bool,
}

/// One matrix's bounds, as the output contract writes them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MuResult {
    pub lower: f64,
    pub upper: f64,
    pub upper_complex: f64,
    pub upper_osborne: f64,
    pub upper_perron: f64,
    pub sigma_max: f64,
    /// Δ of the structure with σ̄(Δ) = 1/lower and det(I − QΔ) = 0 (none when lower = 0)
    pub perturbation: Option<Complex2>,
    /// each block's D factor, entries row-major, each as re then im
    pub d: Vec<f64>,
    /// the G blocks of the real blocks, likewise (empty without a mixed bound)
    pub g: Vec<f64>,
    pub solve_time_s: f64,
    pub status: Status,
}

/// The grid point of a sweep's largest upper bound.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Peak {
    pub index: usize,
    pub omega_rad_s: f64,
    pub upper: f64,
}

/// The output of `mu`: a result per matrix and, for a sweep, its peak.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MuOutput {
    pub results: Vec<MuResult>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak: Option<Peak>,
}

/// The output contract's name of a solve status.
pub fn status_name(s: SolveStatus) -> &'static str {
    match s {
        SolveStatus::Converged => "converged",
        SolveStatus::IterationLimit => "iteration_limit",
        SolveStatus::Stalled => "stalled",
        SolveStatus::NotRun => "not_run",
    }
}

/// Parses and validates a `mu` input text; errors name the file, line, column and field.
pub fn parse_input(path: &Path, text: &str) -> Result<MuInput, InputError> {
    let src = Source::new(path, text);
    let raw: RawInput = serde_json::from_str(text).map_err(|e| {
        let (line, column) = (e.line().max(1), e.column().max(1));
        InputError {
            file: path.to_path_buf(),
            line,
            column,
            field: String::new(),
            message: format!(
                "{}; expected {{\"blocks\": [...], \"matrices\": [{{\"re\": [[...]], \"im\": [[...]]}}]}}",
                strip_position(&e.to_string())
            ),
        }
    })?;
    let at = |steps: &[JsonStep<'_>], field: String, msg: String| {
        let o = locate(text, steps);
        src.error(o..o, field, msg)
    };
    if raw.blocks.is_empty() {
        return Err(at(
            &[JsonStep::Key("blocks")],
            "blocks".into(),
            "the block structure is empty: give at least one block".into(),
        ));
    }
    let mut blocks = Vec::new();
    for (i, b) in raw.blocks.iter().enumerate() {
        let steps = [JsonStep::Key("blocks"), JsonStep::Index(i)];
        let field = format!("blocks[{i}]");
        let positive = |v: Option<usize>, name: &str| -> Result<usize, InputError> {
            match v {
                Some(x) if x >= 1 => Ok(x),
                Some(_) => Err(at(
                    &steps,
                    format!("{field}.{name}"),
                    format!("`{name}` must be at least 1"),
                )),
                None => Err(at(
                    &steps,
                    field.clone(),
                    format!("a \"{}\" block needs `{name}`", b.kind),
                )),
            }
        };
        let block = match b.kind.as_str() {
            "real" | "complex" => {
                if b.rows.is_some() || b.cols.is_some() {
                    return Err(at(&steps, field, format!("a \"{}\" block is a repeated scalar δ·I: give `size`, not rows/cols", b.kind)));
                }
                let r = positive(b.size, "size")?;
                if b.kind == "real" {
                    Block::RealScalar { repeat: r }
                } else {
                    Block::ComplexScalar { repeat: r }
                }
            }
            "full" => {
                if b.size.is_some() {
                    return Err(at(&steps, field, "a \"full\" block takes `rows` and `cols`, not `size`".into()));
                }
                Block::FullComplex { rows: positive(b.rows, "rows")?, cols: positive(b.cols, "cols")? }
            }
            other => {
                return Err(at(&steps, format!("{field}.kind"), format!("unknown block kind \"{other}\"; valid kinds are \"real\", \"complex\" (repeated scalars δ·I_size) and \"full\" (a full complex rows×cols block)")))
            }
        };
        blocks.push(block);
    }
    let structure = BlockStructure::new(blocks)
        .map_err(|e| at(&[JsonStep::Key("blocks")], "blocks".into(), e.to_string()))?;
    let (qr, qc) = structure.q_shape();
    if raw.matrices.is_empty() {
        return Err(at(
            &[JsonStep::Key("matrices")],
            "matrices".into(),
            "give at least one matrix".into(),
        ));
    }
    let mut matrices = Vec::new();
    for (k, m) in raw.matrices.iter().enumerate() {
        let parts: [(&str, Option<&Vec<Vec<f64>>>); 2] =
            [("re", Some(&m.re)), ("im", m.im.as_ref())];
        for (name, part) in parts {
            let Some(rows) = part else { continue };
            let steps = [
                JsonStep::Key("matrices"),
                JsonStep::Index(k),
                JsonStep::Key(name),
            ];
            let field = format!("matrices[{k}].{name}");
            if rows.len() != qr {
                return Err(at(&steps, field, format!("{} rows, but this structure needs a {qr}×{qc} matrix (rows = Σ block columns, columns = Σ block rows)", rows.len())));
            }
            for (i, row) in rows.iter().enumerate() {
                let rsteps = [
                    JsonStep::Key("matrices"),
                    JsonStep::Index(k),
                    JsonStep::Key(name),
                    JsonStep::Index(i),
                ];
                if row.len() != qc {
                    return Err(at(
                        &rsteps,
                        format!("{field}[{i}]"),
                        format!(
                            "row {i} has {} entries; this structure needs {qc} columns",
                            row.len()
                        ),
                    ));
                }
            }
        }
        let im = |i: usize, j: usize| m.im.as_ref().map_or(0.0, |x| x[i][j]);
        matrices.push(Mat::from_fn(qr, qc, |i, j| c64::new(m.re[i][j], im(i, j))));
    }
    if let Some(om) = &raw.omega_rad_s {
        let steps = [JsonStep::Key("omega_rad_s")];
        if om.len() != matrices.len() {
            return Err(at(
                &steps,
                "omega_rad_s".into(),
                format!(
                    "{} frequencies for {} matrices: give one frequency per matrix",
                    om.len(),
                    matrices.len()
                ),
            ));
        }
        for (k, w) in om.iter().enumerate() {
            let bad = |msg: String| {
                let esteps = [JsonStep::Key("omega_rad_s"), JsonStep::Index(k)];
                at(&esteps, format!("omega_rad_s[{k}]"), msg)
            };
            if !w.is_finite() {
                return Err(bad(format!("{w} is not a finite frequency")));
            }
            if k > 0 && *w <= om[k - 1] {
                return Err(bad(format!(
                    "{w} does not exceed omega_rad_s[{}] = {}: the frequencies of a sweep must increase strictly",
                    k - 1,
                    om[k - 1]
                )));
            }
        }
    }
    Ok(MuInput {
        structure,
        matrices,
        omega_rad_s: raw.omega_rad_s,
    })
}

/// serde_json appends " at line L column C"; the location is reported separately.
fn strip_position(s: &str) -> String {
    match s.rfind(" at line ") {
        Some(i) => s[..i].to_string(),
        None => s.to_string(),
    }
}

fn to_rows(m: &CMat, f: impl Fn(c64) -> f64) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| f(m[(i, j)])).collect())
        .collect()
}

/// One matrix's bounds in the form of the output contract.
pub fn result(b: MuBounds) -> MuResult {
    MuResult {
        lower: b.lower,
        upper: b.upper,
        upper_complex: b.upper_complex,
        upper_osborne: b.upper_osborne,
        upper_perron: b.upper_perron,
        sigma_max: b.sigma_max,
        perturbation: b.perturbation.as_ref().map(|p| Complex2 {
            re: to_rows(p, |z| z.re),
            im: to_rows(p, |z| z.im),
        }),
        d: b.d.flat(),
        g: b.g.as_ref().map(|g| g.flat()).unwrap_or_default(),
        solve_time_s: b.solve_time_s,
        status: Status {
            lower: status_name(b.status.lower),
            upper: status_name(b.status.upper),
            upper_complex: status_name(b.status.upper_complex),
            mixed_bound: b.mixed_bound,
        },
    }
}

/// With `--exact`: the optimal-D and D–G bounds solved to optimality as LMIs in clarabel
/// (warm-started from the fast bounds); each replaces the fast one where it is lower, as
/// any D (and G) gives a valid bound.
fn exact(q: faer::MatRef<'_, c64>, s: &BlockStructure, b: MuBounds) -> Result<MuBounds, MuError> {
    // as mu_bounds: a Q of extreme magnitude is solved as 2^−e Q (see mu::range)
    match range::out_of_range_exponent(q) {
        Some(e) => {
            let qs = range::scaled_q(q, -e);
            let bs = exact_in_range(qs.as_ref(), s, range::scaled_bounds(b, -e)?)?;
            range::scaled_bounds(bs, e)
        }
        None => exact_in_range(q, s, b),
    }
}

fn exact_in_range(
    q: faer::MatRef<'_, c64>,
    s: &BlockStructure,
    mut b: MuBounds,
) -> Result<MuBounds, MuError> {
    let settings = LmiMuSettings::default();
    let warm = WarmStart::from(&b);
    let c = upper_lmi(q, s, &settings, Some(&warm))?;
    if c.bound < b.upper_complex {
        b.upper_complex = c.bound;
        b.status.upper_complex = c.status;
        if b.g.is_none() {
            b.upper = c.bound;
            b.d = c.d.clone();
            b.status.upper = c.status;
        }
    }
    if b.mixed_bound {
        let m = upper_mixed_lmi(q, s, &settings, Some(&warm))?;
        if m.bound < b.upper {
            b.upper = m.bound;
            b.d = m.d;
            b.g = m.g;
            b.status.upper_mixed = m.status;
            b.status.upper = m.status;
        }
    }
    Ok(b)
}

/// The bounds of every matrix of `input`: without `omega_rad_s` each on its own (in
/// parallel, cold; one matrix on the calling thread), with it as the warm-started sweep of
/// [`sweep_with_progress`] with its peak; with `exact_lmi` the optimal-D and D–G bounds
/// then solved to optimality as LMIs. `observer` is told each finished matrix; the run
/// stops at [`crate::interrupt::checkpoint`]s between matrices.
pub fn solve(input: &MuInput, exact_lmi: bool, observer: &dyn Observer) -> Result<MuOutput, Error> {
    let settings = MuSettings::default();
    let failed = |(matrix, source): (Option<usize>, MuError)| Error::Mu { matrix, source };
    let n = input.matrices.len() as u64;
    observer.start(
        if exact_lmi {
            "fast bounds"
        } else {
            "μ bounds"
        },
        n,
    );
    let one = |k: usize, q: &CMat| {
        let b = mu_bounds(q.as_ref(), &input.structure, &settings, None).map_err(|e| (Some(k), e));
        observer.advance(1);
        crate::interrupt::checkpoint().map_err(|e| (Some(k), e.into()))?;
        b
    };
    // the fast bounds: one by one, or as a warm-started sweep
    let (fast, peak) = match &input.omega_rad_s {
        None if input.matrices.len() == 1 => {
            (vec![one(0, &input.matrices[0]).map_err(failed)?], None)
        }
        None => {
            let fast = input
                .matrices
                .par_iter()
                .enumerate()
                .map(|(k, q)| one(k, q))
                .collect::<Result<Vec<_>, _>>()
                .map_err(failed)?;
            (fast, None)
        }
        Some(om) => {
            let done = || observer.advance(1);
            let r = sweep_with_progress(
                om,
                &input.matrices,
                &input.structure,
                &settings,
                None,
                &done,
            )
            .map_err(|e| failed((None, e)))?;
            let peak = Peak {
                index: r.peak.grid_index,
                omega_rad_s: r.peak.omega_rad_s,
                upper: r.peak.bounds.upper,
            };
            (r.bounds, Some(peak))
        }
    };
    observer.finish();
    if !exact_lmi {
        let results = fast.into_iter().map(result).collect();
        return Ok(MuOutput { results, peak });
    }
    observer.start("LMI bounds", n);
    let results = input
        .matrices
        .par_iter()
        .zip(fast)
        .enumerate()
        .map(|(k, (q, b))| {
            let t0 = Instant::now();
            let fast_time = b.solve_time_s;
            let mut b = exact(q.as_ref(), &input.structure, b).map_err(|e| (Some(k), e))?;
            b.solve_time_s = fast_time + t0.elapsed().as_secs_f64();
            observer.advance(1);
            crate::interrupt::checkpoint().map_err(|e| (Some(k), e.into()))?;
            Ok(result(b))
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(failed)?;
    observer.finish();
    Ok(MuOutput { results, peak })
}

/// Reads and validates a `mu` input file; errors name the file, line, column and field.
pub fn read_input(input: &Path) -> Result<MuInput, Error> {
    let text = std::fs::read_to_string(input).map_err(|e| InputError {
        file: input.to_path_buf(),
        line: 1,
        column: 1,
        field: String::new(),
        message: format!("cannot read the input file: {e}"),
    })?;
    Ok(parse_input(input, &text)?)
}
