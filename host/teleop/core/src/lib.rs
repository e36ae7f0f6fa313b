//! The teleoperation core shared by every camera-to-robot pipeline.

pub mod clock;
pub mod runtime;
pub mod transport;
