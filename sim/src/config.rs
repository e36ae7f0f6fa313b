//! Hardware configuration (design.md sections 5-7): everything the model does not take from the
//! network program. It is plain data, loadable from TOML with every field
//! optional (missing fields keep the defaults of the paper's XC7A75T design, Fast Reactive Grasping section
//! III-C). [`HwConfig::validate`] checks it against the device and the network and yields the
//! derived [`Timing`] and [`Geometry`] the units are built from, in a [`Validated`] that
//! cannot be changed afterwards. Every field has a stated bound ([`limits`]); the error of a
//! refused field names it and its bound.
//!
//! Config (this module), state (the units' registers) and statistics ([`crate::stats`]) are
//! kept apart: a configuration is never mutated by a run.

use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError};
use crate::program::Program;

/// Most planes a bank may hold (the width of the simulator's read-data bus arrays).
pub const MAX_PLANES: usize = 16;
/// Input channels carried by one 112-byte weight record (design.md section 4).
pub const RECORD_CHANNELS: usize = quant::network::LANES;
/// Most pipeline cycles between the window register and the write (size of the in-flight ring).
pub const MAX_PIPELINE: u32 = 63;

/// The whole hardware configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HwConfig {
    /// FPGA clock in MHz (the paper's design closes timing at 50 MHz); 1 to 500
    /// ([`limits::MIN_CLOCK_MHZ`], [`limits::MAX_CLOCK_MHZ`]): it sets the cycles of a link slot.
    pub clock_mhz: f64,
    /// Input lanes of the convolution unit; each lane has one read bus and `taps` DSP48E1. At
    /// most 16 ([`limits::MAX_LANES`]).
    pub lanes: usize,
    /// Kernel taps per lane; the network is 3x3, so this must be 9.
    pub taps: usize,
    pub image: ImageSize,
    pub link: LinkTiming,
    pub pipeline: PipelineStages,
    pub bram: BramGeometry,
    pub device: Device,
    pub energy: EnergyCoefficients,
    pub mcu: McuModel,
}

impl Default for HwConfig {
    fn default() -> Self {
        Self {
            clock_mhz: 50.0,
            lanes: 12,
            taps: 9,
            image: ImageSize::default(),
            link: LinkTiming::default(),
            pipeline: PipelineStages::default(),
            bram: BramGeometry::default(),
            device: Device::default(),
            energy: EnergyCoefficients::default(),
            mcu: McuModel::default(),
        }
    }
}

/// Camera image geometry: the network's spatial sizes follow from it (pool halves, upsample
/// doubles), so both sides must be multiples of 4, and at least 8: the smallest map is then
/// 2x2 and a layer's last write never hits the address the next layer reads first. Each side
/// is at most 512 ([`limits::MAX_IMAGE_SIDE`]): the image sets every pass's cycles and the
/// banks' memory.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImageSize {
    /// Pixels per row, 8..=512, a multiple of 4.
    pub width: usize,
    /// Rows, 8..=512, a multiple of 4.
    pub height: usize,
}

impl Default for ImageSize {
    fn default() -> Self {
        Self {
            width: quant::network::IMAGE_WIDTH,
            height: quant::network::IMAGE_HEIGHT,
        }
    }
}

/// Timing of the microcontroller's parallel link, in time rather than FPGA cycles (the MCU's
/// pace does not change with the FPGA clock).
///
/// Each byte of a record is one handshake slot of `byte_period_ns`: the MCU drives the byte and
/// raises its strobe, the FPGA samples it through its synchroniser and acknowledges. Before the
/// 112 data bytes the FPGA's request is answered by `header_bytes` command slots (the record
/// select), so a record takes `(header_bytes + 112) * ceil(byte_period_ns * f_clk)` cycles.
/// Default: 740 ns, i.e. 37 cycles at 50 MHz, and one header slot: 113 x 37 = 4,181 cycles =
/// 83.6 us per record, the IO time of design.md section 5 (fitted to Table I's conv3 stalls; the
/// table's conv1 IO of 0.076 ms disagrees, design.md section 10.3).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinkTiming {
    /// Time of one byte slot, ns: positive, at most 10,000 ([`limits::MAX_BYTE_PERIOD_NS`]).
    pub byte_period_ns: f64,
    /// Command slots before a record's data, at most 255 ([`limits::MAX_HEADER_BYTES`]).
    pub header_bytes: u32,
}

