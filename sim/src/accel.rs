//! The accelerator top level (Fast Reactive Grasping section III-C, Fig. 4; design.md section 5): owns every unit
//! by value and advances them one clock cycle at a time.
//!
//! # One cycle
//! Units are Mealy machines: `tick(inputs) -> outputs` computes the cycle's outputs from the
//! registered state and the inputs, then performs the clock edge. Signals travel as arguments;
//! the order below makes every combinational path run forward:
//! 1. sample the registered status of the weight registers (shadow full) and of the datapath
//!    units (last cycle of a pass or layer);
//! 2. [`ProgramControl`] decides this cycle's control: stall, swap, unit starts, layer end;
//! 3. the datapath units tick on the read data their source banks latched at the last edge
//!    (convolution, then pooling, then upsampling); they return read and write requests;
//! 4. the banks tick with the requests addressed to them (port limits checked);
//! 5. the link ticks with `accept` = the shadow is free after this edge (a swap now, or empty);
//! 6. the weight registers tick: swap first, then the link's byte strobe.
//!
//! A request is a plain value (no request when its plane mask is 0). In the cycles where the
//! pooling and upsampling units neither work nor start (all convolution and stall cycles),
//! steps 3 and 4 skip them and hand the convolution unit's two requests straight to their
//! banks; otherwise all three units tick and the requests are sorted by bank.
//!
//! Per-layer activity is counted from these outputs ([`crate::stats`]): counters of the
//! current layer (and the convolution unit's DSP operations and, in the cycles only it may
//! request, its plane reads and writes) accumulate locally and are stored when the layer
//! ends. An [`Observer`] gets
//! events and, if it asks, a per-cycle [`Probe`].

use quant::golden::Fmap;
use quant::network::Shape;
use quant::record::RecordStream;
use quant::tensor::Tensor3;

use crate::bram::{BramBank, ReadReq, WriteReq, plane_count};
use crate::config::{HwConfig, Validated};
use crate::control::{PcIn, ProgramControl, Start};
use crate::conv::{ConvIn, ConvOut, ConvUnit};
use crate::error::{Result, SimError};
use crate::kernel::Kernel;
use crate::link::{LinkFeed, LinkIn, McuLink};
use crate::observe::{Event, Observer, Probe};
use crate::pool::{MapIn, MapOut, MapStart, PoolUnit, UpsampleUnit};
use crate::program::StepKind;
use crate::stats::{LayerStats, Stats};
use crate::weights::{WeightIn, WeightRegs};

/// Result of one simulated inference.
#[derive(Clone, Debug)]
pub struct Simulation {
    pub stats: Stats,
    /// Every layer's output map as read back from its destination bank, in program order.
    pub outputs: Vec<Fmap>,
}

/// The accelerator.
#[derive(Clone, Debug)]
pub struct Accelerator {
    hw: Validated,
    banks: Vec<BramBank>,
    conv: ConvUnit,
    pool: PoolUnit,
    up: UpsampleUnit,
    weights: WeightRegs,
    link: McuLink,
    pc: ProgramControl,
    cycle: u64,
    kernel: Kernel,
    stepping: Stepping,
}

/// How the cycle loop advances through the cycles in which only the convolution unit works.
/// Both give the same cycles, activity and outputs (the tests compare them on random
/// configurations, streams and images); a run with a per-cycle [`Observer`] always steps cycle
/// by cycle, as the probes need every cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Stepping {
    /// Every cycle through the whole loop of this module's list: the reference.
    PerCycle,
    /// Quiet spans: while a convolution pass runs, neither ends nor starts anything, the
    /// pooling and upsampling units idle and the link only counts down its slot, the loop
    /// ticks the convolution unit and its two banks alone ([`ConvUnit::span`]), and then
    /// advances the link by the span at once ([`McuLink::skip`]); while program control waits
    /// for a record that is still on its way between two slot ends, the whole span is one
    /// step. Program control, weight registers and events do nothing in such cycles (a span
    /// ends the cycle before any of them acts).
    #[default]
    Spans,
}

impl Accelerator {
    /// Build the accelerator for a configuration, refusing one that does not fit.
    pub fn new(config: &HwConfig) -> Result<Self> {
        Ok(Self::from_validated(config.validate()?))
    }

