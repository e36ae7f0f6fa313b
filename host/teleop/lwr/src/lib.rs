//! The RGB-D marker pipeline of the arm-and-hand paper ("A RGB-D Camera-Based Approach for Robot
//! Arm-Hand Teleoperated Control"), described in `docs/teleop/lwr.md`: eleven blue markers on the
//! operator's hand seen by an RGB-D camera, tracked by a Rao-Blackwellized particle filter, lifted
//! to 3-D; the fingers' flexion codes select a workspace quadrant and a grasp, the wrist drives a
//! KUKA LWR 4+ through geometric IK behind an FRI-like loop, and a DLR/HIT Hand II closes the
//! grasp from a grasp database.

pub mod camera;
pub mod code;
pub mod command;
pub mod detect;
pub mod eval;
pub mod features;
pub mod fri;
pub mod hand;
pub mod ik;
pub mod lift;
pub mod mapping;
pub mod pipeline;
pub mod recording;
pub mod robot_pc;
pub mod scene;
pub mod t2cmd;
pub mod track;
