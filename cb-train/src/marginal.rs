//! A learned marginal `r(Z)` for the CB bonus: a diagonal Gaussian fitted to
//! the posteriors of the training images, and the KL of a posterior from it.
//!
//! The paper's bound (its Eq. 3) holds for any `r(Z)`; CB picks `N(0, I)`.
//! With a linear decoder `q(y|z)` the code's scale and offset per dimension
//! are free (rescale `z_k` and undo it in the decoder: no prediction
//! changes), so the KL to `N(0, I)` carries whatever slack training left in
//! them. Measured against the moment-matched aggregate posterior of the
//! training codes, that slack is gone: `r_k = N(m_k, s_k^2)` with `m_k =
//! E[mu_k]` and `s_k^2 = E[mu_k^2 + sigma_k^2] - m_k^2`, the Gaussian closest
//! (in KL from the aggregate posterior) to what training produced.

use serde::{Deserialize, Serialize};

/// Smallest variance of a fitted dimension (a dimension every training image
/// maps to the same point would otherwise divide by zero).
pub const MIN_VAR: f64 = 1e-12;

/// `r(Z) = N(mean, diag(var))`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DiagonalGaussian {
    /// Per-dimension mean.
    pub mean: Vec<f64>,
    /// Per-dimension variance.
    pub var: Vec<f64>,
}

/// Moment sums of posteriors, to fit a [`DiagonalGaussian`] from.
#[derive(Debug, Clone, PartialEq)]
pub struct MarginalFit {
    sum_mu: Vec<f64>,
    sum_mu2: Vec<f64>,
    sum_second: Vec<f64>,
    count: usize,
}

impl MarginalFit {
    /// No posteriors yet, of `k` dimensions.
    pub fn new(k: usize) -> Self {
        Self {
            sum_mu: vec![0.0; k],
            sum_mu2: vec![0.0; k],
            sum_second: vec![0.0; k],
            count: 0,
        }
    }

    /// Add one posterior `N(mu, diag(sigma^2))` (both of length `k`).
    pub fn add(&mut self, mu: &[f32], sigma: &[f32]) {
        for (((m, m2), s2), (&u, &s)) in self
            .sum_mu
            .iter_mut()
            .zip(self.sum_mu2.iter_mut())
            .zip(self.sum_second.iter_mut())
            .zip(mu.iter().zip(sigma))
        {
            let (u, s) = (f64::from(u), f64::from(s));
            *m += u;
            *m2 += u * u;
            *s2 += u * u + s * s;
        }
        self.count += 1;
    }

    /// The moment-matched Gaussian of the posteriors added, the aggregate
    /// posterior's mean and variance (`None` before the first).
    pub fn fit(&self) -> Option<DiagonalGaussian> {
        self.fit_from(&self.sum_second)
    }

    /// The Gaussian fitted to the posterior means alone (`m_k = E[mu_k]`,
    /// `s_k^2 = Var(mu_k)`): the spread of the codes without the posteriors'
    /// own noise (`None` before the first).
    pub fn fit_means(&self) -> Option<DiagonalGaussian> {
        self.fit_from(&self.sum_mu2)
    }

    fn fit_from(&self, second: &[f64]) -> Option<DiagonalGaussian> {
        if self.count == 0 {
            return None;
        }
        let n = self.count as f64;
        let mean: Vec<f64> = self.sum_mu.iter().map(|s| s / n).collect();
        let var = second
            .iter()
            .zip(&mean)
            .map(|(s2, m)| (s2 / n - m * m).max(MIN_VAR))
            .collect();
        Some(DiagonalGaussian { mean, var })
    }
}

impl DiagonalGaussian {
    /// `KL[N(mu, diag(sigma^2)) || self]` in nats:
    /// `sum_k ln(s_k / sigma_k) + (sigma_k^2 + (mu_k - m_k)^2) / (2 s_k^2) - 1/2`
    /// (exact, as cb-core's bonus; a `sigma` that underflowed to 0 counts as
    /// the smallest positive f64).
    pub fn kl(&self, mu: &[f32], sigma: &[f32]) -> f64 {
        self.mean
            .iter()
            .zip(&self.var)
            .zip(mu.iter().zip(sigma))
            .map(|((m, v), (&u, &s))| {
                let (u, s2) = (f64::from(u), f64::from(s) * f64::from(s));
                0.5 * ((v / s2.max(f64::MIN_POSITIVE)).ln() + (s2 + (u - m) * (u - m)) / v - 1.0)
            })
            .sum()
    }
}

