//! The pooling and upsampling units (Fast Reactive Grasping section III-C-1: "2x2 filters", max pooling and
//! nearest-neighbour upsampling; design.md section 5).
//!
//! Both work on all planes of the map in parallel, one address of the read bank per cycle, and
//! write every plane at once through the write bus. Their first read address is issued in the
//! last cycle of the previous layer (the cycle the program control swaps the banks), so that
//! the data of pixel 0 is on the read buses in the unit's first cycle:
//! - pooling consumes one input pixel per cycle, `H x W` cycles. It keeps the horizontal
//!   maximum of the current pair and, on even rows, a line of `W / 2` pair maxima; on odd rows
//!   the second pixel of a pair completes a 2x2 window, which is written that cycle;
//! - upsampling produces one output pixel per cycle, `2H x 2W` cycles, reading input pixel
//!   `(y / 2, x / 2)` for output `(y, x)` and writing it straight through.

use crate::bram::{ReadReq, WriteReq};
use crate::config::MAX_PLANES;

/// Program control's command to start a pooling or upsampling layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct MapStart {
    pub layer: u8,
    pub source_bank: u8,
    pub dest_bank: u8,
    /// Input map size and planes.
    pub planes: u8,
    pub height: u32,
    pub width: u32,
}

/// Inputs of one cycle.
#[derive(Clone, Copy, Debug)]
pub struct MapIn<'a> {
    pub start: Option<MapStart>,
    pub bus: &'a [u8; MAX_PLANES],
}

/// Outputs of one cycle.
#[derive(Clone, Copy, Debug, Default)]
pub struct MapOut {
    pub read: ReadReq,
    pub write: WriteReq,
}

impl MapStart {
    /// Input width.
    #[inline]
    fn w(&self) -> usize {
        self.width as usize
    }

    /// Input pixels.
    #[inline]
    fn pixels(&self) -> usize {
        self.height as usize * self.width as usize
    }

    /// All the map's planes.
    #[inline]
    fn plane_mask(&self) -> u16 {
        ((1u32 << self.planes) - 1) as u16
    }
}

#[inline]
fn read(s: &MapStart, addr: usize) -> ReadReq {
    ReadReq {
        bank: s.source_bank,
        layer: s.layer,
        planes: s.plane_mask(),
        addr: addr as u32,
    }
}

#[inline]
fn write(s: &MapStart, addr: usize, data: u128) -> WriteReq {
    WriteReq {
        bank: s.dest_bank,
        layer: s.layer,
        planes: s.plane_mask(),
        addr: addr as u32,
        data,
    }
}

/// 2x2 max pooling, stride 2.
#[derive(Clone, Debug)]
pub struct PoolUnit {
    busy: bool,
    job: MapStart,
    /// Input pixel on the bus this cycle, and its coordinates.
    i: usize,
    x: usize,
    y: usize,
    pair: [u8; MAX_PLANES],
    line: Vec<[u8; MAX_PLANES]>,
}

impl PoolUnit {
    pub fn new(max_width: usize) -> Self {
        Self {
            busy: false,
            job: MapStart::default(),
            i: 0,
            x: 0,
            y: 0,
            pair: [0; MAX_PLANES],
            line: vec![[0; MAX_PLANES]; max_width / 2],
        }
    }

    #[inline]
    pub fn busy(&self) -> bool {
        self.busy
    }

    /// The cycle about to be processed is the layer's last (registered decode).
    #[inline]
    pub fn last(&self) -> bool {
        self.busy && self.i + 1 == self.job.pixels()
    }

    #[inline]
    pub fn source(&self) -> usize {
        self.job.source_bank as usize
    }

    /// Input pixel index being processed.
    pub fn position(&self) -> usize {
        self.i
    }

    /// One clock edge.
    #[inline]
    pub fn tick(&mut self, cycle: u64, input: MapIn<'_>) -> MapOut {
        let mut out = MapOut::default();
        if self.busy {
            let j = self.job;
            let v = input.bus;
            if self.x.is_multiple_of(2) {
                self.pair = *v;
            } else {
                for (p, &b) in self.pair.iter_mut().zip(v) {
                    *p = (*p).max(b);
                }
                let cell = &mut self.line[self.x / 2];
                if self.y.is_multiple_of(2) {
                    *cell = self.pair;
                } else {
                    let mut m = *cell;
                    for (a, &b) in m.iter_mut().zip(&self.pair) {
                        *a = (*a).max(b);
                    }
                    out.write = write(
                        &j,
                        (self.y / 2) * (j.w() / 2) + self.x / 2,
                        u128::from_le_bytes(m),
                    );
                }
            }
            let n = j.pixels();
            if self.i + 1 < n {
                out.read = read(&j, self.i + 1);
            }
            self.i += 1;
            self.x += 1;
            if self.x == j.w() {
                self.x = 0;
                self.y += 1;
            }
            self.busy = self.i < n;
        }
        if let Some(s) = input.start {
            if self.busy || out.read.is_some() {
                panic!("cycle {cycle}: pool layer {} started while busy", s.layer);
            }
            assert!(s.w() / 2 <= self.line.len());
            self.job = s;
            self.busy = true;
            (self.i, self.x, self.y) = (0, 0, 0);
            out.read = read(&s, 0);
        }
        out
    }
}

/// Nearest-neighbour upsampling by 2.
#[derive(Clone, Debug, Default)]
pub struct UpsampleUnit {
    busy: bool,
    job: MapStart,
    /// Output pixel written this cycle and its coordinates.
    j: usize,
    x: usize,
    y: usize,
}

impl UpsampleUnit {
    #[inline]
    pub fn busy(&self) -> bool {
        self.busy
    }

    /// The cycle about to be processed is the layer's last (registered decode).
    #[inline]
    pub fn last(&self) -> bool {
        self.busy && self.j + 1 == 4 * self.job.pixels()
    }

    #[inline]
    pub fn source(&self) -> usize {
        self.job.source_bank as usize
    }

    /// Output pixel index being produced.
    pub fn position(&self) -> usize {
        self.j
    }

    /// One clock edge.
    #[inline]
    pub fn tick(&mut self, cycle: u64, input: MapIn<'_>) -> MapOut {
        let mut out = MapOut::default();
        if self.busy {
            let s = self.job;
            let ow = 2 * s.w();
            let n = 4 * s.pixels();
            out.write = write(&s, self.j, u128::from_le_bytes(*input.bus));
            self.j += 1;
            self.x += 1;
            if self.x == ow {
                self.x = 0;
                self.y += 1;
            }
            if self.j < n {
                out.read = read(&s, (self.y / 2) * s.w() + self.x / 2);
            }
            self.busy = self.j < n;
        }
        if let Some(s) = input.start {
            if self.busy || out.read.is_some() {
                panic!(
                    "cycle {cycle}: upsample layer {} started while busy",
                    s.layer
                );
            }
            self.job = s;
            self.busy = true;
            (self.j, self.x, self.y) = (0, 0, 0);
            out.read = read(&s, 0);
        }
        out
    }
}
