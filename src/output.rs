//! Writing results: atomic files and output folders.

use std::io::Write;
use std::path::Path;

use anyhow::Context;

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, so a
/// crash never leaves a half-written file. Creates the folder if needed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::other(format!("{} is not a file path", path.display())))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// Writes an experiment's `runs.csv` (the text `csv`) and `summary.json` (`summary` as
/// pretty JSON) into `out`, atomically.
pub fn write_runs_and_summary(
    out: &Path,
    csv: &str,
    summary: &impl serde::Serialize,
) -> anyhow::Result<()> {
    write_atomic(&out.join("runs.csv"), csv.as_bytes())
        .with_context(|| format!("writing {}", out.join("runs.csv").display()))?;
    let json = serde_json::to_string_pretty(summary)?;
    write_atomic(&out.join("summary.json"), json.as_bytes())
        .with_context(|| format!("writing {}", out.join("summary.json").display()))
}

/// A CSV cell: the value with three decimals, or empty when absent.
pub fn csv_opt(v: Option<f64>) -> String {
    v.map_or_else(String::new, |v| format!("{v:.3}"))
}
