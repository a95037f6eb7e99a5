//! The closed loop on the host: the same [`cb_onboard::run_closed_loop`] the
//! firmware runs, with a `Vec` for the link and `Instant` for the clock.

use cb_onboard::link::Link;
use cb_onboard::{
    Agent, AgentError, Buffers, LoopTotals, Precision, Scenario, StepTiming, run_closed_loop,
};
use serde::Serialize;
use treasure_hunt::World;

use crate::host::{InstantClock, VecSink};

/// Bytes of the link's encoding buffer: one kept 24 x 24 frame with room to
/// spare. The firmware uses the same.
pub const LINK_BUFFER: usize = 1024;

/// What the agent needs in memory, in bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Memory {
    /// The policy blob.
    pub policy_blob: usize,
    /// The compressor blob.
    pub compressor_blob: usize,
    /// f32 scratch (the larger network's; 0 for int8).
    pub scratch_f32: usize,
    /// i8 scratch (the larger network's; 0 for f32).
    pub scratch_i8: usize,
    /// One f32 frame plus one 8-bit copy for the link.
    pub frame_buffers: usize,
    /// The agent's own state (networks' plans, normaliser, trigger, RNG).
    pub agent_state: usize,
    /// The world's state.
    pub world_state: usize,
    /// The link's state and its encoding buffer.
    pub link_state: usize,
}

/// One run of the loop on the host.
#[derive(Debug, Clone)]
pub struct SimRun {
    /// The telemetry stream, as it would leave the device.
    pub stream: Vec<u8>,
    /// Per-step timing in nanoseconds.
    pub timing: Vec<StepTiming>,
    /// The loop's totals.
    pub totals: LoopTotals,
    /// Memory the agent needs.
    pub memory: Memory,
    /// Arithmetic of the networks.
    pub precision: Precision,
    /// Policy multiply-accumulates per step.
    pub policy_macs: usize,
    /// Compressor multiply-accumulates per step.
    pub compressor_macs: usize,
}

/// [`simulate`] with cb-core capped at its portable f32 kernels
/// ([`cb_core::simd`]): the arithmetic every x86-64 and the firmware share.
/// The AVX2 + FMA kernels round each multiply-add once, which can move a
/// bonus across the trigger's threshold and keep another frame, so recorded
/// figures and the comparison with the firmware use this. The cap is
/// process-wide and lifted afterwards.
pub fn simulate_portable(
    policy: &[u8],
    compressor: &[u8],
    scenario: &Scenario,
) -> Result<SimRun, AgentError> {
    with_portable(|| simulate(policy, compressor, scenario))
}

/// `f` with cb-core capped at its portable f32 kernels, the cap lifted
/// afterwards. The cap is process-wide: a lock keeps two of these (tests on
/// several threads) from lifting each other's.
pub fn with_portable<T>(f: impl FnOnce() -> T) -> T {
    static CAP: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _held = CAP
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    cb_core::simd::cap(Some(cb_core::simd::Level::Portable));
    let out = f();
    cb_core::simd::cap(None);
    out
}

/// Run `scenario` with the given policy and compressor blobs.
pub fn simulate(
    policy: &[u8],
    compressor: &[u8],
    scenario: &Scenario,
) -> Result<SimRun, AgentError> {
    let mut agent = scenario.agent(policy, compressor, None)?;
    let mut world = World::new(scenario.world, scenario.seed)?;
    let mut link: Link<VecSink, LINK_BUFFER> = Link::new(VecSink::default(), scenario.link)?;
    let len = scenario.world.obs_len();
    let (mut frame, mut pixels) = (vec![0.0f32; len], vec![0u8; len]);
    let mut sf = vec![0.0f32; agent.scratch_f32()];
    let mut si = vec![0i8; agent.scratch_i8()];
    let memory = Memory {
        policy_blob: policy.len(),
        compressor_blob: compressor.len(),
        scratch_f32: sf.len() * 4,
        scratch_i8: si.len(),
        frame_buffers: len * 5,
        agent_state: std::mem::size_of::<Agent<'_>>(),
        world_state: std::mem::size_of::<World>(),
        link_state: std::mem::size_of::<Link<VecSink, LINK_BUFFER>>(),
    };
    let mut timing = Vec::with_capacity(scenario.steps as usize);
    let totals = run_closed_loop(
        &mut agent,
        &mut world,
        &mut link,
        &mut InstantClock::default(),
        scenario.steps,
        scenario.seed,
        Buffers {
            frame: &mut frame,
            pixels: &mut pixels,
            scratch_f32: &mut sf,
            scratch_i8: &mut si,
        },
        &mut |_, t| timing.push(t),
    )?;
    Ok(SimRun {
        stream: link.into_sink().0,
        timing,
        totals,
        memory,
        precision: agent.policy().precision(),
        policy_macs: agent.policy().macs(),
        compressor_macs: agent.compressor().macs(),
    })
}
