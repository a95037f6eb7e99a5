//! burn (flex, inference, batch 1) against cb-core on the same network, in one
//! run: the latency of one forward pass to mu, sigma and the KL bonus.

use std::time::Instant;

use burn::prelude::*;
use cb_core::blob::{Architecture, Preprocess};

use crate::error::TrainError;
use crate::export::to_blob;
use crate::loss::kl_per_sample;
use crate::model::CbNet;
use crate::obs_stats::ObsStats;
use crate::stats::median;

/// Single-core peak of this machine's f32 multiply-accumulate rate, from the
/// nominal clock in `/proc/cpuinfo` (2.6 GHz) x 2 FMA ports x 8 AVX2 lanes.
pub const PEAK_MACS_PER_S: f64 = 2.6e9 * 2.0 * 8.0;

/// One model's measurement.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchRow {
    /// Model name.
    pub model: String,
    /// MACs per forward pass.
    pub macs: usize,
    /// Median burn latency, microseconds.
    pub burn_us: f64,
    /// Median cb-core latency, microseconds.
    pub core_us: f64,
}

/// Time `rounds` alternating rounds of `per_round` forward passes each in burn
/// and in cb-core, and return the median per-pass latencies.
pub fn bench_model(
    name: &str,
    arch: &Architecture,
    rounds: usize,
    per_round: usize,
) -> Result<BenchRow, TrainError> {
    let device = Device::flex();
    let net = CbNet::new(arch, None, &device)?;
    let len = usize::from(arch.input.channels)
        * usize::from(arch.input.height)
        * usize::from(arch.input.width);
    let obs: Vec<f32> = (0..len)
        .map(|i| ((i * 7919) % 256) as f32 / 255.0)
        .collect();
    let mut stats = ObsStats::new(len);
    stats.update(&obs);
    stats.update(&obs.iter().map(|x| 1.0 - x).collect::<Vec<_>>());
    let pre = Preprocess::default();
    let bytes = to_blob(&net, &stats, pre)?.to_bytes()?;
    let model = cb_core::Model::from_bytes(&bytes)?;
    let mut scratch = vec![0.0f32; model.scratch_len()];
    let shape = [
        1,
        usize::from(arch.input.channels),
        usize::from(arch.input.height),
        usize::from(arch.input.width),
    ];
    // burn's side normalises the raw observation too, as cb-core does, with
    // the statistics converted once outside the timed loop.
    let frozen = stats.frozen();
    let burn_once = || -> f32 {
        let x = frozen.normalise(&obs, pre.clip);
        let xt = Tensor::<4>::from_data(TensorData::new(x, shape), &device);
        match net.posterior(net.features(xt)) {
            Some((mu, pre_sigma)) => kl_per_sample(mu, pre_sigma)
                .into_data()
                .try_into_vec::<f32>()
                .ok()
                .and_then(|v| v.first().copied())
                .unwrap_or(f32::NAN),
            None => f32::NAN,
        }
    };
    // Warm up both (allocator, caches, burn's kernels).
    for _ in 0..per_round {
        std::hint::black_box(burn_once());
        std::hint::black_box(model.posterior(&obs[..], &mut scratch)?.bonus);
    }
    let (mut tb, mut tc) = (Vec::new(), Vec::new());
    for _ in 0..rounds {
        let t = Instant::now();
        for _ in 0..per_round {
            std::hint::black_box(burn_once());
        }
        tb.push(t.elapsed().as_secs_f64() * 1e6 / per_round as f64);
        let t = Instant::now();
        for _ in 0..per_round {
            std::hint::black_box(
                model
                    .posterior(std::hint::black_box(&obs[..]), &mut scratch)?
                    .bonus,
            );
        }
        tc.push(t.elapsed().as_secs_f64() * 1e6 / per_round as f64);
    }
    Ok(BenchRow {
        model: name.into(),
        macs: model.macs(),
        burn_us: median(tb),
        core_us: median(tc),
    })
}
