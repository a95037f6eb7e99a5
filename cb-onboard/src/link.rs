//! The telemetry link: postcard-serialised [`Message`]s, each followed by its
//! CRC-32 and COBS-framed (postcard's `CrcModifier` and `Cobs` flavours), so
//! a ground station can find message boundaries in a byte stream (every
//! frame ends with the only zero byte it contains), resynchronise after
//! garbage and reject corrupted frames (all but about 2^-32 of random
//! corruptions: the CRC-32's odds).
//!
//! Wire format of one frame: `COBS(postcard(Message) || crc32_le) || 0x00`,
//! with CRC-32/ISO-HDLC (the zlib CRC) over the postcard bytes.
//!
//! [`Link`] sends into a [`ByteSink`] under a bandwidth budget: a token
//! bucket refilled by `budget_bytes_per_s / step_hz` bytes per control step
//! and holding at most one second's budget. Telemetry records are always
//! sent (they are what the ground station steers by; they may overdraw the
//! bucket); a kept frame is sent only when the bucket holds its size, and is
//! counted as dropped otherwise.
//!
//! (Over 400 lines: the encoder, the decoder and the budget are one wire
//! format; the last 160 lines are its unit tests.)

use postcard::ser_flavors::crc::CrcModifier;
use postcard::ser_flavors::{Cobs, Slice};
use serde::{Deserialize, Serialize};

use crate::error::AgentError;
pub use crate::platform::ByteSink;
use crate::precision::Precision;

/// The CRC of every frame: CRC-32/ISO-HDLC (zlib's).
pub const CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// First message of a run: what produced the stream.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    /// Arithmetic of the agent's networks.
    pub precision: Precision,
    /// Seed of the world and of the agent.
    pub seed: u64,
    /// Steps the run will take.
    pub steps: u32,
    /// Pixels per frame.
    pub frame_len: u32,
    /// Multiply-accumulates of the policy per step.
    pub policy_macs: u32,
    /// Multiply-accumulates of the compressor per step.
    pub compressor_macs: u32,
    /// Quantile of the bonus above which the trigger keeps a frame.
    pub trigger_quantile: f32,
}

/// One control step's telemetry.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Step index from 0.
    pub step: u32,
    /// Action taken.
    pub action: u8,
    /// Extrinsic reward.
    pub reward: f32,
    /// The scored frame carried the distraction (simulator ground truth).
    pub distracted: bool,
    /// Raw KL bonus of the new frame, nats.
    pub bonus: f32,
    /// Bonus after the intrinsic-reward normaliser.
    pub normalised: f32,
    /// The trigger kept the frame.
    pub keep: bool,
}

/// A frame the trigger kept, as 8-bit pixels (`round(255 * v)`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KeptFrame<'a> {
    /// The step whose new frame this is.
    pub step: u32,
    /// Row-major pixels.
    #[serde(borrow)]
    pub pixels: &'a [u8],
}

/// What a link has sent and dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct LinkStats {
    /// Frames (messages) written to the sink, of every kind.
    pub messages: u32,
    /// Bytes written to the sink.
    pub bytes: u64,
    /// Kept frames sent.
    pub frames_sent: u32,
    /// Kept frames dropped for want of budget.
    pub frames_dropped: u32,
    /// Bytes of the dropped frames.
    pub bytes_dropped: u64,
}

/// Last message of a run: its totals. Contains nothing timing-dependent, so a
/// run's stream is the same on every platform.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EndRecord {
    /// Steps taken.
    pub steps: u32,
    /// Extrinsic reward collected.
    pub items: f32,
    /// Frames the trigger kept.
    pub kept: u32,
    /// The link's counters before this message.
    pub link: LinkStats,
}

/// Everything that crosses the link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Message<'a> {
    /// Start of a run.
    Hello(Hello),
    /// One step.
    Step(StepRecord),
    /// A kept frame.
    #[serde(borrow)]
    Frame(KeptFrame<'a>),
    /// End of a run.
    End(EndRecord),
}

impl Message<'_> {
    /// The kind's name, for errors and reports.
    pub fn kind(&self) -> &'static str {
        match self {
            Message::Hello(_) => "hello",
            Message::Step(_) => "step",
            Message::Frame(_) => "frame",
            Message::End(_) => "end",
        }
    }
}

/// Encode `msg` as one frame (COBS, with the trailing zero) into `buf`;
/// returns the frame's bytes.
pub fn encode<'b>(msg: &Message<'_>, buf: &'b mut [u8]) -> Result<&'b mut [u8], AgentError> {
    let capacity = buf.len();
    let err = |_| AgentError::Encode {
        kind: msg.kind(),
        capacity,
    };
    let cobs = Cobs::try_new(Slice::new(buf)).map_err(err)?;
    postcard::serialize_with_flavor(msg, CrcModifier::new(cobs, CRC.digest())).map_err(err)
}

/// Why a frame was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// Not valid COBS (or empty, or holding a zero byte).
    Cobs,
    /// Shorter than a CRC.
    Short,
    /// The CRC does not match.
    Crc,
    /// The CRC matched but the bytes are not one whole message.
    Message,
}

