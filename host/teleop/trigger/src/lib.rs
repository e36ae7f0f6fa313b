//! The in-hand grasp trigger on top of the teleoperation pipelines (`docs/teleop/trigger.md`):
//! the fingertip cameras of Fast Reactive Grasping (Sec. III-A, IV-B), segmented on the in-hand
//! FPGA, ride on the robot hand of a teleoperation pipeline and fire the grasp while the
//! operator's own gesture path is still on its way.
//!
//! - [`mount`]: N fingertip cameras posed on the teleoperated hand; the in-hand system's
//!   [`inhand_scenario::system::World`] that renders the object from the hand's and the
//!   object's poses;
//! - [`arbiter`]: the arbitration between the operator's command and the trigger (armed only,
//!   release always wins, never on stale or flagged data, every decision logged with a reason);
//! - [`compare`]: the trigger's and the operator's grasp times from the event that makes the
//!   grasp possible, trial by trial, with medians and distributions;
//! - [`highspeed`]: the ruler catch on the teleoperated high-speed hand in one time loop;
//! - [`lwr`]: the LWR handover end to end, the arm-and-hand pipeline and the in-hand system in
//!   one time loop.
//!
//! May depend on the in-hand crates (`inhand-system`, `inhand-grasp`, `inhand-scenario`,
//! `inhand-render`), the teleoperation core and the pipeline crates; nothing depends on it but
//! the command line.

pub mod arbiter;
pub mod compare;
pub mod highspeed;
pub mod lwr;
pub mod mount;
