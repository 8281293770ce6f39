//! The cost model's unit costs as measured on a machine, and their file.
//!
//! `gridtrace analyze calibrate` measures t_x, t_i and t_r (for triangles
//! and for the paper's polygons) and the t₀ of (15) and writes them as
//! `calibration.csv`: a `constant,ns,how` header, then one row per
//! constant. Other rows (the analysis's `micro …` rows) are notes, not
//! constants, and are passed over. Invariant: a calibration read from a
//! file has every constant once, finite and positive; anything else is an
//! error naming the file, the line and the constant, never a silent
//! fallback to other constants.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::{CostModel, ray_overhead};

/// The file's first line.
pub const CALIBRATION_HEADER: &str = "constant,ns,how";

/// The unit costs of (10) and (15), ns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibration {
    /// t_x: one next-cell step with its bit test (the triangle fit).
    pub t_x: f64,
    /// t_x of the polygon fit, which also carries the per-voxel polygon
    /// cell records.
    pub t_x_polygon: f64,
    /// t_i for a polygon: plane intersection plus its edge tests.
    pub t_i_polygon: f64,
    /// t_i for a triangle: one watertight triangle test.
    pub t_i_triangle: f64,
    /// t_r for a polygon reference (signature check and voxel lookup).
    pub t_r_polygon: f64,
    /// t_r for a triangle reference.
    pub t_r_triangle: f64,
    /// t_s + t_e: a ray that exits without a hit (set-up, background).
    pub t_se: f64,
    /// t_s + t_l: a ray that ends on an object (set-up, lighting).
    pub t_sl: f64,
}

/// Why a calibration file could not be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrationError {
    /// The file could not be read. The operating system's reason is the
    /// `source()`.
    #[error("cannot read {}", file.display())]
    Read {
        /// The file.
        file: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The first line is not [`CALIBRATION_HEADER`].
    #[error("{}: line 1: expected the header `{CALIBRATION_HEADER}`, not `{found}`", file.display())]
    Header {
        /// The file.
        file: PathBuf,
        /// The first line as written.
        found: String,
    },
    /// A constant is not a positive, finite number of ns.
    #[error("{}: line {line}: {constant} must be a positive number of ns, not `{value}`", file.display())]
    BadValue {
        /// The file.
        file: PathBuf,
        /// The 1-based line.
        line: usize,
        /// The constant's name.
        constant: &'static str,
        /// The value as written.
        value: String,
    },
    /// A constant is given twice.
    #[error("{}: line {line}: {constant} is given again (first on line {first})", file.display())]
    Repeated {
        /// The file.
        file: PathBuf,
        /// The 1-based line of the second row.
        line: usize,
        /// The 1-based line of the first.
        first: usize,
        /// The constant's name.
        constant: &'static str,
    },
    /// Constants are missing.
    #[error("{}: missing {}", file.display(), missing.join(", "))]
    Missing {
        /// The file.
        file: PathBuf,
        /// The names of the missing constants.
        missing: Vec<&'static str>,
    },
}

impl Calibration {
    /// The constants' names in the file, in the order of [`Calibration::values`].
    pub const NAMES: [&'static str; 8] = [
        "t_x",
        "t_x_polygon",
        "t_i_polygon",
        "t_i_triangle",
        "t_r_polygon",
        "t_r_triangle",
        "t_s+t_e",
        "t_s+t_l",
    ];

    /// The constants, in the order of [`Calibration::NAMES`].
    pub fn values(&self) -> [f64; 8] {
        [
            self.t_x,
            self.t_x_polygon,
            self.t_i_polygon,
            self.t_i_triangle,
            self.t_r_polygon,
            self.t_r_triangle,
            self.t_se,
            self.t_sl,
        ]
    }

    fn from_values(v: [f64; 8]) -> Calibration {
        Calibration {
            t_x: v[0],
            t_x_polygon: v[1],
            t_i_polygon: v[2],
            t_i_triangle: v[3],
            t_r_polygon: v[4],
            t_r_triangle: v[5],
            t_se: v[6],
            t_sl: v[7],
        }
    }

    /// Reads a calibration file.
    pub fn read(path: &Path) -> Result<Calibration, CalibrationError> {
        let text = std::fs::read_to_string(path).map_err(|source| CalibrationError::Read {
            file: path.to_path_buf(),
            source,
        })?;
        Calibration::parse(&text, path)
    }

    /// Parses a calibration file's text; `file` names it in errors.
    pub fn parse(text: &str, file: &Path) -> Result<Calibration, CalibrationError> {
        let mut lines = text.lines();
        let header = lines.next().unwrap_or("");
        if header.trim_end() != CALIBRATION_HEADER {
            return Err(CalibrationError::Header {
                file: file.to_path_buf(),
                found: header.to_string(),
            });
        }
        // The value and the 1-based line of each constant.
        let mut found: [Option<(f64, usize)>; 8] = [None; 8];
        for (i, row) in lines.enumerate() {
            let line = i + 2;
            let mut fields = row.split(',');
            let (Some(name), Some(value)) = (fields.next(), fields.next()) else {
                continue;
            };
            let Some(k) = Calibration::NAMES.iter().position(|n| *n == name) else {
                continue;
            };
            let constant = Calibration::NAMES[k];
            if let Some((_, first)) = found[k] {
                return Err(CalibrationError::Repeated {
                    file: file.to_path_buf(),
                    line,
                    first,
                    constant,
                });
            }
            match value.trim().parse::<f64>() {
                Ok(x) if x.is_finite() && x > 0.0 => found[k] = Some((x, line)),
                _ => {
                    return Err(CalibrationError::BadValue {
                        file: file.to_path_buf(),
                        line,
                        constant,
                        value: value.to_string(),
                    });
                }
            }
        }
        let missing: Vec<&'static str> = Calibration::NAMES
            .iter()
            .zip(&found)
            .filter(|(_, f)| f.is_none())
            .map(|(n, _)| *n)
            .collect();
        if !missing.is_empty() {
            return Err(CalibrationError::Missing {
                file: file.to_path_buf(),
                missing,
            });
        }
        Ok(Calibration::from_values(
            found.map(|f| f.map_or(f64::NAN, |(x, _)| x)),
        ))
    }

