//! Hardware configuration (issue 3 item 6; design.md sections 5-7): everything the model does not
//! take from the network program. It is plain data, loadable from TOML with every field
//! optional (missing fields keep the defaults of the paper's XC7A75T design, Fast Reactive Grasping section
//! III-C). [`HwConfig::validate`] checks it against the device and the network and yields the
//! derived [`Timing`] and [`Geometry`] the units are built from.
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
    /// FPGA clock in MHz (the paper's design closes timing at 50 MHz).
    pub clock_mhz: f64,
    /// Input lanes of the convolution unit; each lane has one read bus and `taps` DSP48E1.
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
/// 2x2 and a layer's last write never hits the address the next layer reads first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImageSize {
    pub width: usize,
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
/// 83.6 us per record, the IO time of design.md section 5 (Table I's 0.0836 ms for conv1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinkTiming {
    pub byte_period_ns: f64,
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
    /// Camera banks (one per fingertip camera), each with R, G and B planes.
    pub camera_banks: usize,
    /// Planes of each of the two working banks.
    pub working_planes: usize,
    /// Data bytes of one RAMB36 (36 kbit with parity, 32 kbit = 4,096 B of 8-bit data).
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
    pub dsp48: usize,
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

/// A configuration that passed [`HwConfig::validate`], with what follows from it.
#[derive(Clone, Debug, PartialEq)]
pub struct Validated {
    pub config: HwConfig,
    pub timing: Timing,
    pub geometry: Geometry,
    pub program: Program,
}

impl Validated {
    /// Seconds per FPGA cycle.
    pub fn cycle_s(&self) -> f64 {
        1e-6 / self.config.clock_mhz
    }
}

fn invalid(field: &'static str, value: impl ToString, reason: &str) -> SimError {
    SimError::Invalid {
        field,
        value: value.to_string(),
        reason: reason.into(),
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
            SimError::Toml {
                line: before.iter().filter(|&&b| b == b'\n').count() + 1,
                column: String::from_utf8_lossy(&before[line_start..])
                    .chars()
                    .count()
                    + 1,
                message: quant::error::truncate(
                    e.message().trim_end().to_owned(),
                    quant::error::MAX_DETAIL,
                ),
            }
        })
    }

    /// The configuration as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a configuration always serialises")
    }

    /// Check the configuration against the device and the network.
    pub fn validate(&self) -> Result<Validated> {
        if !(self.clock_mhz.is_finite() && self.clock_mhz > 0.0) {
            return Err(invalid("clock_mhz", self.clock_mhz, "must be positive"));
        }
        if self.taps != quant::network::TAPS {
            return Err(invalid(
                "taps",
                self.taps,
                "the network's kernels are 3x3, so a lane has 9 taps",
            ));
        }
        if self.lanes == 0 {
            return Err(invalid("lanes", self.lanes, "must be at least 1"));
        }
        let (w, h) = (self.image.width, self.image.height);
        if w < 8 || h < 8 || !w.is_multiple_of(4) || !h.is_multiple_of(4) {
            return Err(invalid(
                "image",
                format!("{w}x{h}"),
                "width and height must be multiples of 4 (two 2x2 poolings) and at least 8 \
                 (so no layer's last write meets the next layer's first read)",
            ));
        }
        let program = Program::new(w, h);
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
        if self.bram.camera_banks == 0 {
            return Err(invalid("bram.camera_banks", 0, "must be at least 1"));
        }
        if self.bram.ramb36_bytes == 0 {
            return Err(invalid("bram.ramb36_bytes", 0, "must be positive"));
        }
        let plane_bytes = w * h;
        let per_plane = plane_bytes.div_ceil(self.bram.ramb36_bytes);
        let total_planes = self.bram.camera_banks * quant::network::IMAGE_CHANNELS + 2 * planes;
        let ramb36 = total_planes * per_plane;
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
        if !(period.is_finite() && period > 0.0) {
            return Err(invalid("link.byte_period_ns", period, "must be positive"));
        }
        // A handshake edge is seen on a clock edge: round the slot up to whole cycles (the
        // small tolerance keeps an exact product such as 740 ns x 50 MHz = 37 at 37).
        let exact = period * self.clock_mhz / 1000.0;
        let byte_cycles = (exact - 1e-9).ceil().max(1.0);
        if byte_cycles > u32::MAX as f64 {
            return Err(invalid("link.byte_period_ns", period, "slot is too long"));
        }
        let byte_cycles = byte_cycles as u32;
        let slots = self.link.header_bytes as u64 + quant::network::RECORD_BYTES as u64;
        let latency = self.pipeline.latency();
        if let Some((name, _)) = self.pipeline.named().iter().find(|(_, l)| *l == 0) {
            return Err(invalid(
                "pipeline",
                name,
                "every stage takes at least one cycle",
            ));
        }
        if latency > MAX_PIPELINE {
            return Err(invalid(
                "pipeline",
                latency,
                "total latency is above the 63 cycles the model holds in flight",
            ));
        }
        let e = &self.energy;
        for (field, v) in [
            ("energy.static_w", e.static_w),
            ("energy.dsp_pj", e.dsp_pj),
            ("energy.bram_pj", e.bram_pj),
            ("energy.clock_pj", e.clock_pj),
            ("energy.link_pj", e.link_pj),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(field, v, "must be finite and non-negative"));
            }
        }
        let m = &self.mcu;
        if !(m.clock_mhz.is_finite() && m.clock_mhz > 0.0) {
            return Err(invalid("mcu.clock_mhz", m.clock_mhz, "must be positive"));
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
        assert!(
            msg.starts_with(
                "cannot parse hardware configuration at line 2, column 1: unknown field `xxx"
            ),
            "{msg}"
        );
        assert!(msg.len() <= 250, "{msg}");
        assert!(std::error::Error::source(&err).is_none());
        let err = HwConfig::from_toml("[link]\nheader_bytes = \"é\"").unwrap_err();
        assert!(
            err.to_string()
                .contains("at line 2, column 16: invalid type"),
            "{err}"
        );
    }
}