/// A mixture marginal `r(Z) = sum_y pi_y N(m_y, diag(s_y^2))` with one
/// component per training label, each the moment-matched Gaussian of that
/// label's training codes and `pi_y` its share of the training images.
///
/// This is the learned mixture marginal of the variational information
/// bottleneck (Alemi, Fischer and Dillon, "Uncertainty in the Variational
/// Information Bottleneck", 2018, who read the rate to it as an
/// out-of-distribution score), fitted after training instead of with it. A
/// code that falls between the labels' clusters is far from every component,
/// and a code of a rare label pays `-ln pi_y` for its small component.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassMixture {
    /// `(ln pi_y, component)` of every label that had training images.
    pub components: Vec<(f64, DiagonalGaussian)>,
}

/// Moment sums per label, to fit a [`ClassMixture`] from.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassMixtureFit {
    per_label: Vec<MarginalFit>,
}

impl ClassMixtureFit {
    /// No posteriors yet, of `k` dimensions and labels `0..labels`.
    pub fn new(k: usize, labels: usize) -> Self {
        Self {
            per_label: vec![MarginalFit::new(k); labels],
        }
    }

    /// Add the posterior of a training image of label `y`; `false` (and
    /// nothing added) if `y` is outside `0..labels`.
    pub fn add(&mut self, y: usize, mu: &[f32], sigma: &[f32]) -> bool {
        match self.per_label.get_mut(y) {
            Some(f) => {
                f.add(mu, sigma);
                true
            }
            None => false,
        }
    }

    /// The mixture of the labels seen so far (`None` before the first).
    pub fn fit(&self) -> Option<ClassMixture> {
        let total: usize = self.per_label.iter().map(|f| f.count).sum();
        if total == 0 {
            return None;
        }
        let components = self
            .per_label
            .iter()
            .filter_map(|f| {
                let share = f.count as f64 / total as f64;
                f.fit().map(|g| (share.ln(), g))
            })
            .collect();
        Some(ClassMixture { components })
    }
}

impl ClassMixture {
    /// The same components with equal weights: what the mixture reads
    /// without the labels' shares, to tell how much of a score is the
    /// distance to the clusters and how much the rarity of a label.
    pub fn equal_weights(&self) -> ClassMixture {
        let ln_pi = -(self.components.len().max(1) as f64).ln();
        ClassMixture {
            components: self
                .components
                .iter()
                .map(|(_, g)| (ln_pi, g.clone()))
                .collect(),
        }
    }

    /// An upper bound on `KL[N(mu, diag(sigma^2)) || r]` in nats:
    /// `min_y KL[p || N_y] - ln pi_y`, since `r >= pi_y N_y` for every `y`.
    /// An upper bound keeps the paper's Eq. 3 bound on `I(X; Z)`; the KL to
    /// a Gaussian mixture has no closed form. NaN if any term is NaN.
    pub fn kl_bound(&self, mu: &[f32], sigma: &[f32]) -> f64 {
        self.components
            .iter()
            .map(|(ln_pi, g)| g.kl(mu, sigma) - ln_pi)
            .fold(f64::INFINITY, |m, t| if t.is_nan() { t } else { m.min(t) })
    }

    /// The variational approximation of the same KL (Hershey and Olsen,
    /// 2007): `-ln sum_y pi_y exp(-KL[p || N_y])`, at most
    /// [`Self::kl_bound`] and at least it minus the log of the number of
    /// components. NaN if any term is NaN.
    pub fn kl_variational(&self, mu: &[f32], sigma: &[f32]) -> f64 {
        neg_log_sum_exp(
            self.components
                .iter()
                .map(|(ln_pi, g)| ln_pi - g.kl(mu, sigma)),
        )
    }
}

