//! Training one method on a training set and scoring test images with it:
//! CB and CB-noKL (the compressor, scored by cb-core), RND (predictor and
//! target, scored by cb-core) and SimHash (counts).

use cb_core::blob::Preprocess;

use crate::error::TrainError;
use crate::export;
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

/// Train `method` on a training set and score the test images.
pub(crate) fn score(
    cfg: &NoveltyConfig,
    method: Method,
    unit: &Unit,
    set: &TrainingSet,
    test: &[f32],
) -> Result<Vec<f64>, TrainError> {
    let (images, labels, keys) = (&set.images, &set.labels, Some(set.keys.as_slice()));
    let arch = mnist_compressor();
    let len = 28 * 28;
    match method {
        Method::Cb | Method::CbNoKl => {
            let beta = if method == Method::Cb { cfg.beta } else { 0.0 };
            let trained = train::train_classifier_from(
                &arch,
                images,
                labels,
                keys,
                10,
                &cfg.train_config(beta, unit.seed),
                None,
            )?;
            let bytes =
                export::to_blob(&trained.net, &trained.stats, preprocess(cfg.clip))?.to_bytes()?;
            let model = cb_core::Model::from_bytes(&bytes)?;
            let mut scratch = vec![0.0f32; model.scratch_len()];
            test.chunks_exact(len)
                .map(|x| {
                    let p = model.posterior(x, &mut scratch)?;
                    Ok(f64::from(if method == Method::Cb {
                        p.bonus
                    } else {
                        p.sigma_sum()
                    }))
                })
                .collect()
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
        Method::Dynamics | Method::None => Err(TrainError::Config(format!(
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
