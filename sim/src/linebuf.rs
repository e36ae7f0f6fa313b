//! The per-lane 3-line buffers of the convolution unit (Fast Reactive Grasping section III-C-1, Fig. 5; design.md
//! section 5): each lane keeps the two previous rows of its input plane in two line FIFOs;
//! every column entry shifts one pixel in from the lane's read bus, the FIFO outputs form the
//! upper two rows of the new window column, and each FIFO passes its output on (the newest
//! pixel into FIFO 1, FIFO 1's output into FIFO 2).
//!
//! A row of the stream has `W + 2` column entries (left padding, `W` pixels, right padding),
//! so a FIFO is `W + 2` deep and entry `e` of a row meets entry `e` of the two rows above at
//! the FIFO outputs. The lanes share one control and shift in lockstep, so the buffers of all
//! lanes are stored lane-minor (one 16-wide row of lanes per FIFO cell), which lets the
//! convolution unit's multiplications run as vector operations, and the two FIFOs' cells of
//! one column entry side by side (one look-up per entry).
//!
//! The buffers hand each new column straight to the convolution unit, which folds it into
//! its column partial sums (see [`crate::conv`]); the 3x3 window exists there as those sums.

/// Lane slots of a window row (12 lanes padded to a vector width; lanes >= 12 stay zero).
pub const LANE_SLOTS: usize = 16;

/// One window column: rows `ky` = 0 (two rows above), 1 (the row above), 2 (the newest row),
/// each [`LANE_SLOTS`] lanes.
pub type Column = [[i16; LANE_SLOTS]; 3];

/// The 3-line buffers of all lanes.
#[derive(Clone, Debug)]
pub struct LineBuffers {
    /// Per column entry, the cells of FIFO 2 (two rows above the newest) and FIFO 1 (the row
    /// above).
    fifos: Vec<[[i16; LANE_SLOTS]; 2]>,
}

impl LineBuffers {
    /// Buffers for rows of `entries` column entries (`W + 2`).
    pub fn new(entries: usize) -> Self {
        Self {
            fifos: vec![[[0; LANE_SLOTS]; 2]; entries],
        }
    }

    /// Column entries a FIFO holds.
    pub fn entries(&self) -> usize {
        self.fifos.len()
    }

    /// Start of a pass: clear the FIFOs (the rows above row 0 are zero padding).
    #[cold]
    pub fn reset(&mut self) {
        self.fifos
            .iter_mut()
            .for_each(|c| *c = [[0; LANE_SLOTS]; 2]);
    }

    /// One clock edge of column entry `e` (0..W+2) with the lanes' new pixels; returns the
    /// window column that enters.
    #[inline(always)]
    pub fn entry(&mut self, e: usize, pixels: [i16; LANE_SLOTS]) -> Column {
        let cells = &mut self.fifos[e];
        let [up2, up1] = *cells;
        *cells = [up1, pixels];
        [up2, up1, pixels]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_come_from_the_rows_above() {
        let mut lb = LineBuffers::new(4);
        lb.reset();
        let px = |v: i16| {
            let mut p = [0; LANE_SLOTS];
            p[1] = v;
            p
        };
        let mut last = [[0; LANE_SLOTS]; 3];
        for row in 0..3i16 {
            for e in 0..4 {
                last = lb.entry(e, px(10 * row + e as i16));
            }
        }
        assert_eq!(last.map(|r| r[1]), [3, 13, 23]);
        lb.reset();
        assert_eq!(lb.entry(3, px(7)).map(|r| r[1]), [0, 0, 7]);
    }
}
