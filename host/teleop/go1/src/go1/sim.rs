//! A simulated Go1 that speaks the SDK's bytes on loopback UDP. [`Go1Robot`] is the robot
//! itself, one unit with no I/O: it decodes each `HighCmd` (a bad CRC or a malformed packet is
//! dropped and counted; the last valid command stays), clamps the commanded body velocity to its
//! limits, follows it with a first-order lag and an acceleration bound, integrates a planar pose,
//! and zeroes its target when its watchdog has seen no valid command for a while. [`Go1Sim`]
//! puts it behind a UDP port (the SDK's 8082 by default) and sends a `HighState` back for each
//! state period. The quadruped-with-arm paper (Sec. 4.3) walks a real Go1; the plant model and
//! its parameters are assumptions, listed with their reasons in `docs/teleop/go1.md`, section
//! 7.1. Two fault modes reproduce what the paper's setup can suffer: a firmware that ignores
//! high-level commands, and a robot that sends no `HighState`.

use std::net::SocketAddr;
use std::time::Duration;

use inhand_teleop::clock::Time;
use inhand_teleop::transport::udp::{DatagramLimit, UdpReceiver};
use serde::{Deserialize, Serialize};

use super::highcmd::{GaitType, HIGH_CMD_LEN, HighCmd, Mode};
use super::highstate::HighState;
use super::{DatagramOut, Go1Error};

/// The simulated robot's parameters, as given.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Go1Params {
    /// Forward speed limit, m/s.
    pub max_forward: f64,
    /// Sideways speed limit, m/s.
    pub max_side: f64,
    /// Yaw-rate limit, rad/s.
    pub max_yaw: f64,
    /// Time constant of the velocity lag, s.
    pub tau_s: f64,
    /// Bound on the linear acceleration, m/s^2.
    pub max_accel: f64,
    /// Bound on the yaw acceleration, rad/s^2.
    pub max_yaw_accel: f64,
    /// No valid command for this long: the target velocity becomes zero.
    pub watchdog_ms: u64,
    /// One `HighState` per this period.
    pub state_period_us: u64,
}

impl Default for Go1Params {
    fn default() -> Self {
        Go1Params {
            max_forward: 1.0,
            max_side: 0.6,
            max_yaw: 2.0,
            tau_s: 0.25,
            max_accel: 1.0,
            max_yaw_accel: 4.0,
            watchdog_ms: 200,
            state_period_us: 2_000,
        }
    }
}

/// [`Go1Params`] checked: every value finite and positive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Go1SimConfig(Go1Params);

impl Go1SimConfig {
    pub fn new(p: Go1Params) -> Result<Self, Go1Error> {
        for (field, v) in [
            ("max_forward", p.max_forward),
            ("max_side", p.max_side),
            ("max_yaw", p.max_yaw),
            ("tau_s", p.tau_s),
            ("max_accel", p.max_accel),
            ("max_yaw_accel", p.max_yaw_accel),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 100.0) {
                return Err(Go1Error::Setting {
                    field,
                    value: v,
                    reason: "must be over 0 and at most 100",
                });
            }
        }
        for (field, v) in [
            ("watchdog_ms", p.watchdog_ms.saturating_mul(1000)),
            ("state_period_us", p.state_period_us),
        ] {
            if v == 0 || v > 10_000_000 {
                return Err(Go1Error::Setting {
                    field,
                    value: v as f64,
                    reason: "must be over 0 and at most 10 s",
                });
            }
        }
        Ok(Go1SimConfig(p))
    }

    pub fn params(&self) -> &Go1Params {
        &self.0
    }
}

/// Fault modes of the simulated robot (`docs/teleop/go1.md`, section 9).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Go1Faults {
    /// Accept and count commands but never move (an SDK/firmware mismatch).
    pub ignore_commands: bool,
    /// Send no `HighState`.
    pub mute: bool,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Go1SimStats {
    pub received: u64,
    pub accepted: u64,
    pub bad_crc: u64,
    pub malformed: u64,
    pub watchdog_stops: u64,
    pub states_sent: u64,
    pub state_send_errors: u64,
}

