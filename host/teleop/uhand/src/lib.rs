//! The webcam-to-uHand pipeline of the MediaPipe-to-uHand paper (MDPI *Technologies* 2025,
//! 13(5), 169): hand landmarks -> distances and three-point angles -> per-user calibration ->
//! flexion in [0, 1] -> servo angles -> pulse widths -> the serial protocol -> the Arduino Uno
//! firmware (real C, built for the ATmega328P by its `Makefile` and for the host by `build.rs`)
//! -> the simulated PCA9685 and servos that the firmware's I2C writes drive.
//! `docs/teleop/uhand.md` describes each part.

pub mod calibration;
pub mod command;
pub mod features;
mod ffi;
pub mod firmware;
pub mod hand_sim;
pub mod handshake;
pub mod mapping;
pub mod pca9685;
pub mod pipeline;
pub mod protocol;
pub mod report;
pub mod rig;
pub mod select;
pub mod servo;
pub mod setup;
pub mod trigger;
pub mod truth;

/// Servo channels: thumb, index, middle, ring, little, wrist (PCA9685 outputs 0..=5).
pub const CHANNELS: usize = 6;

/// The channel names, in channel order.
pub const CHANNEL_NAMES: [&str; CHANNELS] = ["thumb", "index", "middle", "ring", "little", "wrist"];
