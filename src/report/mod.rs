//! Writers for what `analyze` and `design` produce: `report.json`, CSV tables such as
//! `additive.csv`, Markdown and terminal tables, and SVG line plots of σ̄ and μ over
//! frequency (architecture.md, "Output contract").
//!
//! Everything here is pure string building except [`OutputDir`] and the `write_*`
//! functions, which write each file atomically (a temporary file in the same directory,
//! then a rename) so a reader never sees a half-written report. The output contract
//! forbids NaN: [`CsvTable`] refuses non-finite values and names the column and row.
//!
//! - [`svg`]: [`LinePlot`], a Bode-style plot (log frequency axis in rad/s, dB axis,
//!   vertical markers at modes and poles), written by hand; no plotting crate, no fonts.
//! - [`csv`]: [`CsvTable`], numeric tables with a header, shortest round-trip floats.
//! - [`json`]: [`write_atomic`], [`write_json_pretty`] and [`OutputDir`].
//! - [`markdown`]: [`Table`], as a Markdown table or an aligned terminal table.
//! - [`cover_series`]: an axis certificate's interval levels as a stepped series.

pub mod additive_csv;
pub mod analysis_report;
pub mod cover_series;
pub mod csv;
pub mod design_report;
pub mod json;
pub mod markdown;
pub mod requirement_report;
pub mod svg;

/// dB conversion lives in [`crate::units`], below the uncertainty models that also use it;
/// re-exported here because every report writes dB.
pub use crate::units::{to_db, DB_FLOOR};
pub use additive_csv::additive_table;
pub use csv::CsvTable;
pub use json::{write_atomic, write_json_pretty, OutputDir};
pub use markdown::{display_width, Align, Border, Table};
pub use svg::{Colour, Dash, LinePlot, LineStyle, Marker, Series, OKABE_ITO};

use std::path::PathBuf;
use thiserror::Error;

/// What can go wrong when building or writing a report.
#[derive(Debug, Error)]
pub enum ReportError {
    /// The output contract has no NaN or ±∞; `row` is the 1-based data row (the header
    /// is not counted).
    #[error("column `{column}` has the non-finite value {value} in data row {row}; the output contract allows only finite numbers")]
    NonFinite {
        column: String,
        row: usize,
        value: f64,
    },
    #[error("data row {row} has {got} values, the header has {expected} columns")]
    RowLength {
        row: usize,
        got: usize,
        expected: usize,
    },
    #[error("column `{column}` has {got} values, the first column `{first}` has {expected}")]
    ColumnLength {
        column: String,
        got: usize,
        first: String,
        expected: usize,
    },
    #[error("CSV column {index} (1-based) has the name `{name}`: {why}")]
    BadHeader {
        index: usize,
        name: String,
        why: &'static str,
    },
    #[error("CSV line {line}: {why}")]
    Parse { line: usize, why: String },
    #[error("output file name `{name}` is not valid: {why}")]
    BadName { name: String, why: &'static str },
    #[error("cannot create directory {path}: {source}")]
    CreateDir {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write {path} as JSON: {source}")]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
}
