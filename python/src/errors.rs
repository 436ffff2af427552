//! The library's errors as Python exceptions, by the program's exit codes: bad input (exit
//! code 2) is a `hsv_synth.InputError`, a `ValueError` with the program's located message
//! and its parts as attributes (`file`, `line`, `column`, `field`); a failed analysis (exit
//! code 1) is a `hsv_synth.AnalysisError`, a `RuntimeError`.

use hsv_synth::Error;
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

create_exception!(
    hsv_synth,
    InputError,
    PyValueError,
    "Bad input: a problem file, an argument or a matrix that is not valid. The message \
     names where (file:line:column: field, or the argument and index) and what would be \
     valid; `file`, `line`, `column` and `field` hold those parts (None where they do not \
     apply)."
);
create_exception!(
    hsv_synth,
    AnalysisError,
    PyRuntimeError,
    "A computation on valid input that failed: a solver or decomposition that did not \
     converge, a structure that cannot be stabilized, a design that breaks a stated rule \
     (then `report` holds everything found)."
);

/// The error and its causes, as the program prints them (without "error: ").
pub fn message(e: &Error) -> String {
    let mut text = e.to_string();
    let mut source = std::error::Error::source(e);
    while let Some(s) = source {
        text.push_str(&format!("\n  caused by: {s}"));
        source = s.source();
    }
    text
}

fn with_attributes(
    py: Python<'_>,
    text: String,
    file: Option<String>,
    line: Option<usize>,
    column: Option<usize>,
    field: Option<String>,
) -> PyErr {
    let err = InputError::new_err(text);
    let value = err.value(py);
    let _ = value.setattr("file", file);
    let _ = value.setattr("line", line);
    let _ = value.setattr("column", column);
    let _ = value.setattr("field", field);
    err
}

/// The Python exception of a library error.
pub fn to_py(py: Python<'_>, e: &Error) -> PyErr {
    if e.exit_code() == 2 {
        let (file, line, column, field) = match e {
            Error::Input(i) => (
                Some(i.file.display().to_string()),
                Some(i.line),
                Some(i.column),
                Some(i.field.clone()).filter(|f| !f.is_empty()),
            ),
            _ => (None, None, None, None),
        };
        with_attributes(py, message(e), file, line, column, field)
    } else {
        AnalysisError::new_err(message(e))
    }
}

/// Bad input in an argument: `field` names it (`M[2]`, `blocks[1].size`), as a problem
/// file's field is named.
pub fn input_error(field: &str, text: &str) -> PyErr {
    Python::attach(|py| {
        with_attributes(
            py,
            format!("{field}: {text}"),
            None,
            None,
            None,
            Some(field.to_string()),
        )
    })
}
