//! Writing results: atomic files, CSV (through the `csv` crate) and JSON.

use std::io::Write;
use std::path::Path;

use anyhow::Context;

/// Writes `image` to `path` as a PNG, atomically ([`write_atomic`]).
pub fn write_png(image: &image::GrayImage, path: &Path) -> anyhow::Result<()> {
    use anyhow::Context;
    let mut png = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .with_context(|| format!("encoding {}", path.display()))?;
    write_atomic(path, &png).with_context(|| format!("writing {}", path.display()))
}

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

/// Writes an experiment's `runs.csv` (`rows`, [`write_csv`]) and `summary.json` (`summary` as
/// pretty JSON) into `out`, atomically.
pub fn write_runs_and_summary<R: serde::Serialize>(
    out: &Path,
    rows: &[R],
    summary: &impl serde::Serialize,
) -> anyhow::Result<()> {
    write_csv(&out.join("runs.csv"), rows)?;
    write_json(&out.join("summary.json"), summary)
}

/// Writes `value` to `path` as pretty JSON, atomically.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> anyhow::Result<()> {
    let json = serde_json::to_string_pretty(value)?;
    write_atomic(path, json.as_bytes()).with_context(|| format!("writing {}", path.display()))
}

/// The command line this process was started with, space-separated: what result files record
/// as the command that made them.
pub fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

/// `rows` as CSV text: a header of the field names, then one line per row. The `csv` crate
/// quotes a field only where it needs it (a comma, a quote, a line break).
pub fn csv_text<R: serde::Serialize>(rows: &[R]) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::WriterBuilder::new()
        .quote_style(csv::QuoteStyle::Necessary)
        .from_writer(Vec::new());
    for r in rows {
        w.serialize(r)?;
    }
    w.into_inner()
        .map_err(|e| anyhow::anyhow!("cannot finish the CSV text: {}", e.error()))
}

/// Writes `rows` to `path` as CSV ([`csv_text`]), atomically.
pub fn write_csv<R: serde::Serialize>(path: &Path, rows: &[R]) -> anyhow::Result<()> {
    write_atomic(path, &csv_text(rows)?).with_context(|| format!("writing {}", path.display()))
}

/// The rows of the CSV file at `path`, each read by its header's column names.
pub fn read_csv<R: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<Vec<R>> {
    let mut r =
        csv::Reader::from_path(path).with_context(|| format!("cannot read {}", path.display()))?;
    r.deserialize()
        .enumerate()
        .map(|(i, row)| row.with_context(|| format!("{} row {}", path.display(), i + 1)))
        .collect()
}

/// Writes one line per item of `items` with `line`, newline-separated and without a newline
/// after the last (the caller's `println!` ends it): the console text of a summary.
pub fn write_lines<T>(
    f: &mut std::fmt::Formatter<'_>,
    items: impl IntoIterator<Item = T>,
    mut line: impl FnMut(&mut std::fmt::Formatter<'_>, T) -> std::fmt::Result,
) -> std::fmt::Result {
    for (i, item) in items.into_iter().enumerate() {
        if i > 0 {
            writeln!(f)?;
        }
        line(f, item)?;
    }
    Ok(())
}

/// CSV cell formats: `#[serde(serialize_with = "…")]` helpers that write a number with a fixed
/// count of decimals (`{:.N}`), or an absent one as an empty cell; reading takes any number.
pub mod cell {
    use serde::Serializer;

    /// `v` with `D` decimals.
    pub fn fixed<const D: usize, S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&format_args!("{v:.D$}"))
    }

    /// `v` with `D` decimals, or an empty cell.
    pub fn opt<const D: usize, S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(v) => s.collect_str(&format_args!("{v:.D$}")),
            None => s.serialize_str(""),
        }
    }

    /// `v` as its shortest exact decimal (`{}`), or an empty cell.
    pub fn shortest<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(v) => s.collect_str(v),
            None => s.serialize_str(""),
        }
    }

    /// The values with `D` decimals each, space-separated, in one cell.
    pub fn list<const D: usize>(v: &[f64]) -> String {
        v.iter()
            .map(|e| format!("{e:.D$}"))
            .collect::<Vec<_>>()
            .join(" ")
    }
}
