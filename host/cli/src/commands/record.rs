//! `--record FILE.mcap` and `--pcap FILE` of the run commands (`docs/teleop/core.md`, sections
//! 6.3 and 6.6): both files are created before the run starts, so a path that cannot be written
//! fails at once, naming it. Each pipeline has its struct of typed channels (one field per
//! topic) and fills plain message structs it reuses; every message is stamped with the run's
//! simulated time.

use std::borrow::Cow;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use inhand_pcap::Capture;
use inhand_teleop::clock::Time;
use inhand_teleop::runtime::record::msg::{
    CompressedImage, Decision, FingerData, HandInputs, JointState, PixelCount, Points, ProcessData,
};
use inhand_teleop::runtime::record::{Channel, Recorder};
use inhand_teleop::transport::udp::Datagram;

/// `--record FILE.mcap`.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct RecordArgs {
    /// Record the run as an MCAP file (JSON messages with a JSON Schema per channel; opens in
    /// Foxglove, reads with the `mcap` Python package).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
}

/// `--pcap FILE` of the teleop runs that speak UDP.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct PcapArgs {
    /// Capture every UDP datagram of the run as a pcap file for Wireshark (Ethernet, IPv4 and
    /// UDP headers with 127.0.0.1 and the ports used; nanosecond times on the run's clock).
    #[arg(long, value_name = "FILE.pcap")]
    pub pcap: Option<PathBuf>,
}

/// The open output files.
pub struct Sinks {
    pub mcap: Option<Recorder>,
    pub pcap: Option<Capture>,
}

impl RecordArgs {
    /// Creates the recording and the capture `pcap` (before the run).
    pub fn open(&self, pcap: Option<&Path>) -> Result<Sinks> {
        let mcap = self
            .record
            .as_ref()
            .map(|p| Recorder::create(p).with_context(|| format!("--record {}", p.display())))
            .transpose()?;
        let pcap = pcap
            .map(|p| Capture::create(p).with_context(|| format!("--pcap {}", p.display())))
            .transpose()?;
        Ok(Sinks { mcap, pcap })
    }
}

impl Sinks {
    /// Closes both files (the MCAP's summary and footer, the capture's last packets).
    pub fn finish(self) -> Result<()> {
        if let Some(r) = self.mcap {
            let path = r.path().display().to_string();
            r.finish().with_context(|| format!("--record {path}"))?;
        }
        if let Some(c) = self.pcap {
            let path = c.path().to_path_buf();
            let stats = c
                .finish()
                .with_context(|| format!("--pcap {}", path.display()))?;
            if stats.ethernet_frames + stats.udp_datagrams == 0 {
                // An empty capture would read as a run that sent nothing on purpose.
                let _ = std::fs::remove_file(&path);
                bail!(
                    "--pcap {}: the run sent no packet to capture (removed)",
                    path.display()
                );
            }
        }
        Ok(())
    }

    /// A tap for the pipelines' datagrams: writes each into the capture (if any) at its time
    /// on the run's clock, keeping the first error for [`Sinks::tapped`].
    pub fn tap(&mut self) -> Tap<'_> {
        Tap::new(self.pcap.as_mut())
    }
}

/// Writes datagrams handed out by a run into a capture (see [`Sinks::tap`]).
pub struct Tap<'a> {
    capture: Option<&'a mut Capture>,
    error: Option<anyhow::Error>,
}

