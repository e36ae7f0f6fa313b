//! `inhand teleop go1 ...`: the dynamic-gesture pipeline of the quadruped-with-arm paper
//! (`docs/teleop/go1.md`): the whole pipeline into a simulated or real Go1, the pick-and-place
//! mission, the per-frame compute, the Fig. 9 sweeps of the palm joystick, the Fig. 10 closed
//! loop on the simulated LIMO, and the gesture dataset, training and evaluation.

pub mod gestures;
pub mod latency;
pub mod limo;
pub mod mission;
pub mod run;
pub mod sweep;

use anyhow::Result;

/// `inhand teleop go1 ...`.
#[derive(clap::Subcommand)]
pub enum Go1Command {
    /// Run the whole pipeline (operator -> depth -> GRU -> state machine -> Go1 and arm) into a
    /// simulated Go1 on loopback (default) or a real one (`--go1 HOST:PORT`).
    Run(Box<run::Args>),
    /// The pick-and-place mission (the paper's Table 4) over seeded trials.
    Mission(mission::Args),
    /// Per-frame compute of the PC side (keypoints in, HighCmd bytes out), the GRU's share.
    Latency(latency::Args),
    /// Fig. 9a: the palm's azimuth swept through 0-360 deg; the joystick's heading against the
    /// hand's true heading (RMS error, 10-degree bins reached).
    SweepHeading(sweep::HeadingArgs),
    /// Fig. 9b: the palm's tilt swept up from flat; the speed against the tilt (monotone).
    SweepTilt(sweep::TiltArgs),
    /// Fig. 10: the palm drives the simulated LIMO over its serial frames; the odometry's
    /// displacement per quadrant against the command, and the clockwise rotation.
    Limo(limo::Args),
    /// The gesture classifier: synthesise HG5, train a network, evaluate weights.
    #[command(subcommand)]
    Gestures(gestures::GesturesCommand),
}

pub fn run(c: Go1Command) -> Result<()> {
    match c {
        Go1Command::Run(a) => run::run(*a),
        Go1Command::Mission(a) => mission::run(a),
        Go1Command::Latency(a) => latency::run(a),
        Go1Command::SweepHeading(a) => sweep::run_heading(a),
        Go1Command::SweepTilt(a) => sweep::run_tilt(a),
        Go1Command::Limo(a) => limo::run(a),
        Go1Command::Gestures(g) => gestures::run(g),
    }
}

/// One target against its measurement.
#[derive(Debug, serde::Serialize)]
pub struct Check {
    pub name: &'static str,
    pub target: String,
    pub value: String,
    pub pass: bool,
}

/// Prints the checks, one line each.
pub fn print_checks(checks: &[Check]) -> Result<()> {
    for c in checks {
        outln!(
            "  {:4} {}: {} (target {})",
            if c.pass { "ok" } else { "MISS" },
            c.name,
            c.value,
            c.target
        );
    }
    Ok(())
}
