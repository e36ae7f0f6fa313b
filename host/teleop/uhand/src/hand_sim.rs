//! The hand on the bench: the firmware's C code on the host, its TWI writes on the simulated
//! I2C bus to the simulated PCA9685, and one simulated servo per output (PCA9685 channel n
//! drives servo n: thumb, index, middle, ring, little, wrist). Serial bytes in, servo angles and
//! reply bytes out.
//!
//! This is the robot side of the MediaPipe-to-uHand paper's pipeline (MDPI *Technologies*
//! 2025, Sec. 3: Arduino Uno, PCA9685, six servos); `docs/teleop/uhand.md`, sections 3-5.

use thiserror::Error;

use crate::CHANNELS;
use crate::firmware::{Bus, Firmware, FirmwareConfig, FirmwareError, FirmwareInput, TwiWrite};
use crate::pca9685::{ChannelOutput, Pca9685Config, Pca9685Output, Pca9685Sim};
use crate::servo::{ServoConfig, ServoInput, ServoLoad, ServoSignal, ServoSim};

/// Errors of the assembled hand.
#[derive(Debug, Error)]
pub enum HandSimError {
    #[error(transparent)]
    Firmware(#[from] FirmwareError),
    #[error("the bus device is at {bus:?} but the simulated PCA9685 answers at 0x{pca:02X}")]
    Address { bus: Option<u8>, pca: u8 },
}

/// Everything the bench is made of.
#[derive(Clone, Debug)]
pub struct HandSimConfig {
    pub firmware: FirmwareConfig,
    pub bus: Bus,
    pub pca: Pca9685Config,
    pub servo: ServoConfig,
    /// Where the servos rest at power-on, degrees.
    pub initial_deg: [f64; CHANNELS],
}

/// Input of one step.
#[derive(Clone, Copy, Debug)]
pub struct HandInput<'a> {
    /// Bytes the PC sends now.
    pub rx: &'a [u8],
    pub dt_us: u64,
    pub load: [ServoLoad; CHANNELS],
}

/// Output of one step.
#[derive(Clone, Debug)]
pub struct HandOutput {
    pub tx: Vec<u8>,
    pub angles_deg: [f64; CHANNELS],
    /// The PCA9685's outputs 0..=5 at the end of the step.
    pub outputs: [ChannelOutput; CHANNELS],
    pub twi: Vec<TwiWrite>,
}

/// Firmware -> I2C -> PCA9685 -> servos.
pub struct HandSim {
    firmware: Firmware,
    pca: Pca9685Sim,
    servos: [ServoSim; CHANNELS],
}

impl HandSim {
    pub fn new(config: &HandSimConfig) -> Result<Self, HandSimError> {
        if config.bus.device.is_some_and(|a| a != config.pca.addr()) {
            return Err(HandSimError::Address {
                bus: config.bus.device,
                pca: config.pca.addr(),
            });
        }
        Ok(HandSim {
            firmware: Firmware::new(&config.firmware, &config.bus)?,
            pca: Pca9685Sim::new(config.pca),
            servos: config.initial_deg.map(|a| ServoSim::new(config.servo, a)),
        })
    }

    pub fn pca(&self) -> &Pca9685Sim {
        &self.pca
    }

    /// The hand's clock: microseconds since its firmware booted.
    pub fn time_us(&self) -> u64 {
        self.firmware.time_us()
    }

    pub fn firmware_mut(&mut self) -> &mut Firmware {
        &mut self.firmware
    }

    fn drive(
        &mut self,
        out: &Pca9685Output,
        now_us: u64,
        load: &[ServoLoad; CHANNELS],
    ) -> [f64; CHANNELS] {
        let mut angles = [0.0; CHANNELS];
        for (ch, (servo, angle)) in self.servos.iter_mut().zip(angles.iter_mut()).enumerate() {
            *angle = servo
                .tick(ServoInput {
                    now_us,
                    signal: ServoSignal::from_output(out.timing, out.channels[ch]),
                    load: load[ch],
                })
                .angle_deg;
        }
        angles
    }

    pub fn tick(&mut self, input: HandInput<'_>) -> HandOutput {
        let fw = self.firmware.tick(FirmwareInput {
            rx: input.rx,
            dt_us: input.dt_us,
        });
        // Each write changes the outputs at its STOP: the servos see the old outputs until then.
        for w in &fw.twi {
            let before = self.pca.output(w.end_us);
            self.drive(&before, w.end_us, &input.load);
            self.pca.apply(w);
        }
        let now = self.firmware.time_us().max(fw.now_us);
        let out = self.pca.output(now);
        let angles_deg = self.drive(&out, now, &input.load);
        let mut outputs = [ChannelOutput::Off; CHANNELS];
        outputs.copy_from_slice(&out.channels[..CHANNELS]);
        HandOutput {
            tx: fw.tx,
            angles_deg,
            outputs,
            twi: fw.twi,
        }
    }
}
