//! `inhand teleop highspeed ...`: the 1 kHz high-speed hand pipeline of the high-speed hand
//! paper (`docs/teleop/highspeed.md`).

pub mod latency;
pub mod step;
pub mod tree;

use anyhow::Result;

/// `inhand teleop highspeed ...`.
#[derive(clap::Subcommand)]
pub enum HighspeedCommand {
    /// The grasp-type tree: leave-one-out accuracy against depth 1-10 on the synthetic
    /// paper-sized feature set, the chosen depth, the tree.
    Tree(tree::Args),
    /// Step responses of the simulated hand's joints through the 1 kHz PD controller (the
    /// paper's Table 3 and Fig. 14).
    Step(step::Args),
    /// The end-to-end timeline of a grasp: exposure, result, UDP, controller, joints in band
    /// (the paper's 40 ms and Fig. 15), without and with the debounce.
    Latency(latency::Args),
}

pub fn run(c: HighspeedCommand) -> Result<()> {
    match c {
        HighspeedCommand::Tree(a) => tree::run(a),
        HighspeedCommand::Step(a) => step::run(a),
        HighspeedCommand::Latency(a) => latency::run(a),
    }
}