/// Decode one frame (its bytes without the trailing zero) in place. The CRC
/// is checked first, over the bytes as received, and the message must use
/// every byte before it; every error means the frame is dropped.
pub fn decode(frame: &mut [u8]) -> Result<Message<'_>, FrameError> {
    if frame.is_empty() || frame.contains(&0) {
        return Err(FrameError::Cobs);
    }
    let n = cobs::decode_in_place(frame).map_err(|_| FrameError::Cobs)?;
    let body = frame.get(..n).ok_or(FrameError::Cobs)?;
    let split = body.len().checked_sub(4).ok_or(FrameError::Short)?;
    let (payload, crc) = body.split_at(split);
    let crc = u32::from_le_bytes(crc.try_into().map_err(|_| FrameError::Short)?);
    if CRC.checksum(payload) != crc {
        return Err(FrameError::Crc);
    }
    match postcard::take_from_bytes::<Message<'_>>(payload) {
        Ok((msg, [])) => Ok(msg),
        _ => Err(FrameError::Message),
    }
}

/// Settings of a [`Link`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LinkConfig {
    /// Bytes per second the link may carry (2,000 by default: a 16 kbit/s
    /// share of a hobby telemetry radio).
    pub budget_bytes_per_s: u32,
    /// Control steps per second (20 by default).
    pub step_hz: u32,
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self {
            budget_bytes_per_s: 2000,
            step_hz: 20,
        }
    }
}

/// A framed, budgeted link into a byte sink, with an `N`-byte encoding buffer
/// (one frame at a time).
#[derive(Debug)]
pub struct Link<S: ByteSink, const N: usize = 1024> {
    sink: S,
    config: LinkConfig,
    /// Budget in units of 1 / step_hz bytes.
    tokens: i64,
    stats: LinkStats,
    buf: [u8; N],
}

impl<S: ByteSink, const N: usize> Link<S, N> {
    /// A link into `sink`, starting with a full bucket.
    pub fn new(sink: S, config: LinkConfig) -> Result<Self, AgentError> {
        if config.step_hz == 0 {
            return Err(AgentError::Setting {
                name: "step_hz",
                reason: "must be at least 1",
            });
        }
        Ok(Self {
            sink,
            config,
            tokens: Self::capacity(config),
            stats: LinkStats::default(),
            buf: [0; N],
        })
    }

    fn capacity(c: LinkConfig) -> i64 {
        i64::from(c.budget_bytes_per_s) * i64::from(c.step_hz)
    }

    /// The counters so far.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// The settings.
    pub fn config(&self) -> LinkConfig {
        self.config
    }

    /// The sink, to read back what was written.
    pub fn sink(&self) -> &S {
        &self.sink
    }

    /// Give the sink back.
    pub fn into_sink(self) -> S {
        self.sink
    }

    /// One control step has passed: refill the bucket by one step's budget.
    pub fn tick(&mut self) {
        let cap = Self::capacity(self.config);
        self.tokens = (self.tokens + i64::from(self.config.budget_bytes_per_s)).min(cap);
    }

    /// Send `msg` whatever the budget (and charge it).
    pub fn send(&mut self, msg: &Message<'_>) -> Result<(), AgentError> {
        let len = encode(msg, &mut self.buf)?.len();
        self.write(len)
    }

    /// Send `msg` only if the bucket holds its size; returns whether it was
    /// sent. A kept frame that is not sent (no budget, or larger than the
    /// encoding buffer) is counted as dropped. A frame larger than one
    /// second's budget is never sent.
    pub fn offer(&mut self, msg: &Message<'_>) -> Result<bool, AgentError> {
        let is_frame = matches!(msg, Message::Frame(_));
        let len = match encode(msg, &mut self.buf) {
            Ok(frame) => frame.len(),
            Err(_) if is_frame => {
                self.stats.frames_dropped += 1;
                return Ok(false);
            }
            Err(e) => return Err(e),
        };
        let cost = len as i64 * i64::from(self.config.step_hz);
        if self.tokens < cost {
            if is_frame {
                self.stats.frames_dropped += 1;
                self.stats.bytes_dropped += len as u64;
            }
            return Ok(false);
        }
        self.write(len)?;
        if is_frame {
            self.stats.frames_sent += 1;
        }
        Ok(true)
    }

    fn write(&mut self, len: usize) -> Result<(), AgentError> {
        let bytes = self.buf.get(..len).ok_or(AgentError::Sink)?;
        self.sink.write_all(bytes)?;
        self.tokens -= len as i64 * i64::from(self.config.step_hz);
        self.stats.messages += 1;
        self.stats.bytes += len as u64;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Bytes {
        buf: [u8; 4096],
        len: usize,
    }

    impl ByteSink for Bytes {
        fn write_all(&mut self, bytes: &[u8]) -> Result<(), AgentError> {
            let end = self.len + bytes.len();
            self.buf
                .get_mut(self.len..end)
                .ok_or(AgentError::Sink)?
                .copy_from_slice(bytes);
            self.len = end;
            Ok(())
        }
    }

    fn step(i: u32) -> Message<'static> {
        Message::Step(StepRecord {
            step: i,
            action: 3,
            reward: 1.0,
            distracted: true,
            bonus: 0.25,
            normalised: 1.5,
            keep: false,
        })
    }

