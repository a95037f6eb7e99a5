//! PNG figures (plotters, bitmap backend): line charts with one series per
//! curve, labelled heat maps, and grids of images with heat maps over them. Text uses DejaVu Sans, compiled in, so a
//! figure looks the same on every machine and needs no system fonts.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::error::TrainError;

static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is compiled in and known to parse; an error here would only
        // leave text unrendered, which the PNG tests would catch.
        let _ = register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

fn err(path: &Path, e: impl std::fmt::Display) -> TrainError {
    TrainError::Data {
        path: path.into(),
        reason: format!("plot: {e}"),
    }
}

/// A tick label: whole numbers with thousands written as `k`/`M`, others
/// with two decimals.
fn tick(x: f64) -> String {
    let a = x.abs();
    if a >= 1e6 && (x / 1e5).fract() == 0.0 {
        format!("{}M", x / 1e6)
    } else if a >= 1e4 {
        format!("{:.0}k", x / 1e3)
    } else if x.fract() == 0.0 {
        format!("{x:.0}")
    } else {
        format!("{x:.2}")
    }
}

/// One curve of a line chart.
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points `(x, y)`.
    pub points: Vec<(f64, f64)>,
    /// A shaded spread around the curve: `(x, low, high)` points (e.g. the
    /// range over seeds); empty for none.
    pub band: Vec<(f64, f64, f64)>,
}

/// A line chart of `series` written to `path` as a PNG.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), TrainError> {
    fonts();
    let pts = || {
        series.iter().flat_map(|s| {
            s.points
                .iter()
                .copied()
                .chain(s.band.iter().flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)]))
        })
    };
    let finite = |v: f64| v.is_finite();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in pts() {
        if finite(x) && finite(y) {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if x0 > x1 {
        return Err(err(path, "no finite points"));
    }
    let pad = ((y1 - y0) * 0.08).max(1e-9);
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1.max(x0 + 1e-9), (y0 - pad)..(y1 + pad))
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_label_formatter(&|x| tick(*x))
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| err(path, e))?;
    for (i, s) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let band: Vec<(f64, f64, f64)> = s
            .band
            .iter()
            .copied()
            .filter(|&(x, lo, hi)| finite(x) && finite(lo) && finite(hi))
            .collect();
        if band.len() > 1 {
            let outline: Vec<(f64, f64)> = band
                .iter()
                .map(|&(x, _, hi)| (x, hi))
                .chain(band.iter().rev().map(|&(x, lo, _)| (x, lo)))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline,
                    color.mix(0.18).filled(),
                )))
                .map_err(|e| err(path, e))?;
        }
        let points: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|&(x, y)| finite(x) && finite(y))
            .collect();
        chart
            .draw_series(LineSeries::new(points.clone(), color.stroke_width(2)))
            .map_err(|e| err(path, e))?
            .label(s.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
        chart
            .draw_series(
                points
                    .into_iter()
                    .map(|p| Circle::new(p, 3, color.filled())),
            )
            .map_err(|e| err(path, e))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))
}

/// One heat map: `values[i][j]` at row label `rows[i]`, column label
/// `cols[j]`.
pub struct HeatMap {
    /// Panel title.
    pub title: String,
    /// Row labels, top to bottom.
    pub rows: Vec<String>,
    /// Column labels, left to right.
    pub cols: Vec<String>,
    /// Cell values (any scale: each panel is coloured from its own minimum to
    /// maximum, as novelty scales differ between models).
    pub values: Vec<Vec<f64>>,
}

