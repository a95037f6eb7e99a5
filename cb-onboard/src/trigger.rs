//! The novelty trigger: keep a frame when its bonus is above a running
//! quantile of the bonuses seen so far.
//!
//! It ranks the raw KL, not the normalised intrinsic reward: a quantile does
//! not depend on scale, and the reward normaliser's scale (the std of the
//! discounted intrinsic return) drifts while that return fills up, for
//! hundreds of steps at gamma = 0.99, which pushed every later frame below
//! the quantile of the early ones (a random compressor kept 0 of 500 frames
//! that way).
//!
//! The quantile is tracked with the P-square algorithm (Jain and Chlamtac,
//! "The P² algorithm for dynamic calculation of quantiles and histograms
//! without storing observations", CACM 1985): five markers whose heights are
//! adjusted by piecewise-parabolic interpolation as each value arrives. It
//! needs constant memory (about 100 bytes) and constant time per value, has no
//! bins to size in advance, and adapts as the bonus's scale drifts. With
//! quantile `p`, the trigger keeps about `1 - p` of frames once warmed up; a
//! CB agent should spend that share on clean novel frames, not on noise.

/// A P-square estimate of the `p` quantile of a stream, and the decision to
/// keep each new value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trigger {
    p: f32,
    warmup: u32,
    count: u32,
    /// Marker heights (the first five values, sorted, until warmed up).
    q: [f64; 5],
    /// Marker positions (1-based ranks; whole numbers, exact in f64 up to
    /// 2^53 values).
    n: [f64; 5],
    /// Increments of the desired positions per value.
    step: [f64; 5],
}

impl Trigger {
    /// A trigger at quantile `p` in (0, 1) that keeps nothing before it has
    /// seen `warmup >= 5` values. `None` for a `p` or `warmup` out of range.
    pub fn new(p: f32, warmup: u32) -> Option<Self> {
        if !(p > 0.0 && p < 1.0) || warmup < 5 {
            return None;
        }
        let p64 = f64::from(p);
        Some(Self {
            p,
            warmup,
            count: 0,
            q: [0.0; 5],
            n: [1.0, 2.0, 3.0, 4.0, 5.0],
            step: [0.0, p64 / 2.0, p64, (1.0 + p64) / 2.0, 1.0],
        })
    }

    /// The quantile tracked.
    pub fn quantile(&self) -> f32 {
        self.p
    }

    /// Values seen.
    pub fn count(&self) -> u32 {
        self.count
    }

    /// The current estimate of the quantile (`None` before five values).
    pub fn estimate(&self) -> Option<f32> {
        (self.count >= 5).then_some(self.q[2] as f32)
    }

    /// Decide on `x` against the estimate so far (keep it when warmed up and
    /// `x` is above the estimate), then add `x` to the estimate. A non-finite
    /// `x` is never kept and is not added.
    pub fn observe(&mut self, x: f32) -> bool {
        if !x.is_finite() {
            return false;
        }
        let keep = self.count >= self.warmup && self.count >= 5 && f64::from(x) > self.q[2];
        self.add(f64::from(x));
        keep
    }

