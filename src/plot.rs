//! Figures (plotters, with the bundled DejaVu Sans so no system fonts are needed).

use std::path::Path;
use std::sync::Once;

use anyhow::{Context, Result, anyhow};
use image::ImageEncoder;
use plotters::prelude::*;

use crate::output::write_atomic;

static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bundled font is valid; if registration somehow failed, text is skipped.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Width and height of figures, pixels.
const SIZE: (u32, u32) = (900, 560);

/// Largest magnitude an axis of a figure reaches, in the axis's unit: values beyond it are
/// drawn at it. The plotting library's tick computation loops without end on an infinite
/// range and for a very long time on absurd ones; no value a figure of ours shows comes near.
const AXIS_LIMIT: f64 = 1e6;

/// `v` clamped to ±[`AXIS_LIMIT`], or `None` if it is NaN or infinite (not drawn).
fn plottable(v: f64) -> Option<f64> {
    v.is_finite().then(|| v.clamp(-AXIS_LIMIT, AXIS_LIMIT))
}

/// An axis range from `lo` to `hi` that the plotting library can always tick: both ends
/// finite and within ±[`AXIS_LIMIT`] (a non-finite end becomes `fallback`'s), and at least
/// `min_width` wide (widened about the middle).
fn axis_range(lo: f64, hi: f64, min_width: f64, fallback: (f64, f64)) -> std::ops::Range<f64> {
    let lo = plottable(lo).unwrap_or(fallback.0);
    let hi = plottable(hi).unwrap_or(fallback.1);
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    let min_width = plottable(min_width).filter(|w| *w > 0.0).unwrap_or(1.0);
    if hi - lo >= min_width {
        return lo..hi;
    }
    let mid = lo / 2.0 + hi / 2.0;
    (mid - min_width / 2.0)..(mid + min_width / 2.0)
}

/// The pairs of `points` with both values plottable ([`plottable`]), clamped.
fn plottable_points(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    points
        .iter()
        .filter_map(|&(a, b)| plottable(a).zip(plottable(b)))
        .collect()
}

/// Draws one figure twice, with the same code: as PNG at `path` and as SVG beside it
/// (`path` with the extension `svg`). The body is expanded once per backend.
macro_rules! figure {
    ($path:expr, $size:expr, |$root:ident| $body:block) => {{
        let (path, size): (&Path, (u32, u32)) = ($path, $size);
        save_png_sized(path, size, |$root| $body)?;
        save_svg_sized(&path.with_extension("svg"), size, |$root| $body)
    }};
}

/// A white page, the figure drawn on it by `draw`, and the page finished, on any backend.
fn paint<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    draw: impl FnOnce(&DrawingArea<DB, plotters::coord::Shift>) -> Result<()>,
) -> Result<()> {
    root.fill(&WHITE).map_err(|e| anyhow!("drawing: {e}"))?;
    draw(&root)?;
    root.present().map_err(|e| anyhow!("drawing: {e}"))
}

/// Renders a figure with `draw` into an SVG document and writes it, atomically.
fn save_svg_sized(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend, plotters::coord::Shift>) -> Result<()>,
) -> Result<()> {
    let mut svg = String::new();
    paint(
        SVGBackend::with_string(&mut svg, size).into_drawing_area(),
        draw,
    )?;
    write_atomic(path, svg.as_bytes()).with_context(|| format!("writing {}", path.display()))
}

/// Renders a figure with `draw` into an RGB buffer at `size` (width, height) pixels and writes
/// it as PNG, atomically.
fn save_png_sized(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend, plotters::coord::Shift>) -> Result<()>,
) -> Result<()> {
    register_font();
    let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
    paint(
        BitMapBackend::with_buffer(&mut buf, size).into_drawing_area(),
        draw,
    )?;
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(&buf, size.0, size.1, image::ExtendedColorType::Rgb8)
        .context("encoding PNG")?;
    write_atomic(path, &png).with_context(|| format!("writing {}", path.display()))
}

