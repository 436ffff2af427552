//! Python values in and out: block lists, matrices and frequency grids checked with the
//! argument and index in every message; μ results as dicts of floats and ndarrays; reports
//! (serde_json values) as dicts with the keys of report.json.

use crate::errors::input_error;
use hsv_synth::command::mu::{MuOutput, MuResult};
use hsv_synth::linalg::{c64, CMat, RMat};
use hsv_synth::mu::{Block, BlockStructure};
use numpy::{Complex64, PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyList, PyString};
use serde_json::Value;

const KINDS: &str = "valid kinds are \"real\", \"complex\" (repeated scalars δ·I_size) and \
                     \"full\" (a full complex rows×cols block)";

fn positive(item: &Bound<'_, PyAny>, field: &str) -> PyResult<usize> {
    match item.extract::<i64>() {
        Ok(v) if v >= 1 => Ok(v as usize),
        Ok(v) => Err(input_error(field, &format!("{v}: must be at least 1"))),
        Err(_) => Err(input_error(
            field,
            &format!("{}: give a whole number", item.repr()?),
        )),
    }
}

/// `[("real", 3), ("complex", 1), ("full", 2, 2)]`, or the JSON input's
/// `[{"kind": "real", "size": 3}, ...]`.
pub fn blocks(obj: &Bound<'_, PyAny>) -> PyResult<BlockStructure> {
    if obj.is_instance_of::<PyString>() || obj.len().is_err() {
        return Err(input_error(
            "blocks",
            "give a list of blocks such as [(\"real\", 3), (\"complex\", 1), (\"full\", 2, 2)]",
        ));
    }
    let n = obj.len()?;
    if n == 0 {
        return Err(input_error(
            "blocks",
            "the block structure is empty: give at least one block",
        ));
    }
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let b = obj.get_item(i)?;
        let field = format!("blocks[{i}]");
        let (kind, size, rows, cols) = if let Ok(d) = b.cast::<PyDict>() {
            for key in d.keys() {
                let k: String = key.str()?.extract()?;
                if !["kind", "size", "rows", "cols"].contains(&k.as_str()) {
                    return Err(input_error(
                        &field,
                        &format!("unknown key \"{k}\"; a block has \"kind\" and \"size\", or \"kind\", \"rows\" and \"cols\""),
                    ));
                }
            }
            let get = |k: &str| d.get_item(k);
            let kind = get("kind")?.ok_or_else(|| input_error(&field, "a block needs \"kind\""))?;
            (kind, get("size")?, get("rows")?, get("cols")?)
        } else if !b.is_instance_of::<PyString>() && b.len().is_ok_and(|l| (2..=3).contains(&l)) {
            let l = b.len()?;
            let kind = b.get_item(0)?;
            let kind_name: Option<String> = kind.extract().ok();
            if kind_name.as_deref() == Some("full") {
                if l != 3 {
                    return Err(input_error(
                        &field,
                        "a \"full\" block is (\"full\", rows, cols)",
                    ));
                }
                (kind, None, Some(b.get_item(1)?), Some(b.get_item(2)?))
            } else {
                if l != 2 {
                    return Err(input_error(
                        &field,
                        &format!(
                            "a {} block is ({}, size): a repeated scalar δ·I_size",
                            kind.repr()?,
                            kind.repr()?
                        ),
                    ));
                }
                (kind, Some(b.get_item(1)?), None, None)
            }
        } else {
            return Err(input_error(
                &field,
                &format!(
                    "{}: give (\"real\", size), (\"complex\", size) or (\"full\", rows, cols)",
                    b.repr()?
                ),
            ));
        };
        let kind: String = kind.extract().map_err(|_| {
            input_error(&format!("{field}.kind"), &format!("give a string; {KINDS}"))
        })?;
        let block = match kind.as_str() {
            "real" | "complex" => {
                if rows.is_some() || cols.is_some() {
                    return Err(input_error(&field, &format!("a \"{kind}\" block is a repeated scalar δ·I: give `size`, not rows/cols")));
                }
                let size = size.ok_or_else(|| {
                    input_error(&field, &format!("a \"{kind}\" block needs `size`"))
                })?;
                let r = positive(&size, &format!("{field}.size"))?;
                if kind == "real" {
                    Block::RealScalar { repeat: r }
                } else {
                    Block::ComplexScalar { repeat: r }
                }
            }
            "full" => {
                if size.is_some() {
                    return Err(input_error(
                        &field,
                        "a \"full\" block takes `rows` and `cols`, not `size`",
                    ));
                }
                let (Some(rows), Some(cols)) = (rows, cols) else {
                    return Err(input_error(
                        &field,
                        "a \"full\" block needs `rows` and `cols`",
                    ));
                };
                Block::FullComplex {
                    rows: positive(&rows, &format!("{field}.rows"))?,
                    cols: positive(&cols, &format!("{field}.cols"))?,
                }
            }
            other => {
                return Err(input_error(
                    &format!("{field}.kind"),
                    &format!("unknown block kind \"{other}\"; {KINDS}"),
                ))
            }
        };
        out.push(block);
    }
    BlockStructure::new(out).map_err(|e| input_error("blocks", &e.to_string()))
}

