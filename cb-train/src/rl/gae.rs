//! Generalised advantage estimation (Schulman et al. 2016) over a rollout
//! stored time-major (`t * envs + e`).

/// Advantages and returns of one reward stream.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimates {
    /// `A_t`, time-major.
    pub advantages: Vec<f32>,
    /// `A_t + V(s_t)`: the lambda-returns the value head regresses on.
    pub returns: Vec<f32>,
}

/// One reward stream of a rollout, time-major (`t * envs + e`).
#[derive(Debug, Clone, Copy)]
pub struct Stream<'a> {
    /// `r_t`.
    pub rewards: &'a [f32],
    /// `V(s_t)`.
    pub values: &'a [f32],
    /// `V(s_T)` per environment: the bootstrap after the last step.
    pub last_values: &'a [f32],
    /// `dones[t * envs + e]`: the episode ended with step `t` (the next state
    /// belongs to a new episode). `None` ignores episode ends, as the
    /// non-episodic intrinsic stream does.
    pub dones: Option<&'a [bool]>,
}

/// GAE for `envs` environments over `rewards.len() / envs` steps. The
/// slices must have matching lengths (the trainer builds them together).
pub fn gae(stream: Stream<'_>, envs: usize, gamma: f32, lambda: f32) -> Estimates {
    let Stream {
        rewards,
        values,
        last_values,
        dones,
    } = stream;
    let n = rewards.len();
    let steps = n.checked_div(envs).unwrap_or(0);
    let mut advantages = vec![0.0f32; n];
    let mut running = vec![0.0f32; envs];
    for t in (0..steps).rev() {
        for e in 0..envs {
            let i = t * envs + e;
            let next_value = if t + 1 == steps {
                last_values[e]
            } else {
                values[i + envs]
            };
            let ended = dones.is_some_and(|d| d[i]);
            let keep = if ended { 0.0 } else { 1.0 };
            let delta = rewards[i] + gamma * next_value * keep - values[i];
            running[e] = delta + gamma * lambda * keep * running[e];
            advantages[i] = running[e];
        }
    }
    let returns = advantages.iter().zip(values).map(|(a, v)| a + v).collect();
    Estimates {
        advantages,
        returns,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One environment, three steps, worked by hand with gamma 0.5 and
    /// lambda 0.5: rewards 1, 0, 2; values 0.5, 1, 0; bootstrap 4; the
    /// episode ends after step 1.
    #[test]
    fn matches_a_hand_computed_case() {
        let (r, v, last) = ([1.0, 0.0, 2.0], [0.5, 1.0, 0.0], [4.0]);
        let dones = [false, true, false];
        let stream = |dones| Stream {
            rewards: &r,
            values: &v,
            last_values: &last,
            dones,
        };
        let est = gae(stream(Some(&dones)), 1, 0.5, 0.5);
        // t=2: delta = 2 + 0.5*4 - 0 = 4; A = 4
        // t=1: done, delta = 0 + 0 - 1 = -1; A = -1 (no carry over the end)
        // t=0: delta = 1 + 0.5*1 - 0.5 = 1; A = 1 + 0.25 * (-1) = 0.75
        assert_eq!(est.advantages, vec![0.75, -1.0, 4.0]);
        assert_eq!(est.returns, vec![1.25, 0.0, 4.0]);
        // ignoring the episode end (the intrinsic stream):
        // t=1: delta = 0 + 0.5*0 - 1 = -1; A = -1 + 0.25 * 4 = 0
        // t=0: delta = 1; A = 1 + 0.25 * 0 = 1
        let est = gae(stream(None), 1, 0.5, 0.5);
        assert_eq!(est.advantages, vec![1.0, 0.0, 4.0]);
    }

    #[test]
    fn environments_are_independent_and_lambda_one_gives_discounted_returns() {
        // two envs interleaved time-major; zero values, lambda 1: returns are
        // plain discounted sums with the bootstrap
        let r = [1.0, 0.0, 1.0, 0.0, 1.0, 3.0];
        let v = [0.0; 6];
        let stream = Stream {
            rewards: &r,
            values: &v,
            last_values: &[10.0, 0.0],
            dones: Some(&[false; 6]),
        };
        let est = gae(stream, 2, 0.9, 1.0);
        let env0 = 1.0 + 0.9 * (1.0 + 0.9 * (1.0 + 0.9 * 10.0));
        let env1 = 0.0 + 0.9 * (0.0 + 0.9 * 3.0);
        assert!((est.returns[0] - env0).abs() < 1e-5);
        assert!((est.returns[1] - env1).abs() < 1e-5);
        assert!((est.returns[5] - 3.0).abs() < 1e-6);
    }
}