/// Planar pose and body velocity of the simulated robot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Go1Pose {
    /// m, world frame.
    pub x: f64,
    pub y: f64,
    /// rad, counter-clockwise positive.
    pub yaw: f64,
    /// Body-frame forward, side velocity, m/s, and yaw rate, rad/s.
    pub forward: f64,
    pub side: f64,
    pub yaw_rate: f64,
}

/// The robot without I/O.
#[derive(Clone, Debug)]
pub struct Go1Robot {
    config: Go1SimConfig,
    faults: Go1Faults,
    command: Option<HighCmd>,
    last_valid: Option<Time>,
    stopped_by_watchdog: bool,
    last_step: Option<Time>,
    pose: Go1Pose,
    stats: Go1SimStats,
}

fn approach(v: f64, target: f64, dt: f64, tau: f64, max_rate: f64) -> f64 {
    let lag = (target - v) * (1.0 - (-dt / tau).exp());
    v + lag.clamp(-max_rate * dt, max_rate * dt)
}

impl Go1Robot {
    pub fn new(config: Go1SimConfig, faults: Go1Faults) -> Self {
        Go1Robot {
            config,
            faults,
            command: None,
            last_valid: None,
            stopped_by_watchdog: false,
            last_step: None,
            pose: Go1Pose::default(),
            stats: Go1SimStats::default(),
        }
    }

    /// One datagram as it arrived at `now`.
    pub fn receive(&mut self, now: Time, bytes: &[u8]) {
        self.stats.received += 1;
        match HighCmd::decode(bytes) {
            Ok(cmd) => {
                self.stats.accepted += 1;
                self.command = Some(cmd);
                self.last_valid = Some(now);
                self.stopped_by_watchdog = false;
            }
            Err(Go1Error::Crc { .. }) => self.stats.bad_crc += 1,
            Err(_) => self.stats.malformed += 1,
        }
    }

    fn target(&mut self, now: Time) -> (f64, f64, f64) {
        let p = self.config.params();
        let fresh = self
            .last_valid
            .is_some_and(|t| now.saturating_since(t) < Duration::from_millis(p.watchdog_ms));
        if !fresh && self.last_valid.is_some() && !self.stopped_by_watchdog {
            self.stopped_by_watchdog = true;
            self.stats.watchdog_stops += 1;
        }
        match self.command {
            Some(c)
                if fresh && !self.faults.ignore_commands && c.spec().mode == Mode::VelocityWalk =>
            {
                let (f, s, w) = c.body_velocity();
                (
                    f64::from(f).clamp(-p.max_forward, p.max_forward),
                    f64::from(s).clamp(-p.max_side, p.max_side),
                    f64::from(w).clamp(-p.max_yaw, p.max_yaw),
                )
            }
            _ => (0.0, 0.0, 0.0),
        }
    }

    /// Runs the plant to `now`.
    pub fn step(&mut self, now: Time) {
        let (tf, ts, tw) = self.target(now);
        let dt = self
            .last_step
            .map_or(0.0, |t| now.saturating_since(t).as_secs_f64());
        self.last_step = Some(now);
        if dt <= 0.0 {
            return;
        }
        let p = *self.config.params();
        let q = &mut self.pose;
        // Sub-steps of at most 1 ms keep the integration the same whatever the tick.
        let n = (dt / 1e-3).ceil().max(1.0);
        let h = dt / n;
        for _ in 0..n as u64 {
            q.forward = approach(q.forward, tf, h, p.tau_s, p.max_accel);
            q.side = approach(q.side, ts, h, p.tau_s, p.max_accel);
            q.yaw_rate = approach(q.yaw_rate, tw, h, p.tau_s, p.max_yaw_accel);
            let (s, c) = q.yaw.sin_cos();
            q.x += (c * q.forward - s * q.side) * h;
            q.y += (s * q.forward + c * q.side) * h;
            q.yaw = (q.yaw + q.yaw_rate * h + std::f64::consts::PI)
                .rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
        }
    }