/// `-ln sum_i exp(t_i)`, computed from the largest term (the variational
/// approximations of a KL to a mixture); NaN if any term is NaN, infinite
/// when every term is `-inf` (or there is none).
fn neg_log_sum_exp(terms: impl Iterator<Item = f64>) -> f64 {
    let terms: Vec<f64> = terms.collect();
    if terms.iter().any(|t| t.is_nan()) {
        return f64::NAN;
    }
    let top = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !top.is_finite() {
        return -top;
    }
    -(top + terms.iter().map(|t| (t - top).exp()).sum::<f64>().ln())
}

/// The aggregate posterior of the training codes as `r(Z)`: `r = (1/N)
/// sum_i N(mu_i, diag(sigma_i^2))` over `N` training posteriors (at most
/// [`AggregateFit::MAX_CODES`], evenly spaced through the training set). It
/// is the `r(Z)` that makes the paper's Eq. 3 bound on `I(X; Z)` tight (the
/// bound's gap is `KL[q(Z) || r(Z)]`, `q` the aggregate posterior), so the
/// KL of a posterior to it is that posterior's share of the mutual
/// information itself; a density over the codes with one component per
/// training image, where [`ClassMixture`] has one Gaussian per label.
#[derive(Debug, Clone, PartialEq)]
pub struct AggregatePosterior {
    k: usize,
    /// Per code and dimension: `mu`, `1 / (2 sigma^2)`.
    mu: Vec<f64>,
    inv2: Vec<f64>,
    /// Per code: `sum_k ln sigma_k`.
    ln_sigma: Vec<f64>,
}

/// The training posteriors, to fit an [`AggregatePosterior`] from.
#[derive(Debug, Clone, PartialEq)]
pub struct AggregateFit {
    k: usize,
    mu: Vec<f32>,
    sigma: Vec<f32>,
}

impl AggregateFit {
    /// Most training codes the fit keeps (the KL costs `N K` terms per
    /// posterior).
    pub const MAX_CODES: usize = 2000;

    /// No posteriors yet, of `k` dimensions.
    pub fn new(k: usize) -> Self {
        Self {
            k,
            mu: Vec::new(),
            sigma: Vec::new(),
        }
    }

    /// Add the posterior of a training image; `false` (and nothing added)
    /// if it is not `k` long.
    pub fn add(&mut self, mu: &[f32], sigma: &[f32]) -> bool {
        if mu.len() != self.k || sigma.len() != self.k {
            return false;
        }
        self.mu.extend_from_slice(mu);
        self.sigma.extend_from_slice(sigma);
        true
    }

    /// The aggregate of the posteriors added, thinned evenly to at most
    /// [`Self::MAX_CODES`]; `None` before the first (or for `k = 0`). A
    /// `sigma` that underflowed to 0 counts as the smallest positive f64.
    pub fn fit(&self) -> Option<AggregatePosterior> {
        let k = self.k;
        let all = self.mu.len().checked_div(k).filter(|&n| n > 0)?;
        let n = all.min(Self::MAX_CODES);
        let mut r = AggregatePosterior {
            k,
            mu: Vec::with_capacity(n * k),
            inv2: Vec::with_capacity(n * k),
            ln_sigma: Vec::with_capacity(n),
        };
        for j in 0..n {
            let at = (j * all / n) * k;
            let mut ln = 0.0;
            for (&m, &s) in self.mu[at..at + k].iter().zip(&self.sigma[at..at + k]) {
                let v = (f64::from(s) * f64::from(s)).max(f64::MIN_POSITIVE);
                r.mu.push(f64::from(m));
                r.inv2.push(0.5 / v);
                ln += 0.5 * v.ln();
            }
            r.ln_sigma.push(ln);
        }
        Some(r)
    }
}

impl AggregatePosterior {
    /// Training codes kept.
    pub fn len(&self) -> usize {
        self.ln_sigma.len()
    }

    /// Whether no code is kept (never, for one from [`AggregateFit::fit`]).
    pub fn is_empty(&self) -> bool {
        self.ln_sigma.is_empty()
    }