static NUMPY: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

fn numpy(py: Python<'_>) -> PyResult<&Bound<'_, PyModule>> {
    Ok(NUMPY
        .get_or_try_init(py, || -> PyResult<_> { Ok(py.import("numpy")?.unbind()) })?
        .bind(py))
}

/// The index path of the first row whose length differs from its siblings', for the
/// message of a ragged nested list.
fn ragged(obj: &Bound<'_, PyAny>, path: String) -> Option<String> {
    if obj.is_instance_of::<PyString>() {
        return None;
    }
    let n = obj.len().ok()?;
    let mut first: Option<Option<usize>> = None;
    for i in 0..n {
        let item = obj.get_item(i).ok()?;
        let len = if item.is_instance_of::<PyString>() {
            None
        } else {
            item.len().ok()
        };
        match first {
            None => first = Some(len),
            Some(f) if f != len => {
                let say =
                    |l: Option<usize>| l.map_or("a number".to_string(), |l| format!("{l} entries"));
                return Some(format!(
                    "{path}[{i}]: {}, but {path}[0] has {}: every row needs the same length",
                    say(len),
                    say(f)
                ));
            }
            _ => {}
        }
        if let Some(r) = ragged(&item, format!("{path}[{i}]")) {
            return Some(r);
        }
    }
    None
}

/// `obj` as a C-contiguous ndarray of `dtype` (complex128 or float64).
fn as_array<'py>(obj: &Bound<'py, PyAny>, name: &str, dtype: &str) -> PyResult<Bound<'py, PyAny>> {
    let py = obj.py();
    let np = numpy(py)?;
    match np.call_method1("ascontiguousarray", (obj, np.getattr(dtype)?)) {
        Ok(a) => Ok(a),
        Err(e) => {
            if let Some(r) = ragged(obj, name.to_string()) {
                let field = r.split(':').next().unwrap_or(name).to_string();
                let text = r[field.len() + 2..].to_string();
                return Err(input_error(&field, &text));
            }
            let kind = if dtype == "complex128" {
                "complex"
            } else {
                "real"
            };
            Err(input_error(
                name,
                &format!(
                    "cannot be read as an array of {kind} numbers: {}",
                    e.value(py)
                ),
            ))
        }
    }
}

/// M as one matrix (n×n) or a stack (k×n×n), checked to fit `s` and to be finite. The
/// bool says whether it was a stack.
pub fn matrices(
    obj: &Bound<'_, PyAny>,
    s: &BlockStructure,
    name: &str,
) -> PyResult<(Vec<CMat>, bool)> {
    let arr = as_array(obj, name, "complex128")?;
    let arr = arr.cast::<PyArrayDyn<Complex64>>().map_err(PyErr::from)?;
    let shape = arr.shape().to_vec();
    let (k, rows, cols, stacked) = match shape.as_slice() {
        [r, c] => (1, *r, *c, false),
        [k, r, c] => (*k, *r, *c, true),
        other => {
            return Err(input_error(
                name,
                &format!(
                    "an array of shape {other:?}: give one matrix (2-D) or a stack of matrices (3-D, k×rows×cols)"
                ),
            ))
        }
    };
    if k == 0 {
        return Err(input_error(
            name,
            "an empty stack: give at least one matrix",
        ));
    }
    let (qr, qc) = s.q_shape();
    if (rows, cols) != (qr, qc) {
        let what = if rows == cols || qr != qc {
            format!("{rows}×{cols}")
        } else {
            format!("{rows}×{cols}, not square")
        };
        return Err(input_error(
            name,
            &format!("{what}, but this structure needs a {qr}×{qc} matrix (rows = Σ block columns, columns = Σ block rows)"),
        ));
    }
    let ro = arr.readonly();
    let data = ro
        .as_slice()
        .map_err(|e| input_error(name, &e.to_string()))?;
    let mut out = Vec::with_capacity(k);
    for m in 0..k {
        let block = &data[m * rows * cols..(m + 1) * rows * cols];
        if let Some(p) = block
            .iter()
            .position(|z| !(z.re.is_finite() && z.im.is_finite()))
        {
            let at = if stacked {
                format!("{name}[{m}][{}, {}]", p / cols, p % cols)
            } else {
                format!("{name}[{}, {}]", p / cols, p % cols)
            };
            return Err(input_error(
                &at,
                &format!(
                    "{} is not finite: every entry must be a finite number",
                    block[p]
                ),
            ));
        }
        out.push(CMat::from_fn(rows, cols, |i, j| {
            let z = block[i * cols + j];
            c64::new(z.re, z.im)
        }));
    }
    Ok((out, stacked))
}