    /// The accelerator for a validated configuration, with the fastest [`Kernel`] the CPU has.
    pub fn from_validated(hw: Validated) -> Self {
        Self::with_kernel(hw, Kernel::detect())
            .expect("a validated configuration builds every unit with a detected kernel")
    }

    /// The accelerator for a validated configuration, computing its inner operations in the
    /// form `kernel` (refused when the CPU does not have it). Every form gives the same
    /// outputs and cycles.
    pub fn with_kernel(hw: Validated, kernel: Kernel) -> Result<Self> {
        let kernel = kernel.check()?;
        let c = hw.config();
        let plane = hw.geometry().plane_bytes;
        let mut banks = Vec::with_capacity(c.bram.camera_banks + 2);
        for id in 0..c.bram.camera_banks {
            banks.push(BramBank::new(
                id,
                quant::network::IMAGE_CHANNELS,
                plane,
                c.lanes,
                kernel,
            )?);
        }
        for i in 0..2 {
            banks.push(BramBank::new(
                c.bram.camera_banks + i,
                c.bram.working_planes,
                plane,
                c.lanes,
                kernel,
            )?);
        }
        let width = c.image.width;
        Ok(Self {
            conv: ConvUnit::new(width, &c.pipeline, kernel)?,
            pool: PoolUnit::new(width),
            up: UpsampleUnit::default(),
            weights: WeightRegs::default(),
            link: McuLink::new(hw.timing().byte_cycles, hw.timing().header_slots)?,
            pc: ProgramControl::new(hw.program().steps(), c.bram.camera_banks)?,
            banks,
            cycle: 0,
            kernel,
            stepping: Stepping::default(),
            hw,
        })
    }

    /// The validated configuration.
    pub fn hw(&self) -> &Validated {
        &self.hw
    }

    /// The form the inner operations are computed in.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// The same accelerator stepping through its cycles as `stepping` says.
    pub fn with_stepping(mut self, stepping: Stepping) -> Self {
        self.stepping = stepping;
        self
    }

    /// How the cycle loop advances.
    pub fn stepping(&self) -> Stepping {
        self.stepping
    }

    /// Image shape the camera banks hold.
    pub fn image_shape(&self) -> Shape {
        self.hw.program().steps()[0].input
    }

    /// Simulate one inference of `image` from camera bank 0.
    pub fn run(&mut self, stream: &RecordStream, image: &Tensor3<u8>) -> Result<Simulation> {
        self.run_observed(stream, image, 0, &mut ())
    }

    /// Simulate one inference of `image`, captured into camera bank `camera`, reporting to
    /// `obs`: [`Accelerator::run_fed`] with the stream's bytes as the feed.
    pub fn run_observed<O: Observer>(
        &mut self,
        stream: &RecordStream,
        image: &Tensor3<u8>,
        camera: usize,
        obs: &mut O,
    ) -> Result<Simulation> {
        let mut bytes = stream.to_bytes();
        self.run_fed(&mut bytes[..], image, camera, obs)
    }

    /// Simulate one inference of `image` in camera bank `camera` with the link's bytes coming
    /// from `feed` (the microcontroller firmware model: its flash, its wire, its integrity
    /// check). A record the feed aborts on stops the inference with
    /// [`SimError::LinkAborted`]; a rejected record is sent again and costs its link time again.
    pub fn run_fed<O: Observer, F: LinkFeed + ?Sized>(
        &mut self,
        feed: &mut F,
        image: &Tensor3<u8>,
        camera: usize,
        obs: &mut O,
    ) -> Result<Simulation> {
        let expected = self.image_shape();
        if image.shape() != expected {
            return Err(SimError::ImageShape {
                got: image.shape(),
                expected,
            });
        }
        let banks = self.hw.config().bram.camera_banks;
        if camera >= banks {
            return Err(SimError::Camera { camera, banks });
        }
        self.reset(image, camera)?;
        self.simulate(obs, feed)
    }