impl<'a> Tap<'a> {
    /// A tap into `capture` (none: every datagram is dropped), for a run that writes its
    /// recording while it runs and so borrows the sinks' fields apart.
    pub fn new(capture: Option<&'a mut Capture>) -> Tap<'a> {
        Tap {
            capture,
            error: None,
        }
    }

    /// One datagram at run time `t`; after a first error the rest are skipped.
    pub fn write(&mut self, t: Time, d: Datagram<'_>) {
        let Some(cap) = self.capture.as_deref_mut() else {
            return;
        };
        if self.error.is_some() {
            return;
        }
        let at = Duration::from_nanos(t.as_nanos());
        let r = match (d.from, d.to) {
            (SocketAddr::V4(from), SocketAddr::V4(to)) => cap
                .udp(at, from, to, d.bytes)
                .with_context(|| format!("--pcap {}", cap.path().display())),
            (from, to) => Err(anyhow::anyhow!(
                "--pcap {}: datagram {from} -> {to} is not IPv4",
                cap.path().display()
            )),
        };
        if let Err(e) = r {
            self.error = Some(e);
        }
    }

    /// The first error the writes met.
    pub fn done(self) -> Result<()> {
        self.error.map_or(Ok(()), Err)
    }
}

/// Seconds of run time as a clock time (negative or non-finite: the start).
pub fn seconds(t: f64) -> Time {
    if t.is_finite() && t > 0.0 {
        Time::from_nanos((t * 1e9).round() as u64)
    } else {
        Time::ZERO
    }
}

fn set(m: &mut JointState, values: &[f64]) {
    m.position.clear();
    m.position.extend_from_slice(values);
}

fn debug<T: std::fmt::Debug>(v: T) -> Cow<'static, str> {
    Cow::Owned(format!("{v:?}"))
}

/// The uHand run: the features the PC measured per landmark frame, the servo commands, the
/// servo shaft angles every tick and the command stage's state.
pub mod uhand {
    use super::*;
    use inhand_teleop_uhand::CHANNEL_NAMES;
    use inhand_teleop_uhand::rig::RunRecord;

    struct Channels {
        measured: Channel<JointState>,
        filtered: Channel<JointState>,
        command: Channel<JointState>,
        servos: Channel<JointState>,
        state: Channel<Decision>,
    }

    pub fn record(rec: &mut Recorder, run: &RunRecord) -> Result<()> {
        let names = CHANNEL_NAMES.join(",");
        let meta = [("names", names.as_str()), ("unit", "deg")];
        let mut c = Channels {
            measured: rec.channel("/uhand/operator/measured", &meta)?,
            filtered: rec.channel("/uhand/operator/filtered", &meta)?,
            command: rec.channel("/uhand/joint_command", &meta)?,
            servos: rec.channel("/uhand/joint_state", &meta)?,
            state: rec.channel("/uhand/decision", &[])?,
        };
        let mut j = JointState::default();
        let mut last = None;
        // The frames and the ticks merged in time order.
        let mut ticks = run.robot.iter().peekable();
        for f in &run.frames {
            while let Some((t, a)) = ticks.next_if(|(t, _)| *t < f.arrival_s) {
                set(&mut j, a);
                rec.log(&mut c.servos, seconds(*t), &j)?;
            }
            let t = seconds(f.arrival_s);
            set(&mut j, f.measured.as_ref().map_or(&[][..], |m| &m[..]));
            rec.log(&mut c.measured, t, &j)?;
            set(&mut j, f.filtered.as_ref().map_or(&[][..], |m| &m[..]));
            rec.log(&mut c.filtered, t, &j)?;
            set(&mut j, &f.command);
            rec.log(&mut c.command, t, &j)?;
            if last != Some(f.state) {
                last = Some(f.state);
                let d = Decision {
                    label: debug(f.state),
                    reason: f.missing.map_or(Cow::Borrowed(""), debug),
                };
                rec.log(&mut c.state, t, &d)?;
            }
        }
        for (t, a) in ticks {
            set(&mut j, a);
            rec.log(&mut c.servos, seconds(*t), &j)?;
        }
        Ok(())
    }
}

/// The Go1 run, written step by step: the base velocity and arm joint commands, the gripper,
/// the state machine and the gestures.
pub mod go1 {
    use super::*;
    use inhand_teleop_go1::pipeline::FrameRecord;
    use inhand_teleop_go1::state::Mode;

    pub struct Channels {
        base: Channel<JointState>,
        arm: Channel<JointState>,
        decision: Channel<Decision>,
        msg: JointState,
        mode: Option<Mode>,
        gripper: Option<bool>,
    }

