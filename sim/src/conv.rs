//! The convolution unit (Fast Reactive Grasping section III-C-1, Fig. 5; design.md sections 3 and 5): 12 lanes x
//! 9 taps = 108 DSP48E1, one output pixel of one output feature per cycle. One pass computes
//! one output feature over the whole map with the active weight record.
//!
//! # Where a pass's `(H + 1)(W + 3) + 24` cycles come from
//! The pass streams `H + 1` rows: the `H` rows of the input and one zero padding row at the
//! bottom that flushes the last output row through the line buffers (the zero row above row 0
//! is the cleared FIFOs). Each row takes `W + 3` cycles:
//! - 1 turnaround cycle: the row counters load and the window restarts at slot 0; for row 0 it
//!   is the cycle in which the program control swaps the weight registers and starts the pass;
//! - `W + 2` column entries: left padding (zero), the `W` pixels of the row, right padding.
//!   The read address of pixel `x` is issued one cycle before its entry (synchronous BRAM), so
//!   reads are issued in the left-padding cycle and the first `W - 1` pixel cycles.
//!
//! When entry `e >= 2` of row `r >= 1` shifts into the window, the window is centred on output
//! pixel `(r - 1, e - 2)`, which enters the datapath. The datapath is a chain of named
//! pipeline stages ([`crate::config::PipelineStages`]): multiply, tap adder tree, lane adder
//! tree, bias, rounding, shift, saturate/ReLU, write; their latencies add up to the drain
//! latency (24 by default). The last output pixel enters at the last stream cycle and is
//! written 24 cycles later, so a pass is `(H + 1)(W + 3) + 24` cycles: 6,667 at 72x88, 499 at
//! 18x22. The pipeline drains completely before the next pass swaps the weights.
//!
//! In-flight values live in a ring indexed by the pass cycle: an item that entered at cycle
//! `c` is in stage `s` at cycle `c + offset(s)`, and each stage applies its operation when an
//! item reaches it. The 108 products and both adder trees are formed when the item enters the
//! multiply stage (exact i32 arithmetic: the summation order does not change the value); the
//! tree stages carry it on.
//!
//! # The window as column partial sums
//! The model keeps the 3x3 window as two registered partial sums instead of the pixels: each
//! column entry multiplies its column (from [`LineBuffers::entry`]) with the three kernel
//! columns `kx` at once; the `kx = 0` products start partial sum 0, the `kx = 1` products add
//! to partial sum 0 of the previous entry to form partial sum 1, and the `kx = 2` products
//! add to partial sum 1 of the previous entry to give the window's sum. So at entry `e` the
//! sum holds columns `e - 2`, `e - 1`, `e` with kernel columns 0, 1, 2, the same value and
//! cycle as the window register with its 108 multiplications (a transposed adder chain). The
//! partial sums are eight i32 lanes wide (the vector's multiply-add-pair lanes) and reduced
//! to one value when the item enters the ring.

use crate::bram::{BramBank, ReadReq, WriteReq, plane_count};
use crate::config::{MAX_PLANES, PipelineStages};
use crate::error::{Result, SimError};
use crate::kernel::Kernel;
use crate::linebuf::{Column, LANE_SLOTS, LineBuffers};
use crate::weights::ActiveWeights;

const RING: usize = 64;

/// Times a byte: that byte in all sixteen bytes of a write bus word.
const BROADCAST: u128 = u128::MAX / 0xff;

/// A partial sum of the window: eight i32 lanes, lane `j` summing the products of lanes
/// `2j` and `2j + 1` of every row it holds.
pub type Partial = [i32; 8];

/// Program control's command to start a pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvStart {
    pub layer: u8,
    /// Output feature (plane of the destination bank).
    pub feature: u8,
    pub cin: u8,
    pub relu: bool,
    pub source_bank: u8,
    pub dest_bank: u8,
    pub height: u32,
    pub width: u32,
}

/// Inputs of one cycle.
#[derive(Clone, Copy, Debug)]
pub struct ConvIn<'a> {
    pub start: Option<ConvStart>,
    /// The source bank's read data (latched at the last edge).
    pub bus: &'a [u8; MAX_PLANES],
    pub weights: &'a ActiveWeights,
}

