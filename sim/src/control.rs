//! Program control (Fast Reactive Grasping section III-C and Fig. 4: "enables and parametrizes the processing
//! units and manages memory and interface accesses"; design.md section 5): a state machine that
//! walks the fixed layer program.
//!
//! - A convolution layer is one pass per output feature. Before each pass the control waits in
//!   `WaitShadow` until the shadow weight register is full; the cycle it sees it full is the
//!   pass's first cycle, in which it swaps the registers (which frees the shadow for the link's
//!   prefetch) and starts the convolution unit. Cycles spent waiting are IO-stall cycles.
//! - In the last cycle of a layer (a registered decode of the busy unit's counters) it swaps
//!   the read and write banks and, if the next layer is a pooling or upsampling layer, starts
//!   that unit so its first read address is latched at the same edge. A convolution layer
//!   after it begins with `WaitShadow` on the next cycle.
//!
//! So no cycle is lost between layers and the link keeps loading records across layer
//! boundaries whenever the shadow is free.

use crate::conv::ConvStart;
use crate::error::{Result, SimError};
use crate::pool::MapStart;
use crate::program::{Source, Step, StepKind};

/// State of the program control.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PcState {
    WaitShadow { step: usize, pass: usize },
    Conv { step: usize, pass: usize },
    Pool { step: usize },
    Upsample { step: usize },
    Done,
}

impl PcState {
    /// A small code for waveforms: 0 wait, 1 conv, 2 pool, 3 upsample, 4 done.
    pub fn code(&self) -> u8 {
        match self {
            PcState::WaitShadow { .. } => 0,
            PcState::Conv { .. } => 1,
            PcState::Pool { .. } => 2,
            PcState::Upsample { .. } => 3,
            PcState::Done => 4,
        }
    }
}

/// Registered status of the other units, sampled at the start of the cycle.
#[derive(Clone, Copy, Debug, Default)]
pub struct PcIn {
    pub shadow_full: bool,
    pub conv_last: bool,
    pub pool_last: bool,
    pub up_last: bool,
}

/// A unit start command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    Conv(ConvStart),
    Pool(MapStart),
    Upsample(MapStart),
}

/// Control signals of one cycle.
#[derive(Clone, Copy, Debug, Default)]
pub struct PcOut {
    /// Layer this cycle belongs to.
    pub step: u8,
    /// Pass of a convolution layer (0 otherwise).
    pub pass: u8,
    /// Waiting for the shadow register.
    pub stall: bool,
    /// Swap the weight registers at this edge.
    pub swap: bool,
    /// Start a unit at this edge.
    pub start: Option<Start>,
    /// A convolution pass ends with this cycle.
    pub pass_done: bool,
    /// The layer ends with this cycle.
    pub layer_done: bool,
}

/// The program control.
#[derive(Clone, Debug)]
pub struct ProgramControl {
    steps: Vec<Step>,
    camera_bank: usize,
    first_work_bank: usize,
    state: PcState,
}

impl ProgramControl {
    /// The control for a program of at most 255 layers of at most 255 passes each, with at
    /// most 253 camera banks (layers, passes and banks are numbered with 8 bits).
    pub fn new(steps: &[Step], camera_banks: usize) -> Result<Self> {
        let limit = u8::MAX as usize;
        let detail = if steps.len() > limit {
            Some(format!("{} layers, at most {limit}", steps.len()))
        } else if let Some(s) = steps.iter().find(|s| s.passes() > limit) {
            Some(format!(
                "{} has {} passes, at most {limit}",
                s.name,
                s.passes()
            ))
        } else if camera_banks > limit - 2 {
            Some(format!(
                "{camera_banks} camera banks, at most {}",
                limit - 2
            ))
        } else {
            None
        };
        if let Some(detail) = detail {
            return Err(SimError::Unit {
                unit: "program control",
                detail,
            });
        }
        Ok(Self {
            steps: steps.to_vec(),
            camera_bank: 0,
            first_work_bank: camera_banks,
            state: PcState::WaitShadow { step: 0, pass: 0 },
        })
    }

    /// Reset to the start of the program, reading camera bank `camera`.
    pub fn reset(&mut self, camera: usize) {
        self.camera_bank = camera;
        self.state = PcState::WaitShadow { step: 0, pass: 0 };
    }

    #[inline]
    pub fn state(&self) -> PcState {
        self.state
    }

    /// A convolution pass runs (the state in which [`Self::tick`] only reports where it is
    /// until the unit's last cycle).
    #[inline]
    pub fn in_pass(&self) -> bool {
        matches!(self.state, PcState::Conv { .. })
    }