    impl Channels {
        pub fn new(rec: &mut Recorder) -> Result<Self> {
            Ok(Channels {
                base: rec.channel(
                    "/go1/base_command",
                    &[("names", "forward,side,yaw"), ("unit", "m/s,m/s,rad/s")],
                )?,
                arm: rec.channel(
                    "/mycobot/joint_command",
                    &[("names", "J1,J2,J3,J4,J5,J6"), ("unit", "rad")],
                )?,
                decision: rec.channel("/go1/decision", &[])?,
                msg: JointState::default(),
                mode: None,
                gripper: None,
            })
        }

        pub fn write(&mut self, rec: &mut Recorder, r: &FrameRecord) -> Result<()> {
            let t = seconds(r.t_s);
            set(&mut self.msg, &r.cmd);
            rec.log(&mut self.base, t, &self.msg)?;
            set(&mut self.msg, &r.joints);
            rec.log(&mut self.arm, t, &self.msg)?;
            if let Some(g) = r.event {
                let d = Decision {
                    label: Cow::Borrowed(g.name()),
                    reason: Cow::Borrowed("gesture fired"),
                };
                rec.log(&mut self.decision, t, &d)?;
            }
            if self.mode != Some(r.mode) {
                self.mode = Some(r.mode);
                let d = Decision {
                    label: Cow::Borrowed(r.mode.name()),
                    reason: Cow::Borrowed("state"),
                };
                rec.log(&mut self.decision, t, &d)?;
            }
            if self.gripper != Some(r.gripper_closed) {
                self.gripper = Some(r.gripper_closed);
                let d = Decision {
                    label: Cow::Borrowed(if r.gripper_closed {
                        "gripper closed"
                    } else {
                        "gripper open"
                    }),
                    reason: Cow::Borrowed("gripper"),
                };
                rec.log(&mut self.decision, t, &d)?;
            }
            Ok(())
        }
    }
}

/// The LWR run: the eleven markers the camera side estimated (pixels), the LWR's and the
/// hand's joints, the end-effector target and the flange, the phases and grasps.
pub mod lwr {
    use super::*;
    use inhand_teleop_lwr::camera::MARKER_NAMES;
    use inhand_teleop_lwr::pipeline::RunReport;

    struct Channels {
        markers: Channel<Points>,
        arm: Channel<JointState>,
        hand: Channel<JointState>,
        ee: Channel<Points>,
        decision: Channel<Decision>,
    }

    pub fn record(rec: &mut Recorder, r: &RunReport) -> Result<()> {
        let names = MARKER_NAMES.join(",");
        let mut c = Channels {
            markers: rec.channel(
                "/lwr/operator/markers",
                &[
                    ("names", names.as_str()),
                    ("unit", "px"),
                    ("frame", "image"),
                ],
            )?,
            arm: rec.channel(
                "/lwr/joint_state",
                &[("names", "A1,A2,A3,A4,A5,A6,A7"), ("unit", "rad")],
            )?,
            hand: rec.channel("/lwr/hand/joint_state", &[("unit", "rad")])?,
            ee: rec.channel(
                "/lwr/ee",
                &[("names", "flange,target"), ("unit", "m"), ("frame", "base")],
            )?,
            decision: rec.channel("/lwr/decision", &[])?,
        };
        let mut pts = Points::default();
        let mut j = JointState::default();
        let mut last = None;
        for tick in &r.ticks {
            if let Some(f) = &tick.frame {
                let t = seconds(f.t_s);
                pts.points.clear();
                pts.points.extend(
                    f.camera
                        .markers
                        .iter()
                        .map(|m| [m.pixel[0], m.pixel[1], 0.0]),
                );
                pts.lost = false;
                rec.log(&mut c.markers, t, &pts)?;
                let now = (f.command.phase, f.command.grasp, f.command.quadrant);
                if last != Some(now) {
                    last = Some(now);
                    let d = Decision {
                        label: debug(f.command.phase),
                        reason: Cow::Owned(format!(
                            "grasp {}, quadrant {}",
                            f.command.grasp.map_or("none", |g| g.name()),
                            f.command.quadrant.map_or(0, |q| q.number())
                        )),
                    };
                    rec.log(&mut c.decision, t, &d)?;
                }
            }
            let o = &tick.robot;
            let t = seconds(o.t_s);
            set(&mut j, &o.joints);
            rec.log(&mut c.arm, t, &j)?;
            set(&mut j, &o.hand.joints);
            rec.log(&mut c.hand, t, &j)?;
            pts.points.clear();
            pts.points.push(o.flange_m);
            pts.points.extend(o.target_m);
            pts.lost = o.target_m.is_none();
            rec.log(&mut c.ee, t, &pts)?;
        }
        Ok(())
    }
}