/// Outputs of one cycle.
#[derive(Clone, Copy, Debug, Default)]
pub struct ConvOut {
    pub read: ReadReq,
    pub write: WriteReq,
    /// DSP operations started this cycle (enabled DSPs when a pixel enters the multiply stage).
    pub dsp_ops: u32,
    /// An item sits in the multiply stage's first cycle (the DSP valid signal).
    pub dsp_valid: bool,
}

/// Activity of a [`ConvUnit::span`]: what its cycles' requests would have counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SpanActivity {
    pub dsp_ops: u64,
    /// Plane reads (a read of `cin` planes counts `cin`).
    pub reads: u64,
    /// Plane writes.
    pub writes: u64,
}

#[derive(Clone, Copy, Debug, Default)]
struct Item {
    acc: i32,
    addr: u32,
    valid: bool,
}

/// Stage offsets from the window register (cycle of entry) to each operation.
#[derive(Clone, Copy, Debug)]
struct Offsets {
    multiply: usize,
    bias: usize,
    round: usize,
    shift: usize,
    saturate: usize,
    write: usize,
}

impl Offsets {
    fn new(p: &PipelineStages) -> Self {
        let multiply = 1;
        let bias = multiply + (p.multiply + p.tap_tree + p.lane_tree) as usize;
        let round = bias + p.bias as usize;
        let shift = round + p.round as usize;
        let saturate = shift + p.shift as usize;
        // The write is performed at the edge that ends the write stage.
        let write = saturate + (p.saturate + p.write) as usize - 1;
        Self {
            multiply,
            bias,
            round,
            shift,
            saturate,
            write,
        }
    }
}

/// The 108-DSP convolution unit with its line buffers and address generator.
#[derive(Clone, Debug)]
pub struct ConvUnit {
    off: Offsets,
    latency: u32,
    ring: [Item; RING],
    lines: LineBuffers,
    /// Partial sums 0 (kernel column 0) and 1 (kernel columns 0 and 1) of the last entry.
    part: [Partial; 2],
    busy: bool,
    pass: ConvStart,
    /// Decoded from the pass at its start: the read planes, the written plane, the clamp of
    /// the saturate stage and the DSPs enabled per pixel.
    read_planes: u16,
    lane_mask: [i16; LANE_SLOTS],
    clamp: (i32, i32),
    dsps: u32,
    /// The form of [`window_sum`] (one the CPU has: checked by [`ConvUnit::new`]).
    kernel: Kernel,
    /// Cycle of the pass about to be processed, and its row / in-row position.
    t: u32,
    row: u32,
    k: u32,
    stream_cycles: u32,
    pass_cycles: u32,
}

impl ConvUnit {
    /// A unit for maps up to `max_width` wide (at most
    /// [`crate::config::limits::MAX_IMAGE_SIDE`]) with the given pipeline (at most
    /// [`crate::config::MAX_PIPELINE`] cycles) and window sums computed by `kernel`.
    pub fn new(max_width: usize, stages: &PipelineStages, kernel: Kernel) -> Result<Self> {
        let refuse = |detail: String| SimError::Unit {
            unit: "convolution unit",
            detail,
        };
        let max_side = crate::config::limits::MAX_IMAGE_SIDE;
        if max_width > max_side {
            return Err(refuse(format!(
                "maps of {max_width} pixels per row, at most {max_side}"
            )));
        }
        let stage_ok = stages
            .named()
            .iter()
            .all(|&(_, l)| (1..=crate::config::MAX_PIPELINE).contains(&l));
        if !stage_ok || stages.latency() > crate::config::MAX_PIPELINE {
            return Err(refuse(format!(
                "a pipeline of {} cycles; every stage takes at least 1, all at most {}",
                stages.named().iter().map(|&(_, l)| l as u64).sum::<u64>(),
                crate::config::MAX_PIPELINE
            )));
        }
        let kernel = kernel.check()?;
        Ok(Self {
            off: Offsets::new(stages),
            latency: stages.latency(),
            ring: [Item::default(); RING],
            lines: LineBuffers::new(max_width + 2),
            part: [[0; 8]; 2],
            busy: false,
            pass: ConvStart {
                layer: 0,
                feature: 0,
                cin: 0,
                relu: false,
                source_bank: 0,
                dest_bank: 0,
                height: 0,
                width: 0,
            },
            read_planes: 0,
            lane_mask: [0; LANE_SLOTS],
            clamp: (0, 0),
            dsps: 0,
            kernel,
            t: 0,
            row: 0,
            k: 0,
            stream_cycles: 0,
            pass_cycles: 0,
        })
    }

