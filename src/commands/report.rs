//! `tacpalm report`: assembles `results/REPORT.md` from the latest experiment outputs under
//! `results/` (each experiment's `summary.json` or table), with the paper's numbers beside
//! ours and links to every figure (PNG and SVG). It reruns nothing: it reads what the
//! experiments last wrote, and names the command for anything missing.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde_json::Value;

use crate::experiments::pose_estimation::Table2Record;
use crate::output::{read_csv, write_atomic};
use crate::paper::{GRASP_SUCCESS_PCT, PLACEMENT_PCT, table2};

/// Options of `report`.
#[derive(Debug, Clone, clap::Args)]
pub struct ReportArgs {
    /// The results folder the experiments wrote into.
    #[arg(long, default_value = "results")]
    pub results: PathBuf,
    /// Where to write the report.
    #[arg(long, default_value = "results/REPORT.md")]
    pub out: PathBuf,
}

/// What `report` wrote, and the sections that had no results yet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportSummary {
    /// The report written.
    pub out: PathBuf,
    /// Titles of the sections without results.
    pub missing: Vec<String>,
}

impl std::fmt::Display for ReportSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "wrote {}", self.out.display())?;
        if !self.missing.is_empty() {
            write!(f, "\n  not run yet: {}", self.missing.join(", "))?;
        }
        Ok(())
    }
}

/// Writes the report.
pub fn report(args: &ReportArgs) -> Result<ReportSummary> {
    let dir = &args.results;
    let mut md = String::from(
        "# TacPalm results against the paper\n\nAssembled by `tacpalm report` from the latest outputs under `results/`; each section names the command that makes its numbers, and the discussion of each experiment is in its own file (`results/*.md`). All measurements are on the synthetic world; the paper's are on the real robot.\n",
    );
    let mut missing = Vec::new();
    let sections: [(&str, &str, Section); 6] = [
        (
            "Light contact",
            "tacpalm experiment light-contact --out results/light-contact/touch-then-press",
            light_contact,
        ),
        (
            "Pose estimation (Table 2)",
            "tacpalm eval --models assets/models/m1 --models assets/models/m2 --models assets/models/m3 --data data/sensor-a --out results/table2",
            pose_estimation,
        ),
        (
            "Pre-grasp adjustment (Fig. 12)",
            "tacpalm experiment pose-adjustment --out results/pose-adjustment",
            pose_adjustment,
        ),
        (
            "Grasp stability (Fig. 13)",
            "tacpalm experiment grasp-stability --out results/grasp-stability",
            grasp_stability,
        ),
        (
            "Placement (Fig. 14)",
            "tacpalm experiment placement --out results/placement",
            placement,
        ),
        (
            "Robustness under injected faults",
            "tacpalm experiment robustness --out results/robustness",
            robustness,
        ),
    ];
    for (title, command, section) in sections {
        let _ = write!(md, "\n## {title}\n\n`{command}`\n\n");
        match section(dir) {
            Ok(body) => md.push_str(&body),
            Err(e) => {
                let _ = writeln!(md, "Not run yet ({e:#}): run the command above.");
                missing.push(title.to_string());
            }
        }
    }
    md.push_str("\n## Speed\n\n");
    md.push_str(&speed(dir));
    write_atomic(&args.out, md.as_bytes())
        .with_context(|| format!("writing {}", args.out.display()))?;
    Ok(ReportSummary {
        out: args.out.clone(),
        missing,
    })
}

/// A section: its Markdown body from the results folder.
type Section = fn(&Path) -> Result<String>;

fn json(path: &Path) -> Result<Value> {
    let text = std::fs::read_to_string(path).with_context(|| format!("no {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not valid JSON", path.display()))
}

fn num(v: &Value, key: &str) -> Option<f64> {
    v.get(key).and_then(Value::as_f64)
}

fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "—".into(), |v| format!("{v:.digits$}"))
}

/// Links to the figures in `folder` (relative to the report), PNG and SVG where present.
fn figures(dir: &Path, folder: &str) -> String {
    let Ok(entries) = std::fs::read_dir(dir.join(folder)) else {
        return String::new();
    };
    let mut names: Vec<String> = entries
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.ends_with(".png") || n.ends_with(".svg"))
        .collect();
    names.sort();
    if names.is_empty() {
        return String::new();
    }
    let links: Vec<String> = names
        .iter()
        .map(|n| format!("[{n}]({folder}/{n})"))
        .collect();
    format!("\nFigures: {}\n", links.join(", "))
}