/// The high-speed run: the six hand points the image PC sent (pixels), the hand's joints and
/// the controller's reference, the decided grasp.
pub mod highspeed {
    use super::*;
    use inhand_teleop_highspeed::pipeline::RunReport;

    struct Channels {
        points: Channel<Points>,
        joints: Channel<JointState>,
        reference: Channel<JointState>,
        decision: Channel<Decision>,
    }

    pub fn record(rec: &mut Recorder, r: &RunReport) -> Result<()> {
        let mut c = Channels {
            points: rec.channel(
                "/highspeed/operator/points",
                &[("unit", "px"), ("frame", "image")],
            )?,
            joints: rec.channel("/highspeed/joint_state", &[("unit", "rad")])?,
            reference: rec.channel("/highspeed/joint_command", &[("unit", "rad")])?,
            decision: rec.channel("/highspeed/decision", &[])?,
        };
        let mut pts = Points::default();
        let mut j = JointState::default();
        let mut last = None;
        for x in &r.records {
            // One frame per millisecond of the 1 kHz camera.
            let t = Time::from_millis(x.frame);
            pts.points.clear();
            if x.received {
                pts.points.extend(
                    x.points
                        .0
                        .iter()
                        .map(|p| [f64::from(p.x), f64::from(p.y), 0.0]),
                );
            }
            pts.lost = !x.received;
            rec.log(&mut c.points, t, &pts)?;
            set(&mut j, &x.theta);
            rec.log(&mut c.joints, t, &j)?;
            set(&mut j, &x.control.reference);
            rec.log(&mut c.reference, t, &j)?;
            if last != Some(x.decided) {
                last = Some(x.decided);
                let d = Decision {
                    label: x.decided.map_or(Cow::Borrowed("none"), debug),
                    reason: Cow::Owned(format!("tree {:?}, flags {:?}", x.raw, x.flags)),
                };
                rec.log(&mut c.decision, t, &d)?;
            }
        }
        Ok(())
    }
}

/// The in-hand experiments: per trial (one after the other on the clock, each starting where
/// the last ended) the five fingertip images (PNG), the pixel counts, the decoded process
/// data of every bus cycle and the trigger; the capture holds every EtherCAT frame sent and
/// returned.
pub mod scenario {
    use super::*;
    use inhand_scenario::system::RunLog;
    use inhand_system::ethercat::frame::FCS_BYTES;
    use inhand_system::ethercat::pdo::{FINGER_NAMES, FINGERS};

    pub struct Channels {
        images: [Channel<CompressedImage>; FINGERS],
        counts: Channel<PixelCount>,
        process_data: Channel<ProcessData>,
        trigger: Channel<Decision>,
    }

    const IMAGE_TOPICS: [&str; FINGERS] = [
        "/hand/camera/thumb",
        "/hand/camera/index",
        "/hand/camera/middle",
        "/hand/camera/ring",
        "/hand/camera/little",
    ];

    fn us(t: f64) -> Time {
        seconds(t * 1e-6)
    }

    impl Channels {
        pub fn new(rec: &mut Recorder) -> Result<Self> {
            let mut images = Vec::with_capacity(FINGERS);
            for topic in IMAGE_TOPICS {
                images.push(rec.channel(topic, &[])?);
            }
            Ok(Channels {
                images: images
                    .try_into()
                    .map_err(|_| anyhow::anyhow!("five image channels"))?,
                counts: rec.channel("/hand/pixel_counts", &[])?,
                process_data: rec.channel("/hand/ethercat", &[])?,
                trigger: rec.channel("/hand/trigger", &[])?,
            })
        }
    }