    /// Cycles of one pass over an `h x w` map with pipeline latency `latency`.
    pub fn pass_cycles(h: usize, w: usize, latency: u32) -> u64 {
        ((h + 1) * (w + 3)) as u64 + latency as u64
    }

    #[inline]
    pub fn busy(&self) -> bool {
        self.busy
    }

    /// The cycle about to be processed is the pass's last (registered decode).
    #[inline]
    pub fn last(&self) -> bool {
        self.busy && self.t + 1 == self.pass_cycles
    }

    /// Cycles from now before the pass's last cycle (0 when idle or in it): those in which
    /// [`Self::last`] stays false.
    #[inline]
    pub fn quiet_cycles(&self) -> u64 {
        if self.busy {
            (self.pass_cycles - self.t - 1) as u64
        } else {
            0
        }
    }

    /// Bank the unit reads.
    #[inline]
    pub fn source(&self) -> usize {
        self.pass.source_bank as usize
    }

    /// Bank the unit writes.
    #[inline]
    pub fn dest(&self) -> usize {
        self.pass.dest_bank as usize
    }

    /// Layer of the current or last pass.
    #[inline]
    pub fn layer(&self) -> usize {
        self.pass.layer as usize
    }

    /// Row and column position of the stream (for waveforms).
    pub fn position(&self) -> (u32, u32) {
        (self.row, self.k)
    }

    /// Valid items in stage order, for invariant checks.
    fn in_flight(&self) -> usize {
        self.ring.iter().filter(|i| i.valid).count()
    }

    /// Load a pass's parameters (the start command's edge).
    #[inline(never)]
    fn start(&mut self, cycle: u64, s: ConvStart) {
        if self.busy || self.in_flight() != 0 {
            panic!(
                "cycle {cycle}: {} pass {} started while the unit holds {} values in flight",
                s.layer,
                s.feature,
                self.in_flight()
            );
        }
        let cin = s.cin as usize;
        assert!(cin <= LANE_SLOTS && s.width as usize + 2 <= self.lines.entries());
        assert!((s.feature as usize) < MAX_PLANES);
        self.pass = s;
        self.busy = true;
        self.t = 0;
        self.row = 0;
        self.k = 0;
        self.stream_cycles = (s.height + 1) * (s.width + 3);
        self.pass_cycles = self.stream_cycles + self.latency;
        self.read_planes = ((1u32 << cin) - 1) as u16;
        for (l, m) in self.lane_mask.iter_mut().enumerate() {
            *m = if l < cin { 0xff } else { 0 };
        }
        self.clamp = if s.relu { (0, 255) } else { (-128, 127) };
        self.dsps = (cin * quant::network::TAPS) as u32;
    }