    /// The file's text: the header and one row per constant, `how[k]`
    /// saying how constant `k` was measured (quoted, so it may hold
    /// commas; a `"` in it becomes `'`).
    pub fn to_csv(&self, how: &[&str; 8]) -> String {
        let mut csv = format!("{CALIBRATION_HEADER}\n");
        for ((name, v), h) in Calibration::NAMES.iter().zip(self.values()).zip(how) {
            let _ = writeln!(csv, "{name},{v:.4},\"{}\"", h.replace('"', "'"));
        }
        csv
    }

    /// The model of (10) for triangles, with (13)'s sizes of
    /// [`CostModel::MEASURED`].
    pub fn triangle_model(&self) -> CostModel {
        CostModel {
            t_x: self.t_x,
            t_i: self.t_i_triangle,
            t_r: self.t_r_triangle,
            ..CostModel::MEASURED
        }
    }

    /// The model of (10) for the paper's polygons.
    pub fn polygon_model(&self) -> CostModel {
        CostModel {
            t_x: self.t_x_polygon,
            t_i: self.t_i_polygon,
            t_r: self.t_r_polygon,
            ..CostModel::MEASURED
        }
    }

    /// Equation (15)'s t₀ for rays that cross δ objects on average.
    pub fn t0(&self, delta: f64) -> f64 {
        ray_overhead(self.t_se, self.t_sl, delta)
    }

    /// t₀ for a measured fraction of rays that hit.
    pub fn t0_measured(&self, hit_fraction: f64) -> f64 {
        self.t_se * (1.0 - hit_fraction) + self.t_sl * hit_fraction
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "constant,ns,how\nt_x,10,a\nt_x_polygon,11,b\nt_i_polygon,12,c\nt_i_triangle,13,d\nt_r_polygon,14,e\nt_r_triangle,15,f\nt_s+t_e,80,g\nt_s+t_l,90,h\nmicro t_x,1.2,\"i, with a comma\"\n";

    fn parse(text: &str) -> Result<Calibration, CalibrationError> {
        Calibration::parse(text, Path::new("cal.csv"))
    }

    #[test]
    fn parses_every_constant_and_passes_over_notes() {
        let cal = parse(GOOD).unwrap();
        assert_eq!(
            cal.values(),
            [10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 80.0, 90.0]
        );
        let m = cal.triangle_model();
        assert_eq!((m.t_x, m.t_i, m.t_r), (10.0, 13.0, 15.0));
        let m = cal.polygon_model();
        assert_eq!((m.t_x, m.t_i, m.t_r), (11.0, 12.0, 14.0));
        assert_eq!(m.s_o, CostModel::MEASURED.s_o);
        // (15): with no objects every ray misses; t₀ for a hit fraction.
        assert_eq!(cal.t0(0.0), 80.0);
        assert!((cal.t0_measured(0.25) - 82.5).abs() < 1e-12);
        // Windows line ends are fine too.
        assert_eq!(parse(&GOOD.replace('\n', "\r\n")).unwrap(), cal);
    }

    #[test]
    fn round_trip() {
        let cal = parse(GOOD).unwrap();
        let csv = cal.to_csv(&["a", "b, with a comma", "c", "\"d\"", "e", "f", "g", "h"]);
        assert!(
            csv.starts_with("constant,ns,how\nt_x,10.0000,\"a\"\n"),
            "{csv}"
        );
        assert_eq!(parse(&csv).unwrap(), cal);
    }

    #[test]
    fn a_bad_value_names_the_file_line_and_constant() {
        let e = parse(&GOOD.replace("t_i_polygon,12", "t_i_polygon,-3")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "cal.csv: line 4: t_i_polygon must be a positive number of ns, not `-3`"
        );
        for value in ["nan", "inf", "0", "x", "", "1e999"] {
            let e = parse(&GOOD.replace("t_x,10", &format!("t_x,{value}"))).unwrap_err();
            assert!(
                matches!(
                    e,
                    CalibrationError::BadValue {
                        line: 2,
                        constant: "t_x",
                        ..
                    }
                ),
                "{value}: {e}"
            );
        }
    }

    #[test]
    fn missing_repeated_and_headerless_files_are_errors() {
        let e = parse("constant,ns,how\nt_x,10,a\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "cal.csv: missing t_x_polygon, t_i_polygon, t_i_triangle, t_r_polygon, t_r_triangle, t_s+t_e, t_s+t_l"
        );
        let e = parse(&format!("{GOOD}t_r_polygon,3,again\n")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "cal.csv: line 11: t_r_polygon is given again (first on line 6)"
        );
        let e = parse(GOOD.trim_start_matches("constant,ns,how\n")).unwrap_err();
        assert!(matches!(e, CalibrationError::Header { .. }), "{e}");
        assert!(matches!(
            parse("").unwrap_err(),
            CalibrationError::Header { .. }
        ));
        let missing = Path::new("/nonexistent/cal.csv");
        let e = Calibration::read(missing).unwrap_err();
        assert_eq!(e.to_string(), "cannot read /nonexistent/cal.csv");
    }
}
