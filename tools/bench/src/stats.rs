//! Quantiles of latency histograms and the number formats of the report.

use hdrhistogram::Histogram;
use serde::Serialize;

/// A histogram of nanoseconds, 1 ns to 60 s at 3 significant digits (recording never
/// allocates once it exists).
pub fn histogram() -> Histogram<u64> {
    // The bounds are constants that hdrhistogram accepts.
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid histogram bounds")
}

/// The summary of one latency distribution, microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quantiles {
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub mean_us: f64,
    /// Values recorded.
    pub samples: u64,
}

/// p50, p99, p99.9, max and mean of a histogram of nanoseconds, in microseconds
/// (all zero when it is empty).
pub fn quantiles(h: &Histogram<u64>) -> Quantiles {
    if h.is_empty() {
        return Quantiles {
            p50_us: 0.0,
            p99_us: 0.0,
            p999_us: 0.0,
            max_us: 0.0,
            mean_us: 0.0,
            samples: 0,
        };
    }
    let us = |ns: u64| ns as f64 / 1000.0;
    Quantiles {
        p50_us: us(h.value_at_quantile(0.5)),
        p99_us: us(h.value_at_quantile(0.99)),
        p999_us: us(h.value_at_quantile(0.999)),
        max_us: us(h.max()),
        mean_us: h.mean() / 1000.0,
        samples: h.len(),
    }
}

/// A latency in microseconds with about three significant digits: `0.62`, `7.41`, `13.2`, `245`.
pub fn fmt_us(us: f64) -> String {
    if !us.is_finite() {
        return "-".into();
    }
    let a = us.abs();
    if a < 10.0 {
        format!("{us:.2}")
    } else if a < 100.0 {
        format!("{us:.1}")
    } else {
        group_thousands(us.round() as i64)
    }
}

/// A rate or count with thousands separators: `5,123`; below 100 with one decimal.
pub fn fmt_rate(x: f64) -> String {
    if !x.is_finite() {
        return "-".into();
    }
    if x.abs() < 100.0 {
        format!("{x:.1}")
    } else {
        group_thousands(x.round() as i64)
    }
}

/// A ratio `a / b` as `1.07x`; `-` when undefined.
pub fn fmt_ratio(r: Option<f64>) -> String {
    match r {
        Some(r) if r.is_finite() => {
            if r < 10.0 {
                format!("{r:.2}x")
            } else {
                format!("{r:.1}x")
            }
        }
        _ => "-".into(),
    }
}

/// `a / b` if both are finite and `b > 0`.
pub fn ratio(a: f64, b: f64) -> Option<f64> {
    (a.is_finite() && b.is_finite() && b > 0.0).then(|| a / b)
}

/// `1234567` -> `1,234,567`.
pub fn group_thousands(n: i64) -> String {
    let digits = n.unsigned_abs().to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3 + 1);
    if n < 0 {
        out.push('-');
    }
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// The median of `xs` (mean of the middle two for an even count); `None` when empty.
pub fn median(xs: &[f64]) -> Option<f64> {
    if xs.is_empty() {
        return None;
    }
    let mut v: Vec<f64> = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_a_known_distribution() {
        let mut h = histogram();
        for ns in 1..=1000u64 {
            h.record(ns * 1000).unwrap(); // 1 .. 1000 us
        }
        let q = quantiles(&h);
        assert_eq!(q.samples, 1000);
        assert!((q.p50_us - 500.0).abs() < 1.0, "{q:?}");
        assert!((q.p99_us - 990.0).abs() < 1.5, "{q:?}");
        assert!((q.p999_us - 999.0).abs() < 1.5, "{q:?}");
        assert!((q.max_us - 1000.0).abs() < 1.5, "{q:?}");
        assert!((q.mean_us - 500.5).abs() < 1.0, "{q:?}");
    }

    #[test]
    fn empty_histogram_is_all_zero() {
        let q = quantiles(&histogram());
        assert_eq!(q.samples, 0);
        assert_eq!(q.p50_us, 0.0);
        assert_eq!(q.max_us, 0.0);
    }

    #[test]
    fn latency_formatting_keeps_three_digits() {
        assert_eq!(fmt_us(0.6234), "0.62");
        assert_eq!(fmt_us(7.406), "7.41");
        assert_eq!(fmt_us(13.24), "13.2");
        assert_eq!(fmt_us(245.4), "245");
        assert_eq!(fmt_us(12_345.0), "12,345");
        assert_eq!(fmt_us(f64::NAN), "-");
    }

    #[test]
    fn rates_and_ratios() {
        assert_eq!(fmt_rate(5123.4), "5,123");
        assert_eq!(fmt_rate(1_234_567.0), "1,234,567");
        assert_eq!(fmt_rate(42.25), "42.2");
        assert_eq!(group_thousands(-1000), "-1,000");
        assert_eq!(group_thousands(999), "999");
        assert_eq!(fmt_ratio(ratio(3.0, 2.0)), "1.50x");
        assert_eq!(fmt_ratio(ratio(150.0, 2.0)), "75.0x");
        assert_eq!(fmt_ratio(ratio(1.0, 0.0)), "-");
    }

    #[test]
    fn median_of_odd_and_even() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }
}
