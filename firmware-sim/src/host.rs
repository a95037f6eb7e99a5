//! The platform traits on the host: a `Vec` as the byte sink and
//! `std::time::Instant` as the clock (nanosecond ticks).

use cb_onboard::{AgentError, ByteSink, Clock};

/// A byte sink that keeps everything in memory.
#[derive(Debug, Default, Clone)]
pub struct VecSink(pub Vec<u8>);

impl ByteSink for VecSink {
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), AgentError> {
        self.0.extend_from_slice(bytes);
        Ok(())
    }
}

/// Nanoseconds since the clock was made.
#[derive(Debug, Clone, Copy)]
pub struct InstantClock(std::time::Instant);

impl Default for InstantClock {
    fn default() -> Self {
        Self(std::time::Instant::now())
    }
}

impl Clock for InstantClock {
    fn now(&mut self) -> u64 {
        u64::try_from(self.0.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }
}
