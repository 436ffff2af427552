//! Atomic file writes and the output directory of a run.
//!
//! A file is written to a temporary name in its own directory (`.NAME.tmp-PID-N`), flushed
//! to disk and renamed over the target; a rename within one directory is atomic on the
//! file systems we run on, so another tool reading `report.json` sees the old file or
//! the new one, never half of one. On error the temporary file is removed.

use super::{CsvTable, LinePlot, ReportError};
use serde::Serialize;
use std::fs;
use std::io::Write;
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Distinguishes temporary files of concurrent writes from one process.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Write `bytes` to `path` atomically (temporary file in the same directory, then
/// rename), replacing any existing file. The directory must exist.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    let write_err = |source| ReportError::Write {
        path: path.to_path_buf(),
        source,
    };
    let file_name = path.file_name().ok_or_else(|| {
        write_err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "the path does not name a file",
        ))
    })?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut temp_name = std::ffi::OsString::from(".");
    temp_name.push(file_name);
    temp_name.push(format!(".tmp-{}-{n}", std::process::id()));
    let temp = dir.join(temp_name);

    let result = (|| {
        let mut f = fs::File::create(&temp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&temp, path)
    })();
    if let Err(source) = result {
        let _ = fs::remove_file(&temp);
        return Err(write_err(source));
    }
    // Persist the rename itself; not every platform can open a directory, so best effort.
    if let Ok(d) = fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Write `value` as pretty-printed JSON (two-space indent, trailing newline) to `path`
/// atomically. A value that serde_json cannot write (a map with non-string keys) is an
/// error naming the path; note that serde_json writes a NaN or ±∞ `f64` as `null`.
pub fn write_json_pretty<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<(), ReportError> {
    let mut text = serde_json::to_string_pretty(value).map_err(|source| ReportError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

/// The output directory of one run (`results/<problem stem>/` by default): creates it,
/// writes named files in it atomically and remembers what it wrote, in order, for the
/// terminal summary.
#[derive(Debug, Clone)]
pub struct OutputDir {
    root: PathBuf,
    written: Vec<PathBuf>,
}

impl OutputDir {
    /// Create `root` (and its parents) if needed.
    pub fn create(root: impl Into<PathBuf>) -> Result<Self, ReportError> {
        let root = root.into();
        fs::create_dir_all(&root).map_err(|source| ReportError::CreateDir {
            path: root.clone(),
            source,
        })?;
        Ok(Self {
            root,
            written: Vec::new(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.root
    }

    /// The files written so far, as `root.join(name)`, in the order first written; a
    /// file written twice is listed once.
    pub fn written(&self) -> &[PathBuf] {
        &self.written
    }

    /// One line per file written: `wrote results/mach8_flex/report.json`.
    pub fn summary(&self) -> String {
        self.written
            .iter()
            .map(|p| format!("wrote {}\n", p.display()))
            .collect()
    }

    /// Write `bytes` to `name` inside the directory. `name` is a relative path of plain
    /// components (`report.json`, `plots/mu.svg`); missing subdirectories are created.
    pub fn write_bytes(&mut self, name: &str, bytes: &[u8]) -> Result<PathBuf, ReportError> {
        let path = self.target(name)?;
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent).map_err(|source| ReportError::CreateDir {
                path: parent.to_path_buf(),
                source,
            })?;
        }
        write_atomic(&path, bytes)?;
        self.record(&path);
        Ok(path)
    }

    pub fn write_str(&mut self, name: &str, text: &str) -> Result<PathBuf, ReportError> {
        self.write_bytes(name, text.as_bytes())
    }

    /// Pretty-printed JSON, see [`write_json_pretty`].
    pub fn write_json<T: Serialize + ?Sized>(
        &mut self,
        name: &str,
        value: &T,
    ) -> Result<PathBuf, ReportError> {
        let path = self.target(name)?;
        let mut text = serde_json::to_string_pretty(value)
            .map_err(|source| ReportError::Json { path, source })?;
        text.push('\n');
        self.write_bytes(name, text.as_bytes())
    }

    pub fn write_csv(&mut self, name: &str, table: &CsvTable) -> Result<PathBuf, ReportError> {
        self.write_bytes(name, table.to_csv_string().as_bytes())
    }

    pub fn write_svg(&mut self, name: &str, plot: &LinePlot) -> Result<PathBuf, ReportError> {
        self.write_bytes(name, plot.to_svg().as_bytes())
    }

    fn target(&self, name: &str) -> Result<PathBuf, ReportError> {
        let bad = |why| ReportError::BadName {
            name: name.to_string(),
            why,
        };
        let rel = Path::new(name);
        if name.is_empty() {
            return Err(bad("it is empty"));
        }
        if !rel.components().all(|c| matches!(c, Component::Normal(_))) {
            return Err(bad(
                "it must be a relative path inside the output directory, without `..`",
            ));
        }
        if name.ends_with('/') || name.ends_with('\\') {
            return Err(bad("it names a directory, not a file"));
        }
        Ok(self.root.join(rel))
    }

    fn record(&mut self, path: &Path) {
        if !self.written.iter().any(|p| p == path) {
            self.written.push(path.to_path_buf());
        }
    }
}
