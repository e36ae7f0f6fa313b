//! `inhand`: the command line of the in-hand vision toolchain.
//!
//! Every subcommand has `--help`; most have `--json` for scripts. Errors name the file, field
//! or value that is wrong and no command leaves a half-written output file behind.

#[macro_use]
mod output;

mod commands;
mod defaults;
mod progress;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// In-hand FPGA vision: quantize, run and check the finger-camera segmentation CNN.
#[derive(Parser)]
#[command(name = "inhand", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Quantize trained float weights to an 8-bit package (dynamic fixed point).
    Quantize(commands::quantize::Args),
    /// Run the float reference (float weights) or the golden fixed-point model (a package).
    Infer(commands::infer::Args),
    /// Check on every image that the fixed-point pipeline is bit-exact.
    Validate(commands::validate::Args),
    /// Run one inference cycle by cycle on the modelled accelerator (default: built-in example).
    Simulate(commands::simulate::Args),
    /// The per-layer latency, GOPS and energy table from the event-level model.
    Estimate(commands::estimate::Args),
    /// Sweep the event-level model over a grid of hardware fields: CSV, Pareto fronts, plot.
    Explore(commands::explore::Args),
    /// Render a synthetic finger-camera dataset (images + exact masks).
    Dataset(commands::dataset::Args),
    /// Pixel accuracy, IoU and Dice of float weights or a package on a labelled folder.
    Evaluate(commands::evaluate::Args),
    /// Train the float network on a dataset folder (needs the `train` feature).
    Train(commands::train::Args),
    /// Build and report the shipped trained weights (ruler, drill, pencil).
    #[command(subcommand)]
    Weights(commands::weights::Command),
    /// Inspect packages.
    #[command(subcommand)]
    Package(commands::package::Command),
    /// Build (`--package PKG... --out FLASH.bin`) or check (`show FILE`) the MCU's flash image.
    Flash(commands::flash::Args),
    /// Run the paper's experiments on the modelled hand: catch, handover, pencil.
    Scenario(commands::scenario::Args),
    /// The teleoperation robots: list them, forward and inverse kinematics (metres, radians).
    #[command(subcommand)]
    Robot(commands::robot::Command),
    /// Everything at once: the accelerator, the in-hand experiments and the teleoperation
    /// pipelines, with one summary table and an index.html of every plot and recording.
    Demo(commands::demo::Args),
    /// The camera-to-robot teleoperation pipelines (`teleop uhand ...`).
    #[command(subcommand)]
    Teleop(commands::teleop::Command),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Quantize(a) => commands::quantize::run(a),
        Command::Infer(a) => commands::infer::run(a),
        Command::Validate(a) => commands::validate::run(a),
        Command::Simulate(a) => commands::simulate::run(a),
        Command::Estimate(a) => commands::estimate::run(a),
        Command::Explore(a) => commands::explore::run(a),
        Command::Dataset(a) => commands::dataset::run(a),
        Command::Evaluate(a) => commands::evaluate::run(a),
        Command::Train(a) => commands::train::run(a),
        Command::Package(c) => commands::package::run(c),
        Command::Flash(a) => commands::flash::run(a),
        Command::Scenario(a) => commands::scenario::run(a),
        Command::Robot(c) => commands::robot::run(c),
        Command::Teleop(c) => commands::teleop::run(c),
        Command::Demo(a) => commands::demo::run(a),
        Command::Weights(c) => commands::weights::run(c),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of stdout is gone (`inhand estimate | head -1`): end quietly with the
        // status a shell reports for a process ended by SIGPIPE (128 + 13), as `yes | head`
        // does, so that `set -o pipefail` scripts see the same as with other tools.
        Err(e) if e.chain().any(|c| c.is::<output::Closed>()) => ExitCode::from(141),
        Err(e) => {
            eprintln!("error: {}", output::message(&e));
            ExitCode::FAILURE
        }
    }
}
