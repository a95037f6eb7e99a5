//! Reading a telemetry stream back on the ground: split it at the zero bytes
//! that end every COBS frame, decode each frame with its CRC, and keep going
//! after anything that does not decode. A corrupted frame is skipped and
//! counted: a frame is accepted only if its COBS encoding is valid, its
//! CRC-32 matches and its bytes are exactly one message, so a random
//! corruption is misread with probability about 2^-32.

use cb_onboard::link::{self, EndRecord, FrameError, Hello, Message, StepRecord};
use serde::Serialize;

/// Longest frame the decoder accepts (a kept 24 x 24 frame is about 600
/// bytes); longer runs of non-zero bytes are garbage and are skipped.
pub const MAX_FRAME: usize = 4096;

/// A decoded message that owns its data.
#[derive(Debug, Clone, PartialEq)]
pub enum Decoded {
    /// Start of a run.
    Hello(Hello),
    /// One step.
    Step(StepRecord),
    /// A kept frame: the step and its 8-bit pixels.
    Frame {
        /// Step of the frame.
        step: u32,
        /// Row-major pixels.
        pixels: Vec<u8>,
    },
    /// End of a run.
    End(EndRecord),
}

impl From<Message<'_>> for Decoded {
    fn from(m: Message<'_>) -> Self {
        match m {
            Message::Hello(h) => Decoded::Hello(h),
            Message::Step(s) => Decoded::Step(s),
            Message::Frame(f) => Decoded::Frame {
                step: f.step,
                pixels: f.pixels.to_vec(),
            },
            Message::End(e) => Decoded::End(e),
        }
    }
}

/// What the decoder saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct DecodeStats {
    /// Bytes fed.
    pub bytes: u64,
    /// Frames decoded.
    pub decoded: u64,
    /// Frames rejected: bad COBS.
    pub bad_cobs: u64,
    /// Frames rejected: shorter than a CRC.
    pub short: u64,
    /// Frames rejected: CRC mismatch.
    pub bad_crc: u64,
    /// Frames rejected: CRC matched but not one whole message.
    pub bad_message: u64,
    /// Runs of more than [`MAX_FRAME`] non-zero bytes skipped.
    pub oversize: u64,
    /// Bytes after the last zero (a truncated last frame), at `finish`.
    pub trailing: u64,
}

impl DecodeStats {
    /// Frames rejected for any reason.
    pub fn rejected(&self) -> u64 {
        self.bad_cobs + self.short + self.bad_crc + self.bad_message + self.oversize
    }
}

/// A streaming decoder: feed it bytes in any chunks.
#[derive(Debug, Default)]
pub struct StreamDecoder {
    buf: Vec<u8>,
    overflowed: bool,
    stats: DecodeStats,
}

impl StreamDecoder {
    /// A decoder with nothing buffered.
    pub fn new() -> Self {
        Self::default()
    }

    /// Feed `bytes`; every message completed by them goes to `out`.
    pub fn feed(&mut self, bytes: &[u8], out: &mut impl FnMut(Decoded)) {
        self.stats.bytes += bytes.len() as u64;
        for &b in bytes {
            if b != 0 {
                if self.buf.len() < MAX_FRAME {
                    self.buf.push(b);
                } else if !self.overflowed {
                    self.overflowed = true;
                    self.stats.oversize += 1;
                }
                continue;
            }
            if self.overflowed {
                self.overflowed = false;
            } else if !self.buf.is_empty() {
                match link::decode(&mut self.buf) {
                    Ok(m) => {
                        self.stats.decoded += 1;
                        out(m.into());
                    }
                    Err(FrameError::Cobs) => self.stats.bad_cobs += 1,
                    Err(FrameError::Short) => self.stats.short += 1,
                    Err(FrameError::Crc) => self.stats.bad_crc += 1,
                    Err(FrameError::Message) => self.stats.bad_message += 1,
                }
            }
            self.buf.clear();
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> DecodeStats {
        self.stats
    }

    /// End of stream: count what is left without a closing zero (an
    /// unfinished oversize run is already counted as oversize).
    pub fn finish(mut self) -> DecodeStats {
        if !self.overflowed {
            self.stats.trailing = self.buf.len() as u64;
        }
        self.stats
    }
}

/// Decode a whole stream.
pub fn decode_all(bytes: &[u8]) -> (Vec<Decoded>, DecodeStats) {
    let mut d = StreamDecoder::new();
    let mut out = Vec::new();
    d.feed(bytes, &mut |m| out.push(m));
    (out, d.finish())
}
