//! The small statistics of the experiment tables: mean and sample standard deviation, and two
//! paired tests on per-seed differences, both exact: the sign test and the Wilcoxon signed-rank
//! test.
//!
//! Both tests drop zero differences (ties between the two strategies), as is usual. The
//! Wilcoxon test ranks the absolute differences with average ranks for ties and computes the
//! exact distribution of the positive rank sum over the 2^n equally likely sign patterns (the
//! permutation distribution given the ranks), so its p-value is exact for any n, with or
//! without ties; there is no normal approximation.

use serde::Serialize;

/// Mean, sample standard deviation (n - 1 in the denominator) and count of some values.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Spread {
    pub n: usize,
    pub mean: f64,
    /// `None` for fewer than two values.
    pub std: Option<f64>,
    pub min: f64,
    pub max: f64,
}

/// The spread of `values`; `None` when there are none.
pub fn spread(values: &[f64]) -> Option<Spread> {
    if values.is_empty() {
        return None;
    }
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    let std = (n > 1).then(|| (values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64).sqrt());
    let min = values.iter().copied().fold(f64::INFINITY, f64::min);
    let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Some(Spread { n, mean, std, min, max })
}

/// A paired test's result on the differences `a - b`.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct PairedTest {
    /// Differences below zero (`a` smaller), above zero, and zero.
    pub n_negative: usize,
    pub n_positive: usize,
    pub n_zero: usize,
    /// Two-sided exact p-value; `None` when every difference is zero (or there are none).
    pub p_value: Option<f64>,
}

/// Counts the signs of `differences`.
fn signs(differences: &[f64]) -> (usize, usize, usize) {
    let neg = differences.iter().filter(|d| **d < 0.0).count();
    let pos = differences.iter().filter(|d| **d > 0.0).count();
    (neg, pos, differences.len() - neg - pos)
}

/// The two-sided exact sign test: under the null hypothesis each non-zero difference is
/// negative or positive with probability 1/2, so the number of negative ones is Binomial(n, 1/2);
/// the p-value is twice the probability of a count at least as far from n/2 as the observed one
/// (capped at 1).
pub fn sign_test(differences: &[f64]) -> PairedTest {
    let (n_negative, n_positive, n_zero) = signs(differences);
    let n = n_negative + n_positive;
    let p_value = (n > 0).then(|| {
        let k = n_negative.min(n_positive);
        // P(X <= k) for X ~ Binomial(n, 1/2), with the coefficients built up as floats.
        let mut coefficient = 1.0f64;
        let mut tail = 0.0f64;
        for i in 0..=k {
            if i > 0 {
                coefficient *= (n - i + 1) as f64 / i as f64;
            }
            tail += coefficient;
        }
        (2.0 * tail * 0.5f64.powi(n as i32)).min(1.0)
    });
    PairedTest { n_negative, n_positive, n_zero, p_value }
}

/// The Wilcoxon signed-rank test's result: the sign counts, the positive rank sum and the exact
/// two-sided p-value.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct SignedRank {
    #[serde(flatten)]
    pub signs: PairedTest,
    /// The sum of the (average) ranks of the positive differences.
    pub w_plus: f64,
}

