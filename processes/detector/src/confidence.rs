//! The confidence model standing in for YOLOv2's score.
//!
//! With `x = distance / d_v` (horizontal distance over the class's maximum verification
//! distance), `f` the visible fraction clamped to `[0, 1]` and `n` a standard normal draw:
//!
//! ```text
//! mean(x, f) = peak / (1 + exp((x - x_half) / width)) * sqrt(f)
//! c          = clamp(mean + sigma * n, 0, max_confidence)
//! c          = max(c, th_o)            if x <= 1 and f >= min_visible_fraction
//! ```
//!
//! The logistic falls with distance; `x_half` and `width` are solved so that a fully visible
//! object's mean is `mean_confidence_at_dv` at `x = 1` and `mean_confidence_at_2dv` at `x = 2`
//! (defaults 0.78 and 0.42 with a peak of 0.95: about 0.12 at `x = 3`). The square root of the
//! visible fraction lowers partly seen objects. The last line is the paper's model (section
//! 5.2): within the maximum verification distance verification always succeeds, whatever the
//! noise, for an object visible enough to be recognised. Beyond `d_v` the noise decides: at
//! `2 d_v` most draws fall below `th_o`, and below the detection threshold the object is missed.

use crate::DetectorConfig;

/// The confidence model's parameters, derived from a [`DetectorConfig`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfidenceModel {
    pub th_o: f64,
    pub min_visible_fraction: f64,
    pub peak: f64,
    /// The normalised distance at which a fully visible object's mean is half the peak.
    pub x_half: f64,
    /// The logistic's width in normalised distance.
    pub width: f64,
    pub sigma: f64,
    pub max_confidence: f64,
}

impl ConfidenceModel {
    /// The model of a configuration (assumed valid: see [`DetectorConfig::validate`]).
    pub fn new(config: &DetectorConfig) -> ConfidenceModel {
        let peak = config.peak_confidence;
        // peak / (1 + exp((x - x_half) / width)) = m  <=>  (x - x_half) / width = ln(peak / m - 1).
        let l1 = (peak / config.mean_confidence_at_dv - 1.0).ln();
        let l2 = (peak / config.mean_confidence_at_2dv - 1.0).ln();
        let width = 1.0 / (l2 - l1);
        let x_half = 1.0 - l1 * width;
        ConfidenceModel {
            th_o: config.th_o,
            min_visible_fraction: config.min_visible_fraction,
            peak,
            x_half,
            width,
            sigma: config.noise_sigma,
            max_confidence: config.max_confidence,
        }
    }

    /// The mean confidence (before noise and the guarantee).
    pub fn mean(&self, distance_m: f64, d_verify_m: f64, visible_fraction: f64) -> f64 {
        let x = normalised_distance(distance_m, d_verify_m);
        let f = if visible_fraction.is_nan() { 0.0 } else { visible_fraction.clamp(0.0, 1.0) };
        self.peak / (1.0 + ((x - self.x_half) / self.width).exp()) * f.sqrt()
    }

    /// Whether the verification guarantee applies: inside the verification distance and visible
    /// enough.
    pub fn guaranteed(&self, distance_m: f64, d_verify_m: f64, visible_fraction: f64) -> bool {
        normalised_distance(distance_m, d_verify_m) <= 1.0 && visible_fraction >= self.min_visible_fraction
    }

    /// The confidence of a detection at horizontal `distance_m` of a class with maximum
    /// verification distance `d_verify_m`, `visible_fraction` of it visible, with the standard
    /// normal draw `noise_draw` (any value: a non-finite draw counts as 0). Always in
    /// `[0, max_confidence]`, and at least `th_o` where [`ConfidenceModel::guaranteed`] holds.
    pub fn confidence(&self, distance_m: f64, d_verify_m: f64, visible_fraction: f64, noise_draw: f64) -> f32 {
        let noise = if noise_draw.is_finite() { noise_draw } else { 0.0 };
        let mean = self.mean(distance_m, d_verify_m, visible_fraction);
        let mut c = (mean + self.sigma * noise).clamp(0.0, self.max_confidence);
        if self.guaranteed(distance_m, d_verify_m, visible_fraction) {
            c = c.max(self.th_o);
        }
        c as f32
    }
}