impl Default for LinkTiming {
    fn default() -> Self {
        Self {
            byte_period_ns: 740.0,
            header_bytes: 1,
        }
    }
}

/// Latency in cycles of each named stage of the convolution pipeline, from the window register
/// to the write into the working bank (Fast Reactive Grasping Fig. 5). Their sum is the pass's drain
/// latency; the defaults add up to the 24 cycles that Table I implies (6,667 = 73 x 91 + 24).
/// The split is this model's reading of a DSP48E1 design, the paper gives only the total.
/// Every stage takes at least one cycle, the sum at most [`MAX_PIPELINE`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineStages {
    /// DSP48E1 multiply with input (A1/A2 and B1/B2), M and P registers.
    pub multiply: u32,
    /// Adder tree over the 9 taps of a lane (9 -> 5 -> 3 -> 2 -> 1).
    pub tap_tree: u32,
    /// Adder tree over the 12 lane sums (12 -> 6 -> 3 -> 2 -> 1).
    pub lane_tree: u32,
    /// `bias << bias_shift` and its addition.
    pub bias: u32,
    /// Adding the rounding constant `1 << (out_shift - 1)`.
    pub round: u32,
    /// Arithmetic right shift by `out_shift`: one barrel-shifter stage per bit of 0..=31.
    pub shift: u32,
    /// Clamp to [0, 255] (ReLU) or [-128, 127] (logit): compare, then select.
    pub saturate: u32,
    /// Output register and the write bus into the working bank.
    pub write: u32,
}

impl Default for PipelineStages {
    fn default() -> Self {
        Self {
            multiply: 4,
            tap_tree: 4,
            lane_tree: 4,
            bias: 2,
            round: 1,
            shift: 5,
            saturate: 2,
            write: 2,
        }
    }
}

impl PipelineStages {
    /// The stages in datapath order with their names.
    pub fn named(&self) -> [(&'static str, u32); 8] {
        [
            ("multiply", self.multiply),
            ("tap_tree", self.tap_tree),
            ("lane_tree", self.lane_tree),
            ("bias", self.bias),
            ("round", self.round),
            ("shift", self.shift),
            ("saturate", self.saturate),
            ("write", self.write),
        ]
    }

    /// Cycles from the window register to the write: the sum of the stages.
    pub fn latency(&self) -> u32 {
        self.named().iter().map(|(_, l)| l).sum()
    }
}

/// Block-RAM organisation (Fast Reactive Grasping section III-C-2; design.md section 5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BramGeometry {
    /// Camera banks (one per fingertip camera), each with R, G and B planes; 1 to 16
    /// ([`limits::MAX_CAMERA_BANKS`]).
    pub camera_banks: usize,
    /// Planes of each of the two working banks: at least the network's widest layer, at most
    /// [`MAX_PLANES`].
    pub working_planes: usize,
    /// Data bytes of one RAMB36 (36 kbit with parity, 32 kbit = 4,096 B of 8-bit data); 1 to
    /// 4,608 ([`limits::MAX_RAMB36_BYTES`], all 36 kbit).
    pub ramb36_bytes: usize,
}

impl Default for BramGeometry {
    fn default() -> Self {
        Self {
            camera_banks: 5,
            working_planes: 12,
            ramb36_bytes: 4096,
        }
    }
}

/// The FPGA's resources.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Device {
    pub name: String,
    /// DSP48E1 slices, at most [`limits::MAX_DEVICE_BLOCKS`].
    pub dsp48: usize,
    /// RAMB36 blocks, at most [`limits::MAX_DEVICE_BLOCKS`].
    pub ramb36: usize,
}

impl Default for Device {
    fn default() -> Self {
        Self {
            name: "XC7A75T-1CSG324C".into(),
            dsp48: 180,
            ramb36: 105,
        }
    }
}

