//! `hsv-synth design --quiet` run on a problem given as text, in a directory of its own:
//! its exit code, what it printed and its report.json (the directory goes with it).

use std::path::PathBuf;

pub struct DesignRun {
    pub code: Option<i32>,
    /// stdout then stderr
    pub text: String,
    pub report: serde_json::Value,
    dir: PathBuf,
}

impl Drop for DesignRun {
    fn drop(&mut self) {
        std::fs::remove_dir_all(&self.dir).ok();
    }
}

/// Writes `toml` as `<name>.toml` in a fresh directory and designs it there.
pub fn design(name: &str, toml: &str) -> DesignRun {
    let dir = std::env::temp_dir().join(format!("hsv_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, toml).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hsv-synth"))
        .args(["design", "--quiet", "--out"])
        .arg(dir.join("out"))
        .arg(&file)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    let report = std::fs::read_to_string(dir.join("out/report.json"))
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok())
        .unwrap_or(serde_json::Value::Null);
    DesignRun {
        code: out.status.code(),
        text,
        report,
        dir,
    }
}
