//! `firmware-sim`: the shipped Curiosity-Bottleneck agent onboard, on the
//! host and on an emulated Cortex-M4.

mod shipped;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use cb_onboard::{AgentError, Precision, Role, Scenario};
use clap::{Parser, Subcommand, ValueEnum};
use firmware_sim::decode::decode_all;
use firmware_sim::report::{self, Report};
use firmware_sim::{compressor_bench, qemu, simulate, write_atomic};
use treasure_hunt::Onset;

/// Run the shipped trained Treasure Hunt agent (policy + CB compressor)
/// through the no_std onboard agent: world -> policy -> world -> KL bonus ->
/// normaliser -> novelty trigger -> framed telemetry link. Without a
/// subcommand, `run` with its defaults: under a second, no files needed.
#[derive(Parser)]
#[command(version, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand)]
enum Command {
    /// Run the agent in the world, decode its own telemetry stream and print
    /// the report (the default).
    Run(RunArgs),
    /// Print where the shipped agent comes from (the commands that trained
    /// and built it), its blob sizes and its recorded figures.
    Info,
    /// Decode a telemetry stream file (e.g. the firmware's) and print its
    /// report.
    Decode {
        /// The stream file.
        file: PathBuf,
    },
    /// Run the Cortex-M4 firmware under QEMU, compare its telemetry with the
    /// host's for the same scenario, and report flash, RAM and guest
    /// instructions per frame and per MAC; then the static novelty demo's
    /// MNIST compressor alone on ten digits, its bonuses against the host's.
    /// Fails on a mismatch.
    Qemu(QemuArgs),
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
enum PrecisionArg {
    /// f32 networks, f32 bonus.
    F32,
    /// int8 networks, Q16.16 fixed-point bonus.
    Int8,
}

impl From<PrecisionArg> for Precision {
    fn from(p: PrecisionArg) -> Self {
        match p {
            PrecisionArg::F32 => Precision::F32,
            PrecisionArg::Int8 => Precision::Int8,
        }
    }
}

#[derive(clap::Args, Clone)]
struct RunArgs {
    /// Which of the shipped agents.
    #[arg(long, value_enum, default_value = "int8")]
    precision: PrecisionArg,
    /// Distraction onset: none, movement, location (the training world) or
    /// bernoulli:P (each frame with probability P).
    #[arg(long, default_value = "location")]
    onset: String,
    /// Control steps (3,000 is one episode).
    #[arg(long, default_value_t = 3000)]
    steps: u32,
    /// Seed of the world (the agent's sampling seed is derived from it).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Link budget, bytes per second at 20 steps per second (a kept frame
    /// is about 600 bytes: below that budget no frame is ever sent).
    #[arg(long, default_value_t = 2000)]
    budget: u32,
    /// A policy blob to use instead of the shipped one (with --compressor).
    #[arg(long, requires = "compressor")]
    policy: Option<PathBuf>,
    /// A compressor blob to use instead of the shipped one (with --policy).
    #[arg(long, requires = "policy")]
    compressor: Option<PathBuf>,
    /// Folder for telemetry.bin and report.json.
    #[arg(long, default_value = "out/firmware-sim")]
    out: PathBuf,
}

#[derive(clap::Args)]
struct QemuArgs {
    /// Precisions to run (each needs its firmware built).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "int8,f32")]
    precision: Vec<PrecisionArg>,
    /// Folder of the built firmware ELFs (agent-int8, agent-f32,
    /// demo-compressor-int8, demo-compressor-f32).
    #[arg(long)]
    elf_dir: Option<PathBuf>,
    /// The QEMU binary.
    #[arg(long, default_value = "qemu-system-arm")]
    qemu: String,
    /// Working folder (telemetry files) and where firmware.json and
    /// demo-compressor.json are written.
    #[arg(long, default_value = "out/firmware")]
    out: PathBuf,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => run(&cli.run),
        Some(Command::Run(args)) => run(&args),
        Some(Command::Info) => info(),
        Some(Command::Decode { file }) => decode(&file),
        Some(Command::Qemu(args)) => qemu_cmd(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Print to stdout; a closed pipe turns printing off (the command still
/// writes its files), a full one is an error.
fn print(text: &str) -> Result<()> {
    cb_blob::fileio::print(text).context("writing to stdout")
}

fn read(p: &Path) -> Result<Vec<u8>> {
    Ok(cb_blob::fileio::read_bounded(
        p,
        cb_blob::fileio::MAX_BLOB_BYTES,
    )?)
}

fn run(args: &RunArgs) -> Result<()> {
    let onset: Onset = args
        .onset
        .parse()
        .with_context(|| format!("--onset {:?}", args.onset))?;
    if args.steps == 0 {
        bail!("--steps must be at least 1");
    }
    let mut scenario = Scenario::new(onset, args.steps, args.seed);
    scenario.link.budget_bytes_per_s = args.budget;
    let precision = Precision::from(args.precision);
    let (policy, compressor) = match (&args.policy, &args.compressor) {
        (Some(p), Some(c)) => (read(p)?, read(c)?),
        _ => {
            let (p, c) = shipped::blobs(precision);
            (p.to_vec(), c.to_vec())
        }
    };
    let sim = simulate::simulate(&policy, &compressor, &scenario).map_err(|e| {
        let file = match (&args.policy, &args.compressor, blamed(&e)) {
            (Some(p), _, Some(Role::Policy)) => p.display().to_string(),
            (_, Some(c), Some(Role::Compressor)) => c.display().to_string(),
            (Some(p), Some(c), None) => format!("{} and {}", p.display(), c.display()),
            _ => format!("the shipped {precision} agent"),
        };
        anyhow::anyhow!("{file}: {e}")
    })?;
    let (messages, stats) = decode_all(&sim.stream);
    let mut report = Report::from_stream(&messages, stats)?;
    report.compute = Some(report::compute(&sim.timing));
    report.memory = Some(sim.memory);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    write_atomic(&args.out.join("telemetry.bin"), &sim.stream)?;
    let json = serde_json::to_string_pretty(&report)? + "\n";
    write_atomic(&args.out.join("report.json"), json.as_bytes())?;
    print(&format!(
        "{}telemetry: {} ({} bytes), report: {}\n",
        report.to_text(),
        args.out.join("telemetry.bin").display(),
        sim.stream.len(),
        args.out.join("report.json").display()
    ))
}

fn info() -> Result<()> {
    let m = shipped::manifest().context("reading the embedded agent.json")?;
    let mut text = format!(
        "trained with: {}\nbuilt with:   {}\nint8 calibration: {} steps of the f32 agent, world seed {}\n",
        m.train_command, m.ship_command, m.calibration_steps, m.calibration_seed
    );
    for (name, p) in [("f32", Precision::F32), ("int8", Precision::Int8)] {
        let (pol, comp) = shipped::blobs(p);
        text += &format!(
            "{name} blobs: policy {} bytes, compressor {} bytes\n",
            pol.len(),
            comp.len()
        );
    }
    for (name, r) in [
        ("main job, f32", m.main_f32),
        ("main job, int8", m.main_int8),
        ("firmware scenario, f32", m.firmware_f32),
        ("firmware scenario, int8", m.firmware_int8),
    ] {
        text += &format!(
            "{name}: {} steps, {} items, {} frames kept, mean bonus clean {:.3} / distracted {:.3} nats\n",
            r.steps, r.items, r.kept, r.mean_bonus_clean, r.mean_bonus_distracted
        );
    }
    print(&text)
}

/// Which blob an error is about, to name its file.
fn blamed(e: &AgentError) -> Option<Role> {
    match e {
        AgentError::Core { role, .. }
        | AgentError::InputSize { role, .. }
        | AgentError::Precision { role, .. } => Some(*role),
        AgentError::NoPolicyHead | AgentError::Actions { .. } => Some(Role::Policy),
        AgentError::NoCompressorHead => Some(Role::Compressor),
        _ => None,
    }
}

fn decode(file: &Path) -> Result<()> {
    let bytes = read(file)?;
    let (messages, stats) = decode_all(&bytes);
    let report = Report::from_stream(&messages, stats)
        .with_context(|| format!("decoding {}", file.display()))?;
    print(&report.to_text())
}

/// What `qemu` measured for one firmware.
#[derive(serde::Serialize)]
struct FirmwareResult {
    precision: String,
    elf: String,
    sections: qemu::Sections,
    flash_bytes: u64,
    /// The larger of the two below.
    stack_peak_bytes: u64,
    /// Peak stack while building the agent (decoding and planning the blobs).
    stack_peak_setup_bytes: u64,
    /// Peak stack in the closed loop.
    stack_peak_loop_bytes: u64,
    ram_bytes: u64,
    instructions_per_tick: f64,
    policy_macs: u64,
    compressor_macs: u64,
    policy_instructions_per_frame: f64,
    compressor_instructions_per_frame: f64,
    policy_instructions_per_mac: f64,
    compressor_instructions_per_mac: f64,
    step_instructions: f64,
    frames_per_second_at_168_mhz: f64,
    comparison: qemu::Comparison,
    passes: bool,
}

impl QemuArgs {
    /// The built firmware image `name`.
    fn elf(&self, name: &str) -> PathBuf {
        self.elf_dir
            .clone()
            .unwrap_or_else(qemu::default_elf_dir)
            .join(name)
    }
}

fn qemu_cmd(args: &QemuArgs) -> Result<()> {
    let scenario = Scenario::firmware();
    let mut results = Vec::new();
    let mut failed = Vec::new();
    for &p in &args.precision {
        let precision = Precision::from(p);
        let elf = args.elf(qemu::elf_name(precision));
        let fw = qemu::run(&args.qemu, &elf, &args.out.join(precision.to_string()))?;
        let (policy, compressor) = shipped::blobs(precision);
        // The firmware runs cb-core's portable f32 kernels: the host is held
        // to the same arithmetic.
        let host = simulate::simulate_portable(policy, compressor, &scenario)?;
        let cmp = qemu::compare(&host.stream, &fw.stream);
        let ok = qemu::passes(&cmp, precision);
        let sections = qemu::sections(&elf)?;
        let v = |k: &str| fw.printed.get(k);
        let per_tick = fw.printed.instructions_per_tick()?;
        let steps = v("steps")?.max(1) as f64;
        let per_frame = |k: &str| -> Result<f64> { Ok(v(k)? as f64 * per_tick / steps) };
        let (pol, comp, step) = (
            per_frame("policy_ticks")?,
            per_frame("compressor_ticks")?,
            per_frame("step_ticks")?,
        );
        let stack = v("stack_peak")?;
        let r = FirmwareResult {
            precision: precision.to_string(),
            elf: elf
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            sections,
            flash_bytes: sections.flash(),
            stack_peak_bytes: stack,
            stack_peak_setup_bytes: v("stack_peak_setup")?,
            stack_peak_loop_bytes: v("stack_peak_loop")?,
            ram_bytes: sections.data + sections.bss + stack,
            instructions_per_tick: per_tick,
            policy_macs: host.policy_macs as u64,
            compressor_macs: host.compressor_macs as u64,
            policy_instructions_per_frame: pol,
            compressor_instructions_per_frame: comp,
            policy_instructions_per_mac: pol / host.policy_macs.max(1) as f64,
            compressor_instructions_per_mac: comp / host.compressor_macs.max(1) as f64,
            step_instructions: step,
            frames_per_second_at_168_mhz: 168e6 / step,
            comparison: cmp,
            passes: ok,
        };
        print(&format!(
            "{precision} firmware: flash {} bytes (text {} + rodata {} + data {}), RAM {} bytes (data {} + bss {} + peak stack {}: {} building the agent, {} in the loop)\n  \
             per frame: policy {:.0} instructions ({:.2}/MAC over {} MACs), compressor {:.0} ({:.2}/MAC over {} MACs), whole step {:.0}\n  \
             bound on a 168 MHz Cortex-M4F at one instruction per cycle: {:.0} frames/s against a 20 Hz loop\n  \
             telemetry vs host ({} steps): {}, {} action mismatches, max relative bonus difference {:.2e}: {}\n",
            r.flash_bytes,
            sections.text,
            sections.rodata,
            sections.data,
            r.ram_bytes,
            sections.data,
            sections.bss,
            stack,
            r.stack_peak_setup_bytes,
            r.stack_peak_loop_bytes,
            pol,
            r.policy_instructions_per_mac,
            r.policy_macs,
            comp,
            r.compressor_instructions_per_mac,
            r.compressor_macs,
            step,
            r.frames_per_second_at_168_mhz,
            cmp.steps,
            if cmp.identical {
                "byte-identical"
            } else {
                "not byte-identical"
            },
            cmp.action_mismatches,
            cmp.max_rel_diff,
            if ok { "pass" } else { "FAIL" }
        ))?;
        if !ok {
            failed.push(precision.to_string());
        }
        results.push(r);
    }
    let json = serde_json::to_string_pretty(&results)? + "\n";
    let path = args.out.join("firmware.json");
    write_atomic(&path, json.as_bytes())?;
    print(&format!("results: {}\n", path.display()))?;
    let mut demo = Vec::new();
    for &p in &args.precision {
        let precision = Precision::from(p);
        let elf = args.elf(compressor_bench::elf_name(precision));
        let work = args.out.join(format!("demo-compressor-{precision}"));
        let r = compressor_bench::run(&args.qemu, &elf, &work, precision)?;
        let (lo, hi) = r
            .instructions_per_frame
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), &x| {
                (lo.min(x), hi.max(x))
            });
        print(&format!(
            "{precision} novelty-demo compressor (MNIST, {} MACs): {:.0}-{:.0} instructions per digit ({:.2}/MAC), flash {} bytes, peak stack {} bytes; bonuses of {} digits vs host: {}\n",
            r.macs,
            lo,
            hi,
            r.instructions_per_mac,
            r.sections.flash(),
            r.stack_peak_bytes,
            r.frames,
            if r.identical {
                "bit-identical"
            } else {
                "DIFFERENT"
            }
        ))?;
        if !r.identical {
            failed.push(format!("{precision} demo compressor"));
        }
        demo.push(r);
    }
    let json = serde_json::to_string_pretty(&demo)? + "\n";
    let path = args.out.join("demo-compressor.json");
    write_atomic(&path, json.as_bytes())?;
    print(&format!("results: {}\n", path.display()))?;
    if !failed.is_empty() {
        bail!(
            "the firmware's results differ from the host's: {}",
            failed.join(", ")
        );
    }
    Ok(())
}
