//! The teleoperation core shared by every camera-to-robot pipeline.

pub mod landmarks;
pub mod operator;
