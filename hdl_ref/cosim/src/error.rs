//! The one error type of the co-simulation harness: missing or wrong tools, failed builds and
//! runs, unreadable test-bench output, configurations the RTL does not implement, and the
//! disagreements the co-simulation exists to find.

use std::path::PathBuf;

use thiserror::Error;

/// Why a co-simulation or a synthesis run failed.
#[derive(Debug, Error)]
pub enum CosimError {
    /// A file or directory could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A tool is missing after the install attempt, or is not the pinned version.
    #[error("{tool}: found {found:?}, need {expected} ({hint})")]
    ToolVersion {
        tool: &'static str,
        found: Option<String>,
        expected: &'static str,
        hint: String,
    },
    /// Installing the tools with apt-get failed.
    #[error("`{command}` failed ({status}): {output}")]
    Install {
        command: String,
        status: String,
        output: String,
    },
    /// A build or synthesis command exited with an error.
    #[error("`{command}` failed ({status}); last output:\n{output}")]
    Command {
        command: String,
        status: String,
        output: String,
    },
    /// The test bench's output is not what it documents.
    #[error("{path}: {detail}")]
    BenchOutput { path: PathBuf, detail: String },
    /// The configuration asks for something the RTL does not implement.
    #[error("the RTL implements {field} = {supported}, the configuration has {value}")]
    Unsupported {
        field: &'static str,
        value: String,
        supported: String,
    },
    /// The simulator refused the configuration or the input.
    #[error(transparent)]
    Sim(#[from] sim::SimError),
    #[error(transparent)]
    Quant(#[from] quant::QuantError),
    /// Two models disagree on a layer's output.
    #[error(
        "layer {layer} ({name}): {a} and {b} differ at plane {c}, pixel ({y}, {x}): {va} vs {vb}"
    )]
    Output {
        layer: usize,
        name: &'static str,
        a: &'static str,
        b: &'static str,
        c: usize,
        y: usize,
        x: usize,
        va: i32,
        vb: i32,
    },
    /// The RTL and the simulator disagree on a layer's timing.
    #[error("layer {layer} ({name}): {what}: rtl {rtl}, sim {sim}")]
    Timing {
        layer: usize,
        name: &'static str,
        what: &'static str,
        rtl: u64,
        sim: u64,
    },
    /// The test bench's own verdict is not PASS.
    #[error("test bench verdict: {line}")]
    Verdict { line: String },
    /// The synthesized design does not fit the device or misses the expected resource count.
    #[error("synthesis: {detail}")]
    Resources { detail: String },
}

impl CosimError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        CosimError::Io {
            path: path.into(),
            source,
        }
    }
}

/// Result with [`CosimError`].
pub type Result<T> = std::result::Result<T, CosimError>;
