//! The teleoperation core shared by every camera-to-robot pipeline (`docs/teleop/core.md`):
//!
//! - [`operator`]: the synthetic operator, a kinematic human hand driven by scripts, with its
//!   ground truth (section 1);
//! - [`landmarks`]: MediaPipe's landmark frames, from a recording, from UDP or from the synthetic
//!   operator with MediaPipe's noise, dropout and flip models (section 2);
//! - [`kin`]: robots as DH data, forward and inverse kinematics, Jacobians, workspaces (section 3);
//! - [`filter`]: Kalman and One-Euro filters (section 4);
//! - [`clock`] and [`transport`]: simulated and real time, message envelopes, watchdogs, UDP
//!   with fault injection, serial links (section 5);
//! - [`runtime`]: pipeline stages, live runs, MCAP recordings and bit-exact replay, latency
//!   breakdowns (section 6);
//! - [`metrics`]: error metrics, lag, latency statistics (section 7);
//! - [`tensors`]: named float32 tensors and their safetensors bytes, for the pipelines' networks
//!   (section 6).

pub mod clock;
pub mod filter;
pub mod kin;
pub mod landmarks;
pub mod metrics;
pub mod operator;
pub mod runtime;
pub mod tensors;
pub mod transport;
