//! The 112-byte weight record and the 43-record stream of one inference (design.md section 4; Fast
//! Reactive Grasping, Sec. III-C-1: "112 byte for a 3x3 kernel for one output feature and 12 input
//! features").
//!
//! | bytes    | field                                                    |
//! |----------|----------------------------------------------------------|
//! | 0..108   | i8 weights, index `c*9 + ky*3 + kx`; channels >= Cin are 0 |
//! | 108..110 | i16 bias, little-endian                                   |
//! | 110      | u8 bias_shift (0..=15)                                     |
//! | 111      | u8 out_shift (0..=31)                                      |

use crate::error::{QuantError, Result};
use crate::network::{LANES, Network, RECORD_BYTES, TAPS};

/// Largest allowed `bias_shift`.
pub const MAX_BIAS_SHIFT: u8 = 15;
/// Largest allowed `out_shift`.
pub const MAX_OUT_SHIFT: u8 = 31;

/// Kernel, bias and shifts of one output feature.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WeightRecord {
    /// Weight of input feature `c`, tap `(ky, kx)` at `c * 9 + ky * 3 + kx`.
    pub weights: [i8; LANES * TAPS],
    pub bias: i16,
    pub bias_shift: u8,
    pub out_shift: u8,
}

impl Default for WeightRecord {
    fn default() -> Self {
        Self {
            weights: [0; LANES * TAPS],
            bias: 0,
            bias_shift: 0,
            out_shift: 0,
        }
    }
}

impl WeightRecord {
    /// The exact bytes the microcontroller sends.
    pub fn to_bytes(&self) -> [u8; RECORD_BYTES] {
        let mut b = [0u8; RECORD_BYTES];
        for (dst, w) in b.iter_mut().zip(self.weights) {
            *dst = w as u8;
        }
        b[108..110].copy_from_slice(&self.bias.to_le_bytes());
        b[110] = self.bias_shift;
        b[111] = self.out_shift;
        b
    }

    /// Decode the bytes of one record (no range checks; see [`RecordStream::from_bytes`]).
    pub fn from_bytes(b: &[u8; RECORD_BYTES]) -> Self {
        let mut weights = [0i8; LANES * TAPS];
        for (w, &src) in weights.iter_mut().zip(&b[..108]) {
            *w = src as i8;
        }
        Self {
            weights,
            bias: i16::from_le_bytes([b[108], b[109]]),
            bias_shift: b[110],
            out_shift: b[111],
        }
    }

    /// Weight of input feature `c` at tap `t = ky * 3 + kx`.
    #[inline]
    pub fn weight(&self, c: usize, t: usize) -> i8 {
        self.weights[c * TAPS + t]
    }

    /// The largest |acc| this record can reach for any u8 input (every tap at 255 with the
    /// weight's sign), including the shifted bias and the rounding constant. design.md section 3
    /// requires it below 2^31.
    pub fn accumulator_bound(&self) -> u64 {
        let taps: u64 = self
            .weights
            .iter()
            .map(|&w| (w as i64).unsigned_abs() * 255)
            .sum();
        let bias = (self.bias as i64).unsigned_abs() << self.bias_shift.min(63);
        let round = if self.out_shift > 0 {
            1u64 << (self.out_shift - 1).min(62)
        } else {
            0
        };
        taps + bias + round
    }
}

/// The 43 records of one inference in schedule order: conv1 f0..f11, conv2 f0..f11,
/// conv3 f0..f11, conv4 f0..f5, conv5 f0.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecordStream {
    records: Vec<WeightRecord>,
}

impl RecordStream {
    /// Wrap 43 records, checking every design constraint (see [`RecordStream::check`]).
    pub fn new(records: Vec<WeightRecord>) -> Result<Self> {
        let s = Self { records };
        s.check()?;
        Ok(s)
    }

    /// Decode the 4,816 bytes the microcontroller streams.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let n = Network::inhand().record_count();
        if bytes.len() != n * RECORD_BYTES {
            return Err(QuantError::Record {
                index: bytes.len() / RECORD_BYTES,
                layer: "stream",
                feature: 0,
                detail: format!(
                    "stream is {} bytes, expected {} ({n} records of {RECORD_BYTES})",
                    bytes.len(),
                    n * RECORD_BYTES
                ),
            });
        }
        let records = bytes
            .chunks_exact(RECORD_BYTES)
            .map(|c| WeightRecord::from_bytes(c.try_into().expect("exact chunk")))
            .collect();
        Self::new(records)
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        self.records.iter().flat_map(|r| r.to_bytes()).collect()
    }

    pub fn records(&self) -> &[WeightRecord] {
        &self.records
    }

    /// The records of convolution `index` (0 = conv1), one per output feature.
    pub fn conv(&self, index: usize) -> &[WeightRecord] {
        let spec = Network::inhand().convs()[index];
        &self.records[spec.first_record..spec.first_record + spec.cout]
    }

    /// Check count, shift ranges, zero weights beyond each layer's Cin and the i32 accumulator
    /// bound of design.md section 3.
    pub fn check(&self) -> Result<()> {
        let net = Network::inhand();
        if self.records.len() != net.record_count() {
            return Err(QuantError::Record {
                index: self.records.len(),
                layer: "stream",
                feature: 0,
                detail: format!(
                    "{} records, expected {}",
                    self.records.len(),
                    net.record_count()
                ),
            });
        }
        for spec in net.convs() {
            for f in 0..spec.cout {
                let index = spec.first_record + f;
                let r = &self.records[index];
                let err = |detail: String| QuantError::Record {
                    index,
                    layer: spec.name,
                    feature: f,
                    detail,
                };
                if r.bias_shift > MAX_BIAS_SHIFT {
                    return Err(err(format!(
                        "bias_shift {} is above {MAX_BIAS_SHIFT}",
                        r.bias_shift
                    )));
                }
                if r.out_shift > MAX_OUT_SHIFT {
                    return Err(err(format!(
                        "out_shift {} is above {MAX_OUT_SHIFT}",
                        r.out_shift
                    )));
                }
                if let Some(i) = (spec.cin * TAPS..LANES * TAPS).find(|&i| r.weights[i] != 0) {
                    return Err(err(format!(
                        "weight byte {i} (input feature {}) is {} but the layer has only {} inputs",
                        i / TAPS,
                        r.weights[i],
                        spec.cin
                    )));
                }
                let bound = r.accumulator_bound();
                if bound >= 1 << 31 {
                    return Err(err(format!(
                        "accumulator can reach {bound}, not below 2^31"
                    )));
                }
            }
        }
        Ok(())
    }
}
