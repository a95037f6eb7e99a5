//! The decoder against a damaged link: random bit flips, dropped and
//! inserted bytes, truncation and pure noise. Every frame it accepts must be
//! one that was sent (misread = 0), and it must recover the frames that were
//! not touched.

mod common;

use cb_onboard::Scenario;
use common::{COMPRESSOR, POLICY, blob};
use firmware_sim::decode::{Decoded, StreamDecoder, decode_all};
use firmware_sim::simulate::simulate;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use treasure_hunt::Onset;

fn clean_stream() -> (Vec<u8>, Vec<Decoded>) {
    let (p, c) = (blob(POLICY, 24, 1), blob(COMPRESSOR, 24, 2));
    let run = simulate(&p, &c, &Scenario::new(Onset::Bernoulli { p: 0.3 }, 800, 9)).unwrap();
    let (msgs, _) = decode_all(&run.stream);
    (run.stream, msgs)
}

/// Counts: (received, misread). A decoded message is misread if it is not
/// the next-or-later message of the sent sequence.
fn score(sent: &[Decoded], got: &[Decoded]) -> (usize, usize) {
    let (mut i, mut misread) = (0, 0);
    for m in got {
        match sent[i..].iter().position(|s| s == m) {
            Some(k) => i += k + 1,
            None => misread += 1,
        }
    }
    (got.len(), misread)
}

fn decode(bytes: &[u8]) -> Vec<Decoded> {
    decode_all(bytes).0
}

#[test]
fn bit_flips_are_rejected_never_misread() {
    let (stream, sent) = clean_stream();
    let mut rng = StdRng::seed_from_u64(1);
    for flips in [1, 10, 100, 1000] {
        let mut s = stream.clone();
        for _ in 0..flips {
            let i = rng.random_range(0..s.len());
            s[i] ^= 1 << rng.random_range(0..8);
        }
        let (got, stats) = decode_all(&s);
        let (received, misread) = score(&sent, &got);
        eprintln!(
            "{flips} bit flips: sent {}, received {received}, rejected {}, misread {misread}",
            sent.len(),
            stats.rejected()
        );
        assert_eq!(misread, 0, "{flips} flips");
        // each flip damages at most two frames (a zero made or unmade)
        assert!(
            received + 2 * flips >= sent.len(),
            "{flips}: {received} of {}",
            sent.len()
        );
    }
}

#[test]
fn dropped_inserted_bytes_and_truncation_lose_only_their_frames() {
    let (stream, sent) = clean_stream();
    let mut rng = StdRng::seed_from_u64(2);
    let mut totals = [[0usize; 3]; 2];
    for trial in 0..20 {
        let mut s = stream.clone();
        for _ in 0..5 {
            let i = rng.random_range(0..s.len());
            if trial % 2 == 0 {
                s.remove(i);
            } else {
                s.insert(i, rng.random());
            }
        }
        let (got, stats) = decode_all(&s);
        let (received, misread) = score(&sent, &got);
        assert_eq!(misread, 0);
        assert!(received + 10 >= sent.len());
        let t = &mut totals[trial % 2];
        t[0] += received;
        t[1] += stats.rejected() as usize;
        t[2] += misread;
    }
    for (name, t) in ["dropped", "inserted"].iter().zip(totals) {
        eprintln!(
            "5 {name} bytes x 10 streams: sent {}, received {}, rejected {}, misread {}",
            10 * sent.len(),
            t[0],
            t[1],
            t[2]
        );
    }
    // truncated at every length of the first few frames, and in the middle
    for cut in (0..200).chain([stream.len() / 2, stream.len() - 1]) {
        let mut d = StreamDecoder::new();
        let mut got = Vec::new();
        d.feed(&stream[..cut], &mut |m| got.push(m));
        let stats = d.finish();
        assert_eq!(score(&sent, &got).1, 0);
        assert_eq!(
            stats.rejected(),
            0,
            "a cut leaves a trailing partial frame, not a bad one"
        );
    }
    // garbage before the stream: resynchronised at the first zero
    let mut s: Vec<u8> = (0..500).map(|_| rng.random()).collect();
    s.push(0);
    s.extend_from_slice(&stream);
    let (received, misread) = score(&sent, &decode(&s));
    assert_eq!((received, misread), (sent.len(), 0));
}

#[test]
fn random_bytes_decode_to_nothing() {
    let mut rng = StdRng::seed_from_u64(3);
    let noise: Vec<u8> = (0..1_000_000).map(|_| rng.random()).collect();
    let (got, stats) = decode_all(&noise);
    eprintln!(
        "1 MB of random bytes: received {}, rejected {}",
        got.len(),
        stats.rejected()
    );
    assert!(got.is_empty(), "{} messages from noise", got.len());
    assert!(stats.rejected() > 1000);
    // a long run without zeros is skipped as oversize, not buffered forever
    let (got, stats) = decode_all(&vec![7u8; 100_000]);
    assert!(got.is_empty());
    assert_eq!(stats.oversize, 1);
}

#[test]
fn chunking_does_not_change_the_result() {
    let (stream, sent) = clean_stream();
    let mut d = StreamDecoder::new();
    let mut got = Vec::new();
    for chunk in stream.chunks(7) {
        d.feed(chunk, &mut |m| got.push(m));
    }
    assert_eq!(got, sent);
}
