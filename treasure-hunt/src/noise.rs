//! Gaussian pixel noise without `std`: the Box-Muller transform over `libm`,
//! so the host and a microcontroller draw bit-identical noise from one seed
//! (`libm` is plain Rust, and every operation here is IEEE-754 single
//! precision, which the Cortex-M4F's FPU and x86-64 compute alike).

use rand::Rng;

/// A source of `N(0, std^2)` samples; draws two uniforms per pair of samples
/// and hands out the second sample of each pair on the next call.
#[derive(Debug, Clone, Copy)]
pub struct Gaussian {
    std: f32,
    spare: Option<f32>,
}

impl Gaussian {
    /// Samples with standard deviation `std`.
    pub fn new(std: f32) -> Self {
        Self { std, spare: None }
    }

    /// The next sample.
    pub fn sample(&mut self, rng: &mut impl Rng) -> f32 {
        if let Some(z) = self.spare.take() {
            return z * self.std;
        }
        // u1 in (0, 1] keeps the logarithm finite.
        let u1 = 1.0 - rng.random::<f32>();
        let u2 = rng.random::<f32>();
        let r = libm::sqrtf(-2.0 * libm::logf(u1));
        let theta = 2.0 * core::f32::consts::PI * u2;
        self.spare = Some(r * libm::sinf(theta));
        r * libm::cosf(theta) * self.std
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    #[test]
    fn moments_match_the_normal_distribution() {
        let mut rng = StdRng::seed_from_u64(1);
        let mut g = Gaussian::new(0.3);
        let n = 200_000;
        let (mut s1, mut s2, mut s4) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 0..n {
            let z = f64::from(g.sample(&mut rng));
            s1 += z;
            s2 += z * z;
            s4 += z * z * z * z;
        }
        let mean = s1 / n as f64;
        let var = s2 / n as f64 - mean * mean;
        let kurtosis = s4 / n as f64 / (var * var);
        assert!(mean.abs() < 0.003, "mean {mean}");
        assert!((var.sqrt() - 0.3).abs() < 0.003, "std {}", var.sqrt());
        assert!((kurtosis - 3.0).abs() < 0.05, "kurtosis {kurtosis}");
    }
}
