//! Drawing the experiments' figures: PNG through plotters' own rasteriser
//! with a bundled font (no system fonts or fontconfig), encoded by `image`,
//! and SVG as text. Only with the crate's `plots` feature.
//!
//! Invariants (issue 17, "Figures"): the legend sits under each chart, never
//! on its data; a legend swatch is drawn as its series is (a line, a dashed
//! line or a dot); every tick is labelled, log axes included; and a text
//! with a character the bundled font cannot draw is refused before anything
//! is written, so a figure never shows a missing glyph.

use std::path::Path;

use ab_glyph::Font as _;
use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::AnalysisError;
use crate::figure::{Panel, Series, Style};
use crate::glyphs::Glyphs;

/// Width of one panel, pixels.
const PANEL_W: u32 = 720;
/// Height of a chart (the legend goes below it), pixels.
const PANEL_H: u32 = 520;
/// Legend entries per row: two columns of about 320 px hold the longest
/// label the experiments write (~45 characters at 12 px).
const LEGEND_COLUMNS: usize = 2;
/// Height of one legend row, pixels.
const LEGEND_ROW: u32 = 18;
/// Space above and below the legend rows, pixels.
const LEGEND_PAD: u32 = 10;
/// Left edge of the legend, pixels: under the y labels, aligned with the
/// plotting area (`Y_LABELS` + the margin).
const LEGEND_X: i32 = 72;
/// Width of the y-axis label area, pixels.
const Y_LABELS: u32 = 60;
/// At most this many labelled ticks on a log axis.
const MAX_LOG_TICKS: usize = 10;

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

/// The first text of `panels` (title, axis or series name) holding a
/// character the bundled font has no glyph for, with that character.
fn missing_glyph(panels: &[Panel]) -> Option<(char, String)> {
    let font = ab_glyph::FontRef::try_from_slice(epaint_default_fonts::UBUNTU_LIGHT).ok()?;
    panels
        .iter()
        .flat_map(|p| {
            [&p.title, &p.x, &p.y]
                .into_iter()
                .chain(p.series.iter().map(|s| &s.name))
        })
        .find_map(|text| {
            text.chars()
                .find(|&c| !c.is_whitespace() && font.glyph_id(c).0 == 0)
                .map(|c| (c, text.clone()))
        })
}

/// Draws `panels` side by side into `png` and `svg`.
pub(crate) fn plot(png: &Path, svg: &Path, panels: &[Panel]) -> Result<(), AnalysisError> {
    let error = |file: &Path, e: &dyn std::fmt::Display| AnalysisError::Plot {
        file: file.to_path_buf(),
        message: e.to_string(),
    };
    if let Some((c, text)) = missing_glyph(panels) {
        let message = format!("the bundled font has no glyph for {c:?} (in {text:?})");
        return Err(error(png, &message));
    }
    register_font();
    let size = (
        PANEL_W * panels.len() as u32,
        PANEL_H + legend_height(panels),
    );
    {
        let root = SVGBackend::new(svg, size).into_drawing_area();
        draw(&root, panels).map_err(|e| error(svg, &e))?;
        root.present().map_err(|e| error(svg, &e))?;
    }
    let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let font = ab_glyph::FontRef::try_from_slice(epaint_default_fonts::UBUNTU_LIGHT)
            .map_err(|e| error(png, &e))?;
        let inner = BitMapBackend::with_buffer(&mut buf, size);
        let root = Glyphs { inner, font }.into_drawing_area();
        draw(&root, panels).map_err(|e| error(png, &e))?;
        root.present().map_err(|e| error(png, &e))?;
    }
    image::save_buffer(png, &buf, size.0, size.1, image::ColorType::Rgb8)
        .map_err(|e| error(png, &e))
}

/// The height of the legend band under the charts: the longest legend's.
fn legend_height(panels: &[Panel]) -> u32 {
    let rows = panels
        .iter()
        .map(|p| p.series.len().div_ceil(LEGEND_COLUMNS))
        .max()
        .unwrap_or(0);
    2 * LEGEND_PAD + LEGEND_ROW * rows as u32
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

/// The labelled ticks of a log axis over `lo..hi`: the densest of the
/// mantissa sets {1, …, 9}, {1, 2, 5}, {1} that puts at most
/// [`MAX_LOG_TICKS`] in the range (plotters' own picks only powers of ten,
/// which leaves an axis spanning less than a decade with one label or
/// none); every k-th power of ten when even {1} gives too many; the two
/// ends of the range when no set puts two ticks in it.
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let within = |mantissas: &[f64], step: i32| -> Vec<f64> {
        let (first, last) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
        (first..=last)
            .filter(|e| e.rem_euclid(step) == 0)
            .flat_map(|e| mantissas.iter().map(move |m| m * 10f64.powi(e)))
            .filter(|v| (lo..=hi).contains(v))
            .collect()
    };
    let sets: [&[f64]; 3] = [
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0],
        &[1.0, 2.0, 5.0],
        &[1.0],
    ];
    let mut ticks = sets
        .iter()
        .map(|set| within(set, 1))
        .find(|t| t.len() <= MAX_LOG_TICKS)
        .unwrap_or_else(|| within(sets[2], 1));
    let mut step = 1;
    while ticks.len() > MAX_LOG_TICKS {
        step += 1;
        ticks = within(sets[2], step);
    }
    if ticks.len() < 2 {
        // Two significant digits, rounded inwards.
        let unit = |v: f64| 10f64.powf(v.log10().floor() - 1.0);
        ticks = vec![
            (lo / unit(lo)).ceil() * unit(lo),
            (hi / unit(hi)).floor() * unit(hi),
        ];
    }
    ticks
}