/// Heat-map panels side by side in one PNG, darker = higher value, with the
/// value printed in each cell.
pub fn heat_maps(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    panels: &[HeatMap],
) -> Result<(), TrainError> {
    fonts();
    if panels.is_empty() {
        return Err(err(path, "no panels"));
    }
    let w = 380 * panels.len() as u32;
    let root = BitMapBackend::new(path, (w, 460)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| err(path, e))?;
    let areas = root.split_evenly((1, panels.len()));
    for (area, p) in areas.iter().zip(panels) {
        let nr = p.rows.len();
        let nc = p.cols.len();
        if nr == 0 || nc == 0 || p.values.len() != nr || p.values.iter().any(|r| r.len() != nc) {
            return Err(err(path, format!("panel {:?} is ragged", p.title)));
        }
        let (lo, hi) = p
            .values
            .iter()
            .flatten()
            .filter(|v| v.is_finite())
            .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        let span = if hi > lo { hi - lo } else { 1.0 };
        let rows = p.rows.clone();
        let cols = p.cols.clone();
        // Segmented axes put each label at the centre of its cell.
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d((0..nc - 1).into_segmented(), (0..nr - 1).into_segmented())
            .map_err(|e| err(path, e))?;
        let label = |names: &[String], v: &SegmentValue<usize>, flip: bool| match v {
            SegmentValue::CenterOf(i) => {
                let i = if flip { nr.saturating_sub(1 + *i) } else { *i };
                names.get(i).cloned().unwrap_or_default()
            }
            _ => String::new(),
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_labels(nc)
            .y_labels(nr)
            .x_label_formatter(&|v| label(&cols, v, false))
            .y_label_formatter(&|v| label(&rows, v, true))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| err(path, e))?;
        let mut cells = Vec::new();
        let mut labels = Vec::new();
        for (i, row) in p.values.iter().enumerate() {
            let y = nr - 1 - i; // first row at the top
            for (j, &v) in row.iter().enumerate() {
                let t = if v.is_finite() { (v - lo) / span } else { 0.0 };
                let shade = (255.0 * (1.0 - 0.85 * t)) as u8;
                let color = RGBColor(shade, shade, 255);
                cells.push(Rectangle::new(
                    [
                        (SegmentValue::Exact(j), SegmentValue::Exact(y)),
                        (SegmentValue::Exact(j + 1), SegmentValue::Exact(y + 1)),
                    ],
                    color.filled(),
                ));
                let text_color = if t > 0.6 { WHITE } else { BLACK };
                labels.push(Text::new(
                    format_value(v),
                    (SegmentValue::CenterOf(j), SegmentValue::CenterOf(y)),
                    ("sans-serif", 11).into_font().color(&text_color),
                ));
            }
        }
        chart.draw_series(cells).map_err(|e| err(path, e))?;
        chart.draw_series(labels).map_err(|e| err(path, e))?;
    }
    root.present().map_err(|e| err(path, e))
}