    fn reset(&mut self, image: &Tensor3<u8>, camera: usize) -> Result<()> {
        for p in 0..image.shape().c {
            self.banks[camera].load_plane(p, image.plane(p))?;
        }
        let c = self.hw.config();
        self.conv = ConvUnit::new(c.image.width, &c.pipeline, self.kernel)?;
        self.pool = PoolUnit::new(c.image.width);
        self.up = UpsampleUnit::default();
        self.weights = WeightRegs::default();
        self.link.load(self.hw.program().records())?;
        self.pc.reset(camera);
        self.cycle = 0;
        Ok(())
    }

    fn new_stats(&self) -> Stats {
        Stats {
            layers: self
                .hw
                .program()
                .steps()
                .iter()
                .map(|s| LayerStats {
                    name: s.name,
                    multiplications: s.multiplications(),
                    ..Default::default()
                })
                .collect(),
            cycles: 0,
            records: 0,
        }
    }

    /// Read a finished layer's output back from its bank.
    fn snapshot(&self, step: usize) -> Result<Fmap> {
        let s = &self.hw.program().steps()[step];
        let bank = &self.banks[self.pc.dest_bank(s)];
        let data = bank.read_planes(s.output.c, s.output.plane())?;
        let unit = |e: quant::QuantError| SimError::Unit {
            unit: "read-back",
            detail: e.to_string(),
        };
        Ok(match s.kind {
            StepKind::Conv { relu: false } => Fmap::I8(
                Tensor3::from_vec(s.output, data.into_iter().map(|b| b as i8).collect())
                    .map_err(unit)?,
            ),
            _ => Fmap::U8(Tensor3::from_vec(s.output, data).map_err(unit)?),
        })
    }

    /// The cycle loop, in the build the kernel selects.
    fn simulate<O: Observer, F: LinkFeed + ?Sized>(
        &mut self,
        obs: &mut O,
        feed: &mut F,
    ) -> Result<Simulation> {
        #[cfg(target_arch = "x86_64")]
        if self.kernel == Kernel::Avx2 {
            // SAFETY: the accelerator only holds the AVX2 kernel when the CPU has AVX2 and
            // POPCNT (`Kernel::check` in `with_kernel`).
            return unsafe { self.simulate_avx2(obs, feed) };
        }
        self.cycles(obs, feed)
    }

    /// The cycle loop compiled for AVX2 and POPCNT: the same code, with 256-bit vectors for
    /// the 108 multiplications and a popcount for the plane counts.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,popcnt")]
    fn simulate_avx2<O: Observer, F: LinkFeed + ?Sized>(
        &mut self,
        obs: &mut O,
        feed: &mut F,
    ) -> Result<Simulation> {
        self.cycles(obs, feed)
    }

