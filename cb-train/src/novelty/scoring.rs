//! Training one method on a training set and scoring test images with it:
//! CB, its readings CB-sigma, CB-mix and CB-agg, and CB-noKL (the compressor, scored
//! by cb-core), RND (predictor and
//! target, scored by cb-core) and SimHash (counts).

use std::time::Instant;

use cb_core::blob::Preprocess;

use crate::error::TrainError;
use crate::export;
use crate::marginal::{AggregateFit, AggregatePosterior, ClassMixture, ClassMixtureFit};
use crate::novelty::config::{Method, NoveltyConfig, Unit};
use crate::novelty::data::TrainingSet;
use crate::novelty::rnd;
use crate::novelty::simhash::SimHash;
use crate::novelty_demo::mnist_compressor;
use crate::train;

fn preprocess(clip: f32) -> Preprocess {
    Preprocess {
        clip,
        ..Preprocess::default()
    }
}

/// One method's bonuses on the test images and the seconds they took.
pub(crate) struct Scored {
    /// The method.
    pub method: Method,
    /// Bonus of each test image, in test order.
    pub bonuses: Vec<f64>,
    /// Training and scoring time. CB, CB-sigma, CB-mix and CB-agg share one
    /// training, which is charged to the first of them in `methods` (CB in
    /// every experiment); the others show their scoring time only (CB-mix's
    /// and CB-agg's include reading the training codes).
    pub seconds: f64,
}

/// Train each of `methods` on a training set and score the test images,
/// training CB's compressor once for CB and its readings.
pub(crate) fn score_all(
    cfg: &NoveltyConfig,
    methods: &[Method],
    unit: &Unit,
    set: &TrainingSet,
    test: &[f32],
) -> Result<Vec<Scored>, TrainError> {
    let mut cb: Option<Vec<u8>> = None;
    let mut out = Vec::with_capacity(methods.len());
    for &method in methods {
        let t = Instant::now();
        if method.reads_cb_compressor() && cb.is_none() {
            cb = Some(train_compressor(cfg, cfg.beta, unit, set)?);
        }
        let bonuses = if method.reads_cb_compressor() {
            let blob = cb
                .as_ref()
                .ok_or(TrainError::Internal("CB compressor not trained"))?;
            let model = cb_core::Model::from_bytes(blob)?;
            match method {
                Method::Cb => read_posteriors(&model, test, |p| f64::from(p.bonus))?,
                Method::CbMix => {
                    let mixture = class_mixture(&model, set)?;
                    read_posteriors(&model, test, |p| mixture.kl_bound(p.mu, p.sigma))?
                }
                Method::CbAgg => {
                    let aggregate = aggregate_posterior(&model, set)?;
                    read_posteriors(&model, test, |p| aggregate.kl_variational(p.mu, p.sigma))?
                }
                _ => read_posteriors(&model, test, |p| f64::from(p.kl_variance_part()))?,
            }
        } else {
            score(cfg, method, unit, set, test)?
        };
        out.push(Scored {
            method,
            bonuses,
            seconds: t.elapsed().as_secs_f64(),
        });
    }
    Ok(out)
}

/// Train a compressor with KL weight `beta`; its cb-core blob.
fn train_compressor(
    cfg: &NoveltyConfig,
    beta: f64,
    unit: &Unit,
    set: &TrainingSet,
) -> Result<Vec<u8>, TrainError> {
    let trained = train::train_classifier_from(
        &mnist_compressor(),
        &set.images,
        &set.labels,
        Some(set.keys.as_slice()),
        10,
        &cfg.train_config(beta, unit.seed),
        None,
    )?;
    Ok(export::to_blob(&trained.net, &trained.stats, preprocess(cfg.clip))?.to_bytes()?)
}

/// The latent size `K` of CB's compressor `model`.
fn latent_len(model: &cb_core::Model<'_>) -> Result<usize, TrainError> {
    model
        .latent_len()
        .ok_or(TrainError::Internal("CB blob without a compressor head"))
}

