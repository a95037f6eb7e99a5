//! What differs between the host and a device, as three small traits (in the
//! style of embedded-hal): where frames come from, where bytes go, and what
//! time it is. The host simulator and the firmware implement them; the agent
//! and [`crate::run_closed_loop`] are written against them only.

/// What the world answered to one action.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    /// Extrinsic reward of the step.
    pub reward: f32,
    /// The new frame carries the distraction (known to the simulator, not to
    /// the agent; reported in telemetry so a run can be scored).
    pub distracted: bool,
}

/// A camera that the agent's actions move: the world, or a real sensor.
pub trait FrameSource {
    /// Pixels per frame (one channel, row-major).
    fn frame_len(&self) -> usize;
    /// Write the current frame into `out` (`frame_len()` values in [0, 1]).
    fn frame(&mut self, out: &mut [f32]) -> Result<(), crate::AgentError>;
    /// Apply action `action`; the next [`FrameSource::frame`] shows its result.
    fn act(&mut self, action: usize) -> Result<Feedback, crate::AgentError>;
}

/// Where the link's bytes go: a UART, a radio, a semihosting file, a `Vec`.
pub trait ByteSink {
    /// Write all of `bytes` or fail.
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), crate::AgentError>;
}

/// A monotonic tick counter, for per-phase compute timing only: no decision
/// of the agent depends on it, so runs are reproducible whatever the clock.
pub trait Clock {
    /// Ticks since an arbitrary origin.
    fn now(&mut self) -> u64;
}

impl FrameSource for treasure_hunt::World {
    fn frame_len(&self) -> usize {
        self.config().obs_len()
    }

    fn frame(&mut self, out: &mut [f32]) -> Result<(), crate::AgentError> {
        Ok(self.render_into(out)?)
    }

    fn act(&mut self, action: usize) -> Result<Feedback, crate::AgentError> {
        let info = self.step(treasure_hunt::Action::from_index(action)?);
        Ok(Feedback {
            reward: info.reward,
            distracted: info.distracted,
        })
    }
}