    /// One clock edge.
    #[inline(always)]
    pub fn tick(&mut self, cycle: u64, input: ConvIn<'_>) -> ConvOut {
        if let Some(s) = input.start {
            self.start(cycle, s);
        }
        let mut out = ConvOut::default();
        if !self.busy {
            return out;
        }
        let (h, w) = (self.pass.height, self.pass.width);
        let t = self.t as usize;
        let slot = t % RING;
        if self.t < self.stream_cycles {
            let (r, k) = (self.row, self.k);
            if k == 0 {
                if r == 0 {
                    self.lines.reset();
                }
                self.ring[slot].valid = false;
            } else {
                let e = k - 1;
                let mut pixels = [0i16; LANE_SLOTS];
                // Pixel columns are entries 1..=w (wrapping: e = 0 is far above w).
                if r < h && e.wrapping_sub(1) < w {
                    for ((px, &b), &m) in pixels.iter_mut().zip(input.bus).zip(&self.lane_mask) {
                        *px = b as i16 & m;
                    }
                }
                let col = self.lines.entry(e as usize, pixels);
                let window = window_sum(self.kernel, &mut self.part, col, &input.weights.cols);
                if r >= 1 && e >= 2 {
                    self.ring[slot] = Item {
                        acc: window,
                        addr: (r - 1) * w + (e - 2),
                        valid: true,
                    };
                    out.dsp_ops = self.dsps;
                } else {
                    self.ring[slot].valid = false;
                }
            }
            // Reads are issued for entries 0..w (one cycle before the pixel enters).
            if r < h && k.wrapping_sub(1) < w {
                out.read = ReadReq {
                    bank: self.pass.source_bank,
                    layer: self.pass.layer,
                    planes: self.read_planes,
                    addr: r * w + k - 1,
                };
            }
            self.k += 1;
            if self.k == w + 3 {
                self.k = 0;
                self.row += 1;
            }
        } else {
            self.ring[slot].valid = false;
        }
        let at = |o: usize| t.wrapping_sub(o) % RING;
        let wt = input.weights;
        out.dsp_valid = self.ring[at(self.off.multiply)].valid;
        // The stages also operate on the slots that hold no value (stale sums of earlier
        // items and passes), so these adds wrap: only a valid item's sum is bounded by the
        // record check (design.md section 3), and for it wrapping and exact addition agree.
        let bias = &mut self.ring[at(self.off.bias)].acc;
        *bias = bias.wrapping_add(wt.bias_term);
        let round = &mut self.ring[at(self.off.round)].acc;
        *round = round.wrapping_add(wt.round);
        self.ring[at(self.off.shift)].acc >>= wt.out_shift;
        let sat = &mut self.ring[at(self.off.saturate)].acc;
        *sat = (*sat).clamp(self.clamp.0, self.clamp.1);
        let done = &mut self.ring[at(self.off.write)];
        // Before the first write cycle this is a slot the pass has not filled: invalid, as the
        // pass started with nothing in flight.
        if done.valid {
            let feature = self.pass.feature;
            out.write = WriteReq {
                bank: self.pass.dest_bank,
                layer: self.pass.layer,
                planes: 1 << feature,
                addr: done.addr,
                // The value on every byte of the write bus; the bank takes the feature's.
                data: done.acc as u8 as u128 * BROADCAST,
            };
            done.valid = false;
        }
        self.t += 1;
        if self.t == self.pass_cycles {
            self.end(cycle);
        }
        out
    }

