//! `inhand teleop ...`: the teleoperation pipelines (`docs/teleop/uhand.md`).

pub mod metrics;
pub mod run;

use anyhow::Result;

#[derive(clap::Subcommand)]
pub enum Command {
    /// The webcam-to-uHand pipeline (MediaPipe landmarks -> Arduino Uno -> PCA9685 -> servos).
    #[command(subcommand)]
    Uhand(Uhand),
}

#[derive(clap::Subcommand)]
pub enum Uhand {
    /// Run the pipeline on a synthetic operator, a recording or UDP, into the simulated hand
    /// (default) or a real serial port.
    Run(run::Args),
    /// The paper's Table 3 over the four subject profiles, ours beside the paper's.
    Metrics(metrics::Args),
}

pub fn run(c: Command) -> Result<()> {
    match c {
        Command::Uhand(Uhand::Run(a)) => run::run(a),
        Command::Uhand(Uhand::Metrics(a)) => metrics::run(a),
    }
}
