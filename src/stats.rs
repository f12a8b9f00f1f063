//! Small statistics shared by the population, the scorer's evaluation,
//! reports and the fidelity report: ranks, Spearman's ρ, AUROC,
//! percentiles, the two-sample Kolmogorov–Smirnov statistic, straight-line
//! least squares, bootstrap intervals over groups.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Spearman rank correlation of two equally long series (average ranks
/// for ties); `None` when shorter than 2 or either is constant.
pub fn spearman(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() != b.len() || a.len() < 2 {
        return None;
    }
    let (ra, rb) = (ranks(a), ranks(b));
    let mean = (a.len() as f64 + 1.0) / 2.0;
    let (mut num, mut da, mut db) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        num += (x - mean) * (y - mean);
        da += (x - mean).powi(2);
        db += (y - mean).powi(2);
    }
    (da > 0.0 && db > 0.0).then(|| num / (da * db).sqrt())
}

/// 1-based ranks, ties sharing their average rank.
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
    let mut out = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let rank = (i + j) as f64 / 2.0 + 1.0;
        for &k in &idx[i..=j] {
            out[k] = rank;
        }
        i = j + 1;
    }
    out
}

/// Area under the ROC curve of `scores` for `positive` labels: the
/// probability that a random positive scores above a random negative (ties
/// count half). `None` without both classes.
pub fn auroc(scores: &[f64], positive: &[bool]) -> Option<f64> {
    let pos: Vec<f64> = scores
        .iter()
        .zip(positive)
        .filter(|(_, p)| **p)
        .map(|(s, _)| *s)
        .collect();
    let neg: Vec<f64> = scores
        .iter()
        .zip(positive)
        .filter(|(_, p)| !**p)
        .map(|(s, _)| *s)
        .collect();
    if pos.is_empty() || neg.is_empty() {
        return None;
    }
    let mut wins = 0.0;
    for p in &pos {
        for n in &neg {
            wins += if p > n {
                1.0
            } else if p == n {
                0.5
            } else {
                0.0
            };
        }
    }
    Some(wins / (pos.len() * neg.len()) as f64)
}

/// The median of `v`: its middle value, or the mean of its two middle
/// ones; `None` when empty.
pub fn median(v: &[f64]) -> Option<f64> {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(s[n / 2]),
        _ => Some(0.5 * (s[n / 2 - 1] + s[n / 2])),
    }
}

/// The `q`-quantiles (0–1) of `v`, nearest rank; zeros when empty.
pub fn percentiles<const N: usize>(v: &[f64], q: [f64; N]) -> [f64; N] {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    q.map(|q| {
        if s.is_empty() {
            0.0
        } else {
            s[((s.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize]
        }
    })
}

/// A 95 % percentile bootstrap interval of `statistic` over `groups` (each
/// a list of item indices, e.g. one operator's sessions): every draw takes
/// as many groups as there are, with replacement, with all their items
/// (items of one group are not independent), seeded by `seed`. Draws where
/// the statistic is undefined (`None`: a class missing) are left out;
/// `None` when every draw is.
pub fn bootstrap_interval(
    groups: &[Vec<usize>],
    draws: usize,
    seed: u64,
    statistic: impl Fn(&[usize]) -> Option<f64>,
) -> Option<[f64; 2]> {
    if groups.is_empty() {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut values = Vec::with_capacity(draws);
    let mut pick = Vec::new();
    for _ in 0..draws {
        pick.clear();
        for _ in 0..groups.len() {
            pick.extend_from_slice(&groups[rng.random_range(0..groups.len())]);
        }
        values.extend(statistic(&pick).filter(|v| v.is_finite()));
    }
    if values.is_empty() {
        return None;
    }
    let [lo, hi] = percentiles(&values, [0.025, 0.975]);
    Some([lo, hi])
}

/// Two-sample Kolmogorov–Smirnov statistic: the largest distance between
/// the empirical distribution functions of `a` and `b`, in 0–1 (0: the
/// same distribution of values, 1: no overlap). `None` when either is
/// empty; non-finite values are not samples and are left out.
pub fn ks_statistic(a: &[f64], b: &[f64]) -> Option<f64> {
    let sorted = |v: &[f64]| {
        let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        s.sort_by(f64::total_cmp);
        s
    };
    let (a, b) = (sorted(a), sorted(b));
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (mut i, mut j, mut d) = (0, 0, 0.0_f64);
    // Walk the merged values; at each distinct value both ECDFs have taken
    // every sample equal to it, so ties between the samples count as equal.
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as f64 / na - j as f64 / nb).abs());
    }
    Some(d)
}

/// A straight line `y = intercept + slope · x` fitted by least squares.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LineFit {
    /// Slope, units of y per unit of x.
    pub slope: f64,
    /// Intercept, units of y.
    pub intercept: f64,
}

