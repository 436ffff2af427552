//! The field checks that both validators (the plant and analysis sections in
//! `validate.rs`, the design section in `validate_design.rs`) apply: a name that is an
//! identifier, a matrix of the stated shape with finite entries, and the list of signal
//! names an error message offers. Each failure is an [`InputError`] at the value's span.

use super::location::{InputError, Source};
use super::schema::SpannedMatrix;
use super::Signal;
use crate::linalg::RMat;
use faer::Mat;
use std::ops::Range;
use toml::Spanned;

pub(super) type R<T> = Result<T, InputError>;

pub(super) fn span<T>(s: &Spanned<T>) -> Range<usize> {
    s.span()
}

pub(super) fn list(s: &[Signal]) -> String {
    s.iter()
        .map(|x| x.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

pub(super) fn check_identifier(
    src: &Source<'_>,
    s: &Spanned<String>,
    field: &str,
    what: &str,
) -> R<()> {
    let t = s.get_ref();
    let mut chars = t.chars();
    let ok = matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
    // a name that reads as a non-finite number would pass for one in every report
    if ["nan", "inf", "infinity"]
        .iter()
        .any(|w| t.eq_ignore_ascii_case(w))
    {
        return Err(src.error(
            span(s),
            field,
            format!("{what} \"{t}\" reads as a number (not a number or infinity) in the reports: choose another name"),
        ));
    }
    if ok {
        Ok(())
    } else {
        Err(src.error(
            span(s),
            field,
            format!("{what} \"{t}\" is not a valid name: use ASCII letters, digits and '_', not starting with a digit"),
        ))
    }
}

/// The largest |entry| of a model or gain matrix.
const MAX_ENTRY: f64 = 1e100;

pub(super) fn matrix(
    src: &Source<'_>,
    field: &str,
    m: &SpannedMatrix,
    rows: usize,
    cols: usize,
    shape: &str,
) -> R<RMat> {
    let rs = m.get_ref();
    if rs.len() != rows {
        return Err(src.error(
            span(m),
            field,
            format!(
                "expected {rows} rows ({shape} is {rows}×{cols}), found {}",
                rs.len()
            ),
        ));
    }
    for (i, r) in rs.iter().enumerate() {
        if r.get_ref().len() != cols {
            return Err(src.error(
                span(r),
                format!("{field}[{}]", i + 1),
                format!(
                    "row {} has {} entries; expected {cols} ({shape} is {rows}×{cols})",
                    i + 1,
                    r.get_ref().len()
                ),
            ));
        }
        for (j, x) in r.get_ref().iter().enumerate() {
            if !x.get_ref().is_finite() {
                return Err(src.error(
                    span(x),
                    format!("{field}[{}][{}]", i + 1, j + 1),
                    format!(
                        "entry is {}; matrix entries must be finite numbers",
                        x.get_ref()
                    ),
                ));
            }
            // the model multiplies entries (closed loop A − B K C, signal scaling): beyond
            // this they overflow there, far from this file (found by tests/generated_input.rs)
            if x.get_ref().abs() > MAX_ENTRY {
                return Err(src.error(
                    span(x),
                    format!("{field}[{}][{}]", i + 1, j + 1),
                    format!(
                        "entry {:e} is too large: matrix entries must lie within ±{MAX_ENTRY:e} \
                         (the products of the model must stay finite); change the units",
                        x.get_ref()
                    ),
                ));
            }
        }
    }
    Ok(Mat::from_fn(rows, cols, |i, j| {
        *rs[i].get_ref()[j].get_ref()
    }))
}
