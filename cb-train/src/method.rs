//! The novelty measures and exploration bonuses under test, one name table
//! for both experiments: the key used in files, folders, settings and flags
//! (serde and clap both spell it in kebab case: `cb`, `cb-std`, `cb-sigma`,
//! `cb-mix`, `cb-no-kl`, `rnd`, `dynamics`, `sim-hash`, `none`) and the paper's label
//! for tables.

use serde::{Deserialize, Serialize};

/// A novelty measure or exploration bonus.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Curiosity-Bottleneck: bonus = KL of the compressor's posterior from
    /// the prior, the compressor trained to predict the target (the label in
    /// the static experiment, the extrinsic return in PPO).
    Cb,
    /// CB whose compressor predicts the standardised extrinsic return
    /// `(R - mean) / std` (running statistics of the returns seen so far)
    /// instead of the raw `R` (PPO only). With returns of about 100 the
    /// squared error of the raw return dwarfs `beta * KL`, and the posterior
    /// means grow to carry the return's scale; standardising keeps the KL
    /// term binding whatever the task's reward scale.
    CbStd,
    /// CB's compressor, trained exactly as for CB; bonus = the variance part
    /// of CB's KL, `0.5 * sum(sigma^2 - 1 - ln sigma^2)`, without the mean
    /// part `0.5 * sum(mu^2)`. The mean part carries the code's free scale
    /// (a linear decoder undoes any rescaling of a latent dimension) and,
    /// measured, no rarity; see `docs/results/novelty-cause.md`. In
    /// Treasure Hunt it is a method of its own (not among the defaults): the
    /// compressor trains as CB's does and the variance part is the bonus.
    CbSigma,
    /// CB's compressor, trained exactly as for CB; bonus = the KL of the
    /// posterior from a mixture marginal `r(Z) = sum_y pi_y N(m_y, s_y^2)`
    /// fitted to the training codes, one diagonal Gaussian per label with
    /// its share of the training images as weight (its upper bound
    /// `min_y KL[p || N_y] - ln pi_y`; [`crate::marginal::ClassMixture`]).
    /// The paper's bound holds for any `r(Z)`, CB picks `N(0, I)`; a learned
    /// mixture marginal is the variational information bottleneck's own
    /// out-of-distribution score (Alemi et al., 2018). Static experiment
    /// only: it needs the training labels.
    CbMix,
    /// CB's compressor, trained exactly as for CB; bonus = the KL of the
    /// posterior from the aggregate posterior of (up to 2,000) training
    /// codes, `r(Z) = (1/N) sum_i p(Z|x_i)`, the `r(Z)` that makes the
    /// paper's bound tight (its variational approximation;
    /// [`crate::marginal::AggregatePosterior`]). In Treasure Hunt the
    /// codes are the current posteriors of a uniform sample of the frames
    /// seen so far (`bonus.aggregate_frames`), so the bonus is low where the
    /// run's codes are dense: a count in the compressor's code space. Run
    /// only when asked for (`--methods`), in both experiments.
    CbAgg,
    /// CB trained without the KL term; bonus = summed posterior sigma.
    CbNoKl,
    /// Random Network Distillation: the predictor's error.
    Rnd,
    /// Forward-model error in a random feature space (PPO only).
    Dynamics,
    /// SimHash counts of BASS features.
    SimHash,
    /// No bonus: PPO alone (PPO only).
    None,
}

impl Method {
    /// Every method, in table order.
    pub const ALL: [Method; 10] = [
        Method::Cb,
        Method::CbStd,
        Method::CbSigma,
        Method::CbMix,
        Method::CbAgg,
        Method::CbNoKl,
        Method::Rnd,
        Method::Dynamics,
        Method::SimHash,
        Method::None,
    ];

    /// The six of the paper's Fig. 5 (Treasure Hunt), in table order.
    pub const FIG5: [Method; 6] = [
        Method::Cb,
        Method::CbNoKl,
        Method::Rnd,
        Method::Dynamics,
        Method::SimHash,
        Method::None,
    ];

    /// Every Treasure Hunt method: the paper's six and CB-std (the default
    /// methods of `cb-train treasure-hunt`), in table order.
    pub const TREASURE_HUNT: [Method; 7] = [
        Method::Cb,
        Method::CbStd,
        Method::CbNoKl,
        Method::Rnd,
        Method::Dynamics,
        Method::SimHash,
        Method::None,
    ];

    /// Every method `cb-train treasure-hunt` accepts: [`Method::TREASURE_HUNT`],
    /// CB-sigma and CB-agg (not run unless asked for).
    pub const TREASURE_HUNT_ACCEPTED: [Method; 9] = [
        Method::Cb,
        Method::CbStd,
        Method::CbSigma,
        Method::CbAgg,
        Method::CbNoKl,
        Method::Rnd,
        Method::Dynamics,
        Method::SimHash,
        Method::None,
    ];