/// The unlabelled grid lines of a log axis: 1…9 × 10^k.
fn log_grid(lo: f64, hi: f64) -> Vec<f64> {
    let (first, last) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    (first..=last)
        .flat_map(|e| (1..10).map(move |m| f64::from(m) * 10f64.powi(e)))
        .filter(|v| (lo..=hi).contains(v))
        .collect()
}

/// A tick's label: no trailing ".0", six significant digits at most, and
/// powers of ten from 10⁵ up (or below 10⁻³) as "1e5".
fn tick_label(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let rounded: f64 = format!("{v:.5e}").parse().unwrap_or(v);
    let a = rounded.abs();
    if !(1e-3..1e5).contains(&a) {
        let e = a.log10().floor();
        let m: f64 = format!("{:.3}", rounded / 10f64.powf(e))
            .parse()
            .unwrap_or(1.0);
        return format!("{m}e{e}");
    }
    format!("{rounded}")
}

type DrawResult<E> = std::result::Result<(), DrawingAreaErrorKind<E>>;

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[Panel],
) -> DrawResult<DB::ErrorType> {
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (area, p) in areas.iter().zip(panels) {
        let (chart, legend) = area.split_vertically(PANEL_H);
        let (x0, x1) = range(
            p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0)),
            p.log_x,
        );
        let (y0, y1) = range(
            p.series.iter().flat_map(|s| s.points.iter().map(|q| q.1)),
            p.log_y,
        );
        let log = |lo: f64, hi: f64| {
            (lo..hi)
                .log_scale()
                .with_key_points(log_ticks(lo, hi))
                .with_light_points(log_grid(lo, hi))
        };
        match (p.log_x, p.log_y) {
            (true, true) => chart_of(&chart, p, log(x0, x1), log(y0, y1))?,
            (true, false) => chart_of(&chart, p, log(x0, x1), y0..y1)?,
            (false, true) => chart_of(&chart, p, x0..x1, log(y0, y1))?,
            (false, false) => chart_of(&chart, p, x0..x1, y0..y1)?,
        }
        draw_legend(&legend, &p.series)?;
    }
    Ok(())
}

/// One panel's chart on `area`: axes, labelled ticks and the series.
fn chart_of<DB, X, Y>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel,
    x: X,
    y: Y,
) -> DrawResult<DB::ErrorType>
where
    DB: DrawingBackend,
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(x, y)?;
    let label = |v: &f64| tick_label(*v);
    chart
        .configure_mesh()
        .x_desc(p.x.as_str())
        .y_desc(p.y.as_str())
        .x_label_formatter(&label)
        .y_label_formatter(&label)
        .label_style(("sans-serif", 13))
        .draw()?;
    for s in &p.series {
        let color = PALETTE[s.color % PALETTE.len()];
        let pts = s
            .points
            .iter()
            .copied()
            .filter(|q| q.0.is_finite() && q.1.is_finite());
        match s.style {
            Style::Line => chart.draw_series(LineSeries::new(pts, color.stroke_width(2)))?,
            Style::Dashed => {
                chart.draw_series(DashedLineSeries::new(pts, 6, 4, color.stroke_width(2)))?
            }
            Style::Points => chart.draw_series(pts.map(|q| Circle::new(q, 4, color.filled())))?,
        };
    }
    Ok(())
}

