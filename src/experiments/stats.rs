//! Small summary statistics for experiment reports.

/// The median of `v`; `None` when empty.
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    })
}

/// The mean and the largest value of `v`; `None` when empty.
pub fn mean_max(v: &[f64]) -> Option<(f64, f64)> {
    (!v.is_empty()).then(|| {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        (mean, v.iter().copied().fold(f64::NEG_INFINITY, f64::max))
    })
}

/// The largest of the present values; `None` when there are none.
pub fn max_of(v: impl IntoIterator<Item = Option<f64>>) -> Option<f64> {
    v.into_iter().flatten().reduce(f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn medians_means_and_maxima() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(vec![]), None);
        assert_eq!(mean_max(&[1.0, 3.0]), Some((2.0, 3.0)));
        assert_eq!(max_of([Some(1.0), None, Some(4.0)]), Some(4.0));
        assert_eq!(max_of([None]), None);
    }
}
