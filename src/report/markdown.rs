//! Tables of text: as Markdown (for `report.md`) or aligned for the terminal (the CLI's
//! summary).
//!
//! Column widths count displayed characters, not bytes: `σ̄` (σ followed by the
//! combining macron U+0304) is one column wide, as are `ω` and `δ`. Combining marks and
//! zero-width characters count zero; every other character counts one. East-Asian wide
//! characters (two terminal columns) are not handled: the reports do not use them.

/// Horizontal alignment of a column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Align {
    #[default]
    Left,
    Right,
    Center,
}

/// Frame of a terminal table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Border {
    /// Box-drawing characters `┌─┬┐ │ ├┼┤ └┴┘`.
    #[default]
    Box,
    /// No frame: columns separated by two spaces, a line of `-` under the header.
    Plain,
}

/// A table of strings under a header.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    header: Vec<String>,
    align: Vec<Align>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// A table with these column headings, all columns left-aligned.
    pub fn new<I, S>(header: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let header: Vec<String> = header.into_iter().map(Into::into).collect();
        let align = vec![Align::Left; header.len()];
        Self {
            header,
            align,
            rows: Vec::new(),
        }
    }

    /// Set the alignment of every column, in order (numbers usually `Right`).
    ///
    /// # Panics
    /// If `align` does not have one entry per column.
    pub fn with_align(mut self, align: &[Align]) -> Self {
        assert_eq!(
            align.len(),
            self.header.len(),
            "Table::with_align: {} alignments for {} columns",
            align.len(),
            self.header.len()
        );
        self.align = align.to_vec();
        self
    }

    /// Append a row; a short row is padded with empty cells.
    ///
    /// # Panics
    /// If the row has more cells than the table has columns.
    pub fn push_row<I, S>(&mut self, row: I)
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut row: Vec<String> = row.into_iter().map(Into::into).collect();
        assert!(
            row.len() <= self.header.len(),
            "Table::push_row: a row of {} cells for {} columns",
            row.len(),
            self.header.len()
        );
        row.resize(self.header.len(), String::new());
        self.rows.push(row);
    }

    pub fn header(&self) -> &[String] {
        &self.header
    }

    pub fn rows(&self) -> &[Vec<String>] {
        &self.rows
    }

    /// A GitHub-flavoured Markdown table, cells padded so the source lines up too.
    /// `|` in a cell is escaped as `\|` and a line break becomes `<br>`.
    pub fn to_markdown(&self) -> String {
        let esc = |s: &str| {
            s.replace('|', "\\|")
                .replace("\r\n", "<br>")
                .replace(['\n', '\r'], "<br>")
        };
        let header: Vec<String> = self.header.iter().map(|s| esc(s)).collect();
        let rows: Vec<Vec<String>> = self
            .rows
            .iter()
            .map(|r| r.iter().map(|s| esc(s)).collect())
            .collect();
        // The delimiter row needs at least 3 characters (`:-:`).
        let widths: Vec<usize> = self
            .column_widths(&header, &rows)
            .into_iter()
            .map(|w| w.max(3))
            .collect();

        let mut out = String::new();
        let line = |out: &mut String, cells: &[String]| {
            out.push('|');
            for ((cell, &w), &a) in cells.iter().zip(&widths).zip(&self.align) {
                out.push(' ');
                out.push_str(&pad(cell, w, a));
                out.push_str(" |");
            }
            out.push('\n');
        };
        line(&mut out, &header);
        out.push('|');
        for (&w, &a) in widths.iter().zip(&self.align) {
            let dashes = "-".repeat(w);
            let cell = match a {
                Align::Left => format!(":{}", &dashes[1..]),
                Align::Right => format!("{}:", &dashes[1..]),
                Align::Center => format!(":{}:", &dashes[2..]),
            };
            out.push(' ');
            out.push_str(&cell);
            out.push_str(" |");
        }
        out.push('\n');
        for row in &rows {
            line(&mut out, row);
        }
        out
    }

    /// An aligned plain-text table for the terminal. With [`Border::Box`] every line has
    /// the same displayed width; [`Border::Plain`] drops trailing blanks. A line break
    /// inside a cell is shown as a space.
    pub fn to_terminal(&self, border: Border) -> String {
        let flat = |s: &String| s.replace("\r\n", " ").replace(['\n', '\r'], " ");
        let header: Vec<String> = self.header.iter().map(flat).collect();
        let rows: Vec<Vec<String>> = self
            .rows
            .iter()
            .map(|r| r.iter().map(flat).collect())
            .collect();
        let widths = self.column_widths(&header, &rows);

        let mut out = String::new();
        match border {
            Border::Box => {
                let rule = |out: &mut String, l: char, m: char, r: char| {
                    out.push(l);
                    for (j, &w) in widths.iter().enumerate() {
                        if j > 0 {
                            out.push(m);
                        }
                        out.push_str(&"─".repeat(w + 2));
                    }
                    out.push(r);
                    out.push('\n');
                };
                let line = |out: &mut String, cells: &[String], align: &[Align]| {
                    out.push('│');
                    for ((cell, &w), &a) in cells.iter().zip(&widths).zip(align) {
                        out.push(' ');
                        out.push_str(&pad(cell, w, a));
                        out.push_str(" │");
                    }
                    out.push('\n');
                };
                rule(&mut out, '┌', '┬', '┐');
                line(&mut out, &header, &self.align);
                rule(&mut out, '├', '┼', '┤');
                for row in &rows {
                    line(&mut out, row, &self.align);
                }
                rule(&mut out, '└', '┴', '┘');
            }
            Border::Plain => {
                let line = |out: &mut String, cells: &[String]| {
                    let parts: Vec<String> = cells
                        .iter()
                        .zip(&widths)
                        .zip(&self.align)
                        .map(|((c, &w), &a)| pad(c, w, a))
                        .collect();
                    // No trailing blanks from padding the last column.
                    out.push_str(parts.join("  ").trim_end());
                    out.push('\n');
                };
                line(&mut out, &header);
                let rules: Vec<String> = widths.iter().map(|&w| "-".repeat(w)).collect();
                out.push_str(&rules.join("  "));
                out.push('\n');
                for row in &rows {
                    line(&mut out, row);
                }
            }
        }
        out
    }

    fn column_widths(&self, header: &[String], rows: &[Vec<String>]) -> Vec<usize> {
        let mut widths: Vec<usize> = header.iter().map(|h| display_width(h)).collect();
        for row in rows {
            for (w, cell) in widths.iter_mut().zip(row) {
                *w = (*w).max(display_width(cell));
            }
        }
        widths
    }
}

/// Displayed width of `s` in character cells: characters, not bytes, with combining
/// marks (U+0300–036F, U+1AB0–1AFF, U+1DC0–1DFF, U+20D0–20FF, U+FE20–FE2F) and
/// zero-width characters (U+200B–200F, U+2060, U+FEFF) counting zero.
pub fn display_width(s: &str) -> usize {
    s.chars().filter(|&c| !is_zero_width(c)).count()
}

fn is_zero_width(c: char) -> bool {
    matches!(c as u32,
        0x0300..=0x036F
        | 0x1AB0..=0x1AFF
        | 0x1DC0..=0x1DFF
        | 0x20D0..=0x20FF
        | 0xFE20..=0xFE2F
        | 0x200B..=0x200F
        | 0x2060
        | 0xFEFF)
}

fn pad(s: &str, width: usize, align: Align) -> String {
    let fill = width.saturating_sub(display_width(s));
    let (left, right) = match align {
        Align::Left => (0, fill),
        Align::Right => (fill, 0),
        Align::Center => (fill / 2, fill - fill / 2),
    };
    format!("{}{s}{}", " ".repeat(left), " ".repeat(right))
}
