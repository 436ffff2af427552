//! `hsv_synth._native`: the Python bindings of hsv-synth, each function a command of the
//! program through [`hsv_synth::command`], so that it gives what the program writes, bit
//! for bit. The package `hsv_synth` (python/hsv_synth) re-exports these and adds the
//! pure-Python parts (`mu_frequency_response`'s model handling, `Progress`).

mod convert;
mod errors;
mod work;

use errors::{AnalysisError, InputError};
use hsv_synth::command::{self, mu::MuInput, RunOptions};
use hsv_synth::model::StateSpace;
use hsv_synth::problem::Problem;
use hsv_synth::Error;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// μ bounds of one matrix (n×n) or of each of a stack (k×n×n) for a block structure, as
/// `hsv-synth mu` computes them: lower bound with its Δ, D–G (mixed), optimal D, Osborne,
/// Perron, σ̄; with `exact` the optimal-D and D–G bounds also solved as LMIs.
#[pyfunction]
#[pyo3(signature = (m, blocks, *, exact = false, threads = None, progress = None))]
fn mu<'py>(
    py: Python<'py>,
    m: &Bound<'py, PyAny>,
    blocks: &Bound<'py, PyAny>,
    exact: bool,
    threads: Option<i64>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let structure = convert::blocks(blocks)?;
    let (matrices, stacked) = convert::matrices(m, &structure, "M")?;
    let threads = work::threads(threads)?;
    let input = MuInput {
        structure,
        matrices,
        omega_rad_s: None,
    };
    let out = if input.matrices.len() == 1 && progress.is_none() {
        work::inline(py, || command::mu::solve(&input, exact, &command::Quiet))?
    } else {
        work::run(py, threads, progress, |obs| {
            command::mu::solve(&input, exact, obs)
        })?
    };
    convert::mu_output(py, &out, &input.structure, stacked, None)
}

fn sweep<'py>(
    py: Python<'py>,
    input: MuInput,
    threads: Option<i64>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let threads = work::threads(threads)?;
    let out = work::run(py, threads, progress, |obs| {
        command::mu::solve(&input, false, obs)
    })?;
    convert::mu_output(
        py,
        &out,
        &input.structure,
        true,
        input.omega_rad_s.as_deref(),
    )
}

/// The warm-started μ sweep of a frequency response M[k] = M(jω_k) on the strictly
/// increasing grid `omega` (rad/s), as `hsv-synth mu` with `omega_rad_s`, with its peak.
#[pyfunction]
#[pyo3(signature = (m, omega, blocks, *, threads = None, progress = None))]
fn mu_sweep<'py>(
    py: Python<'py>,
    m: &Bound<'py, PyAny>,
    omega: &Bound<'py, PyAny>,
    blocks: &Bound<'py, PyAny>,
    threads: Option<i64>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let structure = convert::blocks(blocks)?;
    let (matrices, _) = convert::matrices(m, &structure, "M")?;
    let omega_rad_s = Some(convert::omegas(omega, matrices.len())?);
    let input = MuInput {
        structure,
        matrices,
        omega_rad_s,
    };
    sweep(py, input, threads, progress)
}

/// μ of G(jω) = C(jωI − A)⁻¹B + D along `omega`, as [`mu_sweep`] of the response.
#[pyfunction]
#[pyo3(signature = (a, b, c, d, omega, blocks, *, threads = None, progress = None))]
#[allow(clippy::too_many_arguments, non_snake_case)]
fn _mu_state_space<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    c: &Bound<'py, PyAny>,
    d: &Bound<'py, PyAny>,
    omega: &Bound<'py, PyAny>,
    blocks: &Bound<'py, PyAny>,
    threads: Option<i64>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let structure = convert::blocks(blocks)?;
    let (A, B, C, D) = (
        convert::real_matrix(a, "sys.A")?,
        convert::real_matrix(b, "sys.B")?,
        convert::real_matrix(c, "sys.C")?,
        convert::real_matrix(d, "sys.D")?,
    );
    let n = A.nrows();
    let shapes = [
        ("sys.A", (A.nrows(), A.ncols()), (n, n)),
        ("sys.B", (B.nrows(), B.ncols()), (n, B.ncols())),
        ("sys.C", (C.nrows(), C.ncols()), (C.nrows(), n)),
        ("sys.D", (D.nrows(), D.ncols()), (C.nrows(), B.ncols())),
    ];
    for (name, got, want) in shapes {
        if got != want {
            return Err(errors::input_error(
                name,
                &format!(
                    "{}×{}, but a model with {n} states, {} inputs and {} outputs needs {}×{}",
                    got.0,
                    got.1,
                    B.ncols(),
                    C.nrows(),
                    want.0,
                    want.1
                ),
            ));
        }
    }
    let (qr, qc) = structure.q_shape();
    if (C.nrows(), B.ncols()) != (qr, qc) {
        return Err(errors::input_error(
            "sys",
            &format!(
                "{} outputs × {} inputs, but this structure needs a {qr}×{qc} response (rows = Σ block columns, columns = Σ block rows)",
                C.nrows(),
                B.ncols()
            ),
        ));
    }
    let n_omega = omega.len().unwrap_or(0);
    let omega_rad_s = convert::omegas(omega, n_omega)?;
    let sys = StateSpace::new(A, B, C, D).map_err(|e| errors::to_py(py, &e.into()))?;
    let response = py
        .detach(|| sys.freq_response(&omega_rad_s))
        .map_err(|e| errors::to_py(py, &e.into()))?;
    let input = MuInput {
        structure,
        matrices: response.values,
        omega_rad_s: Some(omega_rad_s),
    };
    sweep(py, input, threads, progress)
}