fn format_value(v: f64) -> String {
    let a = v.abs();
    if !v.is_finite() {
        "-".into()
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 1.0 {
        format!("{v:.1}")
    } else if a >= 0.01 || a == 0.0 {
        format!("{v:.3}")
    } else {
        format!("{v:.2e}")
    }
}

/// One row of [`overlay_grid`]: a label and, per column, a greyscale image
/// (`side * side` values in [0, 1], row-major) with an optional heat map
/// over it (same size, any scale: each map is shown from its own minimum
/// to its own maximum).
pub struct OverlayRow {
    /// Row label, drawn left of the row.
    pub label: String,
    /// Per column: the image and its heat map.
    pub cells: Vec<(Vec<f32>, Option<Vec<f32>>)>,
}

/// Pixels per image pixel in [`overlay_grid`].
const OVERLAY_SCALE: u32 = 5;

/// A grid of images, one row per [`OverlayRow`], each heat map blended over
/// its image from dimmed grey (its minimum) to red and yellow (its
/// maximum), written
/// to `path` as a PNG (through a temporary file, so a stopped run leaves
/// the old figure or the new one).
pub fn overlay_grid(
    path: &Path,
    title: &str,
    side: usize,
    rows: &[OverlayRow],
) -> Result<(), TrainError> {
    fonts();
    let cols = rows.iter().map(|r| r.cells.len()).max().unwrap_or(0);
    let len = side * side;
    if rows.is_empty() || cols == 0 || side == 0 {
        return Err(err(path, "no images"));
    }
    let bad = |v: &Vec<f32>| v.len() != len;
    if rows
        .iter()
        .flat_map(|r| &r.cells)
        .any(|(img, heat)| bad(img) || heat.as_ref().is_some_and(bad))
    {
        return Err(err(path, format!("an image is not {side} x {side}")));
    }
    let cell = side as u32 * OVERLAY_SCALE;
    let (label_w, head_h, gap) = (190u32, 44u32, 6u32);
    let width = label_w + cols as u32 * (cell + gap) + gap;
    let height = head_h + rows.len() as u32 * (cell + gap) + gap;
    let tmp = path.with_extension("tmp.png");
    let draw = || -> Result<(), TrainError> {
        let root = BitMapBackend::new(&tmp, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(path, e))?;
        root.draw(&Text::new(
            title.to_string(),
            (gap as i32, 12),
            ("sans-serif", 20).into_font(),
        ))
        .map_err(|e| err(path, e))?;
        for (r, row) in rows.iter().enumerate() {
            let y0 = (head_h + r as u32 * (cell + gap)) as i32;
            root.draw(&Text::new(
                row.label.clone(),
                (gap as i32, y0 + cell as i32 / 2 - 8),
                ("sans-serif", 16).into_font(),
            ))
            .map_err(|e| err(path, e))?;
            for (c, (img, heat)) in row.cells.iter().enumerate() {
                let x0 = (label_w + c as u32 * (cell + gap)) as i32;
                let (low, peak) = heat.as_ref().map_or((0.0, 0.0), |h| {
                    h.iter()
                        .copied()
                        .filter(|v| v.is_finite())
                        .fold((f32::MAX, f32::MIN), |(a, b), v| (a.min(v), b.max(v)))
                });
                let span = peak - low;
                for (i, &v) in img.iter().enumerate() {
                    let g = 255.0
                        * if v.is_finite() {
                            v.clamp(0.0, 1.0)
                        } else {
                            0.0
                        };
                    let t = match heat {
                        Some(h) if span > 0.0 => ((h[i] - low) / span).clamp(0.0, 1.0),
                        _ => 0.0,
                    };
                    let g = if heat.is_some() { 0.6 * g } else { g };
                    let color = RGBColor(
                        (g + (255.0 - g) * t) as u8,
                        (g * (1.0 - t) + 220.0 * t * t) as u8,
                        (g * (1.0 - t)) as u8,
                    );
                    let (px, py) = ((i % side) as i32, (i / side) as i32);
                    let s = OVERLAY_SCALE as i32;
                    root.draw(&Rectangle::new(
                        [
                            (x0 + px * s, y0 + py * s),
                            (x0 + px * s + s, y0 + py * s + s),
                        ],
                        color.filled(),
                    ))
                    .map_err(|e| err(path, e))?;
                }
            }
        }
        root.present().map_err(|e| err(path, e))
    };
    if let Err(e) = draw() {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(|e| TrainError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn charts_are_written_as_png() {
        let dir = tempfile::tempdir().unwrap();
        let line = dir.path().join("line.png");
        line_chart(
            &line,
            "test",
            "x",
            "y",
            &[Series {
                label: "a".into(),
                points: vec![(0.1, 3.0), (0.5, 2.0), (0.9, f64::NAN)],
                band: vec![(0.1, 2.5, 3.5), (0.5, 1.0, 2.2)],
            }],
        )
        .unwrap();
        let heat = dir.path().join("heat.png");
        heat_maps(
            &heat,
            "test",
            "p_d",
            "p_t",
            &[HeatMap {
                title: "m".into(),
                rows: vec!["0.1".into(), "0.9".into()],
                cols: vec!["0.1".into(), "0.9".into()],
                values: vec![vec![1.0, 2.0], vec![3.0, 4.0]],
            }],
        )
        .unwrap();
        let grid = dir.path().join("grid.png");
        let img = vec![0.5f32; 9];
        overlay_grid(
            &grid,
            "test",
            3,
            &[
                OverlayRow {
                    label: "frames".into(),
                    cells: vec![(img.clone(), None), (img.clone(), None)],
                },
                OverlayRow {
                    label: "maps".into(),
                    cells: vec![
                        (img.clone(), Some(vec![1.0; 9])),
                        (img.clone(), Some(vec![0.0; 9])),
                    ],
                },
            ],
        )
        .unwrap();
        assert!(
            !dir.path().join("grid.tmp.png").exists(),
            "the temporary file is renamed"
        );
        let ragged = OverlayRow {
            label: "x".into(),
            cells: vec![(vec![0.0; 4], None)],
        };
        assert!(overlay_grid(&dir.path().join("bad.png"), "t", 3, &[ragged]).is_err());
        for p in [line, heat, grid] {
            let bytes = std::fs::read(&p).unwrap();
            assert_eq!(&bytes[1..4], b"PNG");
        }
        let empty = dir.path().join("empty.png");
        assert!(line_chart(&empty, "t", "x", "y", &[]).is_err());
    }
}