    /// `n` quiet cycles at once ([`Self::quiet_cycles`] at least `n`, no start), reading the
    /// source bank `src` and writing the destination bank `dst` directly: the same state
    /// changes, bank contents and read-data register as `n` calls of [`Self::tick`] with each
    /// request handed to its bank. The two banks differ (a pass never writes the bank it reads).
    /// Returns `None`, with nothing done, when the pass's addresses or planes are not all
    /// inside the banks (the per-cycle ticks then refuse the first bad request as the banks'
    /// port checks do).
    ///
    /// Per cycle this is [`Self::tick`] without the request values: the read data is the
    /// cell of the last read (its other planes are masked off by the lanes anyway), the
    /// write stores the feature's byte, and the activity is counted, not returned.
    #[inline(always)]
    pub fn span(
        &mut self,
        n: u64,
        weights: &ActiveWeights,
        src: &mut BramBank,
        dst: &mut BramBank,
    ) -> Option<SpanActivity> {
        let (h, w) = (self.pass.height, self.pass.width);
        let plane = h as usize * w as usize;
        let feature = self.pass.feature as usize;
        let inside = plane <= src.len()
            && plane <= dst.len()
            && self.read_planes & !src.plane_mask() == 0
            && plane_count(self.read_planes) <= src.read_buses()
            && (1u16 << feature) & !dst.plane_mask() == 0;
        if !inside || n > self.quiet_cycles() {
            return None;
        }
        let mut act = SpanActivity::default();
        let mut bus = *src.dout();
        let mut last_read = None;
        let (cells, out) = (src.cells(), dst.cells_mut());
        let mut mask = [0u8; MAX_PLANES];
        for (m, &l) in mask.iter_mut().zip(&self.lane_mask) {
            *m = l as u8;
        }
        let wt = weights;
        for _ in 0..n {
            let t = self.t as usize;
            let slot = t % RING;
            if self.t < self.stream_cycles {
                let (r, k) = (self.row, self.k);
                if k == 0 {
                    if r == 0 {
                        self.lines.reset();
                    }
                    self.ring[slot].valid = false;
                } else {
                    let e = k - 1;
                    let mut pixels = [0i16; LANE_SLOTS];
                    if r < h && e.wrapping_sub(1) < w {
                        for ((px, &b), &m) in pixels.iter_mut().zip(&bus).zip(&mask) {
                            *px = (b & m) as i16;
                        }
                    }
                    let col = self.lines.entry(e as usize, pixels);
                    let window = window_sum(self.kernel, &mut self.part, col, &wt.cols);
                    if r >= 1 && e >= 2 {
                        self.ring[slot] = Item {
                            acc: window,
                            addr: (r - 1) * w + (e - 2),
                            valid: true,
                        };
                        act.dsp_ops += self.dsps as u64;
                    } else {
                        self.ring[slot].valid = false;
                    }
                }
                if r < h && k.wrapping_sub(1) < w {
                    let addr = r * w + k - 1;
                    bus = cells[addr as usize];
                    last_read = Some(addr);
                    act.reads += 1;
                }
                self.k += 1;
                if self.k == w + 3 {
                    self.k = 0;
                    self.row += 1;
                }
            } else {
                self.ring[slot].valid = false;
            }
            let at = |o: usize| t.wrapping_sub(o) % RING;
            let bias = &mut self.ring[at(self.off.bias)].acc;
            *bias = bias.wrapping_add(wt.bias_term);
            let round = &mut self.ring[at(self.off.round)].acc;
            *round = round.wrapping_add(wt.round);
            self.ring[at(self.off.shift)].acc >>= wt.out_shift;
            let sat = &mut self.ring[at(self.off.saturate)].acc;
            *sat = (*sat).clamp(self.clamp.0, self.clamp.1);
            let done = &mut self.ring[at(self.off.write)];
            if done.valid {
                out[done.addr as usize][feature] = done.acc as u8;
                done.valid = false;
                act.writes += 1;
            }
            self.t += 1;
        }
        if let Some(addr) = last_read {
            src.latch(addr, self.read_planes);
        }
        act.reads *= plane_count(self.read_planes) as u64;
        Some(act)
    }

    /// The pass's last edge: the pipeline must have drained.
    #[inline(never)]
    fn end(&mut self, cycle: u64) {
        self.busy = false;
        if self.in_flight() != 0 {
            panic!(
                "cycle {cycle}: {} pass {} ended with {} values in flight",
                self.pass.layer,
                self.pass.feature,
                self.in_flight()
            );
        }
    }
}

