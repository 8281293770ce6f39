//! The unit costs of the paper's time model, (10) and (15), as measured on
//! this machine by `calibrate`, and their file, `calibration.csv`
//! (`constant,ns,how` rows).

use std::path::Path;

use grid_build::CostModel;

use crate::AnalysisError;
use crate::synth::Prims;

/// The unit costs of (10) and (15), measured on this machine, ns.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Calibration {
    /// t_x: one next-cell step with its bit test (the triangle fit).
    pub(crate) t_x: f64,
    /// t_x of the polygon fit, which also carries the per-voxel polygon
    /// cell records.
    pub(crate) t_x_polygon: f64,
    /// t_i for a polygon: plane intersection plus its edge tests.
    pub(crate) t_i_polygon: f64,
    /// t_i for a triangle: one watertight triangle test.
    pub(crate) t_i_triangle: f64,
    /// t_r for a polygon reference (signature check and voxel lookup).
    pub(crate) t_r_polygon: f64,
    /// t_r for a triangle reference.
    pub(crate) t_r_triangle: f64,
    /// t_s + t_e: a ray that exits without a hit (set-up, sky).
    pub(crate) t_se: f64,
    /// t_s + t_l: a ray that ends on an object (set-up, lighting).
    pub(crate) t_sl: f64,
}

impl Calibration {
    pub(crate) const NAMES: [&'static str; 8] = [
        "t_x",
        "t_x_polygon",
        "t_i_polygon",
        "t_i_triangle",
        "t_r_polygon",
        "t_r_triangle",
        "t_s+t_e",
        "t_s+t_l",
    ];

    pub(crate) fn values(&self) -> [f64; 8] {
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

    /// The model for the paper's polygons or for triangles.
    pub(crate) fn model(&self, prims: Prims) -> CostModel {
        let (t_x, t_i, t_r) = match prims {
            Prims::Polygons => (self.t_x_polygon, self.t_i_polygon, self.t_r_polygon),
            Prims::Triangles => (self.t_x, self.t_i_triangle, self.t_r_triangle),
        };
        CostModel {
            t_x,
            t_i,
            t_r,
            ..CostModel::MEASURED
        }
    }

    /// (15): t₀ = t_s + t_e·e^(−δ) + t_l·(1 − e^(−δ)), δ = αNρ₀/2.
    pub(crate) fn t0(&self, delta: f64) -> f64 {
        grid_build::ray_overhead(self.t_se, self.t_sl, delta)
    }

    /// t₀ for a measured hit fraction.
    pub(crate) fn t0_measured(&self, hits: f64) -> f64 {
        self.t_se * (1.0 - hits) + self.t_sl * hits
    }
}

/// The calibration's file name in an output directory.
pub(crate) const CALIBRATION_CSV: &str = "calibration.csv";
/// rows, such as the micro-measurements, are ignored). Every constant of
/// [`Calibration::NAMES`] must be there once, finite and positive.
pub(crate) fn parse_calibration(text: &str) -> Result<Calibration, String> {
    let mut v = [f64::NAN; 8];
    for (i, line) in text.lines().enumerate().skip(1) {
        let mut f = line.split(',');
        let (Some(name), Some(value)) = (f.next(), f.next()) else {
            continue;
        };
        if let Some(k) = Calibration::NAMES.iter().position(|n| *n == name) {
            match value.trim().parse::<f64>() {
                Ok(x) if x.is_finite() && x > 0.0 => v[k] = x,
                _ => {
                    return Err(format!(
                        "line {}: {name} must be a positive number of ns, not `{value}`",
                        i + 1
                    ));
                }
            }
        }
    }
    let missing: Vec<&str> = Calibration::NAMES
        .iter()
        .zip(v)
        .filter(|(_, x)| x.is_nan())
        .map(|(n, _)| *n)
        .collect();
    if missing.is_empty() {
        Ok(Calibration::from_values(v))
    } else {
        Err(format!("missing {}", missing.join(", ")))
    }
}

/// The cost model of a calibration file written by `analyze calibrate`,
/// for `--calibration`: the polygon or the triangle constants.
pub fn cost_model(path: &Path, polygons: bool) -> Result<CostModel, AnalysisError> {
    let error = |message: String| AnalysisError::Calibration {
        file: path.to_path_buf(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| error(format!("cannot read: {e}")))?;
    let cal = parse_calibration(&text).map_err(error)?;
    Ok(cal.model(if polygons {
        Prims::Polygons
    } else {
        Prims::Triangles
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "constant,ns,how\nt_x,10,a\nt_x_polygon,11,b\nt_i_polygon,12,c\nt_i_triangle,13,d\nt_r_polygon,14,e\nt_r_triangle,15,f\nt_s+t_e,80,g\nt_s+t_l,90,h\nmicro t_x,1.2,i\n";

    #[test]
    fn parses_every_constant_and_ignores_other_rows() {
        let cal = parse_calibration(GOOD).unwrap();
        assert_eq!(
            cal.values(),
            [10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 80.0, 90.0]
        );
        let m = cal.model(Prims::Triangles);
        assert_eq!((m.t_x, m.t_i, m.t_r), (10.0, 13.0, 15.0));
        let m = cal.model(Prims::Polygons);
        assert_eq!((m.t_x, m.t_i, m.t_r), (11.0, 12.0, 14.0));
        // (15): no objects, every ray misses; t₀ for a hit fraction.
        assert_eq!(cal.t0(0.0), 80.0);
        assert!((cal.t0_measured(0.25) - 82.5).abs() < 1e-12);
    }

    #[test]
    fn a_bad_or_missing_constant_is_named() {
        let bad = GOOD.replace("t_i_polygon,12", "t_i_polygon,-3");
        let e = parse_calibration(&bad).unwrap_err();
        assert!(
            e.contains("line 4") && e.contains("t_i_polygon") && e.contains("-3"),
            "{e}"
        );
        for value in ["nan", "inf", "0", "x", ""] {
            let bad = GOOD.replace("t_x,10", &format!("t_x,{value}"));
            assert!(parse_calibration(&bad).is_err(), "{value}");
        }
        let e = parse_calibration("constant,ns,how\nt_x,10,a\n").unwrap_err();
        assert!(e.starts_with("missing t_x_polygon, t_i_polygon"), "{e}");
    }
}