    /// Waiting for the shadow register before a pass.
    #[inline]
    pub fn waiting(&self) -> bool {
        matches!(self.state, PcState::WaitShadow { .. })
    }

    #[inline]
    pub fn done(&self) -> bool {
        self.state == PcState::Done
    }

    /// Bank that `step` reads.
    pub fn source_bank(&self, step: &Step) -> usize {
        match step.source {
            Source::Camera => self.camera_bank,
            Source::Work(i) => self.first_work_bank + i,
        }
    }

    /// Bank that `step` writes.
    pub fn dest_bank(&self, step: &Step) -> usize {
        self.first_work_bank + step.dest
    }

    fn map_start(&self, index: usize) -> MapStart {
        let s = &self.steps[index];
        MapStart {
            layer: index as u8,
            source_bank: self.source_bank(s) as u8,
            dest_bank: self.dest_bank(s) as u8,
            planes: s.input.c as u8,
            height: s.input.h as u32,
            width: s.input.w as u32,
        }
    }

    /// The shadow is full: swap the registers and start pass `pass` of layer `step`.
    #[inline]
    fn start_pass(&mut self, step: usize, pass: usize, out: &mut PcOut) {
        let s = &self.steps[step];
        out.swap = true;
        out.start = Some(Start::Conv(ConvStart {
            layer: step as u8,
            feature: pass as u8,
            cin: s.input.c as u8,
            relu: matches!(s.kind, StepKind::Conv { relu: true }),
            source_bank: self.source_bank(s) as u8,
            dest_bank: self.dest_bank(s) as u8,
            height: s.input.h as u32,
            width: s.input.w as u32,
        }));
        self.state = PcState::Conv { step, pass };
    }

    /// The last cycle of pass `pass` of layer `step`: wait for the next record, or leave the
    /// layer.
    #[inline]
    fn end_pass(&mut self, step: usize, pass: usize, out: &mut PcOut) {
        out.pass_done = true;
        if pass + 1 < self.steps[step].passes() {
            self.state = PcState::WaitShadow {
                step,
                pass: pass + 1,
            };
        } else {
            self.next_layer(step, out);
        }
    }

    /// Leave layer `step` at this edge: swap banks, enter the next layer.
    #[inline]
    fn next_layer(&mut self, step: usize, out: &mut PcOut) {
        out.layer_done = true;
        let n = step + 1;
        self.state = match self.steps.get(n).map(|s| s.kind) {
            None => PcState::Done,
            Some(StepKind::Conv { .. }) => PcState::WaitShadow { step: n, pass: 0 },
            Some(StepKind::Pool) => {
                out.start = Some(Start::Pool(self.map_start(n)));
                PcState::Pool { step: n }
            }
            Some(StepKind::Upsample) => {
                out.start = Some(Start::Upsample(self.map_start(n)));
                PcState::Upsample { step: n }
            }
        };
    }

    /// One clock edge.
    #[inline(always)]
    pub fn tick(&mut self, cycle: u64, input: PcIn) -> PcOut {
        // A running convolution pass that does not end this cycle (most cycles) only reports
        // where it is.
        if let PcState::Conv { step, pass } = self.state
            && !input.conv_last
        {
            return PcOut {
                step: step as u8,
                pass: pass as u8,
                ..PcOut::default()
            };
        }
        self.transition(cycle, input)
    }

    /// [`Self::tick`] in every other cycle: waiting, the end of a pass, pooling, upsampling.
    #[inline(never)]
    fn transition(&mut self, cycle: u64, input: PcIn) -> PcOut {
        let mut out = PcOut::default();
        match self.state {
            PcState::WaitShadow { step, pass } => {
                out.step = step as u8;
                out.pass = pass as u8;
                if input.shadow_full {
                    self.start_pass(step, pass, &mut out);
                } else {
                    out.stall = true;
                }
            }
            PcState::Conv { step, pass } => {
                out.step = step as u8;
                out.pass = pass as u8;
                if input.conv_last {
                    self.end_pass(step, pass, &mut out);
                }
            }
            PcState::Pool { step } => {
                out.step = step as u8;
                if input.pool_last {
                    self.next_layer(step, &mut out);
                }
            }
            PcState::Upsample { step } => {
                out.step = step as u8;
                if input.up_last {
                    self.next_layer(step, &mut out);
                }
            }
            PcState::Done => {
                panic!("cycle {cycle}: program control ticked after the program ended")
            }
        }
        out
    }
}