/// Activity-based energy model (design.md section 6). Defaults come from
/// [`crate::energy::calibrate`] on the reference run; see that module for the derivation.
/// Every coefficient is finite and positive, the static power at most
/// [`limits::MAX_STATIC_W`], the others at most [`limits::MAX_EVENT_PJ`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnergyCoefficients {
    /// Static power of the device in W.
    pub static_w: f64,
    /// Energy of one DSP48E1 doing one multiply-add (one DSP-active cycle), pJ.
    pub dsp_pj: f64,
    /// Energy of one BRAM byte access (read or write), pJ.
    pub bram_pj: f64,
    /// Energy of one clock cycle of the clock tree and the rest of the logic, pJ.
    pub clock_pj: f64,
    /// Energy of one byte slot over the microcontroller link, pJ.
    pub link_pj: f64,
}

impl Default for EnergyCoefficients {
    fn default() -> Self {
        crate::energy::DEFAULT_COEFFICIENTS
    }
}

/// The microcontroller estimate model (design.md section 7): Cortex-M7 cycles per operation.
/// The clock is 1 to 10,000 MHz, every cost positive and at most [`limits::MAX_MCU_CYCLES`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct McuModel {
    pub clock_mhz: f64,
    pub cycles_per_mult: f64,
    pub cycles_per_conv_output: f64,
    pub cycles_per_pool_input: f64,
    pub cycles_per_upsample_output: f64,
}

impl Default for McuModel {
    fn default() -> Self {
        Self {
            clock_mhz: 400.0,
            cycles_per_mult: 24.8,
            cycles_per_conv_output: 796.0,
            cycles_per_pool_input: 12.0,
            cycles_per_upsample_output: 2.9,
        }
    }
}

/// Cycle-level timing derived from a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Timing {
    /// FPGA cycles of one link byte slot.
    pub byte_cycles: u32,
    /// Slots before the data bytes of a record.
    pub header_slots: u32,
    /// Cycles of one whole record over the link.
    pub record_cycles: u64,
    /// Convolution pipeline latency (sum of the named stages).
    pub pipeline_latency: u32,
}

/// Memory and datapath geometry derived from a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Geometry {
    pub lanes: usize,
    pub dsps: usize,
    pub plane_bytes: usize,
    pub ramb36_per_plane: usize,
    pub ramb36_used: usize,
}

/// A configuration that passed [`HwConfig::validate`], with what follows from it. Its fields
/// are private: a value of this type always holds a configuration inside every bound of
/// [`limits`], so the units built from it never overflow, allocate beyond the bounds or run
/// longer than the bounds allow.
#[derive(Clone, Debug, PartialEq)]
pub struct Validated {
    config: HwConfig,
    timing: Timing,
    geometry: Geometry,
    program: Program,
}

impl Validated {
    /// The configuration as validated.
    pub fn config(&self) -> &HwConfig {
        &self.config
    }

    /// The cycle-level timing that follows from it.
    pub fn timing(&self) -> &Timing {
        &self.timing
    }

    /// The memory and datapath geometry that follows from it.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The layer program at the configured image size.
    pub fn program(&self) -> &Program {
        &self.program
    }

    /// Seconds per FPGA cycle.
    pub fn cycle_s(&self) -> f64 {
        1e-6 / self.config.clock_mhz
    }
}