/// A real matrix (A, B, C or D of a state space), finite, of the given shape where known.
pub fn real_matrix(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<RMat> {
    let arr = as_array(obj, name, "float64")?;
    let arr = arr.cast::<PyArrayDyn<f64>>().map_err(PyErr::from)?;
    let shape = arr.shape().to_vec();
    let (rows, cols) = match shape.as_slice() {
        [r, c] => (*r, *c),
        other => {
            return Err(input_error(
                name,
                &format!("an array of shape {other:?}: give a 2-D matrix"),
            ))
        }
    };
    let ro = arr.readonly();
    let data = ro
        .as_slice()
        .map_err(|e| input_error(name, &e.to_string()))?;
    if let Some(p) = data.iter().position(|x| !x.is_finite()) {
        return Err(input_error(
            &format!("{name}[{}, {}]", p / cols, p % cols),
            &format!(
                "{} is not finite: every entry must be a finite number",
                data[p]
            ),
        ));
    }
    Ok(RMat::from_fn(rows, cols, |i, j| data[i * cols + j]))
}

/// A frequency grid for a sweep of `k` matrices: finite, strictly increasing.
pub fn omegas(obj: &Bound<'_, PyAny>, k: usize) -> PyResult<Vec<f64>> {
    let arr = as_array(obj, "omega", "float64")?;
    let arr = arr.cast::<PyArrayDyn<f64>>().map_err(PyErr::from)?;
    if arr.ndim() != 1 {
        return Err(input_error(
            "omega",
            &format!(
                "an array of shape {:?}: give a 1-D grid (rad/s)",
                arr.shape()
            ),
        ));
    }
    let om = arr
        .readonly()
        .as_slice()
        .map_err(|e| input_error("omega", &e.to_string()))?
        .to_vec();
    if om.len() != k {
        return Err(input_error(
            "omega",
            &format!(
                "{} frequencies for {k} matrices: give one frequency per matrix",
                om.len()
            ),
        ));
    }
    for (i, w) in om.iter().enumerate() {
        if !w.is_finite() {
            return Err(input_error(
                &format!("omega[{i}]"),
                &format!("{w} is not a finite frequency"),
            ));
        }
        if i > 0 && *w <= om[i - 1] {
            return Err(input_error(
                &format!("omega[{i}]"),
                &format!(
                    "{w} does not exceed omega[{}] = {}: the frequencies of a sweep must increase strictly",
                    i - 1,
                    om[i - 1]
                ),
            ));
        }
    }
    Ok(om)
}

fn complex_array<'py>(
    py: Python<'py>,
    data: Vec<Complex64>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, data).reshape(shape)?.into_any())
}

fn perturbation_values(r: &MuResult, rows: usize, cols: usize, out: &mut Vec<Complex64>) {
    match &r.perturbation {
        Some(p) => {
            for i in 0..rows {
                for j in 0..cols {
                    out.push(Complex64::new(p.re[i][j], p.im[i][j]));
                }
            }
        }
        None => out.extend(std::iter::repeat_n(
            Complex64::new(f64::NAN, f64::NAN),
            rows * cols,
        )),
    }
}

