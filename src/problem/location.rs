//! Where in a problem file something is: byte spans from the TOML parser turned into
//! 1-based line and column, and the input error that names file, line, column, field
//! and what would be valid.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// Bad input: always says where (file:line:column), which field, and what would be valid.
#[derive(Debug, Clone, PartialEq)]
pub struct InputError {
    pub file: PathBuf,
    pub line: usize,
    pub column: usize,
    /// dotted path of the field, e.g. `parameters[3].range`
    pub field: String,
    /// what is wrong and what would be valid
    pub message: String,
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}: {}",
            self.file.display(),
            self.line,
            self.column,
            if self.field.is_empty() {
                "(document)"
            } else {
                &self.field
            },
            self.message
        )
    }
}

impl std::error::Error for InputError {}

/// The source text of a problem file, for turning byte offsets into lines and columns.
#[derive(Debug, Clone)]
pub struct Source<'a> {
    pub path: &'a Path,
    pub text: &'a str,
}

impl<'a> Source<'a> {
    pub fn new(path: &'a Path, text: &'a str) -> Self {
        Self { path, text }
    }

    /// 1-based (line, column) of a byte offset; the column counts characters.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let before = &self.text[..floor_char_boundary(self.text, offset)];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
        let column = before[line_start..].chars().count() + 1;
        (line, column)
    }

    /// An error at a byte span.
    pub fn error(
        &self,
        span: Range<usize>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> InputError {
        let (line, column) = self.line_col(span.start);
        InputError {
            file: self.path.to_path_buf(),
            line,
            column,
            field: field.into(),
            message: message.into(),
        }
    }
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_are_one_based_and_count_characters() {
        let text = "a = 1\nδb = 2\n";
        let s = Source::new(Path::new("x.toml"), text);
        assert_eq!(s.line_col(0), (1, 1));
        assert_eq!(s.line_col(4), (1, 5));
        assert_eq!(s.line_col(6), (2, 1));
        // 'b' follows a two-byte δ
        assert_eq!(s.line_col(8), (2, 2));
        assert_eq!(s.line_col(10_000), (3, 1));
    }
}