    /// The variational approximation (Hershey and Olsen, 2007) of
    /// `KL[N(mu, diag(sigma^2)) || r]`: `-ln (1/N) sum_i exp(-KL[p || p_i])`,
    /// with `KL[p || p_i] = sum_k ln(sigma_ik / sigma_k) + (sigma_k^2 +
    /// (mu_k - mu_ik)^2) / (2 sigma_ik^2) - 1/2`. NaN for a posterior of
    /// another length or with a NaN.
    pub fn kl_variational(&self, mu: &[f32], sigma: &[f32]) -> f64 {
        if mu.len() != self.k || sigma.len() != self.k {
            return f64::NAN;
        }
        let s2: Vec<f64> = sigma
            .iter()
            .map(|&s| (f64::from(s) * f64::from(s)).max(f64::MIN_POSITIVE))
            .collect();
        let own_ln: f64 = s2.iter().map(|v| 0.5 * v.ln()).sum();
        let u: Vec<f64> = mu.iter().map(|&m| f64::from(m)).collect();
        // `ln (1/N)` folded into every term
        let shift = 0.5 * self.k as f64 - (self.len().max(1) as f64).ln();
        neg_log_sum_exp(
            self.mu
                .chunks_exact(self.k)
                .zip(self.inv2.chunks_exact(self.k))
                .zip(&self.ln_sigma)
                .map(|((m, inv2), ln_i)| {
                    let quad: f64 = m
                        .iter()
                        .zip(inv2)
                        .zip(u.iter().zip(&s2))
                        .map(|((&m, &w), (&u, &v))| (v + (u - m) * (u - m)) * w)
                        .sum();
                    // -KL[p || p_i] + ln (1/N)
                    own_ln - ln_i - quad + shift
                }),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_aggregate_of_one_code_is_that_gaussian() {
        let (mu, sigma) = ([0.3f32, -1.2], [0.5f32, 2.0]);
        let mut fit = AggregateFit::new(2);
        assert!(fit.add(&mu, &sigma));
        let r = fit.fit().unwrap();
        let g = DiagonalGaussian {
            mean: mu.iter().map(|&m| f64::from(m)).collect(),
            var: sigma.iter().map(|&s| f64::from(s * s)).collect(),
        };
        for (m, s) in [([0.0f32, 0.0], [1.0f32, 1.0]), ([0.3, -1.2], [0.5, 2.0])] {
            assert!((r.kl_variational(&m, &s) - g.kl(&m, &s)).abs() < 1e-12);
        }
        // its own code is at KL 0
        assert!(r.kl_variational(&mu, &sigma).abs() < 1e-12);
    }

    #[test]
    fn the_aggregate_reads_a_code_far_from_every_training_code_as_rarer() {
        let a = ([0.0f32, 0.0], [0.3f32, 0.3]);
        let b = ([3.0f32, 3.0], [0.3f32, 0.3]);
        let mut fit = AggregateFit::new(2);
        assert!(AggregateFit::new(2).fit().is_none());
        assert!(fit.add(&a.0, &a.1) && fit.add(&b.0, &b.1));
        assert!(!fit.add(&[0.0; 3], &[1.0; 3]), "a code of another length");
        let r = fit.fit().unwrap();
        assert_eq!(r.len(), 2);
        let between = r.kl_variational(&[1.5, 1.5], &[0.3, 0.3]);
        let at_a = r.kl_variational(&a.0, &a.1);
        // at a training code: ln 2 (half the mixture) plus a tiny share of b
        assert!((at_a - 2f64.ln()).abs() < 1e-6, "{at_a}");
        assert!(between > at_a + 10.0, "{between} vs {at_a}");
        assert!(r.kl_variational(&[0.0], &[1.0]).is_nan());
    }

    #[test]
    fn the_aggregate_thins_evenly_to_its_cap() {
        let mut fit = AggregateFit::new(1);
        for i in 0..5000 {
            assert!(fit.add(&[i as f32], &[1.0]));
        }
        let r = fit.fit().unwrap();
        assert_eq!(r.len(), AggregateFit::MAX_CODES);
        assert_eq!(r.mu[1], 2.0, "every 2.5th code: 0, 2, 5, 7, ...");
        assert_eq!(r.mu[2], 5.0);
    }

    #[test]
    fn the_standard_marginal_gives_cb_core_s_bonus() {
        let (mu, pre) = ([0.3f32, -1.2, 2.0], [0.5f32, -1.0, -3.0]);
        let sigma = pre.map(cb_core::bonus::softplus);
        // CB's own prior, N(0, I)
        let r = DiagonalGaussian {
            mean: vec![0.0; 3],
            var: vec![1.0; 3],
        };
        let kl = cb_core::bonus::kl_bonus(&mu, &pre);
        assert!((r.kl(&mu, &sigma) - f64::from(kl)).abs() < 1e-5);
    }

    #[test]
    fn the_fit_matches_moments_and_is_the_zero_of_its_own_data() {
        let mut f = MarginalFit::new(2);
        f.add(&[1.0, 0.0], &[1.0, 0.5]);
        f.add(&[3.0, 0.0], &[1.0, 0.5]);
        let r = f.fit().unwrap();
        // mean 2; second moment (1 + 1 + 9 + 1) / 2 = 6; var = 6 - 4 = 2
        assert_eq!(r.mean, vec![2.0, 0.0]);
        assert!((r.var[0] - 2.0).abs() < 1e-12 && (r.var[1] - 0.25).abs() < 1e-12);
        // a posterior equal to the fitted marginal costs nothing
        let s = [2f32.sqrt(), 0.5];
        assert!(r.kl(&[2.0, 0.0], &s).abs() < 1e-6);
        // scaling a dimension's codes leaves the KL to the refitted marginal unchanged
        let mut g = MarginalFit::new(2);
        g.add(&[10.0, 0.0], &[10.0, 0.5]);
        g.add(&[30.0, 0.0], &[10.0, 0.5]);
        let rg = g.fit().unwrap();
        let a = r.kl(&[1.0, 0.0], &[1.0, 0.5]);
        let b = rg.kl(&[10.0, 0.0], &[10.0, 0.5]);
        assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        assert!(MarginalFit::new(3).fit().is_none());
        // the fit of the means alone leaves out the posteriors' own variance
        let means = f.fit_means().unwrap();
        assert_eq!(means.mean, vec![2.0, 0.0]);
        assert!((means.var[0] - 1.0).abs() < 1e-12 && means.var[1] == MIN_VAR);
    }

    #[test]
    fn the_class_mixture_prices_rare_labels_and_codes_between_clusters() {
        let mut f = ClassMixtureFit::new(1, 3);
        // label 0: 9 codes near -2; label 1: 1 code near +2; label 2: none
        for _ in 0..9 {
            assert!(f.add(0, &[-2.0], &[0.5]));
        }
        assert!(f.add(1, &[2.0], &[0.5]));
        assert!(!f.add(3, &[0.0], &[1.0]));
        let r = f.fit().unwrap();
        assert_eq!(r.components.len(), 2);
        let common = r.kl_bound(&[-2.0], &[0.5]);
        let rare = r.kl_bound(&[2.0], &[0.5]);
        // the same code in its own cluster: 0 nats plus -ln pi
        assert!((common - -(0.9f64.ln())).abs() < 1e-9, "{common}");
        assert!((rare - -(0.1f64.ln())).abs() < 1e-9, "{rare}");
        // a code between the clusters is far from both
        assert!(r.kl_bound(&[0.0], &[0.5]) > 5.0);
        // the variational form is below the bound by at most ln(2)
        for z in [-3.0f32, -2.0, 0.0, 1.0, 2.0] {
            let (b, v) = (r.kl_bound(&[z], &[0.5]), r.kl_variational(&[z], &[0.5]));
            assert!(
                v <= b + 1e-12 && v >= b - 2f64.ln() - 1e-12,
                "{z}: {v} vs {b}"
            );
        }
        // with equal weights both codes in their own cluster pay ln 2
        let eq = r.equal_weights();
        for z in [-2.0f32, 2.0] {
            assert!((eq.kl_bound(&[z], &[0.5]) - 2f64.ln()).abs() < 1e-9);
        }
        assert!(ClassMixtureFit::new(2, 4).fit().is_none());
        // a NaN posterior is not hidden by the minimum
        assert!(r.kl_bound(&[f32::NAN], &[0.5]).is_nan());
        assert!(r.kl_variational(&[f32::NAN], &[0.5]).is_nan());
    }
}
