//! Numeric CSV tables with a header line, e.g. `additive.csv`
//! (`omega_rad_s,sigma_G_db,total_db,...`, one row per frequency).
//!
//! Every value is written in Rust's shortest round-trip form, so parsing the file back
//! gives the same `f64` bit for bit: plain decimal (`17.6`, `-0.000123`) when
//! 10⁻⁴ ≤ |x| < 10¹⁵, exponent form (`1.5e-7`, `2.5e20`) otherwise. Non-finite values
//! are refused when a row is added, with the column and row named; the output contract
//! has no NaN. Header names are plain identifiers: no comma, quote or line break, so no
//! quoting is ever needed.

use super::ReportError;
use std::fmt::Write as _;

/// A table of finite numbers under a header of column names.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvTable {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl CsvTable {
    /// An empty table with these column names (non-empty, unique, no `,` `"` or line
    /// break, no surrounding spaces).
    pub fn new<I, S>(header: I) -> Result<Self, ReportError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let header: Vec<String> = header.into_iter().map(Into::into).collect();
        for (i, name) in header.iter().enumerate() {
            let why = if name.is_empty() {
                Some("a column name must not be empty")
            } else if name.contains([',', '"', '\n', '\r']) {
                Some("a column name must not contain a comma, a quote or a line break")
            } else if name.trim() != name {
                Some("a column name must not start or end with white space")
            } else if header[..i].contains(name) {
                Some("the name is used by an earlier column")
            } else {
                None
            };
            if let Some(why) = why {
                return Err(ReportError::BadHeader {
                    index: i + 1,
                    name: name.clone(),
                    why,
                });
            }
        }
        Ok(Self {
            header,
            rows: Vec::new(),
        })
    }

    /// A table from named columns of equal length, e.g.
    /// `[("omega_rad_s", omega), ("sigma_G_db", sigma_db)]`.
    pub fn from_columns<S: Into<String>>(
        columns: impl IntoIterator<Item = (S, Vec<f64>)>,
    ) -> Result<Self, ReportError> {
        let (names, data): (Vec<String>, Vec<Vec<f64>>) =
            columns.into_iter().map(|(n, c)| (n.into(), c)).unzip();
        let mut table = Self::new(names)?;
        let n_rows = data.first().map_or(0, Vec::len);
        for (name, col) in table.header.iter().zip(&data) {
            if col.len() != n_rows {
                return Err(ReportError::ColumnLength {
                    column: name.clone(),
                    got: col.len(),
                    first: table.header[0].clone(),
                    expected: n_rows,
                });
            }
        }
        for i in 0..n_rows {
            table.push_row(data.iter().map(|c| c[i]))?;
        }
        Ok(table)
    }

    /// Append one row; refuses a row of the wrong length or with a NaN/±∞ (the error
    /// names the column and the 1-based data row). The table is unchanged on error.
    pub fn push_row(&mut self, row: impl IntoIterator<Item = f64>) -> Result<(), ReportError> {
        let row: Vec<f64> = row.into_iter().collect();
        let row_number = self.rows.len() + 1;
        if row.len() != self.header.len() {
            return Err(ReportError::RowLength {
                row: row_number,
                got: row.len(),
                expected: self.header.len(),
            });
        }
        if let Some((j, &value)) = row.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ReportError::NonFinite {
                column: self.header[j].clone(),
                row: row_number,
                value,
            });
        }
        self.rows.push(row);
        Ok(())
    }

    pub fn header(&self) -> &[String] {
        &self.header
    }

    pub fn rows(&self) -> &[Vec<f64>] {
        &self.rows
    }

    /// The values of the column called `name`, if there is one.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.header.iter().position(|h| h == name)?;
        Some(self.rows.iter().map(|r| r[j]).collect())
    }

    /// The file's text: header line, then one line per row, each ending in `\n`.
    pub fn to_csv_string(&self) -> String {
        let mut out = self.header.join(",");
        out.push('\n');
        for row in &self.rows {
            for (j, v) in row.iter().enumerate() {
                if j > 0 {
                    out.push(',');
                }
                write_number(&mut out, *v);
            }
            out.push('\n');
        }
        out
    }

    /// Read a table written by [`to_csv_string`](Self::to_csv_string) (or any CSV of
    /// plain numbers under an unquoted header); values must be finite.
    pub fn parse(text: &str) -> Result<Self, ReportError> {
        let mut lines = text.lines().enumerate();
        let (_, header) = lines.next().ok_or(ReportError::Parse {
            line: 1,
            why: "the file is empty; expected a header line".into(),
        })?;
        let mut table = Self::new(header.split(','))?;
        for (i, line) in lines {
            if line.is_empty() {
                continue;
            }
            let mut row = Vec::with_capacity(table.header.len());
            for (j, field) in line.split(',').enumerate() {
                let value: f64 = field.trim().parse().map_err(|_| ReportError::Parse {
                    line: i + 1,
                    why: format!("field {} (`{field}`) is not a number", j + 1),
                })?;
                row.push(value);
            }
            table.push_row(row)?;
        }
        Ok(table)
    }
}

/// Shortest round-trip text of a finite `v`: Rust's `{}` never uses an exponent (1e300
/// would be 301 digits), so large and tiny magnitudes use `{:e}`, which is also shortest.
fn write_number(out: &mut String, v: f64) {
    let a = v.abs();
    if a == 0.0 || (1e-4..1e15).contains(&a) {
        let _ = write!(out, "{v}");
    } else {
        let _ = write!(out, "{v:e}");
    }
}
