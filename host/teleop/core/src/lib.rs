//! The teleoperation core shared by every camera-to-robot pipeline (`docs/teleop/core.md`):
//!
//! - [`operator`]: the synthetic operator, a kinematic human hand driven by scripts, with its
//!   ground truth (section 1);
//! - [`landmarks`]: MediaPipe's landmark frames, from a recording, from UDP or from the synthetic
//!   operator with MediaPipe's noise, dropout and flip models (section 2);
//! - [`kin`]: robots as DH data, forward and inverse kinematics, Jacobians, workspaces (section 3);
//! - [`filter`]: Kalman and One-Euro filters (section 4);
//! - [`metrics`]: error metrics, lag, latency statistics (section 7).

pub mod filter;
pub mod kin;
pub mod landmarks;
pub mod metrics;
pub mod operator;
