//! `ship-agent`: build the shipped agent's folder (`firmware-sim/agent/`)
//! from a trained Treasure Hunt run. A separate binary because the main one
//! embeds that folder and cannot be built without it.

use std::path::PathBuf;

use clap::Parser;

/// Copy a trained run's f32 policy and compressor blobs, quantise both to
/// int8 (calibrated on frames the f32 agent sees), record what each agent
/// does in the main-job and firmware scenarios, and write the blobs and
/// agent.json atomically (the manifest last).
#[derive(Parser)]
#[command(version)]
struct Cli {
    /// Run folder of `cb-train treasure-hunt` holding policy.cbnb and
    /// compressor.cbnb (a CB run).
    #[arg(long)]
    run: PathBuf,
    /// Folder to write (the shipped agent lives in firmware-sim/agent).
    #[arg(long, default_value = "firmware-sim/agent")]
    out: PathBuf,
    /// Steps of the f32 agent whose frames calibrate the int8 ranges.
    #[arg(long, default_value_t = 2000)]
    calibration_steps: u32,
    /// The command that trained the run, recorded in agent.json.
    #[arg(long)]
    train_command: String,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    match firmware_sim::ship::ship(
        &cli.run,
        &cli.out,
        &cli.train_command,
        cli.calibration_steps,
    ) {
        Ok(m) => {
            let line = format!(
                "wrote {}: main job f32 {} items, int8 {} items; firmware scenario f32 {} items, int8 {} items\n",
                cli.out.display(),
                m.main_f32.items,
                m.main_int8.items,
                m.firmware_f32.items,
                m.firmware_int8.items
            );
            // a closed stdout loses nothing: the folder is already written
            let _ = std::io::Write::write_all(&mut std::io::stdout(), line.as_bytes());
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