/// One column entry of the transposed window: multiplies the column with the three kernel
/// columns (3 x 36 multiplications, lanes >= 12 are zero), shifts the partial sums `part` on
/// and returns the window's sum, in the form `kernel` selects ([`window_sum_plain`] is the
/// reference). The vector forms are multiply-add-pairs (`pmaddwd`): every i16 x i16 product
/// here fits an i16 and a pair sum fits an i32, so the result is exact. The column is passed
/// by value so that the line buffers' new column can stay in registers. `kernel` must be one
/// the CPU has ([`Kernel::check`]).
#[inline(always)]
fn window_sum(kernel: Kernel, part: &mut [Partial; 2], col: Column, weights: &[Column; 3]) -> i32 {
    match kernel {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a unit only holds a kernel the CPU has (`ConvUnit::new` checks it).
        Kernel::Avx2 => unsafe { window_sum_avx2(part, col, weights) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline, so every CPU this runs on has it.
        Kernel::Sse2 => unsafe { window_sum_sse2(part, col, weights) },
        _ => window_sum_plain(part, col, weights),
    }
}

/// [`window_sum`] in plain Rust, with the same eight partial-sum lanes as the vector forms.
#[inline(always)]
pub fn window_sum_plain(part: &mut [Partial; 2], col: Column, weights: &[Column; 3]) -> i32 {
    let [p0, p1, p2] = weights.map(|w| {
        let mut p = [0; 8];
        for (row, wrow) in col.iter().zip(&w) {
            for (j, (&x, &k)) in row.iter().zip(wrow).enumerate() {
                p[j / 2] += x as i32 * k as i32;
            }
        }
        p
    });
    let window: i32 = part[1].iter().zip(&p2).map(|(a, b)| a + b).sum();
    part[1] = std::array::from_fn(|j| part[0][j] + p1[j]);
    part[0] = p0;
    window
}

/// [`window_sum`] with SSE2: each row and partial sum as two halves of eight i16 / four i32
/// (the same lanes as the 256-bit form).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2")]
#[inline]
fn window_sum_sse2(part: &mut [Partial; 2], col: Column, weights: &[Column; 3]) -> i32 {
    use std::arch::x86_64::{
        __m128i, _mm_add_epi32, _mm_cvtsi128_si32, _mm_madd_epi16, _mm_shuffle_epi32,
    };
    type Halves = [__m128i; 2];
    // SAFETY (all transmutes below): a row of sixteen i16 and a partial sum of eight i32 are
    // exactly the 256 bits of two vectors (value bit-casts).
    let c = col.map(|row| unsafe { std::mem::transmute::<[i16; LANE_SLOTS], Halves>(row) });
    let add = |a: Halves, b: Halves| [_mm_add_epi32(a[0], b[0]), _mm_add_epi32(a[1], b[1])];
    let kx = |w: &Column| {
        let w = w.map(|row| unsafe { std::mem::transmute::<[i16; LANE_SLOTS], Halves>(row) });
        let mut s = [
            _mm_madd_epi16(c[0][0], w[0][0]),
            _mm_madd_epi16(c[0][1], w[0][1]),
        ];
        for ky in 1..3 {
            let m = [
                _mm_madd_epi16(c[ky][0], w[ky][0]),
                _mm_madd_epi16(c[ky][1], w[ky][1]),
            ];
            s = add(s, m);
        }
        s
    };
    let to = |p: Partial| unsafe { std::mem::transmute::<Partial, Halves>(p) };
    let from = |h: Halves| unsafe { std::mem::transmute::<Halves, Partial>(h) };
    let acc = add(to(part[1]), kx(&weights[2]));
    part[1] = from(add(to(part[0]), kx(&weights[1])));
    part[0] = from(kx(&weights[0]));
    let s = _mm_add_epi32(acc[0], acc[1]);
    let s = _mm_add_epi32(s, _mm_shuffle_epi32::<0b01_00_11_10>(s));
    _mm_cvtsi128_si32(_mm_add_epi32(s, _mm_shuffle_epi32::<0b10_11_00_01>(s)))
}

/// [`window_sum`] with AVX2: one multiply-add of sixteen i16 (a window row of lanes) per row
/// and kernel column.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn window_sum_avx2(part: &mut [Partial; 2], col: Column, weights: &[Column; 3]) -> i32 {
    use std::arch::x86_64::{
        __m256i, _mm_add_epi32, _mm_cvtsi128_si32, _mm_shuffle_epi32, _mm256_add_epi32,
        _mm256_castsi256_si128, _mm256_extracti128_si256, _mm256_loadu_si256, _mm256_madd_epi16,
        _mm256_storeu_si256,
    };
    // SAFETY: each load reads one whole row of sixteen i16 or partial sum of eight i32.
    let load = |p: *const i16| unsafe { _mm256_loadu_si256(p.cast::<__m256i>()) };
    // SAFETY: a row of sixteen i16 is exactly the 256 bits of a vector (a value bit-cast, so
    // the column the line buffers just formed can stay in registers).
    let c = col.map(|row| unsafe { std::mem::transmute::<[i16; LANE_SLOTS], __m256i>(row) });
    let kx = |w: &Column| {
        _mm256_add_epi32(
            _mm256_add_epi32(
                _mm256_madd_epi16(c[0], load(w[0].as_ptr())),
                _mm256_madd_epi16(c[1], load(w[1].as_ptr())),
            ),
            _mm256_madd_epi16(c[2], load(w[2].as_ptr())),
        )
    };
    let acc = _mm256_add_epi32(load(part[1].as_ptr().cast()), kx(&weights[2]));
    let p1 = _mm256_add_epi32(load(part[0].as_ptr().cast()), kx(&weights[1]));
    let p0 = kx(&weights[0]);
    // SAFETY: each store writes exactly the eight i32 of one partial sum.
    unsafe {
        _mm256_storeu_si256(part[1].as_mut_ptr().cast::<__m256i>(), p1);
        _mm256_storeu_si256(part[0].as_mut_ptr().cast::<__m256i>(), p0);
    }
    let s = _mm_add_epi32(
        _mm256_castsi256_si128(acc),
        _mm256_extracti128_si256::<1>(acc),
    );
    let s = _mm_add_epi32(s, _mm_shuffle_epi32::<0b01_00_11_10>(s));
    _mm_cvtsi128_si32(_mm_add_epi32(s, _mm_shuffle_epi32::<0b10_11_00_01>(s)))
}

