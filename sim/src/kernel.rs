//! The form the simulator's inner operations are computed in: the window sums of the
//! convolution unit ([`crate::conv`]), the byte-masked merges of the block-RAM banks
//! ([`crate::bram`]) and the build of the cycle loop ([`crate::Accelerator`]). Every form gives
//! the same values and the same cycles; only the host instructions differ. The plain form is
//! the reference the vector forms are tested against, on every CPU.

use crate::error::{Result, SimError};

/// A form of the inner operations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// Scalar Rust on any CPU: the reference.
    Plain,
    /// 128-bit SSE2 window sums and merges (the x86-64 baseline).
    Sse2,
    /// 256-bit AVX2 window sums, SSE2 merges and the cycle loop compiled for AVX2 and POPCNT.
    Avx2,
}

impl Kernel {
    /// Every form, plain first.
    pub const ALL: [Kernel; 3] = [Kernel::Plain, Kernel::Sse2, Kernel::Avx2];

    /// Whether this CPU can run the form.
    pub fn available(self) -> bool {
        match self {
            Kernel::Plain => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Sse2 => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("popcnt")
            }
            #[cfg(not(target_arch = "x86_64"))]
            Kernel::Sse2 | Kernel::Avx2 => false,
        }
    }

    /// The fastest form this CPU can run.
    pub fn detect() -> Kernel {
        if Kernel::Avx2.available() {
            Kernel::Avx2
        } else if Kernel::Sse2.available() {
            Kernel::Sse2
        } else {
            Kernel::Plain
        }
    }

    /// `self`, or an error when this CPU cannot run it.
    pub fn check(self) -> Result<Kernel> {
        if self.available() {
            Ok(self)
        } else {
            Err(SimError::KernelUnavailable { kernel: self })
        }
    }

    /// The form's name, as errors print it.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Plain => "plain",
            Kernel::Sse2 => "SSE2",
            Kernel::Avx2 => "AVX2",
        }
    }
}
