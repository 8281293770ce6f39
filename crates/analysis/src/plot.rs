//! Drawing the experiments' figures: PNG through plotters' own rasteriser
//! with a bundled font (no system fonts or fontconfig), encoded by `image`,
//! and SVG as text. Only with the crate's `plots` feature.

use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::prelude::*;

use crate::AnalysisError;
use crate::figure::{Panel, Style};

/// Width of one panel, pixels.
const PANEL_W: u32 = 720;
/// Height of a figure, pixels.
const PANEL_H: u32 = 520;

const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Registers the bundled font once: the PNGs need no system fonts.
fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        );
    });
}

/// Draws `panels` side by side into `png` and `svg`.
pub(crate) fn plot(png: &Path, svg: &Path, panels: &[Panel]) -> Result<(), AnalysisError> {
    let error = |file: &Path, e: &dyn std::fmt::Display| AnalysisError::Plot {
        file: file.to_path_buf(),
        message: e.to_string(),
    };
    register_font();
    let size = (PANEL_W * panels.len() as u32, PANEL_H);
    {
        let root = SVGBackend::new(svg, size).into_drawing_area();
        draw(&root, panels).map_err(|e| error(svg, &e))?;
        root.present().map_err(|e| error(svg, &e))?;
    }
    let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        draw(&root, panels).map_err(|e| error(png, &e))?;
        root.present().map_err(|e| error(png, &e))?;
    }
    image::save_buffer(png, &buf, size.0, size.1, image::ColorType::Rgb8)
        .map_err(|e| error(png, &e))
}

/// The range of the data, padded; positive for a log axis.
fn range(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (1.0, 10.0);
    }
    if log {
        (lo / 1.3, hi * 1.3)
    } else {
        let pad = ((hi - lo) * 0.05).max(hi.abs() * 1e-3).max(1e-9);
        ((lo - pad).min(0.0_f64.max(lo - pad)), hi + pad)
    }
}

type DrawResult<E> = std::result::Result<(), DrawingAreaErrorKind<E>>;

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[Panel],
) -> DrawResult<DB::ErrorType> {
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (area, p) in areas.iter().zip(panels) {
        let xs = range(
            p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0)),
            p.log_x,
        );
        let ys = range(
            p.series.iter().flat_map(|s| s.points.iter().map(|q| q.1)),
            p.log_y,
        );
        match (p.log_x, p.log_y) {
            (true, true) => {
                let c = ChartBuilder::on(area)
                    .caption(&p.title, ("sans-serif", 18))
                    .margin(12)
                    .x_label_area_size(40)
                    .y_label_area_size(60)
                    .build_cartesian_2d((xs.0..xs.1).log_scale(), (ys.0..ys.1).log_scale())?;
                finish(c, p)?;
            }
            (true, false) => {
                let c = ChartBuilder::on(area)
                    .caption(&p.title, ("sans-serif", 18))
                    .margin(12)
                    .x_label_area_size(40)
                    .y_label_area_size(60)
                    .build_cartesian_2d((xs.0..xs.1).log_scale(), ys.0..ys.1)?;
                finish(c, p)?;
            }
            (false, true) => {
                let c = ChartBuilder::on(area)
                    .caption(&p.title, ("sans-serif", 18))
                    .margin(12)
                    .x_label_area_size(40)
                    .y_label_area_size(60)
                    .build_cartesian_2d(xs.0..xs.1, (ys.0..ys.1).log_scale())?;
                finish(c, p)?;
            }
            (false, false) => {
                let c = ChartBuilder::on(area)
                    .caption(&p.title, ("sans-serif", 18))
                    .margin(12)
                    .x_label_area_size(40)
                    .y_label_area_size(60)
                    .build_cartesian_2d(xs.0..xs.1, ys.0..ys.1)?;
                finish(c, p)?;
            }
        }
    }
    Ok(())
}

fn finish<'a, DB, X, Y>(
    mut chart: ChartContext<'a, DB, Cartesian2d<X, Y>>,
    p: &Panel,
) -> DrawResult<DB::ErrorType>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_desc(p.x.as_str())
        .y_desc(p.y.as_str())
        .label_style(("sans-serif", 13))
        .draw()?;
    for s in &p.series {
        let color = PALETTE[s.color % PALETTE.len()];
        let pts = s
            .points
            .iter()
            .copied()
            .filter(|q| q.0.is_finite() && q.1.is_finite());
        let anno = match s.style {
            Style::Line => chart.draw_series(LineSeries::new(pts, color.stroke_width(2)))?,
            Style::Dashed => {
                chart.draw_series(DashedLineSeries::new(pts, 6, 4, color.stroke_width(2)))?
            }
            Style::Points => chart.draw_series(pts.map(|q| Circle::new(q, 4, color.filled())))?,
        };
        anno.label(s.name.as_str()).legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
        });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    Ok(())
}