    /// Every cycle of one inference, until the program control is done (or the feed aborts).
    #[inline(always)]
    fn cycles<O: Observer, F: LinkFeed + ?Sized>(
        &mut self,
        obs: &mut O,
        feed: &mut F,
    ) -> Result<Simulation> {
        let mut stats = self.new_stats();
        let mut outputs = Vec::with_capacity(stats.layers.len());
        let mut layer_live = false;
        let mut stalling = false;
        // Counters of the current layer, added to its statistics when it ends (DSP operations
        // go to the convolution unit's layer, which is the current one whenever it computes).
        let mut stall_cycles = 0u64;
        let mut passes = 0u64;
        let mut link_bytes = 0u64;
        let mut dsp_ops = 0u64;
        // Plane reads and writes of the convolution unit in the cycles only it may request (its
        // layer's, like the DSP operations).
        let mut conv_reads = 0u64;
        let mut conv_writes = 0u64;
        while !self.pc.done() {
            if !O::CYCLES && self.stepping == Stepping::Spans && layer_live {
                if !stalling {
                    let n = self.quiet_cycles();
                    if n > 0 {
                        self.quiet_span(n, &mut dsp_ops, &mut conv_reads, &mut conv_writes);
                        continue;
                    }
                } else {
                    let n = self.stall_quiet_cycles();
                    if n > 0 {
                        self.link.skip(n);
                        self.cycle += n;
                        stall_cycles += n;
                        continue;
                    }
                }
            }
            let cycle = self.cycle;
            // 1. Registered status.
            let pc_in = PcIn {
                shadow_full: self.weights.shadow_full(),
                conv_last: self.conv.last(),
                pool_last: self.pool.last(),
                up_last: self.up.last(),
            };
            // 2. Program control.
            let ctl = self.pc.tick(cycle, pc_in);
            let (conv_start, pool_start, up_start) = match ctl.start {
                None => (None, None, None),
                Some(Start::Conv(s)) => (Some(s), None, None),
                Some(Start::Pool(s)) => (None, Some(s), None),
                Some(Start::Upsample(s)) => (None, None, Some(s)),
            };
            // 3. Datapath units (an idle unit without a start does nothing and requests
            // nothing).
            let conv = if self.conv.busy() || conv_start.is_some() {
                self.conv.tick(
                    cycle,
                    ConvIn {
                        start: conv_start,
                        bus: self.banks[self.conv.source()].dout(),
                        weights: self.weights.active(),
                    },
                )
            } else {
                ConvOut::default()
            };
            let maps = self.pool.busy() || self.up.busy() || ctl.start.is_some();
            let (pool, up) = if maps {
                self.tick_maps(cycle, pool_start, up_start)
            } else {
                (MapOut::default(), MapOut::default())
            };
            // 4. Banks.
            if maps {
                let reads = [conv.read, pool.read, up.read];
                let writes = [conv.write, pool.write, up.write];
                dispatch(&mut self.banks, cycle, &reads, &writes);
                for r in &reads {
                    stats.layers[r.layer as usize].bram_reads += plane_count(r.planes) as u64;
                }
                for w in &writes {
                    stats.layers[w.layer as usize].bram_writes += plane_count(w.planes) as u64;
                }
            } else {
                dispatch_one(&mut self.banks, cycle, &conv.read, &conv.write);
                conv_reads += plane_count(conv.read.planes) as u64;
                conv_writes += plane_count(conv.write.planes) as u64;
            }
            // 5. Link, 6. weight registers.
            let link = self.link.tick(
                LinkIn {
                    accept: ctl.swap || !pc_in.shadow_full,
                },
                feed,
            );
            self.weights.tick(
                cycle,
                WeightIn {
                    swap: ctl.swap,
                    byte: link.byte,
                    clear: link.rejected.is_some(),
                },
            );
            if let Some(record) = link.aborted {
                return Err(SimError::LinkAborted {
                    record: record as usize,
                    cycle,
                });
            }
            if ctl.stall {
                self.check_stall(cycle, stats.layers[ctl.step as usize].name);
            }

            // Activity.
            let step = ctl.step as usize;
            if !layer_live {
                stats.layers[step].start_cycle = cycle;
            }
            stall_cycles += ctl.stall as u64;
            passes += ctl.swap as u64;
            link_bytes += link.slot_done as u64;
            dsp_ops += conv.dsp_ops as u64;
            stats.records += link.finished.is_some() as u64;
            if ctl.layer_done {
                let cur = &mut stats.layers[step];
                cur.cycles = cycle + 1 - cur.start_cycle;
                cur.stall_cycles = std::mem::take(&mut stall_cycles);
                cur.passes = std::mem::take(&mut passes);
                cur.link_bytes = std::mem::take(&mut link_bytes);
                let conv_layer = &mut stats.layers[self.conv.layer()];
                conv_layer.dsp_ops += std::mem::take(&mut dsp_ops);
                conv_layer.bram_reads += std::mem::take(&mut conv_reads);
                conv_layer.bram_writes += std::mem::take(&mut conv_writes);
            }

            // Events.
            if !layer_live {
                obs.event(cycle, Event::LayerStart { layer: step });
            }
            layer_live = !ctl.layer_done;
            if ctl.stall != stalling {
                obs.event(
                    cycle,
                    if ctl.stall {
                        Event::StallStart { layer: step }
                    } else {
                        Event::StallEnd { layer: step }
                    },
                );
                stalling = ctl.stall;
            }
            if ctl.swap {
                obs.event(
                    cycle,
                    Event::PassStart {
                        layer: step,
                        pass: ctl.pass as usize,
                    },
                );
            }
            if ctl.pass_done {
                obs.event(
                    cycle,
                    Event::PassEnd {
                        layer: step,
                        pass: ctl.pass as usize,
                    },
                );
            }
            if let Some(record) = link.started {
                obs.event(
                    cycle,
                    Event::RecordStart {
                        record: record as usize,
                    },
                );
            }
            if let Some(record) = link.finished {
                obs.event(
                    cycle,
                    Event::RecordEnd {
                        record: record as usize,
                    },
                );
            }
            if ctl.layer_done {
                obs.event(cycle, Event::LayerEnd { layer: step });
                outputs.push(self.snapshot(step)?);
            }
            if O::CYCLES {
                let none = ReadReq::NONE;
                let rd = [conv.read, pool.read, up.read]
                    .into_iter()
                    .find(ReadReq::is_some)
                    .unwrap_or(none);
                let wr = [conv.write, pool.write, up.write]
                    .into_iter()
                    .find(WriteReq::is_some)
                    .unwrap_or(WriteReq::NONE);
                obs.cycle(&Probe {
                    cycle,
                    state: self.pc.state().code(),
                    layer: ctl.step,
                    pass: ctl.pass,
                    shadow_full: pc_in.shadow_full,
                    link_busy: self.link.busy() || link.finished.is_some(),
                    stall: ctl.stall,
                    rd_bank: rd.bank,
                    rd_addr: rd.addr,
                    rd_en: rd.planes as u32,
                    wr_bank: wr.bank,
                    wr_addr: wr.addr,
                    wr_en: wr.planes as u32,
                    dsp_valid: conv.dsp_valid,
                });
            }
            self.cycle += 1;
        }
        stats.cycles = self.cycle;
        Ok(Simulation { stats, outputs })
    }

