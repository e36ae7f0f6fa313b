//! Running the Verilated test bench (`hdl_ref/tb/tb_accelerator.sv`): writes its input files
//! (image, record stream, expected layers and cycles, one hex byte per line), runs it with the
//! link rate as plusargs and reads back what it documents it writes: every layer's output,
//! per-layer cycles, stall cycles and passes, the logit plane read through the result port,
//! and its one-line verdict.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use quant::record::RecordStream;
use quant::tensor::Tensor3;

use crate::error::{CosimError, Result};
use crate::model::{Model, Variant};

/// The link as the test bench's microcontroller plays it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LinkRate {
    /// FPGA cycles per handshake slot.
    pub byte_cycles: u32,
    /// Command slots before a record's 112 data bytes.
    pub header_slots: u32,
}

/// A deliberate corruption of the faulty build ([`Variant::Faulty`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// The round stage adds nothing: wrong values wherever `out_shift > 0`.
    Round,
    /// Every convolution pass is one cycle longer.
    Drain,
}

impl Fault {
    fn plusarg(self) -> &'static str {
        match self {
            Fault::Round => "+fault_round",
            Fault::Drain => "+fault_drain",
        }
    }
}

/// Timing of one layer as the test bench counted it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LayerTiming {
    pub cycles: u64,
    pub stall_cycles: u64,
    pub passes: u64,
}

/// What one test-bench run produced.
#[derive(Clone, Debug)]
pub struct BenchRun {
    /// Every layer's output bytes, planes after planes.
    pub outputs: Vec<Vec<u8>>,
    pub timing: Vec<LayerTiming>,
    /// Cycles of the whole inference.
    pub cycles: u64,
    /// The logit plane read back through the result port.
    pub result: Vec<u8>,
    /// The test bench's last line: `PASS: ...` or `FAIL: ...`.
    pub verdict: String,
    /// Wall time of the test-bench process.
    pub wall: Duration,
}

/// Inputs of one run.
#[derive(Clone, Copy, Debug)]
pub struct BenchInput<'a> {
    pub stream: &'a RecordStream,
    pub image: &'a Tensor3<u8>,
    /// The bytes every layer must produce, planes after planes.
    pub expected_outputs: &'a [Vec<u8>],
    /// Cycles and stall cycles every layer must take.
    pub expected_timing: &'a [LayerTiming],
    pub expected_cycles: u64,
    pub link: LinkRate,
}

fn hex_lines(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len() * 3);
    for b in bytes {
        writeln!(s, "{b:02x}").expect("writing to a String");
    }
    s
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| CosimError::io(path, e))
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| CosimError::io(path, e))
}

fn bad(path: &Path, detail: String) -> CosimError {
    CosimError::BenchOutput {
        path: path.into(),
        detail,
    }
}

/// Parse a file of hex bytes, one per line, that must hold `len` of them.
fn read_hex(path: &Path, len: usize) -> Result<Vec<u8>> {
    let text = read(path)?;
    let bytes = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            u8::from_str_radix(l.trim(), 16)
                .map_err(|_| bad(path, format!("line {}: {l:?} is not a hex byte", i + 1)))
        })
        .collect::<Result<Vec<u8>>>()?;
    if bytes.len() != len {
        return Err(bad(path, format!("{} bytes, expected {len}", bytes.len())));
    }
    Ok(bytes)
}

/// Parse `cycles.txt`: `<i> <cycles> <stall> <passes>` per layer, then `total <cycles>`.
fn read_cycles(path: &Path, layers: usize) -> Result<(Vec<LayerTiming>, u64)> {
    let text = read(path)?;
    let mut lines = text.lines();
    let mut timing = Vec::with_capacity(layers);
    for i in 0..layers {
        let line = lines
            .next()
            .ok_or_else(|| bad(path, format!("{i} layer lines, expected {layers}")))?;
        let f: Vec<u64> = line
            .split_whitespace()
            .map(str::parse)
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| {
                bad(
                    path,
                    format!("line {}: {line:?} is not four numbers", i + 1),
                )
            })?;
        if f.len() != 4 || f[0] != i as u64 {
            return Err(bad(
                path,
                format!(
                    "line {}: {line:?} is not '{i} <cycles> <stall> <passes>'",
                    i + 1
                ),
            ));
        }
        timing.push(LayerTiming {
            cycles: f[1],
            stall_cycles: f[2],
            passes: f[3],
        });
    }
    let last = lines.next().unwrap_or("");
    let total = last
        .strip_prefix("total ")
        .and_then(|t| t.trim().parse().ok())
        .ok_or_else(|| bad(path, format!("last line {last:?} is not 'total <cycles>'")))?;
    Ok((timing, total))
}

