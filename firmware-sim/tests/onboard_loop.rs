//! The onboard Treasure Hunt loop through cb-core: determinism, totals and
//! blob mismatches.

use cb_core::Model;
use cb_core::blob::{Activation, Architecture, Heads, InputShape, Layer};
use firmware_sim::onboard::{OnboardError, Telemetry, run};
use firmware_sim::treasure_hunt::{Onset, WorldConfig};

fn arch(heads: Heads) -> Architecture {
    let mut layers = heapless::Vec::new();
    for l in [
        Layer::Conv2d {
            out_channels: 4,
            kernel: [3, 3],
            stride: [2, 2],
            padding: [1, 1],
        },
        Layer::Activation(Activation::Relu),
        Layer::Flatten,
        Layer::Dense { out: 16 },
        Layer::Activation(Activation::Relu),
    ] {
        layers.push(l).unwrap();
    }
    Architecture {
        input: InputShape {
            channels: 1,
            height: 24,
            width: 24,
        },
        layers,
        heads,
    }
}

fn blob(heads: Heads, seed: u64) -> Vec<u8> {
    cb_blob::random::random_blob(arch(heads), seed)
        .unwrap()
        .to_bytes()
        .unwrap()
}

const POLICY: Heads = Heads {
    latent: None,
    policy_actions: Some(5),
    value_outputs: Some(2),
};
const COMPRESSOR: Heads = Heads {
    latent: Some(8),
    policy_actions: None,
    value_outputs: None,
};

#[test]
fn the_loop_is_deterministic_and_its_totals_add_up() {
    let (pb, cb) = (blob(POLICY, 1), blob(COMPRESSOR, 2));
    let (policy, compressor) = (
        Model::from_bytes(&pb).unwrap(),
        Model::from_bytes(&cb).unwrap(),
    );
    let cfg = WorldConfig {
        onset: Onset::LOCATION,
        ..WorldConfig::default()
    };
    let collect = |seed| {
        let mut v: Vec<Telemetry> = Vec::new();
        let s = run(&policy, &compressor, cfg, 400, seed, &mut |t| v.push(*t)).unwrap();
        (s, v)
    };
    let (s, a) = collect(3);
    let (_, b) = collect(3);
    let strip = |v: &[Telemetry]| {
        v.iter()
            .map(|t| {
                (
                    t.action,
                    t.reward.to_bits(),
                    t.distracted,
                    t.bonus.to_bits(),
                )
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&a), strip(&b));
    assert_eq!(a.len(), 400);
    assert_eq!(s.items, a.iter().map(|t| t.reward).sum::<f32>());
    assert_eq!(
        s.distracted_frames,
        a.iter().filter(|t| t.distracted).count()
    );
    assert!(
        a.iter()
            .all(|t| t.action < 5 && t.bonus.is_finite() && t.bonus >= 0.0)
    );
    // a random policy walks: more than one action is used
    assert!(a.iter().any(|t| t.action != a[0].action));
}

#[test]
fn mismatched_blobs_are_errors() {
    let (pb, cb) = (blob(POLICY, 1), blob(COMPRESSOR, 2));
    let (policy, compressor) = (
        Model::from_bytes(&pb).unwrap(),
        Model::from_bytes(&cb).unwrap(),
    );
    let cfg = WorldConfig::default();
    let mut sink = |_: &Telemetry| {};
    // the roles swapped: no latent in the "compressor"
    assert!(matches!(
        run(&compressor, &policy, cfg, 10, 0, &mut sink),
        Err(OnboardError::Mismatch(_))
    ));
    // a compressor for 42x42 frames
    let other = cb_blob::random::random_blob(cb_blob::random::small_compressor(), 3)
        .unwrap()
        .to_bytes()
        .unwrap();
    let other = Model::from_bytes(&other).unwrap();
    assert!(matches!(
        run(&policy, &other, cfg, 10, 0, &mut sink),
        Err(OnboardError::Mismatch(_))
    ));
    // the compressor used as a policy: no policy head
    assert!(matches!(
        run(&compressor, &compressor, cfg, 10, 0, &mut sink),
        Err(OnboardError::Mismatch(_))
    ));
}