    /// Cycles from now in which only the convolution unit acts ([`Stepping::Spans`]): a pass
    /// runs and does not end, no other unit works or starts, and the link neither starts a
    /// record nor ends a slot. 0 when this cycle is not one of them.
    #[inline(always)]
    fn quiet_cycles(&self) -> u64 {
        if !self.pc.in_pass() || self.pool.busy() || self.up.busy() {
            return 0;
        }
        let accept = !self.weights.shadow_full();
        self.conv.quiet_cycles().min(self.link.quiet_cycles(accept))
    }

    /// Cycles from now of a wait that goes on ([`Stepping::Spans`]): program control waits
    /// for the shadow register, every datapath unit idles, and the link is sending a record
    /// without ending a slot. 0 when this cycle is not one of them (a wait with nothing on the
    /// link takes the per-cycle loop, whose check refuses it).
    #[inline(always)]
    fn stall_quiet_cycles(&self) -> u64 {
        let idle = !self.conv.busy() && !self.pool.busy() && !self.up.busy();
        if !self.pc.waiting() || !idle || self.weights.shadow_full() || !self.link.busy() {
            return 0;
        }
        self.link.quiet_cycles(true)
    }

    /// `n` quiet cycles ([`Self::quiet_cycles`]): the convolution unit and its banks tick,
    /// the link counts its slot down by `n`; the unit's counters go to the layer's.
    #[inline(always)]
    fn quiet_span(
        &mut self,
        n: u64,
        dsp_ops: &mut u64,
        conv_reads: &mut u64,
        conv_writes: &mut u64,
    ) {
        let (source, dest) = (self.conv.source(), self.conv.dest());
        let end = self.cycle + n;
        if source != dest {
            let (lo, hi) = self.banks.split_at_mut(source.max(dest));
            let (src, dst) = if source < dest {
                (&mut lo[source], &mut hi[0])
            } else {
                (&mut hi[0], &mut lo[dest])
            };
            if let Some(act) = self.conv.span(n, self.weights.active(), src, dst) {
                *dsp_ops += act.dsp_ops;
                *conv_reads += act.reads;
                *conv_writes += act.writes;
                self.link.skip(n);
                self.cycle = end;
                return;
            }
        }
        for cycle in self.cycle..end {
            let conv = self.conv.tick(
                cycle,
                ConvIn {
                    start: None,
                    bus: self.banks[source].dout(),
                    weights: self.weights.active(),
                },
            );
            dispatch_one(&mut self.banks, cycle, &conv.read, &conv.write);
            *conv_reads += plane_count(conv.read.planes) as u64;
            *conv_writes += plane_count(conv.write.planes) as u64;
            *dsp_ops += conv.dsp_ops as u64;
        }
        self.link.skip(n);
        self.cycle = end;
    }