fn light_contact(dir: &Path) -> Result<String> {
    let mut out = String::from(
        "| method | detected | contact depth in 2–4 mm | mean depth, mm | range, mm |\n| --- | --- | --- | --- | --- |\n",
    );
    for (name, folder) in [
        (
            "touch-then-press (default)",
            "light-contact/touch-then-press",
        ),
        ("paper threshold", "light-contact/paper-threshold"),
    ] {
        let s = json(&dir.join(folder).join("summary.json"))?;
        let _ = writeln!(
            out,
            "| {name} | {}/{} | {}/{} | {} | {}–{} |",
            fmt(num(&s, "detected"), 0),
            fmt(num(&s, "trials"), 0),
            fmt(num(&s, "within_ideal"), 0),
            fmt(num(&s, "detected"), 0),
            fmt(num(&s, "mean_depth_mm"), 2),
            fmt(num(&s, "min_depth_mm"), 2),
            fmt(num(&s, "max_depth_mm"), 2),
        );
    }
    out.push_str("| paper (real robot) | all | all | 2.9 | 2–4 |\n");
    out.push_str(&figures(dir, "light-contact/touch-then-press"));
    Ok(out)
}

/// The M3 rows of a `table2.csv`.
fn m3_rows(path: &Path) -> Result<Vec<Table2Record>> {
    let rows: Vec<Table2Record> = read_csv(path)?;
    Ok(rows.into_iter().filter(|r| r.model_set == "M3").collect())
}

fn pose_estimation(dir: &Path) -> Result<String> {
    let path = dir.join("table2/table2.csv");
    if !path.is_file() {
        anyhow::bail!("no {}", path.display());
    }
    let rows = m3_rows(&path)?;
    // The estimates averaged over mirrored frames (what the strategy scenes use), if evaluated.
    let mirrored_rows = m3_rows(&dir.join("table2-mirrored/table2.csv")).unwrap_or_default();
    let mut out = String::from(if mirrored_rows.is_empty() {
        "MAE per held-out test object, M3 (ours / paper):\n\n| object | X, mm | Y, mm | yaw, ° |\n| --- | --- | --- | --- |\n"
    } else {
        "MAE per held-out test object, M3 (ours / ours averaged over the frame's mirror images, `tacpalm eval --mirror … --out results/table2-mirrored` / paper; the strategy scenes estimate from the frame alone, with M2):\n\n| object | X, mm | Y, mm | yaw, ° |\n| --- | --- | --- | --- |\n"
    });
    for f in &rows {
        let twin = mirrored_rows.iter().find(|m| m.object == f.object);
        let paper = table2(&f.object, "M3");
        let cell = |pick: fn(&Table2Record) -> Option<f64>, p: Option<f64>| match (pick(f), p) {
            (None, None) => "—".to_string(),
            (o, p) if twin.is_some() => {
                format!(
                    "{} / {} / {}",
                    fmt(o, 2),
                    fmt(twin.and_then(pick), 2),
                    fmt(p, 2)
                )
            }
            (o, p) => format!("{} / {}", fmt(o, 2), fmt(p, 2)),
        };
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} |",
            f.object,
            cell(|r| r.x_mae_mm, paper.and_then(|p| p.x_mm)),
            cell(|r| r.y_mae_mm, paper.and_then(|p| p.y_mm)),
            cell(|r| r.yaw_mae_deg, paper.and_then(|p| p.yaw_deg)),
        );
    }
    out.push_str(&figures(dir, "table2"));
    Ok(out)
}

