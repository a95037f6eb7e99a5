//! What both firmware images share: the platform traits on a Cortex-M4 under
//! QEMU (a semihosting file as the link, SysTick as the clock), stack
//! painting, the instruction-count calibration, and the closed loop of the
//! shipped agent in the Treasure Hunt world ([`run`]).
//!
//! Each `src/bin` file is one firmware: the int8 or f32 agent, which embeds
//! its blobs from `firmware-sim/agent/` and calls [`run`], or the static
//! novelty demo's compressor alone on ten MNIST digits
//! (`firmware-sim/novelty-demo/`, [`compressor_bench`]).
#![no_std]

pub mod compressor_bench;

use cb_onboard::link::Link;
use cb_onboard::{
    Agent, AgentError, Buffers, ByteSink, Clock, Precision, Scenario, run_closed_loop,
};
use cortex_m::peripheral::{SYST, syst::SystClkSource};
use cortex_m_semihosting::{debug, hprintln, nr};
use treasure_hunt::World;

/// Bytes of the link's encoding buffer (the host simulator uses the same).
pub const LINK_BUFFER: usize = 1024;
/// Pixels of one frame of the shipped agent's world (24 x 24).
pub const FRAME: usize = 576;

/// The telemetry stream goes to a file on the host through semihosting
/// (`telemetry.bin` in QEMU's working folder), as a UART would carry it.
pub struct SemihostingFile {
    fd: usize,
}

impl SemihostingFile {
    /// Create (or truncate) the host file `name`, which must end with a NUL.
    pub fn create(name: &str) -> Option<Self> {
        let b = name.as_bytes();
        if b.last() != Some(&0) {
            return None;
        }
        // SAFETY: SYS_OPEN with a NUL-terminated name and its length.
        let fd = unsafe {
            cortex_m_semihosting::syscall!(OPEN, b.as_ptr(), nr::open::W_TRUNC_BINARY, b.len() - 1)
        };
        (fd as isize != -1).then_some(Self { fd })
    }
}

impl ByteSink for SemihostingFile {
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), AgentError> {
        // SAFETY: SYS_WRITE of a live buffer; returns the bytes not written.
        let left =
            unsafe { cortex_m_semihosting::syscall!(WRITE, self.fd, bytes.as_ptr(), bytes.len()) };
        if left == 0 {
            Ok(())
        } else {
            Err(AgentError::Sink)
        }
    }
}

/// SysTick on the core clock, counting down from 2^24 - 1 and extended to 64
/// bits by counting wraps (the clock must be read at least once per 2^24
/// ticks; every step reads it several times). Under `-icount shift=0` a tick
/// is a fixed number of guest instructions.
pub struct SysTickClock {
    last: u32,
    wraps: u64,
}

impl SysTickClock {
    /// Start SysTick.
    pub fn start(mut syst: SYST) -> Self {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(0x00FF_FFFF);
        syst.clear_current();
        syst.enable_counter();
        Self { last: 0, wraps: 0 }
    }
}

impl Clock for SysTickClock {
    fn now(&mut self) -> u64 {
        let elapsed = 0x00FF_FFFF - SYST::get_current();
        if elapsed < self.last {
            self.wraps += 1;
        }
        self.last = elapsed;
        (self.wraps << 24) | u64::from(elapsed)
    }
}

/// Instructions in the calibration loop (two per iteration: `subs`, `bne`).
pub const CALIBRATION_INSTRUCTIONS: u32 = 2_000_000;

/// Ticks of a loop of [`CALIBRATION_INSTRUCTIONS`] instructions.
pub fn calibrate(clock: &mut SysTickClock) -> u64 {
    let n: u32 = CALIBRATION_INSTRUCTIONS / 2;
    let t0 = clock.now();
    // SAFETY: a register-only countdown loop; touches no memory.
    unsafe {
        core::arch::asm!("2:", "subs {0}, #1", "bne 2b", inout(reg) n => _, options(nomem, nostack));
    }
    clock.now() - t0
}

const PAINT: u32 = 0xC5C5_C5C5;

unsafe extern "C" {
    static mut __sheap: u32;
    static _stack_start: u32;
}

