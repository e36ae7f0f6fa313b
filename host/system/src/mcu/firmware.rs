//! The microcontroller's cyclic firmware between the FPGA and the bus (Fast Reactive Grasping section III-A:
//! the STM32H753 "reports results to the robot's control PC over 100 Mbit/s EtherCAT at
//! 1 kHz"): it keeps the latest result of every finger with its frame sequence number,
//! capture time and latency, marks dropped frames and aborted inferences, applies the PC's
//! object-class selection to the loader, and hands the PC's grasp commands to the motors.
//! Between camera frames the values are held; every EtherCAT cycle reports their age.

use crate::ethercat::pdo::{
    FINGERS, FingerData, GraspCommand, Inputs, Outputs, errors, finger, status,
};
use crate::inference::FingerResult;

use super::Loader;

/// Firmware configuration.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct FirmwareConfig {
    /// A finger's DETECTED flag is set at this many positive pixels.
    pub detect_pixels: u16,
    /// Error bits stay set this long after their event, us (one camera period).
    pub error_hold_us: f64,
}

impl Default for FirmwareConfig {
    fn default() -> Self {
        Self {
            detect_pixels: 100,
            error_hold_us: 1e6 / 10.4,
        }
    }
}

#[derive(Clone, Copy, Debug, Default)]
struct Slot {
    data: FingerData,
    capture_us: f64,
}

/// The firmware state.
pub struct Firmware {
    config: FirmwareConfig,
    loader: Loader,
    fingers: [Slot; FINGERS],
    /// Last time each error bit's event happened.
    error_at: [Option<f64>; 16],
    retransmissions_seen: u64,
    command: GraspCommand,
    refused_class: Option<u8>,
}

impl Firmware {
    pub fn new(config: FirmwareConfig, loader: Loader) -> Self {
        Self {
            config,
            loader,
            fingers: [Slot::default(); FINGERS],
            error_at: [None; 16],
            retransmissions_seen: 0,
            command: GraspCommand::Hold,
            refused_class: None,
        }
    }

    pub fn loader(&self) -> &Loader {
        &self.loader
    }

    pub fn loader_mut(&mut self) -> &mut Loader {
        &mut self.loader
    }

    fn raise(&mut self, bit: u16, now_us: f64) {
        self.error_at[bit.trailing_zeros() as usize] = Some(now_us);
    }

    /// A finger's result from the FPGA.
    pub fn on_result(&mut self, r: &FingerResult) {
        let now = r.done_us;
        let retx = self.loader.stats().retransmissions;
        if retx > self.retransmissions_seen {
            self.retransmissions_seen = retx;
            self.raise(errors::LINK_RETRANSMIT, now);
        }
        if r.over_budget {
            self.raise(errors::OVER_BUDGET, now);
        }
        let slot = &mut self.fingers[r.finger];
        slot.capture_us = r.capture_us;
        let latency = (r.done_us - r.capture_us)
            .round()
            .clamp(0.0, u16::MAX as f64) as u16;
        slot.data = match r.positive {
            Some(count) => FingerData {
                positive: count.min(u16::MAX as u32) as u16,
                flags: finger::VALID
                    | if count >= self.config.detect_pixels as u32 {
                        finger::DETECTED
                    } else {
                        0
                    },
                age_ms: 0,
                seq: r.seq as u16,
                capture_us: r.capture_us as u32,
                latency_us: latency,
            },
            None => FingerData {
                positive: 0,
                flags: finger::VALID | finger::ABORTED,
                age_ms: 0,
                seq: r.seq as u16,
                capture_us: r.capture_us as u32,
                latency_us: latency,
            },
        };
        if r.positive.is_none() {
            self.raise(errors::LINK_ABORT, now);
        }
    }

    /// Frame `seq` of `finger` never arrived.
    pub fn on_drop(&mut self, finger_id: usize, seq: u32, capture_us: f64, now_us: f64) {
        let slot = &mut self.fingers[finger_id];
        slot.capture_us = capture_us;
        slot.data = FingerData {
            positive: 0,
            flags: finger::VALID | finger::DROPPED,
            age_ms: 0,
            seq: seq as u16,
            capture_us: capture_us as u32,
            latency_us: 0,
        };
        self.raise(errors::FRAME_DROP, now_us);
    }