fn pose_adjustment(dir: &Path) -> Result<String> {
    let s = json(&dir.join("pose-adjustment/summary.json"))?;
    let mut out = String::from(
        "| object | reached grasp pose | median moves | median offset after touch 1 / 2 / 3, mm | width error mean / max, mm | centring error mean / max, mm |\n| --- | --- | --- | --- | --- | --- |\n",
    );
    let pair = |v: &Value| {
        v.as_array()
            .filter(|a| a.len() == 2)
            .map_or("—".into(), |a| {
                format!("{} / {}", fmt(a[0].as_f64(), 2), fmt(a[1].as_f64(), 2))
            })
    };
    for row in listed(&s, "objects").context("a list of objects")? {
        let offsets: Vec<String> = row["median_offset_mm"]
            .as_array()
            .map(|a| a.iter().map(|v| fmt(v.as_f64(), 2)).collect())
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "| {} | {}/{} | {} | {} | {} | {} |",
            row["object"].as_str().unwrap_or("?"),
            fmt(num(row, "reached"), 0),
            fmt(num(row, "runs"), 0),
            fmt(num(row, "median_moves"), 1),
            if offsets.is_empty() {
                "—".into()
            } else {
                offsets.join(" / ")
            },
            pair(&row["width_error_mm"]),
            pair(&row["centring_error_mm"]),
        );
    }
    out.push_str(
        "\nAims (issue 4; the paper shows these runs in Fig. 12): the curved servo converges within 2 adjustments in the median run; width and centring errors ≤ 1 mm.\n",
    );
    out.push_str(&figures(dir, "pose-adjustment"));
    Ok(out)
}

/// The list under `key` of a summary that names its sensor (`{"sensor": …, key: […]}`), or
/// the summary itself where it is a bare list (written before sensors were named).
fn listed<'a>(s: &'a Value, key: &str) -> Option<&'a Vec<Value>> {
    s.get(key).unwrap_or(s).as_array()
}

/// The `all` rows of a per-group summary, in its order.
fn all_rows(s: &Value) -> Result<Vec<&Value>> {
    Ok(listed(s, "groups")
        .context("a list of summaries")?
        .iter()
        .filter(|r| r["object"] == "all")
        .collect())
}

fn grasp_stability(dir: &Path) -> Result<String> {
    let s = json(&dir.join("grasp-stability/summary.json"))?;
    let mut out = String::from(
        "| group | grasps | success, ours | success, paper | median end pressure, kPa | median peak force, N | deepest press, mm |\n| --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for row in all_rows(&s)? {
        let group = row["group"].as_str().unwrap_or("?");
        let paper = GRASP_SUCCESS_PCT.iter().find(|(g, _)| *g == group);
        let _ = writeln!(
            out,
            "| {group} | {} | {} % | {} | {} | {} | {} |",
            fmt(num(row, "runs"), 0),
            fmt(num(row, "rate").map(|r| 100.0 * r), 1),
            paper.map_or("—".into(), |(_, p)| format!("{p} %")),
            fmt(num(row, "median_pressure_kpa"), 1),
            fmt(num(row, "median_peak_force_n"), 2),
            fmt(num(row, "max_indentation_mm"), 2),
        );
    }
    out.push_str(&figures(dir, "grasp-stability"));
    Ok(out)
}

fn placement(dir: &Path) -> Result<String> {
    let s = json(&dir.join("placement/summary.json"))?;
    let mut out = String::from(
        "| group | trials | held grasps | placed, % of held (ours) | paper | deepest indentation, mm |\n| --- | --- | --- | --- | --- | --- |\n",
    );
    for row in all_rows(&s)? {
        let group = row["group"].as_str().unwrap_or("?");
        let paper = PLACEMENT_PCT.iter().find(|(g, _)| *g == group);
        let _ = writeln!(
            out,
            "| {group} | {} | {} | {} % | {} | {} |",
            fmt(num(row, "runs"), 0),
            fmt(num(row, "grasped"), 0),
            fmt(num(row, "rate_of_grasped").map(|r| 100.0 * r), 1),
            paper.map_or("—".into(), |(_, p)| format!("{p} %")),
            fmt(num(row, "max_indentation_mm"), 2),
        );
    }
    out.push_str(&figures(dir, "placement"));
    Ok(out)
}

fn robustness(dir: &Path) -> Result<String> {
    let s = json(&dir.join("robustness/summary.json"))?;
    let mut out = String::from(
        "The paper has no such experiment.\n\n| fault | grasp success | dropped | safe stops / stops | unsafe |\n| --- | --- | --- | --- | --- |\n",
    );
    for row in listed(&s, "faults").context("a list of faults")? {
        let _ = writeln!(
            out,
            "| {} | {}/{} ({} %) | {} | {}/{} | {} |",
            row["fault"].as_str().unwrap_or("?"),
            fmt(num(row, "successes"), 0),
            fmt(num(row, "trials"), 0),
            fmt(num(row, "success_rate").map(|r| 100.0 * r), 1),
            fmt(num(row, "dropped"), 0),
            fmt(num(row, "safe_stops"), 0),
            fmt(num(row, "stops"), 0),
            fmt(num(row, "unsafe_endings"), 0),
        );
    }
    out.push_str(&figures(dir, "robustness"));
    Ok(out)
}