/// The exact two-sided Wilcoxon signed-rank test on `differences` (see the module's note on
/// zeros and ties). The p-value is the probability, over the 2^n sign patterns, of a positive
/// rank sum at least as far from its mean n(n+1)/4 as the observed one.
pub fn signed_rank_test(differences: &[f64]) -> SignedRank {
    let (n_negative, n_positive, n_zero) = signs(differences);
    let mut nonzero: Vec<f64> = differences.iter().copied().filter(|d| *d != 0.0 && !d.is_nan()).collect();
    nonzero.sort_by(|a, b| a.abs().total_cmp(&b.abs()));
    let n = nonzero.len();
    // Twice the average ranks, which are integers (a tie group over ranks i+1..=j has the
    // average (i+1+j)/2).
    let mut doubled = vec![0usize; n];
    let mut i = 0;
    while i < n {
        let mut j = i + 1;
        while j < n && nonzero[j].abs() == nonzero[i].abs() {
            j += 1;
        }
        for r in &mut doubled[i..j] {
            *r = i + 1 + j;
        }
        i = j;
    }
    let w_plus_doubled: usize = nonzero.iter().zip(&doubled).filter(|(d, _)| **d > 0.0).map(|(_, r)| r).sum();
    let total: usize = doubled.iter().sum();
    let p_value = (n > 0).then(|| {
        // The distribution of the doubled positive rank sum: each rank enters with probability
        // 1/2, independently.
        let mut dist = vec![0.0f64; total + 1];
        dist[0] = 1.0;
        let mut reach = 0;
        for &r in &doubled {
            for s in (0..=reach).rev() {
                let p = dist[s] * 0.5;
                dist[s] = p;
                dist[s + r] += p;
            }
            reach += r;
        }
        // Compare doubled distances from the mean, total/2, as integers: |2s - total|.
        let observed = (2 * w_plus_doubled).abs_diff(total);
        let p: f64 = dist.iter().enumerate().filter(|(s, _)| (2 * s).abs_diff(total) >= observed).map(|(_, p)| p).sum();
        p.min(1.0)
    });
    SignedRank { signs: PairedTest { n_negative, n_positive, n_zero, p_value }, w_plus: w_plus_doubled as f64 / 2.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn spread_is_the_mean_and_the_sample_standard_deviation() {
        let s = spread(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]).expect("values");
        assert_eq!(s.n, 8);
        assert!(close(s.mean, 5.0));
        // Sum of squares 32 over n - 1 = 7.
        assert!(close(s.std.expect("two or more"), (32.0f64 / 7.0).sqrt()));
        assert_eq!((s.min, s.max), (2.0, 9.0));
        let one = spread(&[3.5]).expect("one value");
        assert_eq!((one.mean, one.std), (3.5, None));
        assert_eq!(spread(&[]), None);
    }

    #[test]
    fn sign_test_matches_the_binomial_tails_by_hand() {
        // 9 of 10 negative: 2 * (1 + 10) / 1024.
        let mut d = vec![-1.0; 9];
        d.push(2.0);
        let t = sign_test(&d);
        assert_eq!((t.n_negative, t.n_positive, t.n_zero), (9, 1, 0));
        assert!(close(t.p_value.expect("p"), 22.0 / 1024.0));
        // 16 of 16: 2 / 2^16.
        assert!(close(sign_test(&[-0.5; 16]).p_value.expect("p"), 2.0 / 65536.0));
        // 3 against 2 (and a zero, dropped): 2 * (1 + 5 + 10) / 32 = 1 after the cap.
        let t = sign_test(&[-1.0, -2.0, -3.0, 4.0, 5.0, 0.0]);
        assert_eq!(t.n_zero, 1);
        assert_eq!(t.p_value, Some(1.0));
        // 7 of 8: 2 * (1 + 8) / 256.
        let t = sign_test(&[-1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, 1.0]);
        assert!(close(t.p_value.expect("p"), 18.0 / 256.0));
        assert_eq!(sign_test(&[0.0, 0.0]).p_value, None);
        assert_eq!(sign_test(&[]).p_value, None);
    }

    #[test]
    fn signed_rank_test_matches_hand_computed_distributions() {
        // Ranks 1, 2, 3, 4 with the 4 negative: W+ = 6. Of the 16 subsets of {1, 2, 3, 4}, two
        // sum to the mean 5 (1+4, 2+3); every other sum is at least 1 away: p = 14/16.
        let t = signed_rank_test(&[1.0, 2.0, 3.0, -4.0]);
        assert_eq!(t.w_plus, 6.0);
        assert!(close(t.signs.p_value.expect("p"), 14.0 / 16.0));
        // All ten positive: W+ = 55, the maximum; only all-positive and all-negative are as
        // extreme: 2 / 1024.
        let d: Vec<f64> = (1..=10).map(f64::from).collect();
        let t = signed_rank_test(&d);
        assert_eq!(t.w_plus, 55.0);
        assert!(close(t.signs.p_value.expect("p"), 2.0 / 1024.0));
        // Five negative: 2 / 32, the smallest p-value five pairs can give.
        assert!(close(signed_rank_test(&[-0.1, -0.2, -0.3, -0.4, -0.5]).signs.p_value.expect("p"), 2.0 / 32.0));
        // Ranks 1..6 with 1 and 2 negative: W+ = 18 of 21, mean 10.5, |18 - 10.5| = 7.5, so the
        // sums 0..3 and 18..21; subsets of {1..6} with sum <= 3: {}, {1}, {2}, {3}, {1,2}: 5
        // of 64, and as many at the top: p = 10/64.
        let t = signed_rank_test(&[-1.0, -2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(t.w_plus, 18.0);
        assert!(close(t.signs.p_value.expect("p"), 10.0 / 64.0));
    }

    #[test]
    fn signed_rank_test_gives_tied_differences_their_average_rank_and_drops_zeros() {
        // |d| = 1, 1, 2: ranks 1.5, 1.5, 3. All positive: W+ = 6, the maximum of the eight sign
        // patterns' sums (0, 1.5, 1.5, 3, 3, 4.5, 4.5, 6); as extreme: 0 and 6: p = 2/8.
        let t = signed_rank_test(&[1.0, 1.0, 2.0, 0.0]);
        assert_eq!((t.w_plus, t.signs.n_zero), (6.0, 1));
        assert!(close(t.signs.p_value.expect("p"), 0.25));
        // 1, 1, -2: W+ = 3, the mean: p = 1.
        let t = signed_rank_test(&[1.0, 1.0, -2.0]);
        assert_eq!(t.w_plus, 3.0);
        assert!(close(t.signs.p_value.expect("p"), 1.0));
        assert_eq!(signed_rank_test(&[0.0]).signs.p_value, None);
    }

    #[test]
    fn both_tests_are_symmetric_in_the_sign_of_the_differences() {
        let d = [0.3, -1.2, 2.5, 4.0, -0.7, 3.3, 1.1];
        let flipped: Vec<f64> = d.iter().map(|v| -v).collect();
        assert_eq!(sign_test(&d).p_value, sign_test(&flipped).p_value);
        let (a, b) = (signed_rank_test(&d), signed_rank_test(&flipped));
        assert!(close(a.signs.p_value.expect("p"), b.signs.p_value.expect("p")));
        assert!(close(a.w_plus + b.w_plus, 28.0));
    }
}