    /// The `HighState` of the robot now.
    pub fn state(&self) -> HighState {
        let q = &self.pose;
        let walking = self
            .command
            .is_some_and(|c| c.spec().mode == Mode::VelocityWalk)
            && !self.stopped_by_watchdog
            && !self.faults.ignore_commands;
        let (s, c) = (q.yaw / 2.0).sin_cos();
        let mut st = HighState {
            mode: if walking {
                Mode::VelocityWalk as u8
            } else {
                Mode::Idle as u8
            },
            gait_type: if walking {
                GaitType::Trot
            } else {
                GaitType::Idle
            },
            position: [q.x as f32, q.y as f32, 0.0],
            velocity: [q.forward as f32, q.side as f32, q.yaw_rate as f32],
            yaw_speed: q.yaw_rate as f32,
            ..HighState::default()
        };
        st.imu.quaternion = [c as f32, 0.0, 0.0, s as f32];
        st.imu.rpy = [0.0, 0.0, q.yaw as f32];
        st.imu.gyroscope = [0.0, 0.0, q.yaw_rate as f32];
        st
    }

    pub fn pose(&self) -> Go1Pose {
        self.pose
    }

    /// The last valid command, if any.
    pub fn command(&self) -> Option<&HighCmd> {
        self.command.as_ref()
    }

    pub fn faults(&self) -> Go1Faults {
        self.faults
    }

    pub fn set_faults(&mut self, faults: Go1Faults) {
        self.faults = faults;
    }

    pub fn stats(&self) -> Go1SimStats {
        self.stats
    }
}

/// The simulated Go1 on a loopback UDP port.
#[derive(Debug)]
pub struct Go1Sim<O> {
    robot: Go1Robot,
    rx: UdpReceiver,
    state_out: O,
    buf: Vec<u8>,
    next_state: Option<Time>,
    /// The last `HighState` sent.
    state: Vec<u8>,
}

impl<O: DatagramOut> Go1Sim<O> {
    /// Binds `bind` (a loopback address; port 0 picks one) and sends `HighState` to
    /// `state_out` (the real robot answers the sender's address; the core's UDP receiver does
    /// not report it, so the client's state port is given here).
    pub fn bind(
        bind: SocketAddr,
        config: Go1SimConfig,
        faults: Go1Faults,
        state_out: O,
    ) -> Result<Self, Go1Error> {
        // Datagrams up to four HighCmds long reach the decoder (which counts them as
        // malformed); the receiver counts longer ones as oversize.
        let limit = DatagramLimit::new(HIGH_CMD_LEN * 4)?;
        let rx = UdpReceiver::bind(bind, limit)?;
        Ok(Go1Sim {
            robot: Go1Robot::new(config, faults),
            rx,
            state_out,
            buf: Vec::new(),
            next_state: None,
            state: Vec::new(),
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.rx.local_addr()
    }

    /// Takes every datagram waiting, runs the plant to `now` and sends the state when due;
    /// true when it sent one ([`Go1Sim::state_bytes`]).
    pub fn tick(&mut self, now: Time) -> Result<bool, Go1Error> {
        while self.rx.try_recv(&mut self.buf)? {
            self.robot.receive(now, &self.buf);
        }
        self.robot.step(now);
        let period = Duration::from_micros(self.robot.config.params().state_period_us);
        if self.next_state.is_none_or(|t| now >= t) {
            self.next_state = Some(now.saturating_add(period));
            if !self.robot.faults.mute {
                self.state = self.robot.state().encode()?;
                match self.state_out.send_at(now, &self.state) {
                    Ok(()) => {
                        self.robot.stats.states_sent += 1;
                        return Ok(true);
                    }
                    Err(_) => self.robot.stats.state_send_errors += 1,
                }
            }
        }
        Ok(false)
    }

    /// The last `HighState` packet sent.
    pub fn state_bytes(&self) -> &[u8] {
        &self.state
    }

    pub fn state_out(&self) -> &O {
        &self.state_out
    }

    pub fn robot(&self) -> &Go1Robot {
        &self.robot
    }

    pub fn robot_mut(&mut self) -> &mut Go1Robot {
        &mut self.robot
    }

    pub fn state_out_mut(&mut self) -> &mut O {
        &mut self.state_out
    }
}
