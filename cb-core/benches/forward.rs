//! Forward-pass latency of cb-core (f32) at batch 1, for the paper's
//! Atari-sized compressor and the small onboard one. Throughput is reported in
//! multiply-accumulates, so criterion's "elem/s" reads as MAC/s.
//!
//! `cargo bench -p cb-core --bench forward` (every kernel level of
//! [`cb_core::simd`] the machine supports, side by side)

use cb_blob::random::{atari_compressor, random_blob, random_observation, small_compressor};
use cb_core::Model;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;

fn forward(c: &mut Criterion) {
    let mut group = c.benchmark_group("forward_f32");
    for (name, arch) in [
        ("atari_84x84", atari_compressor()),
        ("small_42x42", small_compressor()),
    ] {
        let bytes = random_blob(arch, 1)
            .expect("blob")
            .to_bytes()
            .expect("bytes");
        let model = Model::from_bytes(&bytes).expect("model");
        let obs = random_observation(model.input_len(), 2);
        let pixels: Vec<u8> = obs.iter().map(|&x| (x * 255.0) as u8).collect();
        let mut scratch = vec![0.0f32; model.scratch_len()];
        println!(
            "{name}: {} params, {} MACs, {} B blob, {} f32 scratch",
            model.params(),
            model.macs(),
            bytes.len(),
            model.scratch_len()
        );
        group.throughput(Throughput::Elements(model.macs() as u64));
        // Each kernel level this machine runs, in one run (criterion's
        // process, the cap is ours).
        for level in cb_core::simd::supported() {
            cb_core::simd::cap(Some(level));
            let id = |what: &str| BenchmarkId::new(format!("{what}_{}", level.name()), name);
            group.bench_function(id("posterior_f32_obs"), |b| {
                b.iter(|| {
                    let p = model
                        .posterior(black_box(&obs[..]), &mut scratch)
                        .expect("forward");
                    black_box(p.bonus)
                })
            });
            // A batch of 16 through `Model::bonuses`: the time is per batch;
            // the throughput (MAC/s) compares with the single passes'.
            let batch = random_observation(16 * model.input_len(), 3);
            let mut batch_scratch = vec![0.0f32; model.batch_scratch_len(16)];
            let mut bonuses = [0.0f32; 16];
            group.throughput(Throughput::Elements(16 * model.macs() as u64));
            group.bench_function(id("bonuses_batch16"), |b| {
                b.iter(|| {
                    model
                        .bonuses(black_box(&batch[..]), &mut batch_scratch, &mut bonuses)
                        .expect("batch");
                    black_box(bonuses[0])
                })
            });
            group.throughput(Throughput::Elements(model.macs() as u64));
            group.bench_function(id("posterior_u8_pixels"), |b| {
                b.iter(|| {
                    let p = model
                        .posterior(black_box(&pixels[..]), &mut scratch)
                        .expect("forward");
                    black_box(p.bonus)
                })
            });
        }
        cb_core::simd::cap(None);
    }
    group.finish();

    let bytes = random_blob(small_compressor(), 1)
        .expect("blob")
        .to_bytes()
        .expect("bytes");
    c.bench_function("load_small_42x42", |b| {
        b.iter(|| Model::from_bytes(black_box(&bytes)).expect("load").params())
    });
}

criterion_group!(benches, forward);
criterion_main!(benches);