/// The legend of one panel, in rows of [`LEGEND_COLUMNS`] under its chart:
/// each entry a swatch drawn as its series is, then its name.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &[Series],
) -> DrawResult<DB::ErrorType> {
    let column = (PANEL_W as i32 - LEGEND_X) / LEGEND_COLUMNS as i32;
    let font =
        TextStyle::from(("sans-serif", 13).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    for (i, s) in series.iter().enumerate() {
        let color = PALETTE[s.color % PALETTE.len()];
        let x = LEGEND_X + column * (i % LEGEND_COLUMNS) as i32;
        let y = (LEGEND_PAD + LEGEND_ROW * (i / LEGEND_COLUMNS) as u32 + LEGEND_ROW / 2) as i32;
        let stroke = color.stroke_width(2);
        match s.style {
            Style::Line => area.draw(&PathElement::new(vec![(x, y), (x + 24, y)], stroke))?,
            // Three dashes of the series' 6-on, 4-off pattern.
            Style::Dashed => {
                for d in [0, 10, 20] {
                    area.draw(&PathElement::new(vec![(x + d, y), (x + d + 6, y)], stroke))?;
                }
            }
            Style::Points => area.draw(&Circle::new((x + 12, y), 4, color.filled()))?,
        }
        area.draw(&Text::new(s.name.as_str(), (x + 32, y), font.clone()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_text_the_font_cannot_draw_is_found() {
        let panel = |name: &str| {
            Panel::new(
                "t",
                "x",
                "y",
                false,
                false,
                vec![Series::line(name, vec![(1.0, 1.0)], 0)],
            )
        };
        assert_eq!(missing_glyph(&[panel("N^(1/3) · ρ, α₀, t−t0")]), None);
        assert_eq!(
            missing_glyph(&[panel("∝ N^1/3")]),
            Some(('∝', "∝ N^1/3".to_owned()))
        );
    }

    /// The first inked column of "1" drawn at x = 0, with or without
    /// [`Glyphs`].
    fn first_inked_column(glyph_by_glyph: bool) -> Option<usize> {
        register_font();
        let (w, h) = (80u32, 60u32);
        let mut buf = vec![255u8; (w * h * 3) as usize];
        let style = TextStyle::from(("sans-serif", 40).into_font());
        {
            let inner = BitMapBackend::with_buffer(&mut buf, (w, h));
            let text = Text::new("1", (0, 10), style);
            if glyph_by_glyph {
                let font =
                    ab_glyph::FontRef::try_from_slice(epaint_default_fonts::UBUNTU_LIGHT).ok()?;
                let root = Glyphs { inner, font }.into_drawing_area();
                root.draw(&text).ok()?;
                root.present().ok()?;
            } else {
                let root = inner.into_drawing_area();
                root.draw(&text).ok()?;
                root.present().ok()?;
            }
        }
        (0..w as usize).find(|&x| (0..h as usize).any(|y| buf[(y * w as usize + x) * 3] < 128))
    }

    /// plotters' own text drawing puts the ink of "1" at the pen, losing
    /// the digit's left side bearing ("(13)" read "(1 3)"); [`Glyphs`]
    /// keeps it: the ink starts where the font's outline does.
    #[test]
    fn a_glyph_keeps_its_left_side_bearing() {
        let font = ab_glyph::FontRef::try_from_slice(epaint_default_fonts::UBUNTU_LIGHT)
            .expect("the bundled font parses");
        let one = ab_glyph::Font::outline_glyph(
            &font,
            font.glyph_id('1')
                .with_scale_and_position(40.0, ab_glyph::point(0.0, 20.0)),
        )
        .expect("\"1\" has an outline");
        let bearing = one.px_bounds().min.x as usize;
        assert!(bearing >= 2, "the test needs a visible bearing: {bearing}");
        let kept = first_inked_column(true).expect("drawn");
        assert!(kept.abs_diff(bearing) <= 1, "{kept} vs {bearing}");
        assert!(first_inked_column(false).expect("drawn") + 2 <= kept);
    }

    #[test]
    fn every_log_axis_gets_at_least_two_labels_and_at_most_ten() {
        for (lo, hi) in [
            (16.0, 160.0),
            (0.77, 1.3),
            (2.0, 3.0),
            (1.05, 1.77),
            (1e-3, 1e9),
        ] {
            let ticks = log_ticks(lo, hi);
            assert!(
                (2..=MAX_LOG_TICKS).contains(&ticks.len()),
                "{lo}..{hi}: {ticks:?}"
            );
            assert!(ticks.iter().all(|t| (lo..=hi).contains(t)), "{ticks:?}");
        }
        assert_eq!(
            log_ticks(77.0, 14_000.0),
            vec![100.0, 200.0, 500.0, 1e3, 2e3, 5e3, 1e4]
        );
    }

    #[test]
    fn tick_labels_are_short() {
        let labels: Vec<String> = [0.0, 0.001, 0.3 + 1e-17, 2.6, 2000.0, 1e5, 2.5e6, 1e-4]
            .map(tick_label)
            .into();
        assert_eq!(
            labels,
            ["0", "0.001", "0.3", "2.6", "2000", "1e5", "2.5e6", "1e-4"]
        );
    }
}