    /// The paper's four of the static experiment (Fig. 4, Table 1),
    /// CB-sigma and CB-mix (both read from CB's compressor, so they cost no
    /// training), in table order.
    pub const STATIC: [Method; 6] = [
        Method::Cb,
        Method::CbSigma,
        Method::CbMix,
        Method::CbNoKl,
        Method::Rnd,
        Method::SimHash,
    ];

    /// Every method `cb-train novelty` accepts: [`Method::STATIC`] and
    /// CB-agg.
    pub const STATIC_ACCEPTED: [Method; 7] = [
        Method::Cb,
        Method::CbSigma,
        Method::CbMix,
        Method::CbAgg,
        Method::CbNoKl,
        Method::Rnd,
        Method::SimHash,
    ];

    /// Whether the method's bonus comes from a compressor trained with the
    /// KL term on the extrinsic return (CB, CB-std, CB-sigma, CB-agg): the
    /// methods whose final return the Treasure Hunt report tests against the
    /// others.
    pub fn is_cb_variant(self) -> bool {
        matches!(
            self,
            Method::Cb | Method::CbStd | Method::CbSigma | Method::CbAgg
        )
    }

    /// Whether the bonus is read from CB's compressor trained with the KL
    /// term (CB, CB-sigma, CB-mix and CB-agg share one training in the
    /// static experiment).
    pub fn reads_cb_compressor(self) -> bool {
        matches!(
            self,
            Method::Cb | Method::CbSigma | Method::CbMix | Method::CbAgg
        )
    }

    /// The key in files, folders, settings and flags (serde's spelling).
    pub fn key(self) -> &'static str {
        match self {
            Method::Cb => "cb",
            Method::CbStd => "cb-std",
            Method::CbSigma => "cb-sigma",
            Method::CbMix => "cb-mix",
            Method::CbAgg => "cb-agg",
            Method::CbNoKl => "cb-no-kl",
            Method::Rnd => "rnd",
            Method::Dynamics => "dynamics",
            Method::SimHash => "sim-hash",
            Method::None => "none",
        }
    }

    /// The paper's name, for tables and plots.
    pub fn label(self) -> &'static str {
        match self {
            Method::Cb => "CB",
            Method::CbStd => "CB-std",
            Method::CbSigma => "CB-sigma",
            Method::CbMix => "CB-mix",
            Method::CbAgg => "CB-agg",
            Method::CbNoKl => "CB-noKL",
            Method::Rnd => "RND",
            Method::Dynamics => "Dynamics",
            Method::SimHash => "SimHash",
            Method::None => "PPO alone",
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

impl std::str::FromStr for Method {
    type Err = crate::TrainError;

    /// Parse a [`Method::key`] (as serde and clap spell it).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::ALL
            .into_iter()
            .find(|m| m.key() == s)
            .ok_or_else(|| crate::TrainError::UnknownName {
                kind: "method",
                name: s.to_string(),
                expected: Method::ALL.map(Method::key).join(", "),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serde_clap_and_the_key_spell_every_method_alike() {
        use clap::ValueEnum;
        for m in Method::ALL {
            let json = serde_json::to_string(&m).unwrap();
            assert_eq!(json, format!("\"{}\"", m.key()));
            assert_eq!(serde_json::from_str::<Method>(&json).unwrap(), m);
            let clap_name = m.to_possible_value().unwrap();
            assert_eq!(clap_name.get_name(), m.key());
            assert_eq!(m.key().parse::<Method>().unwrap(), m);
        }
        assert!("simhash".parse::<Method>().is_err());
        assert!("cb-nokl".parse::<Method>().is_err());
        assert!(
            Method::FIG5
                .iter()
                .chain(&Method::STATIC)
                .all(|m| Method::TREASURE_HUNT.contains(m) || Method::STATIC.contains(m))
        );
        assert!(
            Method::FIG5
                .iter()
                .all(|m| Method::TREASURE_HUNT.contains(m))
        );
        assert!(!Method::TREASURE_HUNT.contains(&Method::CbSigma));
        assert!(
            Method::TREASURE_HUNT
                .iter()
                .all(|m| Method::TREASURE_HUNT_ACCEPTED.contains(m))
        );
        assert!(!Method::TREASURE_HUNT_ACCEPTED.contains(&Method::CbMix));
        assert!(!Method::STATIC.contains(&Method::CbStd));
        assert!(
            Method::ALL
                .iter()
                .all(|m| Method::TREASURE_HUNT.contains(m) || Method::STATIC_ACCEPTED.contains(m))
        );
        assert!(
            Method::STATIC
                .iter()
                .all(|m| Method::STATIC_ACCEPTED.contains(m))
        );
        assert!(!Method::STATIC.contains(&Method::CbAgg));
    }
}
