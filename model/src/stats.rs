//! Order statistics for benchmark tables and run summaries: one definition of a percentile
//! for every figure weldcell reports.

/// The `p`-quantile (0 ≤ p ≤ 1) of `sorted` (ascending) by the nearest-rank rule: the smallest
/// value with at least a share `p` of the values at or below it (`p = 0`: the minimum, `p = 1`:
/// the maximum). `None` when empty.
pub fn percentile<T: Copy>(sorted: &[T], p: f64) -> Option<T> {
    if sorted.is_empty() {
        return None;
    }
    let n = sorted.len();
    let rank = (n as f64 * p.clamp(0.0, 1.0)).ceil() as usize;
    Some(sorted[rank.clamp(1, n) - 1])
}

/// The median (nearest rank) of `v`, which it sorts; NaN when empty.
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    percentile(v, 0.5).unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank() {
        let v: Vec<u32> = (1..=100).collect();
        assert_eq!(percentile(&v, 0.5), Some(50));
        assert_eq!(percentile(&v, 0.99), Some(99));
        assert_eq!(percentile(&v, 0.999), Some(100));
        assert_eq!(percentile(&v, 0.0), Some(1));
        assert_eq!(percentile(&v, 1.0), Some(100));
        assert_eq!(percentile::<u32>(&[], 0.5), None);
        assert_eq!(percentile(&[7], 0.99), Some(7));
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert!(median(&mut []).is_nan());
    }
}
