//! The f32 agent: f32 policy and compressor, f32 bonus.
#![no_std]
#![no_main]

use cb_firmware as _;
use cortex_m_rt::entry;

static POLICY: &[u8] = include_bytes!("../../../firmware-sim/agent/policy-f32.cbnb");
static COMPRESSOR: &[u8] = include_bytes!("../../../firmware-sim/agent/compressor-f32.cbnb");

/// f32 scratch elements: the shipped f32 networks need 5,024 on the Cortex-M4 (the agent checks at start).
const SCRATCH_F32: usize = 6144;

#[entry]
fn main() -> ! {
    cb_firmware::run::<SCRATCH_F32, 0>(cb_onboard::Precision::F32, POLICY, COMPRESSOR)
}
