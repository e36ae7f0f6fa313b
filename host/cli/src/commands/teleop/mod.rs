//! `inhand teleop PIPELINE ...`: the camera-to-robot teleoperation pipelines
//! (`docs/teleop/core.md`, `docs/teleop/uhand.md`). Every pipeline takes its synthetic subject
//! and gesture sequence through the same two flags, [`OperatorArgs`].

pub mod calibrate;
pub mod go1;
pub mod highspeed;
pub mod metrics;
pub mod run;
pub mod synth;
pub mod workspace;

use anyhow::{Context, Result};
use inhand_teleop::operator::{Profile, Script};

/// The pipelines.
#[derive(clap::Subcommand)]
pub enum Command {
    /// The webcam-to-uHand pipeline (MediaPipe landmarks -> servo angles -> serial -> Arduino
    /// Uno -> PCA9685 -> six servos).
    #[command(subcommand)]
    Uhand(UhandCommand),
    /// The quadruped-with-arm pipeline (depth keypoints -> palm joystick, virtual box and IK,
    /// GRU gestures -> state machine -> Go1, myCobot, LIMO).
    #[command(subcommand)]
    Go1(go1::Go1Command),
    /// The 1 kHz high-speed hand pipeline (1000 fps camera -> CNN + ROI tracking -> grasp
    /// type -> 10-DoF hand).
    #[command(subcommand)]
    Highspeed(highspeed::HighspeedCommand),
}

/// `inhand teleop uhand ...`.
#[derive(clap::Subcommand)]
pub enum UhandCommand {
    /// Run the pipeline on a synthetic operator, a recording or UDP, into the simulated hand
    /// (default) or a real serial port.
    Run(run::Args),
    /// The paper's Table 3 over the four subject profiles, ours beside the paper's.
    Metrics(metrics::Args),
    /// Write a landmark recording (JSONL) and its ground truth for a subject and a script.
    Synth(synth::Args),
    /// Per-user calibration (open hand, then fist) from a recording or a synthetic subject.
    Calibrate(calibrate::Args),
    /// The human and robot index fingertip workspaces (the paper's Fig. 12) and their reach.
    Workspace(workspace::Args),
}

/// `--operator PROFILE` and `--script FILE.toml|NAME`: the synthetic subject and its gesture
/// sequence, shared by every pipeline.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct OperatorArgs {
    /// Subject profile: a built-in name (adult_m, adult_f, young_a, young_b) or a TOML file
    /// (default adult_m).
    #[arg(long, value_name = "PROFILE")]
    pub operator: Option<String>,
    /// Gesture script: a built-in name (default, calibration, fig10a_extended,
    /// fig10b_partial_flexion, fig10c_index_flexion, fig10d_wrist_rotation, table3) or a `.toml`
    /// file.
    #[arg(long, value_name = "FILE.toml|NAME")]
    pub script: Option<String>,
}

/// The profile used when no `--operator` is given.
pub const DEFAULT_PROFILE: &str = "adult_m";
/// The script used when no `--script` is given (by every command but `calibrate`).
pub const DEFAULT_SCRIPT: &str = "default";

impl OperatorArgs {
    /// The profile and script, with the defaults (adult_m, the default script).
    pub fn load(&self) -> Result<(Profile, Script)> {
        self.load_with_script(DEFAULT_SCRIPT)
    }

    /// The profile and script, with `default_script` when no `--script` is given.
    pub fn load_with_script(&self, default_script: &str) -> Result<(Profile, Script)> {
        let profile_name = self.operator.as_deref().unwrap_or(DEFAULT_PROFILE);
        let profile =
            Profile::load(profile_name).with_context(|| format!("--operator {profile_name}"))?;
        let script_name = self.script.as_deref().unwrap_or(default_script);
        let script =
            Script::load(script_name).with_context(|| format!("--script {script_name}"))?;
        Ok((profile, script))
    }
}

pub fn run(c: Command) -> Result<()> {
    match c {
        Command::Uhand(u) => match u {
            UhandCommand::Run(a) => run::run(a),
            UhandCommand::Metrics(a) => metrics::run(a),
            UhandCommand::Synth(a) => synth::run(a),
            UhandCommand::Calibrate(a) => calibrate::run(a),
            UhandCommand::Workspace(a) => workspace::run(a),
        },
        Command::Go1(g) => go1::run(g),
        Command::Highspeed(h) => highspeed::run(h),
    }
}
