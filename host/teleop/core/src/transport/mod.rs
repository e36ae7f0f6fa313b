//! How messages move between the parts of a teleoperation pipeline: the message envelope
//! (sequence number, timestamp, CRC-32) and its newest-wins receiver, the stream watchdog,
//! UDP on loopback with a seeded fault injector, and the serial link to a robot's
//! microcontroller. See `docs/teleop/core.md`, section 5.

pub mod envelope;
pub mod fault;
pub mod serial;
pub mod udp;
pub mod watchdog;