/// Histogram of contact depths (true indentation where the palm stopped, mm) in 0.1 mm bins, with the ideal band shaded and the mean
/// marked — the synthetic counterpart of the paper's Fig. 11a.
pub fn depth_histogram(
    path: &Path,
    depths: &[f64],
    trials: usize,
    ideal: (f64, f64),
    mean: f64,
) -> Result<()> {
    const BIN: f64 = 0.1;
    /// Widest histogram drawn, mm (1000 bins); depths beyond fall in the end bins.
    const SPAN_MM: f64 = 100.0;
    let detected = depths.len();
    let depths: Vec<f64> = depths
        .iter()
        .filter_map(|&d| plottable(d).map(|d| d.clamp(-SPAN_MM, SPAN_MM)))
        .collect();
    let x_max = depths.iter().copied().fold(5.0f64, f64::max).ceil();
    let x_min = depths.iter().copied().fold(0.0f64, f64::min).floor();
    let x_min = x_min.max(x_max - SPAN_MM);
    let nbins = ((x_max - x_min) / BIN).round() as usize;
    let mut counts = vec![0u32; nbins.max(1)];
    for &d in &depths {
        let i = (((d - x_min) / BIN).floor().max(0.0) as usize).min(counts.len() - 1);
        counts[i] += 1;
    }
    let y_max = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 1.15;
    let (mean_x, band) = (
        plottable(mean).unwrap_or(0.0).clamp(x_min, x_max),
        (
            plottable(ideal.0).unwrap_or(0.0).clamp(x_min, x_max),
            plottable(ideal.1).unwrap_or(0.0).clamp(x_min, x_max),
        ),
    );
    figure!(path, SIZE, |root| {
        let e = |e: DrawingAreaErrorKind<_>| anyhow!("drawing: {e}");
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Light contact: true contact depth ({detected} of {trials} detected, mean {mean:.2} mm)"
                ),
                ("sans-serif", 22),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(55)
            .build_cartesian_2d(x_min..x_max, 0.0..y_max)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("indentation where the palm stopped (mm)")
            .y_desc("trials")
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(e)?;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(band.0, 0.0), (band.1, y_max)],
                RGBColor(200, 235, 200).filled(),
            )))
            .map_err(e)?
            .label(format!("ideal {}–{} mm", ideal.0, ideal.1))
            .legend(|(x, y)| {
                Rectangle::new(
                    [(x, y - 5), (x + 15, y + 5)],
                    RGBColor(200, 235, 200).filled(),
                )
            });
        chart
            .draw_series(
                counts
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| **c > 0)
                    .map(|(i, &c)| {
                        let x0 = x_min + i as f64 * BIN;
                        Rectangle::new(
                            [(x0, 0.0), (x0 + BIN, c as f64)],
                            RGBColor(60, 100, 170).filled(),
                        )
                    }),
            )
            .map_err(e)?;
        chart
            .draw_series(LineSeries::new(
                [(mean_x, 0.0), (mean_x, y_max)],
                RED.stroke_width(2),
            ))
            .map_err(e)?
            .label("mean")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 15, y)], RED.stroke_width(2)));
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.9))
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(e)?;
        Ok(())
    })
}

/// One panel of [`predicted_vs_true`]: a target's name with its unit, and (true, predicted)
/// pairs.
pub struct Panel {
    /// Axis title, e.g. "X (mm)".
    pub title: String,
    /// Points (true, predicted), in the title's unit.
    pub points: Vec<(f64, f64)>,
}

/// Predicted against true value per target, side by side, with the identity line — the
/// synthetic counterpart of the paper's Fig. 10.
pub fn predicted_vs_true(path: &Path, caption: &str, panels: &[Panel]) -> Result<()> {
    let width = 420 * panels.len().max(1) as u32;
    figure!(path, (width, 460), |root| {
        let e = |e: DrawingAreaErrorKind<_>| anyhow!("drawing: {e}");
        let root = root.titled(caption, ("sans-serif", 20)).map_err(e)?;
        for (area, panel) in root
            .split_evenly((1, panels.len().max(1)))
            .iter()
            .zip(panels)
        {
            let points = plottable_points(&panel.points);
            let (lo, hi) = points.iter().fold((0.0f64, 0.0f64), |(lo, hi), &(t, p)| {
                (lo.min(t).min(p), hi.max(t).max(p))
            });
            let pad = ((hi - lo) * 0.05).max(0.5);
            let range = axis_range(lo - pad, hi + pad, 1.0, (-1.0, 1.0));
            let mut chart = ChartBuilder::on(area)
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(range.clone(), range.clone())
                .map_err(e)?;
            chart
                .configure_mesh()
                .x_desc(format!("true {}", panel.title))
                .y_desc(format!("predicted {}", panel.title))
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(e)?;
            chart
                .draw_series(
                    points
                        .iter()
                        .map(|&p| Circle::new(p, 2, RGBColor(60, 100, 170).mix(0.5).filled())),
                )
                .map_err(e)?;
            chart
                .draw_series(LineSeries::new(
                    [(range.start, range.start), (range.end, range.end)],
                    RED.stroke_width(1),
                ))
                .map_err(e)?;
        }
        Ok(())
    })
}

/// One run's errors at each touch, for [`adjustment_errors`].
pub struct ErrorSeries {
    /// `family-size`.
    pub object: String,
    /// Offset error at each touch, mm.
    pub offset_mm: Vec<f64>,
    /// Yaw error at each touch, degrees (empty for objects without a yaw).
    pub yaw_deg: Vec<f64>,
}

