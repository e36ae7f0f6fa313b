//! The one error type of the simulator: configurations that do not fit the device, the network
//! or the model's bounds (design.md section 5), inputs of the wrong shape and units built with
//! values they cannot hold. A broken simulator invariant inside the cycle loop is not an error
//! but a panic that names the cycle and the address.

use thiserror::Error;

/// Why a configuration or an input was refused.
#[derive(Debug, Error)]
pub enum SimError {
    /// The convolution unit needs more DSP48E1 slices than the device has.
    #[error(
        "convolution unit needs {needed} DSP48E1 ({lanes} lanes x {taps} taps) but the device has {available}: over by {over}"
    )]
    DspOverBudget {
        needed: usize,
        available: usize,
        over: usize,
        lanes: usize,
        taps: usize,
    },
    /// The camera and working banks need more RAMB36 blocks than the device has.
    #[error(
        "BRAM banks need {needed} RAMB36 ({planes} planes of {plane_bytes} B, {per_plane} RAMB36 each) but the device has {available}: over by {over}"
    )]
    BramOverBudget {
        needed: usize,
        available: usize,
        over: usize,
        planes: usize,
        plane_bytes: usize,
        per_plane: usize,
    },
    /// A convolution has more input features than the unit has lanes; the program control
    /// does not split a layer over several passes.
    #[error(
        "{layer} has {cin} input features but the convolution unit has {lanes} lanes: over by {over}"
    )]
    CinAboveLanes {
        layer: &'static str,
        cin: usize,
        lanes: usize,
        over: usize,
    },
    /// A working bank has fewer planes than a layer has features, or more than the simulator
    /// models.
    #[error("working banks have {planes} planes but {detail}")]
    WorkingPlanes { planes: usize, detail: String },
    /// Any other configuration value out of its range; `field` is its TOML path.
    #[error("invalid hardware configuration: {field} = {value}: {reason}")]
    Invalid {
        field: &'static str,
        value: String,
        reason: String,
    },
    /// The TOML text does not parse into a configuration: where (line, column and the line's
    /// text, which names the field, cut to `quant::error::NAME_ECHO` bytes) and why (the
    /// parser's message cut to 120 bytes, without its own echo of the source).
    #[error(
        "cannot parse hardware configuration at line {line}, column {column} (`{text}`): {message}"
    )]
    Toml {
        line: usize,
        column: usize,
        text: String,
        message: String,
    },
    /// The image does not match the configured camera geometry.
    #[error("image is {got} but the configuration expects {expected}")]
    ImageShape {
        got: quant::Shape,
        expected: quant::Shape,
    },
    /// The camera bank index is beyond the configured number of camera banks.
    #[error("camera {camera} does not exist: the configuration has {banks} camera banks")]
    Camera { camera: usize, banks: usize },
    /// The link feed aborted the inference on a record: it failed the feed's integrity check,
    /// or the feed does not hold it.
    #[error(
        "inference aborted at cycle {cycle}: the link feed refused record {record} (failed its integrity check or not in the stream)"
    )]
    LinkAborted { record: usize, cycle: u64 },
    /// A unit was asked to hold or take something it cannot.
    #[error("{unit}: {detail}")]
    Unit { unit: &'static str, detail: String },
    /// The CPU cannot run the requested form of the inner operations.
    #[error("the {} kernel needs CPU features this CPU does not have", kernel.name())]
    KernelUnavailable { kernel: crate::kernel::Kernel },
}

/// Result with [`SimError`].
pub type Result<T> = std::result::Result<T, SimError>;