    /// A stall cycle: the record waited for must be on its way.
    #[inline(never)]
    fn check_stall(&self, cycle: u64, layer: &str) {
        if !self.link.busy() && !self.weights.shadow_full() {
            panic!("cycle {cycle}: {layer} waits for a record but the link has no more");
        }
    }

    /// Step 3 for the pooling and upsampling units, in the cycles either of them works or
    /// starts.
    #[inline(always)]
    fn tick_maps(
        &mut self,
        cycle: u64,
        pool_start: Option<MapStart>,
        up_start: Option<MapStart>,
    ) -> (MapOut, MapOut) {
        let pool = if self.pool.busy() || pool_start.is_some() {
            self.pool.tick(
                cycle,
                MapIn {
                    start: pool_start,
                    bus: self.banks[self.pool.source()].dout(),
                },
            )
        } else {
            MapOut::default()
        };
        let up = if self.up.busy() || up_start.is_some() {
            self.up.tick(
                cycle,
                MapIn {
                    start: up_start,
                    bus: self.banks[self.up.source()].dout(),
                },
            )
        } else {
            MapOut::default()
        };
        (pool, up)
    }
}

/// Step 4 when only the convolution unit may request: its read and its write, each to its
/// bank (one bank tick when both address the same bank); banks nobody addresses hold.
#[inline(always)]
fn dispatch_one(banks: &mut [BramBank], cycle: u64, read: &ReadReq, write: &WriteReq) {
    match (read.is_some(), write.is_some()) {
        (false, false) => {}
        (true, false) => banks[read.bank as usize].tick(cycle, &[*read], &[]),
        (false, true) => banks[write.bank as usize].tick(cycle, &[], &[*write]),
        (true, true) if read.bank == write.bank => {
            banks[read.bank as usize].tick(cycle, &[*read], &[*write]);
        }
        (true, true) => {
            banks[read.bank as usize].tick(cycle, &[*read], &[]);
            banks[write.bank as usize].tick(cycle, &[], &[*write]);
        }
    }
}

/// Step 4 in general: hand each bank the requests addressed to it and tick it; banks nobody
/// addresses hold. When only one unit requests (most pooling and upsampling cycles) this is
/// [`dispatch_one`] for it.
#[inline(never)]
fn dispatch(banks: &mut [BramBank], cycle: u64, reads: &[ReadReq; 3], writes: &[WriteReq; 3]) {
    let requests = |u: usize| reads[u].is_some() || writes[u].is_some();
    let only = match (requests(0), requests(1), requests(2)) {
        (false, false, false) => return,
        (true, false, false) => Some(0),
        (false, true, false) => Some(1),
        (false, false, true) => Some(2),
        _ => None,
    };
    if let Some(u) = only {
        return dispatch_one(banks, cycle, &reads[u], &writes[u]);
    }
    let mut targets = [u8::MAX; 6];
    let mut n = 0;
    let banks_of = reads
        .iter()
        .filter(|r| r.is_some())
        .map(|r| r.bank)
        .chain(writes.iter().filter(|w| w.is_some()).map(|w| w.bank));
    for bank in banks_of {
        if !targets[..n].contains(&bank) {
            targets[n] = bank;
            n += 1;
        }
    }
    for &bank in &targets[..n] {
        let mut r = [ReadReq::NONE; 3];
        let mut nr = 0;
        for x in reads.iter().filter(|x| x.is_some() && x.bank == bank) {
            r[nr] = *x;
            nr += 1;
        }
        let mut w = [WriteReq::NONE; 3];
        let mut nw = 0;
        for x in writes.iter().filter(|x| x.is_some() && x.bank == bank) {
            w[nw] = *x;
            nw += 1;
        }
        banks[bank as usize].tick(cycle, &r[..nr], &w[..nw]);
    }
}