/// The bounds [`HwConfig::validate`] holds every field to. The fields that set the work of one
/// run (clock, link timing, image size, banks) are bounded so that the slowest accepted
/// configuration, every one of them at its maximum, still simulates one inference within
/// seconds on one core; the others so that no derived quantity overflows or becomes infinite.
pub mod limits {
    /// Lowest FPGA clock, MHz (far slower clocks would overflow the VCD's picosecond times).
    pub const MIN_CLOCK_MHZ: f64 = 1.0;
    /// Highest FPGA clock, MHz.
    pub const MAX_CLOCK_MHZ: f64 = 500.0;
    /// Most convolution lanes: a lane reads one plane, a bank has at most 16 planes.
    pub const MAX_LANES: usize = super::MAX_PLANES;
    /// Smallest image side: the smallest map, after two poolings, is then 2x2, and no layer's
    /// last write meets the next layer's first read.
    pub const MIN_IMAGE_SIDE: usize = 8;
    /// Largest image side, pixels.
    pub const MAX_IMAGE_SIDE: usize = 512;
    /// Longest link byte period, ns.
    pub const MAX_BYTE_PERIOD_NS: f64 = 10_000.0;
    /// Most command slots before a record's data bytes.
    pub const MAX_HEADER_BYTES: u32 = 255;
    /// Most cycles of one pipeline stage (the whole pipeline holds at most
    /// [`super::MAX_PIPELINE`]).
    pub const MAX_STAGE: u32 = super::MAX_PIPELINE;
    /// Most camera banks.
    pub const MAX_CAMERA_BANKS: usize = 16;
    /// Most data bytes of one RAMB36 (36 kbit, parity bits used as data).
    pub const MAX_RAMB36_BYTES: usize = 4_608;
    /// Most DSP48E1 slices and most RAMB36 blocks of a device.
    pub const MAX_DEVICE_BLOCKS: usize = 100_000;
    /// Largest static power, W.
    pub const MAX_STATIC_W: f64 = 1_000.0;
    /// Largest energy of one DSP operation, BRAM byte, clock cycle or link slot, pJ.
    pub const MAX_EVENT_PJ: f64 = 1e9;
    /// Lowest and highest microcontroller clock, MHz.
    pub const MIN_MCU_CLOCK_MHZ: f64 = 1.0;
    pub const MAX_MCU_CLOCK_MHZ: f64 = 10_000.0;
    /// Most microcontroller cycles per operation.
    pub const MAX_MCU_CYCLES: f64 = 1e6;
}