/// Run the test bench in `dir` (created; its previous files are overwritten).
pub fn run_bench(
    model: &Model,
    dir: &Path,
    input: &BenchInput<'_>,
    fault: Option<Fault>,
) -> Result<BenchRun> {
    if fault.is_some() && model.variant != Variant::Faulty {
        return Err(CosimError::Unsupported {
            field: "fault",
            value: format!("{fault:?}"),
            supported: "faults only in the faulty build".into(),
        });
    }
    let expect = dir.join("expect");
    let out = dir.join("out");
    if out.exists() {
        std::fs::remove_dir_all(&out).map_err(|e| CosimError::io(&out, e))?;
    }
    for d in [&expect, &out] {
        std::fs::create_dir_all(d).map_err(|e| CosimError::io(d, e))?;
    }
    let image_file = dir.join("image.hex");
    let weights_file = dir.join("weights.hex");
    write(&image_file, &hex_lines(input.image.data()))?;
    write(&weights_file, &hex_lines(&input.stream.to_bytes()))?;
    for (i, bytes) in input.expected_outputs.iter().enumerate() {
        write(&expect.join(format!("layer{i}.hex")), &hex_lines(bytes))?;
    }
    let mut cycles = String::new();
    for t in input.expected_timing {
        writeln!(cycles, "{} {}", t.cycles, t.stall_cycles).expect("writing to a String");
    }
    writeln!(cycles, "{}", input.expected_cycles).expect("writing to a String");
    write(&expect.join("cycles.txt"), &cycles)?;

    let arg = |name: &str, p: &PathBuf| format!("+{name}={}", p.display());
    let mut cmd = Command::new(&model.exe);
    cmd.arg(arg("image", &image_file))
        .arg(arg("weights", &weights_file))
        .arg(arg("expect", &expect))
        .arg(arg("out", &out))
        .arg(format!("+byte_cycles={}", input.link.byte_cycles))
        .arg(format!("+header_slots={}", input.link.header_slots));
    if let Some(f) = fault {
        cmd.arg(f.plusarg());
    }
    let t0 = Instant::now();
    let text = crate::run_command(&mut cmd)?;
    let wall = t0.elapsed();
    let verdict = text
        .lines()
        .rfind(|l| l.starts_with("PASS") || l.starts_with("FAIL"))
        .ok_or_else(|| {
            bad(
                &model.exe,
                format!("no PASS/FAIL line in its output:\n{text}"),
            )
        })?
        .to_string();
    // A check inside the design ends the run at once (no output files, only its FAIL line),
    // a time-out before the last layer (no file for the layers not reached).
    let layer_files: Vec<PathBuf> = (0..input.expected_outputs.len())
        .map(|i| out.join(format!("layer{i}.hex")))
        .collect();
    let cycles_file = out.join("cycles.txt");
    if !cycles_file.exists() || !layer_files.iter().all(|f| f.exists()) {
        return Err(CosimError::Verdict { line: verdict });
    }
    let (timing, cycles) = read_cycles(&cycles_file, layer_files.len())?;
    let outputs = layer_files
        .iter()
        .zip(input.expected_outputs)
        .map(|(f, e)| read_hex(f, e.len()))
        .collect::<Result<Vec<_>>>()?;
    let last = input.expected_outputs.last().map_or(0, Vec::len);
    let result = read_hex(&out.join("result.hex"), last)?;
    Ok(BenchRun {
        outputs,
        timing,
        cycles,
        result,
        verdict,
        wall,
    })
}
