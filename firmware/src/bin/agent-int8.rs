//! The int8 agent: int8 policy and compressor (TensorFlow-Lite-Micro
//! arithmetic), Q16.16 fixed-point bonus.
#![no_std]
#![no_main]

use cb_firmware as _;
use cortex_m_rt::entry;

static POLICY: &[u8] = include_bytes!("../../../firmware-sim/agent/policy-int8.cbnb");
static COMPRESSOR: &[u8] = include_bytes!("../../../firmware-sim/agent/compressor-int8.cbnb");

/// i8 scratch bytes: the shipped int8 networks need 2,504 (the agent checks at start).
const SCRATCH_I8: usize = 2560;

#[entry]
fn main() -> ! {
    cb_firmware::run::<0, SCRATCH_I8>(cb_onboard::Precision::Int8, POLICY, COMPRESSOR)
}