/// Picks one error list out of a run.
type Pick = fn(&ErrorSeries) -> &Vec<f64>;

/// Colours for objects, in order of first appearance.
const PALETTE: [RGBColor; 4] = [
    RGBColor(60, 100, 170),
    RGBColor(200, 90, 40),
    RGBColor(50, 150, 80),
    RGBColor(140, 70, 160),
];

/// Colours for the bars of a grouped chart: the palette, then grey (the last of the grasp
/// experiments' five groups, the control).
const BAR_PALETTE: [RGBColor; 5] = [
    PALETTE[0],
    PALETTE[1],
    PALETTE[2],
    PALETTE[3],
    RGBColor(120, 120, 120),
];

fn colour_of(names: &mut Vec<String>, name: &str) -> RGBColor {
    colour_in(&PALETTE, names, name)
}

/// The colour of `name` in `palette`, by its order of first appearance in `names`.
fn colour_in(palette: &[RGBColor], names: &mut Vec<String>, name: &str) -> RGBColor {
    let i = names.iter().position(|n| n == name).unwrap_or_else(|| {
        names.push(name.to_string());
        names.len() - 1
    });
    palette[i % palette.len()]
}

/// The synthetic counterpart of the paper's Fig. 12: offset and yaw error at each touch of
/// every curved-top run (touch 1 is the initial error), and where the palm centre was, in
/// the object's body frame, when it saw each edge of an edged top (`edges`: one entry per
/// object).
pub fn adjustment_errors(
    path: &Path,
    runs: &[ErrorSeries],
    edges: &[(String, Vec<(f64, f64)>)],
) -> Result<()> {
    figure!(path, (1300, 460), |root| {
        let e = |e: DrawingAreaErrorKind<_>| anyhow!("drawing: {e}");
        let areas = root.split_evenly((1, 3));
        let touches = runs
            .iter()
            .map(|r| r.offset_mm.len())
            .max()
            .unwrap_or(1)
            .max(2);
        let panels: [(&str, Pick); 2] = [
            ("offset error (mm)", |r| &r.offset_mm),
            ("yaw error (°)", |r| &r.yaw_deg),
        ];
        for (area, (title, pick)) in areas.iter().zip(panels) {
            let top = runs
                .iter()
                .flat_map(|r| pick(r).iter().copied().filter_map(plottable))
                .fold(1.0f64, f64::max);
            let mut chart = ChartBuilder::on(area)
                .margin(12)
                .caption(format!("curved tops: {title}"), ("sans-serif", 16))
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(1.0..touches as f64, 0.0..top * 1.05)
                .map_err(e)?;
            chart
                .configure_mesh()
                .x_desc("touch (1 = first contact)")
                .y_desc(title)
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(e)?;
            let mut names = Vec::new();
            for r in runs {
                let colour = colour_of(&mut names, &r.object);
                let points = pick(r)
                    .iter()
                    .enumerate()
                    .filter_map(|(i, &v)| Some(((i + 1) as f64, plottable(v)?)));
                chart
                    .draw_series(LineSeries::new(points, colour.mix(0.4).stroke_width(1)))
                    .map_err(e)?;
            }
        }
        let edges: Vec<(&String, Vec<(f64, f64)>)> = edges
            .iter()
            .map(|(object, points)| (object, plottable_points(points)))
            .collect();
        let reach = edges
            .iter()
            .flat_map(|(_, p)| p.iter().map(|&(u, v)| u.abs().max(v.abs())))
            .fold(10.0f64, f64::max)
            * 1.1;
        let mut chart = ChartBuilder::on(&areas[2])
            .margin(12)
            .caption(
                "edged tops: palm centre at each edge seen",
                ("sans-serif", 16),
            )
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(-reach..reach, -reach..reach)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("across, object frame (mm)")
            .y_desc("along (mm)")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(e)?;
        let mut names = Vec::new();
        for (object, points) in &edges {
            let colour = colour_of(&mut names, object);
            chart
                .draw_series(
                    points
                        .iter()
                        .map(|&p| Circle::new(p, 3, colour.mix(0.6).filled())),
                )
                .map_err(e)?
                .label(object.to_string())
                .legend(move |(x, y)| Circle::new((x, y), 3, colour.filled()));
        }
        if !edges.is_empty() {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 13))
                .draw()
                .map_err(e)?;
        }
        Ok(())
    })
}

/// One group of bars: a label on the x axis and (series name, value) pairs.
#[derive(Debug, Clone, PartialEq)]
pub struct BarGroup {
    /// Label under the group.
    pub label: String,
    /// One bar per series: its name and height.
    pub values: Vec<(String, f64)>,
}

