//! The dynamic-gesture pipeline of the quadruped-with-arm paper ("Human-Robot Interaction Using
//! Dynamic Hand Gesture for Teleoperation of Quadruped Robots with a Robotic Arm"), described in
//! `docs/teleop/go1.md`: keypoints lifted to 3-D with a depth camera, the palm as a joystick for
//! the base, the palm centre in a virtual box for the arm, GRU gestures driving a state machine,
//! and the real wire formats of the Unitree Go1, the myCobot 280 and the AgileX LIMO, each with a
//! simulated robot on loopback.

pub mod arm;
pub mod depth;
pub mod fig10;
pub mod gesture;
pub mod go1;
pub mod joystick;
pub mod limo;
pub mod mission;
pub mod mycobot;
pub mod pipeline;
pub mod state;
pub mod trigger;
