//! The webcam-to-uHand pipeline of the MediaPipe-to-uHand paper (MDPI *Technologies* 2025,
//! 13(5), 169): hand landmarks -> distances and three-point angles -> per-user calibration ->
//! flexion in [0, 1] -> servo angles -> pulse widths (`docs/teleop/uhand.md`).

pub mod calibration;
pub mod command;
pub mod features;
pub mod mapping;
pub mod select;
