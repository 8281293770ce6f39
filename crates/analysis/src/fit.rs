//! The statistics the experiments reduce their measurements with: the
//! median, least-squares lines (with and without an intercept) and power-law
//! exponents. Pure functions of their inputs.

/// The median of `v` (sorting it); NaN for no values.
pub(crate) fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.is_empty() {
        f64::NAN
    } else if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// The first quartile, the median and the third quartile of `v` (sorting
/// it; linear interpolation between order statistics); NaN for no values.
/// The interval every timed comparison of issue 17 is reported with.
pub(crate) fn quartiles(v: &mut [f64]) -> [f64; 3] {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| {
        if v.is_empty() {
            return f64::NAN;
        }
        let x = q * (v.len() - 1) as f64;
        let (i, f) = (x.floor() as usize, x - x.floor());
        let j = (i + 1).min(v.len() - 1);
        v[i] + f * (v[j] - v[i])
    };
    [at(0.25), at(0.5), at(0.75)]
}

/// Least-squares line y = a + b·x; returns (a, b).
pub(crate) fn fit_line(points: &[(f64, f64)]) -> (f64, f64) {
    let k = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / k, sy / k);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (x, y) in points {
        sxy += (x - mx) * (y - my);
        sxx += (x - mx) * (x - mx);
    }
    let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    (my - b * mx, b)
}

/// costs; `None` when singular or a cost comes out negative.
pub(crate) fn fit_two(rows: &[([f64; 2], f64)]) -> Option<[f64; 2]> {
    let (mut s00, mut s01, mut s11, mut s0y, mut s1y) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (x, y) in rows {
        s00 += x[0] * x[0];
        s01 += x[0] * x[1];
        s11 += x[1] * x[1];
        s0y += x[0] * y;
        s1y += x[1] * y;
    }
    let det = s00 * s11 - s01 * s01;
    if det.abs() < 1e-12 * (s00 * s11).max(1e-300) {
        return None;
    }
    let a = (s0y * s11 - s1y * s01) / det;
    let b = (s1y * s00 - s0y * s01) / det;
    (a > 0.0 && b > 0.0 && a.is_finite() && b.is_finite()).then_some([a, b])
}

/// Least-squares slope of log y against log x.
pub(crate) fn exponent(points: &[(f64, f64)]) -> f64 {
    let logs: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.0 > 0.0 && p.1 > 0.0)
        .map(|p| (p.0.ln(), p.1.ln()))
        .collect();
    fit_line(&logs).1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_even_and_no_values() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&mut [7.0]), 7.0);
        assert!(median(&mut []).is_nan());
        // An outlier moves the mean, not the median.
        assert_eq!(median(&mut [1.0, 1e9, 2.0, 3.0, 2.0]), 2.0);
    }

    #[test]
    fn quartiles_interpolate_between_order_statistics() {
        assert_eq!(quartiles(&mut [5.0, 1.0, 4.0, 2.0, 3.0]), [2.0, 3.0, 4.0]);
        assert_eq!(quartiles(&mut [1.0, 2.0]), [1.25, 1.5, 1.75]);
        assert_eq!(quartiles(&mut [7.0]), [7.0; 3]);
        assert!(quartiles(&mut []).iter().all(|q| q.is_nan()));
    }

    #[test]
    fn fit_line_recovers_a_line() {
        let points: Vec<(f64, f64)> = (0..10)
            .map(|i| (f64::from(i), 3.0 + 0.5 * f64::from(i)))
            .collect();
        let (a, b) = fit_line(&points);
        assert!(
            (a - 3.0).abs() < 1e-12 && (b - 0.5).abs() < 1e-12,
            "{a} {b}"
        );
        // Symmetric noise about the line leaves it where it is.
        let noisy: Vec<(f64, f64)> = points
            .iter()
            .flat_map(|&(x, y)| [(x, y + 1.0), (x, y - 1.0)])
            .collect();
        let (a2, b2) = fit_line(&noisy);
        assert!((a2 - a).abs() < 1e-12 && (b2 - b).abs() < 1e-12);
        // All x equal: no slope, the mean as intercept.
        assert_eq!(fit_line(&[(1.0, 2.0), (1.0, 4.0)]), (3.0, 0.0));
    }

    #[test]
    fn fit_two_recovers_positive_costs_and_refuses_the_rest() {
        let rows: Vec<([f64; 2], f64)> = [[1.0, 2.0], [3.0, 1.0], [2.0, 5.0], [4.0, 4.0]]
            .iter()
            .map(|&x| (x, 1.5 * x[0] + 0.25 * x[1]))
            .collect();
        let [a, b] = fit_two(&rows).unwrap();
        assert!(
            (a - 1.5).abs() < 1e-12 && (b - 0.25).abs() < 1e-12,
            "{a} {b}"
        );
        // A negative cost is refused.
        let negative: Vec<([f64; 2], f64)> =
            rows.iter().map(|&(x, _)| (x, 2.0 * x[0] - x[1])).collect();
        assert_eq!(fit_two(&negative), None);
        // Collinear columns are singular.
        let singular: Vec<([f64; 2], f64)> = (1..5)
            .map(|i| ([f64::from(i), 2.0 * f64::from(i)], f64::from(i)))
            .collect();
        assert_eq!(fit_two(&singular), None);
    }

    #[test]
    fn exponent_of_a_power_law() {
        let points: Vec<(f64, f64)> = [10.0, 100.0, 1000.0, 1e4]
            .iter()
            .map(|&n: &f64| (n, 7.0 * n.powf(1.0 / 3.0)))
            .collect();
        assert!((exponent(&points) - 1.0 / 3.0).abs() < 1e-12);
        // Non-positive points have no logarithm and are left out.
        let mut with_zero = points.clone();
        with_zero.push((0.0, 5.0));
        with_zero.push((50.0, -1.0));
        assert!((exponent(&with_zero) - 1.0 / 3.0).abs() < 1e-12);
    }
}