/// `distance / d_v`, infinite for nonsense input (so the object is out of reach).
fn normalised_distance(distance_m: f64, d_verify_m: f64) -> f64 {
    if distance_m.is_finite() && distance_m >= 0.0 && d_verify_m.is_finite() && d_verify_m > 0.0 {
        distance_m / d_verify_m
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    fn model() -> ConfidenceModel {
        ConfidenceModel::new(&DetectorConfig::default())
    }

    #[test]
    fn the_logistic_meets_its_calibration_points() {
        let m = model();
        let c = DetectorConfig::default();
        assert!((m.mean(4.0, 4.0, 1.0) - c.mean_confidence_at_dv).abs() < 1e-12);
        assert!((m.mean(8.0, 4.0, 1.0) - c.mean_confidence_at_2dv).abs() < 1e-12);
        assert!(m.mean(0.0, 4.0, 1.0) > 0.9 && m.mean(12.0, 4.0, 1.0) < 0.15);
    }

    proptest! {
        #[test]
        fn inside_the_verification_distance_and_visible_enough_confidence_reaches_th_o(
            d_v in 0.5f64..6.0,
            x in 0.0f64..=1.0,
            f in 0.5f64..=1.0,
            noise in prop::num::f64::ANY,
        ) {
            let m = model();
            let c = m.confidence(x * d_v, d_v, f, noise);
            prop_assert!(f64::from(c) >= m.th_o, "c = {c} at x = {x}, f = {f}, noise = {noise}");
        }

        #[test]
        fn confidence_stays_within_zero_and_the_maximum(
            d in prop::num::f64::ANY,
            d_v in prop::num::f64::ANY,
            f in prop::num::f64::ANY,
            noise in prop::num::f64::ANY,
        ) {
            let m = model();
            let c = m.confidence(d, d_v, f, noise);
            prop_assert!((0.0..=m.max_confidence as f32).contains(&c), "{c}");
        }

        #[test]
        fn mean_confidence_falls_with_distance_and_rises_with_visibility(
            d_v in 0.5f64..6.0,
            x in 0.0f64..4.0,
            dx in 0.01f64..2.0,
            f in 0.05f64..0.95,
            df in 0.01f64..0.5,
        ) {
            let m = model();
            prop_assert!(m.mean(x * d_v, d_v, f) > m.mean((x + dx) * d_v, d_v, f));
            prop_assert!(m.mean(x * d_v, d_v, f) < m.mean(x * d_v, d_v, (f + df).min(1.0)));
        }

        #[test]
        fn at_twice_the_verification_distance_a_substantial_share_is_low_confidence(
            d_v in 1.5f64..4.0,
            seed in any::<u64>(),
        ) {
            let m = model();
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let n = 400;
            let mut low = 0;
            for _ in 0..n {
                let noise: f64 = StandardNormal.sample(&mut rng);
                if f64::from(m.confidence(2.0 * d_v, d_v, 1.0, noise)) < m.th_o {
                    low += 1;
                }
            }
            // The expected share is P(N(0.42, 0.1) < 0.5) = 0.79.
            prop_assert!(low * 2 > n, "{low} of {n}");
        }
    }

    #[test]
    fn over_many_seeded_trials_fully_visible_objects_inside_d_v_always_score_th_o() {
        let m = model();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for trial in 0..100_000 {
            let d_v = 1.5 + 2.5 * f64::from(trial % 100) / 99.0;
            let x = f64::from(trial % 1000) / 999.0;
            let noise: f64 = StandardNormal.sample(&mut rng);
            let c = m.confidence(x * d_v, d_v, 1.0, noise * 5.0);
            assert!(f64::from(c) >= m.th_o, "trial {trial}: {c}");
        }
    }

    #[test]
    fn far_objects_are_sometimes_missed_and_never_guaranteed() {
        let m = model();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = 2000;
        let mut missed = 0;
        for _ in 0..n {
            let noise: f64 = StandardNormal.sample(&mut rng);
            if m.confidence(3.0 * 2.0, 2.0, 1.0, noise) < 0.2 {
                missed += 1;
            }
        }
        assert!(missed > n / 2, "{missed} of {n} missed at 3 d_v");
        assert!(!m.guaranteed(1.01 * 3.0, 3.0, 1.0) && !m.guaranteed(1.0, 3.0, 0.49));
    }
}