fn speed(dir: &Path) -> String {
    let mut out = String::from("| benchmark | measured | aim |\n| --- | --- | --- |\n");
    match json(&dir.join("bench/grasp_stability.json")) {
        Ok(g) => {
            let _ = writeln!(
                out,
                "| whole grasp-stability experiment (`tacpalm bench grasp-stability`) | {} s for {} grasps on {} cores{} | ≤ 60 s |",
                fmt(num(&g, "wall_s"), 1),
                fmt(num(&g, "grasps"), 0),
                fmt(num(&g, "cpus"), 0),
                g["cpu"]
                    .as_str()
                    .map(|c| format!(" ({c})"))
                    .unwrap_or_default(),
            );
        }
        Err(e) => {
            let _ = writeln!(out, "| grasp-stability | not run ({e:#}) | ≤ 60 s |");
        }
    }
    match json(&dir.join("bench/frame_path.json")) {
        Ok(f) => {
            let ours = &f["tacpalm"];
            let python = &f["python"];
            let _ = writeln!(
                out,
                "| per-frame path at {}×{} (`bench/frame_path.py`): frame / touching frame | {} / {} ms (Python {} / {} ms) | ≤ 2 ms |",
                ours["frame"][0],
                ours["frame"][1],
                fmt(num(ours, "frame_ms"), 3),
                fmt(num(ours, "touching_frame_ms"), 3),
                fmt(num(python, "frame_ms"), 3),
                fmt(num(python, "touching_frame_ms"), 3),
            );
        }
        Err(e) => {
            let _ = writeln!(out, "| per-frame path | not run ({e:#}) | ≤ 2 ms |");
        }
    }
    out.push_str("\nDetails and the machine: `BENCHMARKS.md`.\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::csv_text;

    #[test]
    fn table2_cells_round_once_as_the_eval_table_does() {
        // The value behind an older CSV's "1.0850": rounded once it is 1.08, as table2.md says.
        let mae = 1.084_966_f64;
        let row = Table2Record {
            model_set: "M3".into(),
            object: "hemisphere-45".into(),
            frames: 3,
            shape_accuracy: Some(1.0),
            x_mae_mm: Some(mae),
            y_mae_mm: None,
            z_mae_mm: None,
            rx_mae_deg: None,
            ry_mae_deg: None,
            yaw_mae_deg: Some(0.25),
            sensor: None,
        };
        let text = String::from_utf8(csv_text(&[row]).unwrap()).unwrap();
        assert_eq!(
            text,
            "model_set,object,frames,shape_accuracy,x_mae_mm,y_mae_mm,z_mae_mm,rx_mae_deg,\
             ry_mae_deg,yaw_mae_deg,sensor\nM3,hemisphere-45,3,1.0000,1.084966,,,,,0.25,\n"
        );
        // A table written before the depth and tilt columns reads as it did.
        let old = "model_set,object,frames,shape_accuracy,x_mae_mm,y_mae_mm,yaw_mae_deg\n\
                   M3,hemisphere-45,3,1.0000,1.084966,,0.25\n";
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("old.csv"), old).unwrap();
        let back = m3_rows(&dir.path().join("old.csv")).unwrap();
        assert_eq!((back[0].z_mae_mm, back[0].yaw_mae_deg), (None, Some(0.25)));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("table2.csv");
        std::fs::write(&path, text).unwrap();
        let back = m3_rows(&path).unwrap();
        assert_eq!(fmt(back[0].x_mae_mm, 2), "1.08");
        assert_eq!((back[0].y_mae_mm, back[0].yaw_mae_deg), (None, Some(0.25)));
    }

    #[test]
    fn the_committed_table_is_written_back_byte_for_byte() {
        // `tacpalm eval` writes what `tacpalm report` reads, through the same record.
        for path in [
            "results/table2/table2.csv",
            "results/table2-mirrored/table2.csv",
        ] {
            let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
            let rows: Vec<Table2Record> = read_csv(&path).unwrap();
            let bytes = std::fs::read(&path).unwrap();
            assert_eq!(csv_text(&rows).unwrap(), bytes, "{}", path.display());
        }
    }
}
