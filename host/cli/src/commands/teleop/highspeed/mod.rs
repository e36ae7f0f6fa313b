//! `inhand teleop highspeed ...`: the 1 kHz pipeline of the high-speed hand paper
//! (`docs/teleop/highspeed.md`): the 1000 fps camera's frames and the CNN's dataset, the CNN's
//! training, the tracking experiment of Table 2, the grasp-type tree, the hand's step responses
//! and the end-to-end timeline.

pub mod latency;
pub mod run;
pub mod step;
pub mod synth;
pub mod track;
pub mod train;
pub mod tree;

use anyhow::Result;
use inhand_teleop_highspeed::track::Mode;

/// `inhand teleop highspeed ...`.
#[derive(clap::Subcommand)]
pub enum HighspeedCommand {
    /// Render a sequence's frames (PGM) with their ground truth (gt.csv), and the CNN's
    /// training dataset.
    Synth(synth::Args),
    /// Train the fingertip CNN on the dataset (needs the `train` feature).
    Train(train::Args),
    /// Table 2: the fused points against the hold-last-CNN baseline, the CNN on every frame
    /// and the ground truth.
    Track(track::Args),
    /// The grasp-type tree: leave-one-out accuracy against depth 1-10 on the synthetic
    /// paper-sized feature set, the chosen depth, the tree.
    Tree(tree::Args),
    /// Step responses of the simulated hand's joints through the 1 kHz PD controller (the
    /// paper's Table 3 and Fig. 14).
    Step(step::Args),
    /// The whole chain end to end in one time loop: camera, CNN thread, tracking, tree,
    /// debounce, UDP, controller, hand; the grasp decisions and the latency budget
    /// (`--live`: paced at real 1 kHz).
    Run(run::Args),
    /// The end-to-end timeline of a grasp: exposure, result, UDP, controller, joints in band
    /// (the paper's 40 ms and Fig. 15), without and with the debounce.
    Latency(latency::Args),
}

pub fn run(c: HighspeedCommand) -> Result<()> {
    match c {
        HighspeedCommand::Synth(a) => synth::run(a),
        HighspeedCommand::Train(a) => train::run(a),
        HighspeedCommand::Track(a) => track::run(a),
        HighspeedCommand::Tree(a) => tree::run(a),
        HighspeedCommand::Step(a) => step::run(a),
        HighspeedCommand::Latency(a) => latency::run(a),
        HighspeedCommand::Run(a) => run::run(a),
    }
}

/// `--mode`: the tracking mode of Algorithm 1 (`low-latency`) or Algorithm A1 with its default
/// timeout (`high-accuracy`).
pub(crate) fn parse_mode(s: &str) -> Result<Mode, String> {
    match s {
        "low-latency" => Ok(Mode::LowLatency),
        "high-accuracy" => Ok(Mode::high_accuracy()),
        _ => Err(format!("unknown mode {s:?} (low-latency, high-accuracy)")),
    }
}
