//! Choosing an action from policy logits.

use rand::Rng;

/// How the agent turns policy logits into an action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ActionMode {
    /// Sample from softmax(logits) with the agent's seeded generator: the
    /// trained PPO policy as it was trained.
    Sample,
    /// The most likely action (the first one on ties).
    Argmax,
}

/// Sample an action index from softmax(`logits`); returns it and its log
/// probability. The trainer's rollouts and the onboard agent both sample with
/// this (and `libm`'s `exp`, not the platform's), so a policy makes the same
/// choices in training, on the host and on a Cortex-M4 for the same generator
/// state. Allocation-free. An empty `logits` gives action 0.
pub fn sample_action(logits: &[f32], rng: &mut impl Rng) -> (usize, f32) {
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let weight = |l: f32| libm::exp(f64::from(l - max));
    let total: f64 = logits.iter().map(|&l| weight(l)).sum();
    let mut u = rng.random::<f64>() * total;
    let mut chosen = (
        logits.len().saturating_sub(1),
        logits.last().map_or(0.0, |&l| weight(l)),
    );
    for (i, &l) in logits.iter().enumerate() {
        let w = weight(l);
        if u < w {
            chosen = (i, w);
            break;
        }
        u -= w;
    }
    (chosen.0, libm::log(chosen.1 / total) as f32)
}

/// Index of the largest logit (the first on ties; 0 for an empty slice).
pub fn argmax(logits: &[f32]) -> usize {
    let mut best = 0;
    for (i, &l) in logits.iter().enumerate() {
        if logits.get(best).is_some_and(|&b| l > b) {
            best = i;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    #[test]
    fn sampling_follows_the_softmax() {
        let logits = [0.0f32, libm::logf(3.0), f32::NEG_INFINITY, 0.0, 0.0];
        let mut rng = StdRng::seed_from_u64(3);
        let mut counts = [0usize; 5];
        let n = 60_000;
        for _ in 0..n {
            let (a, logp) = sample_action(&logits, &mut rng);
            counts[a] += 1;
            let want = if a == 1 {
                libm::logf(3.0 / 6.0)
            } else {
                libm::logf(1.0 / 6.0)
            };
            assert!((logp - want).abs() < 1e-5);
        }
        assert_eq!(counts[2], 0);
        let share = counts[1] as f64 / n as f64;
        assert!((share - 0.5).abs() < 0.01, "{share}");
    }

    #[test]
    fn argmax_takes_the_first_largest() {
        assert_eq!(argmax(&[0.0, 2.0, 2.0, -1.0]), 1);
        assert_eq!(argmax(&[]), 0);
        assert_eq!(argmax(&[f32::NEG_INFINITY, -5.0]), 1);
    }
}