/// Hand `add` the label and posterior of each training image under `model`.
fn each_training_posterior(
    model: &cb_core::Model<'_>,
    set: &TrainingSet,
    mut add: impl FnMut(u8, &cb_core::Posterior<'_>) -> Result<(), TrainError>,
) -> Result<(), TrainError> {
    let mut scratch = vec![0.0f32; model.scratch_len()];
    for (x, &y) in set.images.chunks_exact(28 * 28).zip(&set.labels) {
        add(y, &model.posterior(x, &mut scratch)?)?;
    }
    Ok(())
}

/// The class mixture marginal of the training set's codes under `model`
/// (CB-mix's `r(Z)`).
fn class_mixture(
    model: &cb_core::Model<'_>,
    set: &TrainingSet,
) -> Result<ClassMixture, TrainError> {
    let mut fit = ClassMixtureFit::new(latent_len(model)?, 10);
    each_training_posterior(model, set, |y, p| {
        fit.add(usize::from(y), p.mu, p.sigma)
            .then_some(())
            .ok_or(TrainError::Internal("a training label outside 0-9"))
    })?;
    fit.fit()
        .ok_or_else(|| TrainError::MissingData("no training images for CB-mix".into()))
}

/// The aggregate posterior of the training set's codes under `model`
/// (CB-agg's `r(Z)`).
fn aggregate_posterior(
    model: &cb_core::Model<'_>,
    set: &TrainingSet,
) -> Result<AggregatePosterior, TrainError> {
    let mut fit = AggregateFit::new(latent_len(model)?);
    each_training_posterior(model, set, |_, p| {
        fit.add(p.mu, p.sigma)
            .then_some(())
            .ok_or(TrainError::Internal("a posterior of another length"))
    })?;
    fit.fit()
        .ok_or_else(|| TrainError::MissingData("no training images for CB-agg".into()))
}

/// `read` of each test image's posterior under `model`.
fn read_posteriors(
    model: &cb_core::Model<'_>,
    test: &[f32],
    read: impl Fn(&cb_core::Posterior<'_>) -> f64,
) -> Result<Vec<f64>, TrainError> {
    let mut scratch = vec![0.0f32; model.scratch_len()];
    test.chunks_exact(28 * 28)
        .map(|x| Ok(read(&model.posterior(x, &mut scratch)?)))
        .collect()
}

/// Train `method` (not CB, CB-sigma or CB-mix) on a training set and score the
/// test images.
fn score(
    cfg: &NoveltyConfig,
    method: Method,
    unit: &Unit,
    set: &TrainingSet,
    test: &[f32],
) -> Result<Vec<f64>, TrainError> {
    let (images, keys) = (&set.images, Some(set.keys.as_slice()));
    let arch = mnist_compressor();
    let len = 28 * 28;
    match method {
        Method::Cb | Method::CbSigma | Method::CbMix | Method::CbAgg => Err(TrainError::Internal(
            "CB and its readings are scored from one shared compressor by score_all",
        )),
        Method::CbNoKl => {
            let blob = train_compressor(cfg, 0.0, unit, set)?;
            read_posteriors(&cb_core::Model::from_bytes(&blob)?, test, |p| {
                f64::from(p.sigma_sum())
            })
        }
        Method::Rnd => {
            let trained = rnd::train_rnd(&arch, images, keys, &cfg.train_config(0.0, unit.seed))?;
            let pre = preprocess(cfg.clip);
            let pb = export::to_blob(&trained.predictor, &trained.stats, pre)?.to_bytes()?;
            let tb = export::to_blob(&trained.target, &trained.stats, pre)?.to_bytes()?;
            let (pm, tm) = (
                cb_core::Model::from_bytes(&pb)?,
                cb_core::Model::from_bytes(&tb)?,
            );
            let mut ps = vec![0.0f32; pm.scratch_len()];
            let mut ts = vec![0.0f32; tm.scratch_len()];
            test.chunks_exact(len)
                .map(|x| {
                    let p = pm.infer(x, &mut ps)?.values;
                    let t = tm.infer(x, &mut ts)?.values;
                    let (p, t) = p
                        .zip(t)
                        .ok_or(TrainError::Internal("RND blob without values"))?;
                    let se: f64 = p.iter().zip(t).map(|(a, b)| f64::from(a - b).powi(2)).sum();
                    Ok(se / p.len() as f64)
                })
                .collect()
        }
        Method::CbStd | Method::Dynamics | Method::None => Err(TrainError::Config(format!(
            "{} is not a static novelty measure",
            method.label()
        ))),
        Method::SimHash => {
            let mut h = SimHash::new(cfg.simhash, 28, 28, unit.seed ^ 0x51A4)?;
            for x in images.chunks_exact(len) {
                h.observe(x)?;
            }
            test.chunks_exact(len).map(|x| h.bonus(x)).collect()
        }
    }
}
