//! The double-buffered weight registers (Fast Reactive Grasping section III-C-1: "stored in a double
//! buffered shift register"; design.md sections 4 and 5): an active 112-byte register that drives
//! the DSPs during a pass and a shadow register that the microcontroller link fills byte by
//! byte meanwhile. A pass starts by swapping them; the shadow is then empty and the link may
//! load the next record.
//!
//! The active register's wiring to the DSP inputs is modelled as one weight column per kernel
//! column `kx`, laid out like a window column of [`crate::linebuf`], decoded once when the
//! registers swap.

use quant::network::{RECORD_BYTES, TAPS};
use quant::record::WeightRecord;

use crate::config::RECORD_CHANNELS;
use crate::linebuf::{Column, LANE_SLOTS};

/// The active record as the convolution datapath sees it.
#[derive(Clone, Debug)]
pub struct ActiveWeights {
    /// `cols[kx][ky][lane]`: the weights of kernel column `kx`, laid out like a window column.
    pub cols: [Column; 3],
    /// `bias << bias_shift`.
    pub bias_term: i32,
    /// `1 << (out_shift - 1)`, or 0.
    pub round: i32,
    pub out_shift: u32,
}

impl ActiveWeights {
    fn decode(r: &WeightRecord) -> Self {
        let mut cols = [[[0i16; LANE_SLOTS]; 3]; 3];
        for (kx, col) in cols.iter_mut().enumerate() {
            for (ky, row) in col.iter_mut().enumerate() {
                for (lane, w) in row[..RECORD_CHANNELS].iter_mut().enumerate() {
                    *w = r.weight(lane, ky * 3 + kx) as i16;
                }
            }
        }
        debug_assert_eq!(TAPS, 9);
        Self {
            cols,
            bias_term: (r.bias as i32) << r.bias_shift,
            round: if r.out_shift > 0 {
                1 << (r.out_shift - 1)
            } else {
                0
            },
            out_shift: r.out_shift as u32,
        }
    }
}

/// Inputs of one cycle.
#[derive(Clone, Copy, Debug, Default)]
pub struct WeightIn {
    /// Program control starts a pass: shadow -> active at this edge.
    pub swap: bool,
    /// The link's byte strobe: byte `index` of the record in the shadow.
    pub byte: Option<(u8, u8)>,
    /// The link rejected the record being received: the shadow discards its bytes.
    pub clear: bool,
}

/// Active and shadow registers.
#[derive(Clone, Debug)]
pub struct WeightRegs {
    shadow: [u8; RECORD_BYTES],
    filled: usize,
    active: ActiveWeights,
}

impl Default for WeightRegs {
    fn default() -> Self {
        Self {
            shadow: [0; RECORD_BYTES],
            filled: 0,
            active: ActiveWeights::decode(&WeightRecord::default()),
        }
    }
}

impl WeightRegs {
    /// The shadow holds a whole record (registered flag).
    #[inline]
    pub fn shadow_full(&self) -> bool {
        self.filled == RECORD_BYTES
    }

    /// Bytes in the shadow so far.
    pub fn shadow_fill(&self) -> usize {
        self.filled
    }

    #[inline]
    pub fn active(&self) -> &ActiveWeights {
        &self.active
    }

    /// One clock edge: the swap happens before this edge's byte write.
    #[inline(always)]
    pub fn tick(&mut self, cycle: u64, input: WeightIn) {
        if input.swap {
            self.swap(cycle);
        }
        if input.clear {
            self.filled = 0;
        }
        if let Some((index, value)) = input.byte {
            if index as usize != self.filled {
                panic!(
                    "cycle {cycle}: link wrote shadow byte {index} but the shadow holds {} bytes",
                    self.filled
                );
            }
            self.shadow[self.filled] = value;
            self.filled += 1;
        }
    }
}

impl WeightRegs {
    /// Shadow -> active (once per pass).
    #[inline(never)]
    fn swap(&mut self, cycle: u64) {
        if !self.shadow_full() {
            panic!(
                "cycle {cycle}: weight swap with {} of {RECORD_BYTES} shadow bytes",
                self.filled
            );
        }
        self.active = ActiveWeights::decode(&WeightRecord::from_bytes(&self.shadow));
        self.filled = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn swap_moves_a_full_shadow_into_the_active_register() {
        let mut regs = WeightRegs::default();
        let mut r = WeightRecord::default();
        r.weights[0] = 5;
        r.bias = -3;
        r.bias_shift = 2;
        r.out_shift = 4;
        for (i, b) in r.to_bytes().iter().enumerate() {
            assert!(!regs.shadow_full());
            regs.tick(
                i as u64,
                WeightIn {
                    swap: false,
                    byte: Some((i as u8, *b)),
                    clear: false,
                },
            );
        }
        assert!(regs.shadow_full());
        regs.tick(
            200,
            WeightIn {
                swap: true,
                byte: None,
                clear: false,
            },
        );
        assert!(!regs.shadow_full());
        let a = regs.active();
        assert_eq!((a.bias_term, a.round, a.out_shift), (-12, 8, 4));
        // Lane 0, tap (ky, kx) = (0, 0).
        assert_eq!(a.cols[0][0][0], 5);
        assert_eq!(a.cols[0][0][1..], [0; 15]);
    }

    #[test]
    #[should_panic(expected = "cycle 7: weight swap with 0 of 112 shadow bytes")]
    fn swap_of_an_empty_shadow_panics() {
        WeightRegs::default().tick(
            7,
            WeightIn {
                swap: true,
                byte: None,
                clear: false,
            },
        );
    }

    #[test]
    #[should_panic(expected = "cycle 3: link wrote shadow byte 5 but the shadow holds 0 bytes")]
    fn out_of_order_byte_panics() {
        WeightRegs::default().tick(
            3,
            WeightIn {
                swap: false,
                byte: Some((5, 1)),
                clear: false,
            },
        );
    }
}