/// Paint the free RAM between the end of the statics and the current stack
/// pointer (less a margin) with a pattern.
pub fn paint_stack() {
    let sp = cortex_m::register::msp::read() as usize;
    let bottom = &raw mut __sheap as usize;
    let mut p = bottom;
    while p + 4 < sp - 256 {
        // SAFETY: between the end of .bss and the live stack: unused RAM.
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
}

/// Peak stack use since [`paint_stack`], bytes: from the top of RAM down to
/// the lowest word whose pattern was overwritten. An overestimate by at most
/// the 256-byte margin left unpainted below the stack pointer, and it counts
/// the stack of the `hprintln!` calls made before it is read.
pub fn stack_peak() -> usize {
    let bottom = &raw mut __sheap as usize;
    let top = &raw const _stack_start as usize;
    let mut p = bottom;
    // SAFETY: reads of RAM between the statics and the top of the stack.
    while p < top && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
        p += 4;
    }
    top - p
}

/// End the QEMU run with `code`.
pub(crate) fn exit(code: debug::ExitStatus) -> ! {
    debug::exit(code);
    #[allow(clippy::empty_loop)]
    loop {}
}

fn fail(what: &str, e: AgentError) -> ! {
    hprintln!("error: {}: {}", what, e);
    exit(debug::EXIT_FAILURE)
}

/// What every firmware does first: paint the stack, start SysTick and
/// calibrate it; the clock and the calibration loop's ticks.
pub(crate) fn start() -> (SysTickClock, u64) {
    paint_stack();
    let Some(peripherals) = cortex_m::Peripherals::take() else {
        hprintln!("error: peripherals taken");
        exit(debug::EXIT_FAILURE)
    };
    let mut clock = SysTickClock::start(peripherals.SYST);
    let ticks = calibrate(&mut clock);
    (clock, ticks)
}

/// Run the firmware scenario ([`Scenario::firmware`]) with the given blobs,
/// which must have precision `precision`: world and agent in a closed loop,
/// telemetry to `telemetry.bin`, measurements printed as `key=value`, then
/// exit QEMU. `SF` and `SI` are the f32 and i8 scratch sizes.
pub fn run<const SF: usize, const SI: usize>(
    precision: Precision,
    policy: &[u8],
    compressor: &[u8],
) -> ! {
    let (mut clock, calibration_ticks) = start();
    let scenario = Scenario::firmware();
    let mut agent = scenario
        .agent(policy, compressor, Some(precision))
        .unwrap_or_else(|e| fail("agent", e));
    // Building the agent (decoding and planning both blobs, the int8 bonus
    // table) needs more stack than the loop: measure the two apart.
    let stack_setup = stack_peak();
    paint_stack();
    let mut world = World::new(scenario.world, scenario.seed)
        .unwrap_or_else(|e| fail("world", AgentError::World(e)));
    let file = SemihostingFile::create("telemetry.bin\0")
        .unwrap_or_else(|| fail("opening telemetry.bin", AgentError::Sink));
    let mut link: Link<SemihostingFile, LINK_BUFFER> =
        Link::new(file, scenario.link).unwrap_or_else(|e| fail("link", e));
    let mut frame = [0.0f32; FRAME];
    let mut pixels = [0u8; FRAME];
    let mut sf = [0.0f32; SF];
    let mut si = [0i8; SI];
    let (mut policy_ticks, mut compressor_ticks, mut step_ticks) = (0u64, 0u64, 0u64);
    let totals = run_closed_loop(
        &mut agent,
        &mut world,
        &mut link,
        &mut clock,
        scenario.steps,
        scenario.seed,
        Buffers {
            frame: &mut frame,
            pixels: &mut pixels,
            scratch_f32: &mut sf,
            scratch_i8: &mut si,
        },
        &mut |_, t| {
            policy_ticks += t.policy;
            compressor_ticks += t.compressor;
            step_ticks += t.total;
        },
    )
    .unwrap_or_else(|e| fail("closed loop", e));
    hprintln!(
        "precision={} steps={} items={} kept={} link_bytes={}",
        precision,
        totals.steps,
        totals.items as u32,
        totals.kept,
        totals.link.bytes
    );
    let stack_loop = stack_peak();
    hprintln!(
        "policy_ticks={} compressor_ticks={} step_ticks={} calibration_instructions={} calibration_ticks={}",
        policy_ticks,
        compressor_ticks,
        step_ticks,
        CALIBRATION_INSTRUCTIONS,
        calibration_ticks
    );
    hprintln!(
        "stack_peak={} stack_peak_setup={} stack_peak_loop={} scratch_f32={} scratch_i8={} agent_state={}",
        stack_setup.max(stack_loop),
        stack_setup,
        stack_loop,
        agent.scratch_f32() * 4,
        agent.scratch_i8(),
        core::mem::size_of::<Agent<'_>>()
    );
    exit(debug::EXIT_SUCCESS)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    hprintln!("panic: {}", info);
    exit(debug::EXIT_FAILURE)
}
