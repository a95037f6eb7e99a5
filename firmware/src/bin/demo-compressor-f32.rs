//! The static novelty demo's MNIST compressor (f32) alone, on the first ten
//! MNIST test digits: guest instructions per bonus.
#![no_std]
#![no_main]

use cb_firmware as _;
use cortex_m_rt::entry;

static COMPRESSOR: &[u8] = include_bytes!("../../../firmware-sim/novelty-demo/compressor-f32.cbnb");
static DIGITS: &[u8] = include_bytes!("../../../firmware-sim/novelty-demo/mnist-t10k-first-10.u8");

/// f32 scratch: the demo compressor needs 13,664 (54,656 bytes; checked).
const SCRATCH_F32: usize = 13_664;

#[entry]
fn main() -> ! {
    cb_firmware::compressor_bench::run_f32::<SCRATCH_F32>(COMPRESSOR, DIGITS, 28 * 28)
}
