//! The closed loop on the host: determinism, totals that add up, a stream
//! that decodes to what was sent, and every mismatched blob refused.

mod common;

use cb_onboard::{AgentError, Role, Scenario};
use common::{COMPRESSOR, POLICY, blob, int8_blob};
use firmware_sim::decode::{Decoded, decode_all};
use firmware_sim::report::Report;
use firmware_sim::simulate::simulate;
use treasure_hunt::Onset;

fn scenario(steps: u32, seed: u64) -> Scenario {
    Scenario::new(Onset::Bernoulli { p: 0.2 }, steps, seed)
}

#[test]
fn the_loop_is_deterministic_and_its_stream_adds_up() {
    let (p, c) = (blob(POLICY, 24, 1), blob(COMPRESSOR, 24, 2));
    let s = scenario(600, 3);
    let a = simulate(&p, &c, &s).unwrap();
    let b = simulate(&p, &c, &s).unwrap();
    assert_eq!(a.stream, b.stream, "same seed, same bytes");
    assert_ne!(
        a.stream,
        simulate(&p, &c, &scenario(600, 4)).unwrap().stream
    );
    let (msgs, stats) = decode_all(&a.stream);
    assert_eq!(stats.rejected(), 0);
    assert_eq!(stats.trailing, 0);
    let steps: Vec<_> = msgs
        .iter()
        .filter_map(|m| match m {
            Decoded::Step(s) => Some(*s),
            _ => None,
        })
        .collect();
    assert_eq!(steps.len(), 600);
    assert!(steps.iter().enumerate().all(|(i, s)| s.step == i as u32));
    assert!(
        steps
            .iter()
            .all(|s| s.action < 5 && s.bonus.is_finite() && s.bonus >= 0.0)
    );
    assert!(steps.iter().any(|s| s.action != steps[0].action));
    let r = Report::from_stream(&msgs, stats).unwrap();
    assert_eq!(r.end.steps, 600);
    assert_eq!(r.items as f32, a.totals.items);
    assert_eq!(r.end.kept as usize, steps.iter().filter(|s| s.keep).count());
    assert_eq!(r.frames_received as u32, r.end.link.frames_sent);
    assert_eq!(
        r.end.link.frames_sent + r.end.link.frames_dropped,
        r.end.kept
    );
    // the trigger keeps about 10% once warmed up (a random compressor's bonus
    // is not novelty, but the quantile still holds)
    let rate = r.end.kept as f64 / 500.0;
    assert!((0.04..0.2).contains(&rate), "trigger rate {rate}");
    // about 20% of frames distracted
    assert!(
        (80..160).contains(&r.distracted_frames),
        "{}",
        r.distracted_frames
    );
    // kept frames carry the pixels of their step's frame
    assert!(
        msgs.iter()
            .any(|m| matches!(m, Decoded::Frame { pixels, .. } if pixels.len() == 576))
    );
}

#[test]
fn the_int8_agent_runs_with_the_fixed_point_bonus() {
    let (p, c) = (int8_blob(POLICY, 5), int8_blob(COMPRESSOR, 6));
    let run = simulate(&p, &c, &scenario(200, 0)).unwrap();
    assert_eq!(run.precision, cb_onboard::Precision::Int8);
    assert_eq!(run.memory.scratch_f32, 0);
    let (msgs, stats) = decode_all(&run.stream);
    assert_eq!(stats.rejected(), 0);
    for m in &msgs {
        if let Decoded::Step(s) = m {
            // a Q16.16 value: an integer number of 2^-16 nats
            assert_eq!((s.bonus * 65536.0).fract(), 0.0, "{}", s.bonus);
        }
    }
}

#[test]
fn mismatched_blobs_are_one_line_errors() {
    let (p, c) = (blob(POLICY, 24, 1), blob(COMPRESSOR, 24, 2));
    let s = scenario(10, 0);
    let err = |p: &[u8], c: &[u8]| simulate(p, c, &s).unwrap_err();
    assert_eq!(err(&c, &p), AgentError::NoPolicyHead);
    assert_eq!(err(&p, &p), AgentError::NoCompressorHead);
    let other = blob(COMPRESSOR, 42, 3);
    assert_eq!(
        err(&p, &other),
        AgentError::InputSize {
            role: Role::Compressor,
            expected: 576,
            found: 42 * 42
        }
    );
    let q = int8_blob(COMPRESSOR, 4);
    assert!(matches!(
        err(&p, &q),
        AgentError::Precision {
            role: Role::Compressor,
            ..
        }
    ));
    let mut bad = c.clone();
    let mid = bad.len() / 2;
    bad[mid] ^= 0x40;
    let e = err(&p, &bad);
    assert!(
        matches!(
            e,
            AgentError::Core {
                role: Role::Compressor,
                ..
            }
        ),
        "{e}"
    );
    assert!(!e.to_string().contains('\n'));
    assert!(matches!(
        err(&[], &c),
        AgentError::Core {
            role: Role::Policy,
            ..
        }
    ));
}
