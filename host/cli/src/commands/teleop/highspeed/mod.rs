//! `inhand teleop highspeed ...`: the 1 kHz pipeline of the high-speed hand paper
//! (`docs/teleop/highspeed.md`): the 1000 fps camera's frames and the CNN's dataset, the CNN's
//! training, and the tracking experiment of Table 2.

pub mod synth;
pub mod track;
pub mod train;

use anyhow::Result;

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
}

pub fn run(c: HighspeedCommand) -> Result<()> {
    match c {
        HighspeedCommand::Synth(a) => synth::run(a),
        HighspeedCommand::Train(a) => train::run(a),
        HighspeedCommand::Track(a) => track::run(a),
    }
}
