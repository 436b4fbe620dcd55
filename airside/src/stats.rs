//! Summary statistics shared by the campaign reports and the vision evaluation: one definition
//! of a percentile, so a p95 means the same in every table. No frames or units of its own: the
//! values keep theirs.

/// The `q`-quantile of `values` (`q` in [0, 1], clamped; 0.5 the median, 0.95 the p95, 1 the
/// maximum) by linear interpolation between the order statistics: with the `n` finite values
/// sorted as `x_0 ≤ … ≤ x_{n-1}` and `h = q (n - 1)`, it is `x_⌊h⌋ + (h - ⌊h⌋)(x_⌊h⌋+1 - x_⌊h⌋)`
/// (type 7 of Hyndman and Fan, the default of NumPy, R and spreadsheets). NaN values are left
/// out; none left gives NaN. The input need not be sorted.
pub fn percentile(values: &[f64], q: f64) -> f64 {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| !v.is_nan()).collect();
    sorted.sort_by(f64::total_cmp);
    percentile_of_sorted(&sorted, q)
}

/// [`percentile`] of values already sorted ascending, without NaN (not checked).
pub fn percentile_of_sorted(sorted: &[f64], q: f64) -> f64 {
    let Some(last) = sorted.len().checked_sub(1) else { return f64::NAN };
    let h = if q.is_nan() { 0.0 } else { q.clamp(0.0, 1.0) } * last as f64;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(last);
    let frac = h - lo as f64;
    // On an order statistic, that value itself (an infinite neighbour would make it NaN).
    if frac == 0.0 { sorted[lo] } else { sorted[lo] + frac * (sorted[hi] - sorted[lo]) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    /// Against NumPy's `np.percentile(x, [0, 25, 50, 90, 95, 100])` of the same values.
    #[test]
    fn interpolates_between_order_statistics_as_numpy_does() {
        let x = [5.0, 1.0, 4.0, 2.0, 3.0];
        for (q, want) in [(0.0, 1.0), (0.25, 2.0), (0.5, 3.0), (0.9, 4.6), (0.95, 4.8), (1.0, 5.0)]
        {
            assert!(close(percentile(&x, q), want), "q {q}: {}", percentile(&x, q));
        }
        // Ten values: the p95 lies between the two largest.
        let y: Vec<f64> = (1..=10).map(f64::from).collect();
        assert!(close(percentile(&y, 0.95), 9.55));
        assert!(close(percentile(&y, 0.5), 5.5));
    }

    #[test]
    fn edge_cases() {
        assert!(percentile(&[], 0.5).is_nan());
        assert!(percentile(&[f64::NAN, f64::NAN], 0.5).is_nan());
        assert!(close(percentile(&[7.0], 0.95), 7.0));
        assert!(close(percentile(&[1.0, f64::NAN, 3.0], 0.5), 2.0), "NaN is left out");
        assert!(close(percentile(&[1.0, 3.0], -1.0), 1.0), "q clamped below");
        assert!(close(percentile(&[1.0, 3.0], 2.0), 3.0), "q clamped above");
        assert!(close(percentile(&[1.0, f64::INFINITY], 0.0), 1.0));
        assert!(percentile(&[1.0, f64::INFINITY], 1.0).is_infinite());
    }

    #[test]
    fn sorted_and_unsorted_agree() {
        let x = [0.3, 0.1, 0.9, 0.5, 0.7, 0.2];
        let mut s = x.to_vec();
        s.sort_by(f64::total_cmp);
        for q in [0.0, 0.1, 0.5, 0.95, 1.0] {
            assert!(close(percentile(&x, q), percentile_of_sorted(&s, q)));
        }
    }
}