    /// The outputs the PC wrote in this cycle; returns a new grasp command for the motors.
    pub fn on_outputs(&mut self, o: Outputs) -> Option<GraspCommand> {
        if self.loader.selected() == Some(o.class as u16) {
            self.refused_class = None;
        } else if self.refused_class != Some(o.class) {
            match self.loader.select(o.class as u16) {
                Ok(()) => self.refused_class = None,
                // A state, not an event: the bit stays set while the request stands.
                Err(_) => self.refused_class = Some(o.class),
            }
        }
        if o.command != self.command {
            self.command = o.command;
            return Some(o.command);
        }
        None
    }

    /// The inputs as the slave controller reads them at `now_us`.
    pub fn inputs(&self, now_us: f64) -> Inputs {
        let mut errs = 0u16;
        for (bit, at) in self.error_at.iter().enumerate() {
            if let Some(t) = at
                && now_us - t < self.config.error_hold_us
            {
                errs |= 1 << bit;
            }
        }
        if self.refused_class.is_some() {
            errs |= errors::UNKNOWN_OBJECT;
        }
        let fingers = std::array::from_fn(|f| {
            let s = &self.fingers[f];
            let mut d = s.data;
            if d.flags & finger::VALID != 0 {
                d.age_ms = ((now_us - s.capture_us) / 1_000.0).clamp(0.0, 255.0) as u8;
            }
            d
        });
        Inputs {
            cycle: 0,
            time_us: now_us as u32,
            class: self.loader.selected().map_or(0xff, |c| c as u8),
            status: if self.loader.selected().is_some() {
                status::WEIGHTS_READY
            } else {
                0
            } | if matches!(self.command, GraspCommand::Hold | GraspCommand::Open) {
                0
            } else {
                status::GRASPING
            },
            errors: errs,
            fingers,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcu::flash::tests::object;
    use crate::mcu::{FlashImage, LoaderConfig};

    fn firmware() -> Firmware {
        let flash =
            FlashImage::build(vec![object("ruler", 1), object("drill", 2)], 1 << 21).unwrap();
        Firmware::new(
            FirmwareConfig::default(),
            Loader::new(flash, LoaderConfig::default(), 1),
        )
    }

    #[test]
    fn values_are_held_with_their_age_and_unknown_classes_flagged() {
        let mut fw = firmware();
        let sel = |class| Outputs {
            class,
            command: GraspCommand::Hold,
            cycle: 0,
        };
        assert_eq!(fw.on_outputs(sel(1)), None);
        assert_eq!(fw.inputs(0.0).class, 1);
        let r = FingerResult {
            finger: 1,
            seq: 4,
            capture_us: 10_000.0,
            ready_us: 18_000.0,
            start_us: 18_000.0,
            done_us: 23_463.76,
            positive: Some(640),
            cycles: 273_188,
            over_budget: false,
            error: None,
        };
        fw.on_result(&r);
        let i = fw.inputs(60_000.0);
        assert_eq!(i.fingers[1].positive, 640);
        assert_eq!(i.fingers[1].age_ms, 50);
        assert_eq!(i.fingers[1].latency_us, 13_464);
        assert!(i.fingers[1].usable());
        assert!(!i.fingers[0].usable());
        fw.on_drop(1, 5, 106_000.0, 124_000.0);
        let i = fw.inputs(125_000.0);
        assert!(!i.fingers[1].usable());
        assert_eq!(i.errors, errors::FRAME_DROP);
        // An unknown class keeps the old selection and sets the error bit.
        fw.on_outputs(sel(9));
        let i = fw.inputs(131_000.0);
        assert_eq!(i.class, 1);
        assert!(i.errors & errors::UNKNOWN_OBJECT != 0);
        assert_eq!(fw.loader().stats().refused_selects, 1);
        assert_eq!(
            fw.on_outputs(Outputs {
                class: 1,
                command: GraspCommand::Catch,
                cycle: 0
            }),
            Some(GraspCommand::Catch)
        );
        assert_eq!(fw.inputs(133_000.0).errors & errors::UNKNOWN_OBJECT, 0);
    }
}