fn invalid(field: &'static str, value: impl ToString, reason: impl Into<String>) -> SimError {
    SimError::Invalid {
        field,
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// `value` must be finite and in `[lo, hi]` (`lo` excluded when `lo_open`).
fn in_range(
    field: &'static str,
    value: f64,
    lo: f64,
    lo_open: bool,
    hi: f64,
    unit: &str,
) -> Result<()> {
    let above_lo = if lo_open { value > lo } else { value >= lo };
    if value.is_finite() && above_lo && value <= hi {
        return Ok(());
    }
    let bracket = if lo_open { "(" } else { "[" };
    // Plain digits for ordinary values, an exponent for those that would print long.
    let shown = if value.is_finite() && value != 0.0 && !(1e-6..1e15).contains(&value.abs()) {
        format!("{value:e}")
    } else {
        value.to_string()
    };
    Err(invalid(
        field,
        shown,
        format!("must be finite and in {bracket}{lo}, {hi}]{unit}"),
    ))
}

/// `value` must be in `lo..=hi`.
fn count_in(field: &'static str, value: usize, lo: usize, hi: usize) -> Result<()> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(invalid(field, value, format!("must be in {lo}..={hi}")))
    }
}

impl HwConfig {
    /// Parse TOML; missing fields keep their defaults, unknown fields are refused.
    pub fn from_toml(text: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| {
            let at = e.span().map_or(0, |s| s.start.min(text.len()));
            let before = &text.as_bytes()[..at];
            let line_start = before
                .iter()
                .rposition(|&b| b == b'\n')
                .map_or(0, |p| p + 1);
            let line_end = text[line_start..]
                .find('\n')
                .map_or(text.len(), |n| line_start + n);
            SimError::Toml {
                line: before.iter().filter(|&&b| b == b'\n').count() + 1,
                column: String::from_utf8_lossy(&before[line_start..])
                    .chars()
                    .count()
                    + 1,
                text: quant::error::clip(
                    text[line_start..line_end].trim(),
                    quant::error::NAME_ECHO,
                )
                .into_owned(),
                message: quant::error::clip(e.message().trim_end(), 120).into_owned(),
            }
        })
    }

    /// The configuration as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a configuration always serialises")
    }

    /// Check the configuration against the bounds of [`limits`], the device and the network,
    /// with checked arithmetic throughout, and derive its timing and geometry.
    pub fn validate(&self) -> Result<Validated> {
        use limits::*;
        in_range(
            "clock_mhz",
            self.clock_mhz,
            MIN_CLOCK_MHZ,
            false,
            MAX_CLOCK_MHZ,
            " MHz",
        )?;
        if self.taps != quant::network::TAPS {
            return Err(invalid(
                "taps",
                self.taps,
                "the network's kernels are 3x3, so a lane has 9 taps",
            ));
        }
        count_in("lanes", self.lanes, 1, MAX_LANES)?;
        let (w, h) = (self.image.width, self.image.height);
        count_in("image.width", w, MIN_IMAGE_SIDE, MAX_IMAGE_SIDE)?;
        count_in("image.height", h, MIN_IMAGE_SIDE, MAX_IMAGE_SIDE)?;
        if !w.is_multiple_of(4) || !h.is_multiple_of(4) {
            return Err(invalid(
                "image",
                format!("{w}x{h}"),
                "width and height must be multiples of 4 (two 2x2 poolings)",
            ));
        }
        count_in("device.dsp48", self.device.dsp48, 0, MAX_DEVICE_BLOCKS)?;
        count_in("device.ramb36", self.device.ramb36, 0, MAX_DEVICE_BLOCKS)?;
        let program = Program::new(w, h);
        // lanes <= 16 and taps == 9: no overflow.
        let dsps = self.lanes * self.taps;
        if dsps > self.device.dsp48 {
            return Err(SimError::DspOverBudget {
                needed: dsps,
                available: self.device.dsp48,
                over: dsps - self.device.dsp48,
                lanes: self.lanes,
                taps: self.taps,
            });
        }
        if let Some(step) = program
            .steps()
            .iter()
            .find(|s| s.is_conv() && s.input.c > self.lanes)
        {
            return Err(SimError::CinAboveLanes {
                layer: step.name,
                cin: step.input.c,
                lanes: self.lanes,
                over: step.input.c - self.lanes,
            });
        }
        let widest = program.max_channels();
        let planes = self.bram.working_planes;
        if planes < widest {
            return Err(SimError::WorkingPlanes {
                planes,
                detail: format!("the network has layers of {widest} features"),
            });
        }
        if planes > MAX_PLANES {
            return Err(SimError::WorkingPlanes {
                planes,
                detail: format!("the simulator models at most {MAX_PLANES}"),
            });
        }
        count_in(
            "bram.camera_banks",
            self.bram.camera_banks,
            1,
            MAX_CAMERA_BANKS,
        )?;
        count_in(
            "bram.ramb36_bytes",
            self.bram.ramb36_bytes,
            1,
            MAX_RAMB36_BYTES,
        )?;
        // Sides <= 512, banks <= 16, planes <= 16: every product below fits a usize; the
        // checked forms make that independent of the bounds.
        let overflow = |field: &'static str, value: String| {
            invalid(field, value, "the derived block-RAM size overflows")
        };
        let plane_bytes = w
            .checked_mul(h)
            .ok_or_else(|| overflow("image", format!("{w}x{h}")))?;
        let per_plane = plane_bytes.div_ceil(self.bram.ramb36_bytes);
        let total_planes = self
            .bram
            .camera_banks
            .checked_mul(quant::network::IMAGE_CHANNELS)
            .and_then(|c| c.checked_add(planes.checked_mul(2)?))
            .ok_or_else(|| overflow("bram.camera_banks", self.bram.camera_banks.to_string()))?;
        let ramb36 = total_planes
            .checked_mul(per_plane)
            .ok_or_else(|| overflow("bram.ramb36_bytes", self.bram.ramb36_bytes.to_string()))?;
        if ramb36 > self.device.ramb36 {
            return Err(SimError::BramOverBudget {
                needed: ramb36,
                available: self.device.ramb36,
                over: ramb36 - self.device.ramb36,
                planes: total_planes,
                plane_bytes,
                per_plane,
            });
        }
        let period = self.link.byte_period_ns;
        in_range(
            "link.byte_period_ns",
            period,
            0.0,
            true,
            MAX_BYTE_PERIOD_NS,
            " ns",
        )?;
        if self.link.header_bytes > MAX_HEADER_BYTES {
            return Err(invalid(
                "link.header_bytes",
                self.link.header_bytes,
                format!("must be in 0..={MAX_HEADER_BYTES}"),
            ));
        }
        // A handshake edge is seen on a clock edge: round the slot up to whole cycles (the
        // small tolerance keeps an exact product such as 740 ns x 50 MHz = 37 at 37). Both
        // factors are bounded, so the slot is at most 10,000 ns x 500 MHz = 5,000 cycles.
        let exact = period * self.clock_mhz / 1000.0;
        let byte_cycles = (exact - 1e-9).ceil().max(1.0) as u32;
        let slots = self.link.header_bytes as u64 + quant::network::RECORD_BYTES as u64;
        for (name, stage) in self.pipeline.named() {
            if stage == 0 || stage > MAX_STAGE {
                return Err(SimError::Invalid {
                    field: "pipeline",
                    value: format!("{name} = {stage}"),
                    reason: format!("every stage takes 1..={MAX_STAGE} cycles"),
                });
            }
        }
        // Eight stages of at most 63 cycles: the sum fits a u32.
        let latency = self.pipeline.latency();
        if latency > MAX_PIPELINE {
            return Err(invalid(
                "pipeline",
                latency,
                format!(
                    "total latency is above the {MAX_PIPELINE} cycles the model holds in flight"
                ),
            ));
        }
        let e = &self.energy;
        in_range("energy.static_w", e.static_w, 0.0, true, MAX_STATIC_W, " W")?;
        for (field, v) in [
            ("energy.dsp_pj", e.dsp_pj),
            ("energy.bram_pj", e.bram_pj),
            ("energy.clock_pj", e.clock_pj),
            ("energy.link_pj", e.link_pj),
        ] {
            in_range(field, v, 0.0, true, MAX_EVENT_PJ, " pJ")?;
        }
        let m = &self.mcu;
        in_range(
            "mcu.clock_mhz",
            m.clock_mhz,
            MIN_MCU_CLOCK_MHZ,
            false,
            MAX_MCU_CLOCK_MHZ,
            " MHz",
        )?;
        for (field, v) in [
            ("mcu.cycles_per_mult", m.cycles_per_mult),
            ("mcu.cycles_per_conv_output", m.cycles_per_conv_output),
            ("mcu.cycles_per_pool_input", m.cycles_per_pool_input),
            (
                "mcu.cycles_per_upsample_output",
                m.cycles_per_upsample_output,
            ),
        ] {
            in_range(field, v, 0.0, true, MAX_MCU_CYCLES, " cycles")?;
        }
        Ok(Validated {
            config: self.clone(),
            timing: Timing {
                byte_cycles,
                header_slots: self.link.header_bytes,
                record_cycles: slots * byte_cycles as u64,
                pipeline_latency: latency,
            },
            geometry: Geometry {
                lanes: self.lanes,
                dsps,
                plane_bytes,
                ramb36_per_plane: per_plane,
                ramb36_used: ramb36,
            },
            program,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 400-byte unknown key: the parser's message echoed the whole source line and was also
    /// the error's source, so the CLI printed it twice
    /// (`fuzz/regressions/hw_toml/long-unknown-key`).
    #[test]
    fn toml_errors_are_located_bounded_and_said_once() {
        let text = format!("clock_mhz = 50.0\n{} = 1\n", "x".repeat(400));
        let err = HwConfig::from_toml(&text).unwrap_err();
        let msg = err.to_string();
        let line = format!("{}...", "x".repeat(quant::error::NAME_ECHO - 3));
        assert!(
            msg.starts_with(&format!(
                "cannot parse hardware configuration at line 2, column 1 (`{line}`): unknown field `xxx"
            )),
            "{msg}"
        );
        assert!(msg.len() <= 300, "{msg}");
        assert!(std::error::Error::source(&err).is_none());
        let err = HwConfig::from_toml("[link]\nheader_bytes = \"é\"").unwrap_err();
        assert!(
            err.to_string()
                .contains("at line 2, column 16 (`header_bytes = \"é\"`): invalid type"),
            "{err}"
        );
    }
}
