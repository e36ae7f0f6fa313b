//! `inhand teleop lwr ...`: the RGB-D marker pipeline of the arm-and-hand paper
//! (`docs/teleop/lwr.md`): the KUKA LWR 4+ and the DLR/HIT Hand II on the robot PC's side.

pub mod hand;
pub mod reach;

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
}

pub fn run(c: LwrCommand) -> Result<()> {
    match c {
        LwrCommand::Hand(a) => hand::run(a),
        LwrCommand::Reach(a) => reach::run(a),
    }
}