/// Least-squares straight line through the points (`x[i]`, `y[i]`);
/// `None` with fewer than 2 points, unequal lengths or a constant `x` (no
/// slope is defined).
pub fn line_fit(x: &[f64], y: &[f64]) -> Option<LineFit> {
    if x.len() != y.len() || x.len() < 2 {
        return None;
    }
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx).powi(2);
    }
    // Relative to the spread of x, so that a constant series with rounding
    // noise is still constant.
    if sxx.is_nan() || sxx <= 1e-12 * (1.0 + mx * mx) * n {
        return None;
    }
    let slope = sxy / sxx;
    Some(LineFit {
        slope,
        intercept: my - slope * mx,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bootstrap_intervals_are_reproducible_from_their_seed_and_resample_whole_groups() {
        // Ten groups of three items; the statistic is the mean of values.
        let values: Vec<f64> = (0..30)
            .map(|i| (i / 3) as f64 + 0.1 * (i % 3) as f64)
            .collect();
        let groups: Vec<Vec<usize>> = (0..10).map(|g| (3 * g..3 * g + 3).collect()).collect();
        let mean = |pick: &[usize]| {
            // Whole groups: every draw holds a multiple of three items.
            assert_eq!(pick.len(), 30);
            Some(pick.iter().map(|&i| values[i]).sum::<f64>() / pick.len() as f64)
        };
        let a = bootstrap_interval(&groups, 500, 7, mean).expect("defined");
        assert_eq!(
            a,
            bootstrap_interval(&groups, 500, 7, mean).expect("defined")
        );
        assert_ne!(
            a,
            bootstrap_interval(&groups, 500, 8, mean).expect("defined")
        );
        let point = mean(&(0..30).collect::<Vec<_>>()).expect("defined");
        assert!(a[0] < point && point < a[1], "{a:?} around {point}");
        // Undefined draws are left out; all undefined is no interval.
        assert_eq!(bootstrap_interval(&groups, 50, 7, |_| None), None);
        assert_eq!(bootstrap_interval(&[], 50, 7, mean), None);
    }

    #[test]
    fn spearman_of_monotone_series_is_one_and_ties_average() {
        let a = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(spearman(&a, &[10.0, 20.0, 30.0, 40.0]), Some(1.0));
        assert_eq!(spearman(&a, &[4.0, 3.0, 2.0, 1.0]), Some(-1.0));
        assert_eq!(ranks(&[5.0, 1.0, 5.0]), vec![2.5, 1.0, 2.5]);
        assert_eq!(spearman(&a, &[1.0; 4]), None);
    }

    #[test]
    fn auroc_counts_ordered_pairs() {
        assert_eq!(auroc(&[3.0, 2.0, 1.0], &[true, false, false]), Some(1.0));
        assert_eq!(auroc(&[1.0, 2.0], &[true, false]), Some(0.0));
        assert_eq!(auroc(&[1.0, 1.0], &[true, false]), Some(0.5));
        assert_eq!(auroc(&[1.0], &[true]), None);
        assert_eq!(
            percentiles(&[3.0, 1.0, 2.0], [0.0, 0.5, 1.0]),
            [1.0, 2.0, 3.0]
        );
    }

    #[test]
    fn the_median_of_an_even_count_is_the_mean_of_its_two_middle_values() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }

    #[test]
    fn percentiles_pick_the_nearest_rank() {
        let v: Vec<f64> = (1..=21).map(f64::from).collect();
        // (21 − 1)·0.05 = 1 → the 2nd value; (21 − 1)·0.95 = 19 → the 20th.
        assert_eq!(percentiles(&v, [0.05, 0.5, 0.95]), [2.0, 11.0, 20.0]);
        assert_eq!(percentiles(&[], [0.5]), [0.0]);
        assert_eq!(percentiles(&[4.0], [0.05, 0.95]), [4.0, 4.0]);
    }

    #[test]
    fn ks_statistic_of_known_samples() {
        let a = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(ks_statistic(&a, &a), Some(0.0));
        assert_eq!(ks_statistic(&a, &[10.0, 11.0]), Some(1.0));
        // ECDFs at 2: a 2/4, b 0/2; at 3: 3/4 vs 1/2; at 5: 1 vs 1 → 0.5.
        assert_eq!(ks_statistic(&a, &[2.5, 5.0]), Some(0.5));
        // Ties across the samples are equal values, not a step apart.
        assert_eq!(ks_statistic(&[1.0, 2.0], &[2.0, 1.0]), Some(0.0));
        assert_eq!(ks_statistic(&[0.0, 0.0, 0.0], &[0.0, 1.0]), Some(0.5));
        assert_eq!(ks_statistic(&a, &[]), None);
    }

    #[test]
    fn line_fit_recovers_a_line_and_refuses_a_constant_x() {
        let x = [0.0, 1.0, 2.0, 3.0];
        let y: Vec<f64> = x.iter().map(|x| -0.97 + 0.27 * x).collect();
        let f = line_fit(&x, &y).expect("a slope");
        assert!((f.slope - 0.27).abs() < 1e-12 && (f.intercept + 0.97).abs() < 1e-12);
        // Least squares through (0,0), (1,1), (2,1): slope 1/2, intercept 1/6.
        let f = line_fit(&[0.0, 1.0, 2.0], &[0.0, 1.0, 1.0]).expect("a slope");
        assert!((f.slope - 0.5).abs() < 1e-12 && (f.intercept - 1.0 / 6.0).abs() < 1e-12);
        assert_eq!(line_fit(&[1800.0; 3], &[1.0, 2.0, 3.0]), None);
        assert_eq!(line_fit(&[1.0], &[1.0]), None);
    }
}