    #[test]
    fn a_frame_round_trips_and_has_one_zero_at_the_end() {
        let pixels = [0u8, 1, 2, 255, 0, 0, 7];
        for msg in [
            step(9),
            Message::Frame(KeptFrame {
                step: 4,
                pixels: &pixels,
            }),
        ] {
            let mut buf = [0u8; 128];
            let frame = encode(&msg, &mut buf).unwrap();
            let (last, body) = frame.split_last_mut().unwrap();
            assert_eq!(*last, 0);
            assert!(!body.contains(&0));
            let mut copy = [0u8; 128];
            copy[..body.len()].copy_from_slice(body);
            assert_eq!(decode(&mut copy[..body.len()]).unwrap(), msg);
        }
    }

    #[test]
    fn a_zero_inside_a_frame_is_rejected() {
        let mut buf = [0u8; 128];
        let frame = encode(&step(7), &mut buf).unwrap();
        let n = frame.len() - 1;
        let mut copy = [0u8; 128];
        copy[..n].copy_from_slice(&frame[..n]);
        copy[n] = 0;
        copy[n + 1] = 5;
        assert_eq!(decode(&mut copy[..n + 2]), Err(FrameError::Cobs));
        assert_eq!(decode(&mut []), Err(FrameError::Cobs));
    }

    #[test]
    fn a_corrupted_payload_is_a_crc_error_and_extra_bytes_a_message_error() {
        let mut body = [0u8; 64];
        let payload = postcard::to_slice(&step(7), &mut body).unwrap().len();
        let crc = CRC.checksum(&body[..payload]);
        let frame = |bytes: &[u8]| {
            let mut out = [0u8; 80];
            let n = cobs::encode(bytes, &mut out);
            let mut v = [0u8; 80];
            v[..n].copy_from_slice(&out[..n]);
            (v, n)
        };
        let mut good = body;
        good[payload..payload + 4].copy_from_slice(&crc.to_le_bytes());
        let (mut f, n) = frame(&good[..payload + 4]);
        assert_eq!(decode(&mut f[..n]), Ok(step(7)));
        let mut bad = good;
        bad[1] ^= 0x10;
        let (mut f, n) = frame(&bad[..payload + 4]);
        assert_eq!(decode(&mut f[..n]), Err(FrameError::Crc));
        // a valid CRC over a message with a byte too many
        let mut long = body;
        long[payload] = 9;
        let crc = CRC.checksum(&long[..payload + 1]);
        long[payload + 1..payload + 5].copy_from_slice(&crc.to_le_bytes());
        let (mut f, n) = frame(&long[..payload + 5]);
        assert_eq!(decode(&mut f[..n]), Err(FrameError::Message));
    }

    #[test]
    fn every_single_bit_flip_is_rejected() {
        let mut buf = [0u8; 128];
        let frame = encode(&step(12345), &mut buf).unwrap();
        let body_len = frame.len() - 1;
        for bit in 0..body_len * 8 {
            let mut copy = [0u8; 128];
            copy[..body_len].copy_from_slice(&frame[..body_len]);
            copy[bit / 8] ^= 1 << (bit % 8);
            // a flip to zero splits the frame: both halves are checked
            for part in copy[..body_len].split_mut(|&b| b == 0) {
                if !part.is_empty() {
                    assert!(decode(part).is_err(), "bit {bit} misread");
                }
            }
        }
    }

    #[test]
    fn the_budget_sends_frames_only_while_it_lasts() {
        let sink = Bytes {
            buf: [0; 4096],
            len: 0,
        };
        let cfg = LinkConfig {
            budget_bytes_per_s: 100,
            step_hz: 10,
        };
        let mut link: Link<Bytes, 256> = Link::new(sink, cfg).unwrap();
        let pixels = [9u8; 60];
        let frame = Message::Frame(KeptFrame {
            step: 0,
            pixels: &pixels,
        });
        // a full bucket (100 bytes) sends one ~70-byte frame, not two
        assert!(link.offer(&frame).unwrap());
        assert!(!link.offer(&frame).unwrap());
        // 10 bytes per step: after 7 steps the bucket holds ~100 again
        for _ in 0..7 {
            link.tick();
        }
        assert!(link.offer(&frame).unwrap());
        let s = link.stats();
        assert_eq!((s.frames_sent, s.frames_dropped), (2, 1));
        assert_eq!(s.bytes as usize, link.sink().len);
        // records go out even on an empty bucket
        link.send(&step(1)).unwrap();
        assert_eq!(link.stats().messages, 3);
        assert!(
            Link::<Bytes, 16>::new(
                Bytes {
                    buf: [0; 4096],
                    len: 0
                },
                LinkConfig {
                    budget_bytes_per_s: 1,
                    step_hz: 0
                }
            )
            .is_err()
        );
    }
}