    fn add(&mut self, x: f64) {
        let c = self.count as usize;
        self.count = self.count.saturating_add(1);
        if c < 5 {
            if let Some(slot) = self.q.get_mut(c) {
                *slot = x;
            }
            if c == 4 {
                self.q.sort_unstable_by(f64::total_cmp);
            }
            return;
        }
        let q = &mut self.q;
        let k = if x < q[0] {
            q[0] = x;
            0
        } else if x >= q[4] {
            q[4] = q[4].max(x);
            3
        } else {
            // q[0] <= x < q[4]: the cell whose upper marker exceeds x
            (1..5).find(|&i| x < q[i]).map_or(3, |i| i - 1)
        };
        for i in k + 1..5 {
            self.n[i] += 1.0;
        }
        // Desired positions from the count (not accumulated, so they do not
        // drift): n'_i = 1 + (count - 1) * step_i.
        let seen = f64::from(self.count) - 1.0;
        for i in 1..4 {
            let d = 1.0 + seen * self.step[i] - self.n[i];
            let up = d >= 1.0 && self.n[i + 1] - self.n[i] > 1.0;
            let down = d <= -1.0 && self.n[i - 1] - self.n[i] < -1.0;
            if !(up || down) {
                continue;
            }
            let s = if up { 1.0 } else { -1.0 };
            let (n, q) = (&self.n, &self.q);
            let parabolic = q[i]
                + s / (n[i + 1] - n[i - 1])
                    * ((n[i] - n[i - 1] + s) * (q[i + 1] - q[i]) / (n[i + 1] - n[i])
                        + (n[i + 1] - n[i] - s) * (q[i] - q[i - 1]) / (n[i] - n[i - 1]));
            let new = if q[i - 1] < parabolic && parabolic < q[i + 1] {
                parabolic
            } else {
                let j = if up { i + 1 } else { i - 1 };
                q[i] + s * (q[j] - q[i]) / (n[j] - n[i])
            };
            self.q[i] = new;
            self.n[i] += s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    #[test]
    fn tracks_quantiles_of_uniform_and_skewed_streams() {
        for p in [0.5f32, 0.9, 0.99] {
            let mut t = Trigger::new(p, 5).unwrap();
            let mut rng = StdRng::seed_from_u64(7);
            for _ in 0..100_000 {
                t.observe(rng.random::<f32>());
            }
            let e = t.estimate().unwrap();
            assert!((e - p).abs() < 0.01, "uniform p {p}: {e}");
            // exponential: quantile -ln(1 - p)
            let mut t = Trigger::new(p, 5).unwrap();
            for _ in 0..100_000 {
                t.observe(-libm::logf(1.0 - rng.random::<f32>()));
            }
            let (e, want) = (t.estimate().unwrap(), -libm::logf(1.0 - p));
            assert!(
                (e - want).abs() < 0.03 * want.max(1.0),
                "exp p {p}: {e} vs {want}"
            );
        }
    }

    #[test]
    fn keeps_the_top_share_after_warm_up_and_nothing_before() {
        let mut t = Trigger::new(0.9, 200).unwrap();
        let mut rng = StdRng::seed_from_u64(1);
        let early = (0..200).filter(|_| t.observe(rng.random::<f32>())).count();
        assert_eq!(early, 0);
        let n = 50_000;
        let kept = (0..n).filter(|_| t.observe(rng.random::<f32>())).count();
        let rate = kept as f32 / n as f32;
        assert!((rate - 0.1).abs() < 0.01, "{rate}");
        assert!(!t.observe(f32::NAN));
        assert_eq!(t.count(), 200 + n as u32);
    }

    #[test]
    fn a_million_values_do_not_drift() {
        let mut t = Trigger::new(0.9, 5).unwrap();
        let mut rng = StdRng::seed_from_u64(9);
        let n = 2_000_000;
        let mut kept = 0;
        for i in 0..n {
            let k = t.observe(rng.random::<f32>());
            if i >= n - 200_000 {
                kept += usize::from(k);
            }
        }
        assert!((t.estimate().unwrap() - 0.9).abs() < 0.005);
        let rate = kept as f32 / 200_000.0;
        assert!((rate - 0.1).abs() < 0.005, "{rate}");
    }

    #[test]
    fn constant_and_rising_streams_stay_finite() {
        let mut t = Trigger::new(0.9, 5).unwrap();
        for _ in 0..1000 {
            assert!(!t.observe(1.0));
        }
        assert_eq!(t.estimate(), Some(1.0));
        for i in 0..10_000 {
            t.observe(i as f32);
        }
        assert!(t.estimate().unwrap().is_finite());
        assert!(Trigger::new(1.0, 5).is_none());
        assert!(Trigger::new(0.5, 4).is_none());
    }
}
