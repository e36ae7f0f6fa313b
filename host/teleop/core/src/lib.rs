//! The teleoperation core shared by every camera-to-robot pipeline.

pub mod filter;
pub mod kin;
pub mod metrics;