impl BarGroup {
    /// Groups `(label, series, value)` triples by label, in first-seen order.
    pub fn collect(items: impl IntoIterator<Item = (String, String, f64)>) -> Vec<BarGroup> {
        let mut groups: Vec<BarGroup> = Vec::new();
        for (label, series, value) in items {
            match groups.iter_mut().find(|g| g.label == label) {
                Some(g) => g.values.push((series, value)),
                None => groups.push(BarGroup {
                    label,
                    values: vec![(series, value)],
                }),
            }
        }
        groups
    }
}

/// Grouped bar chart (one colour per series, same order in every group), like the paper's
/// Fig. 13.
pub fn grouped_bars(path: &Path, caption: &str, y_desc: &str, groups: &[BarGroup]) -> Result<()> {
    let width = (140 + 130 * groups.len() as u32).max(600);
    figure!(path, (width, 520), |root| {
        let e = |e: DrawingAreaErrorKind<_>| anyhow!("drawing: {e}");
        let top = groups
            .iter()
            .flat_map(|g| g.values.iter().filter_map(|v| plottable(v.1)))
            .fold(1.0f64, f64::max)
            * 1.3;
        let n = groups.len().max(1);
        let mut chart = ChartBuilder::on(root)
            .margin(14)
            .caption(caption, ("sans-serif", 18))
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..n as f64, 0.0..top)
            .map_err(e)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            // Ticks every half group; only the ones mid-group carry a label.
            .x_labels(2 * n + 1)
            .x_label_style(("sans-serif", 12))
            .x_label_formatter(&|x| {
                let i = x.floor() as usize;
                groups
                    .get(i)
                    .filter(|_| (x - x.floor() - 0.5).abs() < 0.26)
                    .map_or(String::new(), |g| g.label.clone())
            })
            .y_desc(y_desc)
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(e)?;
        let mut names = Vec::new();
        for (i, g) in groups.iter().enumerate() {
            let k = g.values.len().max(1) as f64;
            for (j, (name, v)) in g.values.iter().enumerate() {
                let colour = colour_in(&BAR_PALETTE, &mut names, name);
                let x0 = i as f64 + 0.1 + 0.8 * j as f64 / k;
                let x1 = x0 + 0.8 / k;
                let Some(v) = plottable(*v) else { continue };
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x0, 0.0), (x1, v)],
                        colour.filled(),
                    )))
                    .map_err(e)?;
            }
        }
        for name in &names {
            let colour = colour_in(&BAR_PALETTE, &mut names.clone(), name);
            chart
                .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())
                .map_err(e)?
                .label(name.clone())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 10, y + 5)], colour.filled())
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(e)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_ranges_are_finite_bounded_and_wide_enough() {
        assert_eq!(axis_range(-2.0, 3.0, 1.0, (0.0, 1.0)), -2.0..3.0);
        assert_eq!(
            axis_range(f64::NAN, f64::INFINITY, 1.0, (-1.0, 1.0)),
            -1.0..1.0
        );
        assert_eq!(
            axis_range(1e308, -1e308, 1.0, (0.0, 1.0)),
            -AXIS_LIMIT..AXIS_LIMIT
        );
        assert_eq!(axis_range(5.0, 5.0, 2.0, (0.0, 1.0)), 4.0..6.0);
        assert_eq!(plottable(f64::NAN), None);
        assert_eq!(plottable(-1e300), Some(-AXIS_LIMIT));
    }

    /// Every figure with hostile values comes back (an infinite range made the plotting
    /// library's tick computation spin for good).
    #[test]
    fn figures_with_non_finite_or_absurd_values_finish() {
        let dir = tempfile::tempdir().expect("a temporary folder");
        let hostile = [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            1e308,
            -1e308,
            2.5,
        ];
        let points: Vec<(f64, f64)> = hostile
            .iter()
            .map(|&v| (v, 1.0))
            .chain([(1.0, f64::INFINITY)])
            .collect();
        let panels = [Panel {
            title: "X (mm)".into(),
            points,
        }];
        predicted_vs_true(&dir.path().join("fig10.png"), "hostile", &panels).expect("drawn");
        depth_histogram(
            &dir.path().join("depths.png"),
            &hostile,
            10,
            (2.0, f64::INFINITY),
            f64::NAN,
        )
        .expect("drawn");
        let runs = [ErrorSeries {
            object: "egg".into(),
            offset_mm: hostile.to_vec(),
            yaw_deg: vec![f64::INFINITY],
        }];
        let edges = [("box".to_string(), vec![(f64::INFINITY, 1e300), (1.0, 2.0)])];
        adjustment_errors(&dir.path().join("adjust.png"), &runs, &edges).expect("drawn");
        let groups = BarGroup::collect(hostile.iter().map(|&v| ("g".into(), format!("{v}"), v)));
        grouped_bars(&dir.path().join("bars.png"), "hostile", "rate", &groups).expect("drawn");
        assert!(dir.path().join("fig10.svg").is_file());
    }
}