#[cfg(test)]
mod tests {
    use super::*;

    use proptest::prelude::*;

    fn column(pixels: bool) -> impl Strategy<Value = Column> {
        let lo = if pixels { 0i16 } else { -128 };
        let hi = if pixels { 255i16 } else { 127 };
        prop::array::uniform3(prop::array::uniform16(lo..=hi)).prop_map(move |mut c| {
            // Lanes 12.. are always zero in the unit (masked pixels, unused weights).
            for row in &mut c {
                row[quant::network::LANES..].fill(0);
            }
            c
        })
    }

    proptest! {
        /// Every form of [`window_sum`] the CPU has gives the plain form's partial sums and the
        /// window's direct sum, entry after entry.
        #[test]
        fn window_sum_forms_agree(
            weights in prop::array::uniform3(column(false)),
            cols in prop::collection::vec(column(true), 3..8),
        ) {
            let mut parts: Vec<(Kernel, [Partial; 2])> = Kernel::ALL
                .iter()
                .filter(|k| k.available())
                .map(|&k| (k, [[0; 8]; 2]))
                .collect();
            for (e, &c) in cols.iter().enumerate() {
                let mut plain_part = parts[0].1;
                let want = window_sum_plain(&mut plain_part, c, &weights);
                for (kernel, part) in &mut parts {
                    let got = window_sum(*kernel, part, c, &weights);
                    prop_assert_eq!(got, want, "{} at entry {}", kernel.name(), e);
                    prop_assert_eq!(*part, plain_part, "{} partial sums", kernel.name());
                }
                if e >= 2 {
                    let mut direct = 0i32;
                    for (kx, col) in cols[e - 2..=e].iter().enumerate() {
                        for (row, wrow) in col.iter().zip(&weights[kx]) {
                            direct += row.iter().zip(wrow).map(|(&x, &k)| x as i32 * k as i32).sum::<i32>();
                        }
                    }
                    prop_assert_eq!(want, direct);
                }
            }
        }
    }

    #[test]
    fn default_offsets_add_up_to_24() {
        let p = PipelineStages::default();
        let o = Offsets::new(&p);
        assert_eq!(p.latency(), 24);
        assert_eq!(o.write, 24);
        assert_eq!((o.bias, o.round, o.shift, o.saturate), (13, 15, 16, 21));
        assert_eq!(ConvUnit::pass_cycles(72, 88, 24), 6_667);
        assert_eq!(ConvUnit::pass_cycles(18, 22, 24), 499);
    }
}
