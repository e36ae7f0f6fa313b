//! `inhand teleop lwr ...`: the RGB-D marker arm-and-hand pipeline (`docs/teleop/lwr.md`): the
//! camera side (a synthetic recording, the tracker on a recording, the accuracy against the
//! reference).

pub mod vision;

use anyhow::Result;

/// `inhand teleop lwr ...`.
#[derive(clap::Subcommand)]
pub enum LwrCommand {
    /// Write a synthetic RGB-D recording (frames, intrinsics, the 60 Hz reference, labels).
    Synth(vision::SynthArgs),
    /// Run detection, tracking, 3-D lifting and the flexion bits over a recording (ours or
    /// yours, in the same layout).
    Track(vision::TrackArgs),
    /// The marker accuracy against the reference (the paper's Fig. 4), MOTA/MOTP and identity
    /// switches, mean +- SD over three seeded repetitions.
    Eval(vision::EvalArgs),
}

pub fn run(c: LwrCommand) -> Result<()> {
    match c {
        LwrCommand::Synth(a) => vision::synth(a),
        LwrCommand::Track(a) => vision::track(a),
        LwrCommand::Eval(a) => vision::eval(a),
    }
}
