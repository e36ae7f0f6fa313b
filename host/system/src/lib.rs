//! The in-hand system's units (Fast Reactive Grasping sections III-A and III-C; design.md
//! sections 7 and 8), each a struct with private state that advances when it is ticked:
//!
//! - [`camera`]: the five synchronised OV2640 fingertip cameras at 10.4 Hz, with dropped and
//!   torn images injected;
//! - [`fpga`]: the FPGA's schedule, the five images of a period segmented one after another
//!   on the cycle-accurate accelerator of `sim`, and [`inference`], the result it hands on;
//! - [`mcu`]: the STM32H753's flash image, the weight loader that streams a class's records to
//!   the FPGA and checks each one, the cyclic firmware and the Cortex-M7 reference inference;
//! - [`ethercat`]: frames, the hand's process data, the bus with loss and corruption, the
//!   master and the slave, and the bus load of the reporting modes;
//! - [`plant`]: the hand's motors and the experiments' plants (falling ruler, person, arm).
//!
//! May depend on `quant`, `sim` and `inhand-rng` (the fault-injection streams), never on the
//! renderer, the controllers, the scenarios or the CLI. The arrows inside run one way:
//! `fpga` -> `mcu` -> `ethercat`, all -> `inference`.

pub mod camera;
pub mod ethercat;
pub mod fpga;
pub mod inference;
pub mod mcu;
pub mod plant;
