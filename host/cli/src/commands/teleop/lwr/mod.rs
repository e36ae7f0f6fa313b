//! `inhand teleop lwr ...`: the RGB-D marker pipeline of the arm-and-hand paper
//! (`docs/teleop/lwr.md`): the camera side (a synthetic recording, the tracker on a recording,
//! the accuracy against the reference), the robot PC's side (the KUKA LWR 4+ and the DLR/HIT
//! Hand II) and the whole chain end to end (`run`).

pub mod hand;
pub mod reach;
pub mod run;
pub mod trigger;
pub mod vision;

use anyhow::Result;

/// `inhand teleop lwr ...`.
#[derive(clap::Subcommand)]
pub enum LwrCommand {
    /// Fig. 3 and Table 1: the hand closed to a grasp of the database, without and with the
    /// cylinder; the executed joints against the targets, the joint torques.
    Hand(hand::Args),
    /// Fig. 5/6, the robot side: a scripted wrist reach through T2CMD, mapping, IK and the
    /// FRI-like loop into the simulated LWR; the end effector against the mapped wrist.
    Reach(reach::Args),
    /// The whole chain end to end: the operator performing a scenario, the camera side, the
    /// command logic, T2CMD, the robot PC, the LWR and the hand; marker error, grasp, tracking.
    Run(run::Args),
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
        LwrCommand::Hand(a) => hand::run(a),
        LwrCommand::Reach(a) => reach::run(a),
        LwrCommand::Run(a) => run::run(a),
        LwrCommand::Synth(a) => vision::synth(a),
        LwrCommand::Track(a) => vision::track(a),
        LwrCommand::Eval(a) => vision::eval(a),
    }
}

/// `--faults P` on the T2CMD link: loss, duplication, reordering (held up to 50 ms) and delay (up
/// to 30 ms) each with probability `p`, no corruption, drawn from `seed`.
fn t2_faults(seed: u64, p: f32) -> inhand_teleop::transport::fault::FaultSpec {
    inhand_teleop::transport::fault::FaultSpec {
        seed,
        loss: p,
        duplicate: p,
        reorder: p,
        reorder_hold_max_us: 50_000,
        delay: p,
        delay_max_us: 30_000,
        corrupt: 0.0,
    }
}