    /// Writes the trials' logs, trial after trial; returns nothing but errors.
    pub fn write(sinks: &mut Sinks, logs: &[RunLog]) -> Result<()> {
        let mut channels = sinks.mcap.as_mut().map(Channels::new).transpose()?;
        let mut offset_us = 0.0;
        for log in logs {
            if let (Some(rec), Some(c)) = (sinks.mcap.as_mut(), channels.as_mut()) {
                trial(rec, c, log, offset_us)?;
            }
            if let Some(cap) = sinks.pcap.as_mut() {
                for b in &log.cycles {
                    let at = |t: f64| Duration::from_secs_f64((offset_us + t).max(0.0) * 1e-6);
                    cap.ethernet(at(b.sent_us), &b.sent[..b.sent.len() - FCS_BYTES])?;
                    if let Some(f) = &b.returned
                        && f.len() >= 14 + FCS_BYTES
                    {
                        cap.ethernet(at(b.returned_us), &f[..f.len() - FCS_BYTES])?;
                    }
                }
            }
            // The next trial starts one bus cycle after this one's end.
            offset_us += log.end_us + 1000.0;
        }
        Ok(())
    }

    /// One run's log, its times shifted by `offset` (us).
    pub fn trial(rec: &mut Recorder, c: &mut Channels, log: &RunLog, offset: f64) -> Result<()> {
        let mut img = CompressedImage {
            format: Cow::Borrowed("png"),
            ..Default::default()
        };
        // Images and counts in the order of their results (the order they were computed).
        for r in &log.results {
            if let Some((_, _, image)) = log
                .images
                .iter()
                .find(|(f, s, _)| *f == r.finger && *s == r.seq)
            {
                let t = us(offset + r.ready_us);
                img.timestamp = t.into();
                img.frame_id = Cow::Borrowed(FINGER_NAMES[r.finger]);
                img.set_data(&inhand_render::png(&quant::image::planes_to_rgb(image)));
                rec.log(&mut c.images[r.finger], t, &img)?;
            }
            let count = PixelCount {
                finger: Cow::Borrowed(FINGER_NAMES[r.finger]),
                seq: r.seq,
                positive: r.positive,
                over_budget: r.over_budget,
                latency_us: r.latency_us().max(0.0),
            };
            rec.log(&mut c.counts, us(offset + r.done_us), &count)?;
        }
        let mut pd = ProcessData::default();
        for b in &log.cycles {
            pd.out_class = b.outputs.class;
            pd.out_command = debug(b.outputs.command);
            pd.out_cycle = b.outputs.cycle;
            pd.inputs = b.inputs.map(|i| HandInputs {
                cycle: i.cycle,
                time_us: i.time_us,
                class: i.class,
                status: i.status,
                errors: i.errors,
                fingers: i
                    .fingers
                    .iter()
                    .zip(FINGER_NAMES)
                    .map(|(f, name)| FingerData {
                        finger: Cow::Borrowed(name),
                        positive: f.positive,
                        flags: f.flags,
                        age_ms: f.age_ms,
                        seq: f.seq,
                        capture_us: f.capture_us,
                        latency_us: f.latency_us,
                    })
                    .collect(),
            });
            rec.log(&mut c.process_data, us(offset + b.returned_us), &pd)?;
        }
        if let Some(t) = &log.trigger {
            let d = Decision {
                label: Cow::Borrowed("trigger"),
                reason: Cow::Owned(format!(
                    "decided at {:.0} us, delivered {}",
                    t.decided_us,
                    t.delivered_us
                        .map_or_else(|| "never".to_string(), |d| format!("at {d:.0} us"))
                )),
            };
            rec.log(&mut c.trigger, us(offset + t.decided_us), &d)?;
        }
        Ok(())
    }
}
