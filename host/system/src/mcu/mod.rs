//! The hand's microcontroller firmware (STM32H753, Fast Reactive Grasping section III-A and III-C): the flash
//! image with one weight stream per object class ([`flash`]), the loader that streams the
//! selected class to the FPGA for every inference and checks each record ([`loader`]), the
//! cyclic firmware that reports results over the bus ([`firmware`]), and the reference
//! inference the paper timed on the Cortex-M7 ([`reference`]).

pub mod firmware;
pub mod flash;
pub mod loader;
pub mod reference;

pub use flash::FlashImage;
pub use loader::{Loader, LoaderConfig, LoaderStats};
