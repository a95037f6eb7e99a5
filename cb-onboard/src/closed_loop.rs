//! The closed loop: frame -> action -> world -> new frame -> bonus ->
//! trigger -> telemetry, for a fixed number of steps, on any platform.

use crate::agent::Agent;
use crate::error::AgentError;
use crate::link::{ByteSink, EndRecord, Hello, KeptFrame, Link, LinkStats, Message, StepRecord};
use crate::platform::{Clock, FrameSource};

/// Clock ticks one step spent in each phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepTiming {
    /// Choosing the action (policy forward pass and sampling).
    pub policy: u64,
    /// Scoring the new frame (compressor forward pass, bonus, normaliser,
    /// trigger).
    pub compressor: u64,
    /// The whole step, world and link included.
    pub total: u64,
}

/// What a run of the loop did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopTotals {
    /// Steps taken.
    pub steps: u32,
    /// Extrinsic reward collected.
    pub items: f32,
    /// Frames the trigger kept.
    pub kept: u32,
    /// The link's counters at the end (the End message included).
    pub link: LinkStats,
}

/// Buffers the loop works in, all the caller's.
#[derive(Debug)]
pub struct Buffers<'b> {
    /// One frame (`FrameSource::frame_len` values).
    pub frame: &'b mut [f32],
    /// One frame as 8-bit pixels, for kept frames.
    pub pixels: &'b mut [u8],
    /// f32 scratch of at least [`Agent::scratch_f32`] elements.
    pub scratch_f32: &'b mut [f32],
    /// i8 scratch of at least [`Agent::scratch_i8`] elements.
    pub scratch_i8: &'b mut [i8],
}

/// Run `steps` steps of `agent` in `env`, sending a Hello, one Step record
/// per step, every kept frame the budget allows, and an End record through
/// `link`; `on_step` sees each record with its timing (by `clock`). `seed`
/// is reported in the Hello only: the caller seeds the world and the agent.
#[allow(clippy::too_many_arguments)]
pub fn run_closed_loop<F, S, C, const N: usize>(
    agent: &mut Agent<'_>,
    env: &mut F,
    link: &mut Link<S, N>,
    clock: &mut C,
    steps: u32,
    seed: u64,
    buffers: Buffers<'_>,
    on_step: &mut dyn FnMut(&StepRecord, StepTiming),
) -> Result<LoopTotals, AgentError>
where
    F: FrameSource,
    S: ByteSink,
    C: Clock,
{
    let len = env.frame_len();
    let frame = buffers.frame.get_mut(..len).ok_or(AgentError::Setting {
        name: "frame buffer",
        reason: "shorter than one frame",
    })?;
    let pixels = buffers.pixels.get_mut(..len).ok_or(AgentError::Setting {
        name: "pixel buffer",
        reason: "shorter than one frame",
    })?;
    let (sf, si) = (buffers.scratch_f32, buffers.scratch_i8);
    link.send(&Message::Hello(Hello {
        precision: agent.compressor().precision(),
        seed,
        steps,
        frame_len: len as u32,
        policy_macs: agent.policy().macs() as u32,
        compressor_macs: agent.compressor().macs() as u32,
        trigger_quantile: agent.config().trigger_quantile,
    }))?;
    env.frame(frame)?;
    let (mut items, mut kept) = (0.0f32, 0u32);
    for step in 0..steps {
        let t0 = clock.now();
        let action = agent.act(frame, sf, si)?;
        let t1 = clock.now();
        let feedback = env.act(action)?;
        env.frame(frame)?;
        let t2 = clock.now();
        let score = agent.score(frame, sf, si)?;
        let t3 = clock.now();
        let record = StepRecord {
            step,
            action: action as u8,
            reward: feedback.reward,
            distracted: feedback.distracted,
            bonus: score.bonus,
            normalised: score.normalised,
            keep: score.keep,
        };
        link.send(&Message::Step(record))?;
        if score.keep {
            kept += 1;
            for (p, &v) in pixels.iter_mut().zip(frame.iter()) {
                *p = libm::roundf(v.clamp(0.0, 1.0) * 255.0) as u8;
            }
            link.offer(&Message::Frame(KeptFrame { step, pixels }))?;
        }
        link.tick();
        items += feedback.reward;
        let t4 = clock.now();
        on_step(
            &record,
            StepTiming {
                policy: t1.wrapping_sub(t0),
                compressor: t3.wrapping_sub(t2),
                total: t4.wrapping_sub(t0),
            },
        );
    }
    link.send(&Message::End(EndRecord {
        steps,
        items,
        kept,
        link: link.stats(),
    }))?;
    Ok(LoopTotals {
        steps,
        items,
        kept,
        link: link.stats(),
    })
}
