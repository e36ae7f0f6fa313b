//! Putting a run together (`docs/teleop/uhand.md` section 7.1): the per-user calibration from
//! the `calibration` script seen through the same noisy landmark source (the MediaPipe-to-uHand
//! paper, Sec. 3.2.3, names d_min and d_max per finger but not how they are taken), the PC side
//! with the chosen filter, and the simulated hand whose firmware limits match the channels.

use inhand_teleop::filter::{FilterConfig, FilterKind};
use inhand_teleop::landmarks::{NoiseModel, SyntheticSource};
use inhand_teleop::operator::{OperatorError, Profile, Script, Side};
use thiserror::Error;

use crate::CHANNELS;
use crate::calibration::{Calibration, CalibrationError};
use crate::command::CommandConfig;
use crate::features::{Features, to_pixels};
use crate::firmware::{Bus, ChannelLimits, FirmwareConfig, FirmwareError, FirmwareSettings};
use crate::hand_sim::HandSimConfig;
use crate::mapping::{Channels, MapMode, Pwm};
use crate::pca9685::{Pca9685Config, Pca9685Error};
use crate::pipeline::{HostConfig, from_label};
use crate::select::Handedness;
use crate::servo::{ServoConfig, ServoError, ServoSettings};

/// Errors of putting a run together.
#[derive(Debug, Error)]
pub enum SetupError {
    #[error(transparent)]
    Operator(#[from] OperatorError),
    #[error("calibration: {0}")]
    Calibration(#[from] CalibrationError),
    #[error(transparent)]
    Firmware(#[from] FirmwareError),
    #[error(transparent)]
    Pca(#[from] Pca9685Error),
    #[error(transparent)]
    Servo(#[from] ServoError),
    #[error("the calibration script `{script}` needs an open-hand step and then a fist step")]
    Script { script: String },
}

/// Margins inside the calibration phases, seconds: the first frames of the open phase and the
/// end of the move into the fist (with the fingers' onset offsets) are left out.
pub const CALIBRATION_MARGIN_S: f64 = 0.3;

/// The open-hand and fist windows of a calibration script (step 0 open, step 1 the fist),
/// seconds of script time.
pub fn calibration_windows(script: &Script) -> Result<[[f64; 2]; 2], SetupError> {
    let bad = || SetupError::Script {
        script: script.name().into(),
    };
    let [open, fist] = script.steps() else {
        return Err(bad());
    };
    let open_hold = open.hold_s().ok_or_else(bad)?;
    let fist_move = fist.move_s().ok_or_else(bad)?;
    let fist_hold = fist.hold_s().ok_or_else(bad)?;
    let m = CALIBRATION_MARGIN_S;
    let fist_start = open_hold + fist_move;
    Ok([
        [m, open_hold - m / 3.0],
        [fist_start + m, fist_start + fist_hold],
    ])
}

/// The per-user calibration: the operator runs `script` (normally the built-in `calibration`)
/// in front of the noisy source; the frames of each phase give their medians.
pub fn calibrate(
    profile: &Profile,
    script: &Script,
    noise: NoiseModel,
    seed: u64,
) -> Result<Calibration, SetupError> {
    let windows = calibration_windows(script)?;
    let op = inhand_teleop::operator::Operator::new(profile.clone(), script, seed);
    let (w, h) = (f64::from(op.camera().width()), f64::from(op.camera().height()));
    let mut src = SyntheticSource::new(op, noise, inhand_rng::mix(seed, 0xca1), None);
    let (mut open, mut fist) = (Vec::new(), Vec::new());
    while let Some(f) = src.next_frame() {
        let t = f.frame.t_ms() / 1000.0;
        let Some(hand) = f
            .frame
            .hands()
            .iter()
            .find(|h| from_label(h.handedness()) == handedness(profile))
        else {
            continue;
        };
        let Ok(features) = Features::measure(&to_pixels(hand.landmarks(), w, h)) else {
            continue;
        };
        if (windows[0][0]..windows[0][1]).contains(&t) {
            open.push(features);
        } else if (windows[1][0]..windows[1][1]).contains(&t) {
            fist.push(features);
        }
    }
    Ok(Calibration::from_frames(&open, &fist)?)
}

/// The label MediaPipe gives the profile's hand.
pub fn handedness(profile: &Profile) -> Handedness {
    match profile.side() {
        Side::Right => Handedness::Right,
        Side::Left => Handedness::Left,
    }
}

/// The PC side with the paper's channels and pulse map and `filter`.
pub fn host_config(calibration: Calibration, filter: FilterKind, hand: Handedness) -> HostConfig {
    HostConfig {
        calibration,
        channels: Channels::paper(),
        map: MapMode::Distance,
        filter: FilterConfig {
            kind: filter,
            ..FilterConfig::default()
        },
        command: CommandConfig::default(),
        pwm: Pwm::standard(),
        width: 640.0,
        height: 480.0,
        handedness: hand,
    }
}

/// The simulated hand for `channels`: the firmware's limits are the channels' ranges (so the
/// firmware does not clip what the PC means), a board oscillator drawn from `seed` with the
/// firmware calibrated to it (docs section 4), servos at rest at 90 degrees.
pub fn hand_config(channels: &Channels, seed: u64) -> Result<HandSimConfig, SetupError> {
    let pca = Pca9685Config::board(0x40, seed)?;
    let limits: [ChannelLimits; CHANNELS] = std::array::from_fn(|k| {
        let c = channels.get(k);
        ChannelLimits {
            min_deg: c.min_deg.round().clamp(0.0, 180.0) as u8,
            max_deg: c.max_deg.round().clamp(0.0, 180.0) as u8,
        }
    });
    Ok(HandSimConfig {
        firmware: FirmwareConfig::new(FirmwareSettings {
            limits,
            osc_hz: pca.osc_hz().round() as u32,
            ..FirmwareSettings::default()
        })?,
        bus: Bus::default(),
        pca,
        servo: ServoConfig::new(ServoSettings::default())?,
        initial_deg: [90.0; CHANNELS],
    })
}