fn status<'py>(py: Python<'py>, r: &MuResult) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("lower", r.status.lower)?;
    d.set_item("upper", r.status.upper)?;
    d.set_item("upper_complex", r.status.upper_complex)?;
    d.set_item("mixed_bound", r.status.mixed_bound)?;
    Ok(d)
}

/// A list of equal-length vectors as a 2-D array, else as a list of 1-D arrays.
fn rows_array<'py>(py: Python<'py>, rows: Vec<&Vec<f64>>) -> PyResult<Bound<'py, PyAny>> {
    let n = rows.first().map_or(0, |r| r.len());
    if rows.iter().all(|r| r.len() == n) {
        let flat: Vec<f64> = rows.iter().flat_map(|r| r.iter().copied()).collect();
        Ok(PyArray1::from_vec(py, flat)
            .reshape([rows.len(), n])?
            .into_any())
    } else {
        let l = PyList::empty(py);
        for r in rows {
            l.append(PyArray1::from_slice(py, r))?;
        }
        Ok(l.into_any())
    }
}

/// The μ output as a dict: for one matrix floats, the perturbation as an ndarray (None
/// without one), d and g as 1-D arrays, status a dict; for a stack (`stacked`) an array
/// over the matrices per figure (the perturbation k×rows×cols, NaN where there is none),
/// status a list of dicts; a sweep adds `omega_rad_s` and `peak`.
pub fn mu_output<'py>(
    py: Python<'py>,
    out: &MuOutput,
    s: &BlockStructure,
    stacked: bool,
    omega: Option<&[f64]>,
) -> PyResult<Bound<'py, PyDict>> {
    let (rows, cols) = s.delta_shape();
    let d = PyDict::new(py);
    let rs = &out.results;
    type Figure = fn(&MuResult) -> f64;
    let figures: [(&str, Figure); 7] = [
        ("lower", |r| r.lower),
        ("upper", |r| r.upper),
        ("upper_complex", |r| r.upper_complex),
        ("upper_osborne", |r| r.upper_osborne),
        ("upper_perron", |r| r.upper_perron),
        ("sigma_max", |r| r.sigma_max),
        ("solve_time_s", |r| r.solve_time_s),
    ];
    if !stacked {
        let r = &rs[0];
        for (name, f) in figures {
            d.set_item(name, f(r))?;
        }
        match &r.perturbation {
            Some(_) => {
                let mut v = Vec::with_capacity(rows * cols);
                perturbation_values(r, rows, cols, &mut v);
                d.set_item("perturbation", complex_array(py, v, &[rows, cols])?)?;
            }
            None => d.set_item("perturbation", py.None())?,
        }
        d.set_item("d", PyArray1::from_slice(py, &r.d))?;
        d.set_item("g", PyArray1::from_slice(py, &r.g))?;
        d.set_item("status", status(py, r)?)?;
    } else {
        for (name, f) in figures {
            d.set_item(name, PyArray1::from_vec(py, rs.iter().map(f).collect()))?;
        }
        let mut v = Vec::with_capacity(rs.len() * rows * cols);
        for r in rs {
            perturbation_values(r, rows, cols, &mut v);
        }
        d.set_item(
            "perturbation",
            complex_array(py, v, &[rs.len(), rows, cols])?,
        )?;
        d.set_item("d", rows_array(py, rs.iter().map(|r| &r.d).collect())?)?;
        d.set_item("g", rows_array(py, rs.iter().map(|r| &r.g).collect())?)?;
        let st = PyList::empty(py);
        for r in rs {
            st.append(status(py, r)?)?;
        }
        d.set_item("status", st)?;
    }
    if let Some(om) = omega {
        d.set_item("omega_rad_s", PyArray1::from_slice(py, om))?;
    }
    if let Some(p) = &out.peak {
        let pk = PyDict::new(py);
        pk.set_item("index", p.index)?;
        pk.set_item("omega_rad_s", p.omega_rad_s)?;
        pk.set_item("upper", p.upper)?;
        d.set_item("peak", pk)?;
    }
    Ok(d)
}

/// A JSON value as Python: objects as dicts (in the report's key order), arrays as lists,
/// integers as int, other numbers as float, null as None.
pub fn json<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => {
            if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any()
            } else if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(json(py, x)?)?;
            }
            l.into_any()
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json(py, x)?)?;
            }
            d.into_any()
        }
    })
}
