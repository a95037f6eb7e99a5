//! The static novelty demo's MNIST compressor (int8, Q16.16 bonus) alone, on
//! the first ten MNIST test digits: guest instructions per bonus.
#![no_std]
#![no_main]

use cb_firmware as _;
use cortex_m_rt::entry;

static COMPRESSOR: &[u8] =
    include_bytes!("../../../firmware-sim/novelty-demo/compressor-int8.cbnb");
static DIGITS: &[u8] = include_bytes!("../../../firmware-sim/novelty-demo/mnist-t10k-first-10.u8");

/// i8 scratch bytes (checked by cb-core).
const SCRATCH_I8: usize = 16_384;

#[entry]
fn main() -> ! {
    cb_firmware::compressor_bench::run_int8::<SCRATCH_I8>(COMPRESSOR, DIGITS, 28 * 28)
}