fn load(py: Python<'_>, path: &Path) -> PyResult<Problem> {
    let problem = py
        .detach(|| Problem::load(path))
        .map_err(|e| errors::to_py(py, &Error::Input(e)))?;
    let warnings = py.import("warnings")?;
    let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
    for w in &problem.warnings {
        warnings.call_method1("warn", (w.to_string(), &category, 3))?;
    }
    Ok(problem)
}

/// `hsv-synth check`: the problem file validated, and what `check` prints as data.
#[pyfunction]
#[pyo3(signature = (path, *, unscaled = false))]
fn check<'py>(py: Python<'py>, path: PathBuf, unscaled: bool) -> PyResult<Bound<'py, PyAny>> {
    let problem = load(py, &path)?;
    let report = work::inline(py, || command::check::report(&problem, unscaled))?;
    convert::json(py, &report)
}

/// `hsv-synth analyze`: report.json's value; the files written to `out` when it is given.
#[pyfunction]
#[pyo3(signature = (path, *, out = None, seed = None, threads = None, unscaled = false, refine = false, progress = None))]
#[allow(clippy::too_many_arguments)]
fn analyze<'py>(
    py: Python<'py>,
    path: PathBuf,
    out: Option<PathBuf>,
    seed: Option<u64>,
    threads: Option<i64>,
    unscaled: bool,
    refine: bool,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let threads = work::threads(threads)?;
    let problem = load(py, &path)?;
    let options = RunOptions {
        seed,
        unscaled,
        refine,
    };
    let run = work::run(py, threads, progress, |obs| {
        command::analyze::run(&problem, &options, out.as_deref(), obs).map(|r| r.report)
    })?;
    convert::json(py, &run)
}

/// `hsv-synth design`: report.json's value (with `design`); the files written to `out`
/// when it is given. A design that breaks a rule raises AnalysisError with the report
/// as its `report`.
#[pyfunction]
#[pyo3(signature = (path, *, structures = None, out = None, seed = None, threads = None, unscaled = false, progress = None))]
#[allow(clippy::too_many_arguments)]
fn design<'py>(
    py: Python<'py>,
    path: PathBuf,
    structures: Option<&Bound<'py, PyAny>>,
    out: Option<PathBuf>,
    seed: Option<u64>,
    threads: Option<i64>,
    unscaled: bool,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let start = Instant::now();
    let asked: Vec<String> = match structures {
        None => Vec::new(),
        Some(s) if s.is_instance_of::<PyString>() => vec![s.extract()?],
        Some(s) => s.extract().map_err(|_| {
            errors::input_error("structures", "give a list of structure names (or one name)")
        })?,
    };
    let threads = work::threads(threads)?;
    let problem = load(py, &path)?;
    let specs = command::design::structures(&problem, &asked).map_err(|e| errors::to_py(py, &e))?;
    let options = RunOptions {
        seed,
        unscaled,
        refine: false,
    };
    let (report, failures) = work::run(py, threads, progress, |obs| {
        command::design::run(&problem, &specs, &options, out.as_deref(), obs, start)
            .map(|r| (r.report, r.failures))
    })?;
    let report = convert::json(py, &report)?;
    if !failures.is_empty() {
        let err = AnalysisError::new_err(format!(
            "design failed (everything found is in the exception's `report`{}):\n  {}",
            if out.is_some() { " and written" } else { "" },
            failures.join("\n  ")
        ));
        err.value(py).setattr("report", report)?;
        return Err(err);
    }
    Ok(report)
}

/// Per-call wall times (s) of the library's μ bounds of one matrix, called in a loop
/// from Rust: the reference of the overhead benchmark (python/bench/overhead.py).
#[pyfunction]
fn _library_mu_times(
    py: Python<'_>,
    m: &Bound<'_, PyAny>,
    blocks: &Bound<'_, PyAny>,
    repeats: usize,
) -> PyResult<Vec<f64>> {
    let structure = convert::blocks(blocks)?;
    let (matrices, _) = convert::matrices(m, &structure, "M")?;
    let input = MuInput {
        structure,
        matrices,
        omega_rad_s: None,
    };
    work::inline(py, || {
        (0..repeats)
            .map(|_| {
                let t = Instant::now();
                let out = command::mu::solve(&input, false, &command::Quiet)?;
                std::hint::black_box(out);
                Ok(t.elapsed().as_secs_f64())
            })
            .collect()
    })
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("AnalysisError", py.get_type::<AnalysisError>())?;
    m.add_function(wrap_pyfunction!(mu, m)?)?;
    m.add_function(wrap_pyfunction!(mu_sweep, m)?)?;
    m.add_function(wrap_pyfunction!(_mu_state_space, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(analyze, m)?)?;
    m.add_function(wrap_pyfunction!(design, m)?)?;
    m.add_function(wrap_pyfunction!(_library_mu_times, m)?)?;
    Ok(())
}
