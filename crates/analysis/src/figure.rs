//! What a figure shows, independent of how it is drawn: panels of named
//! series of points, each a line, a dashed line or dots. Drawn by `plot`
//! with the `plots` feature; without it the experiments still describe
//! their figures, and only the CSV is written.

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Style {
    Line,
    Dashed,
    Points,
}

/// One curve of a panel.
#[cfg_attr(
    not(feature = "plots"),
    expect(dead_code, reason = "only `plot` (the `plots` feature) reads a figure")
)]
pub(crate) struct Series {
    pub(crate) name: String,
    pub(crate) points: Vec<(f64, f64)>,
    pub(crate) style: Style,
    pub(crate) color: usize,
}

impl Series {
    pub(crate) fn line(name: &str, points: Vec<(f64, f64)>, color: usize) -> Series {
        Series {
            name: name.into(),
            points,
            style: Style::Line,
            color,
        }
    }
    pub(crate) fn dashed(name: &str, points: Vec<(f64, f64)>, color: usize) -> Series {
        Series {
            name: name.into(),
            points,
            style: Style::Dashed,
            color,
        }
    }
    pub(crate) fn points(name: &str, points: Vec<(f64, f64)>, color: usize) -> Series {
        Series {
            name: name.into(),
            points,
            style: Style::Points,
            color,
        }
    }
}

/// One chart.
#[cfg_attr(
    not(feature = "plots"),
    expect(dead_code, reason = "only `plot` (the `plots` feature) reads a figure")
)]
pub(crate) struct Panel {
    pub(crate) title: String,
    pub(crate) x: String,
    pub(crate) y: String,
    pub(crate) log_x: bool,
    pub(crate) log_y: bool,
    pub(crate) series: Vec<Series>,
}

impl Panel {
    pub(crate) fn new(
        title: &str,
        x: &str,
        y: &str,
        log_x: bool,
        log_y: bool,
        series: Vec<Series>,
    ) -> Panel {
        Panel {
            title: title.into(),
            x: x.into(),
            y: y.into(),
            log_x,
            log_y,
            series,
        }
    }
}
