//! The pipeline runtime: stages with private state and `process(clock, input) -> output`,
//! run by a [`Runner`] that stamps, records and times every stage boundary, so that every run
//! can be recorded and replayed bit for bit.
//!
//! A pipeline is ordinary typed code: its configuration picks the variant of each slot (a
//! boxed [`Stage`] such as the filter kind), and its `tick` calls the runner once per stage in
//! one fixed order on one clock. A [`Port`] is a typed handle on one boundary, declared once;
//! nothing is looked up by name while the pipeline runs. The design follows copper-rs (`cu29`):
//! tasks with private state, one robot clock that a simulation drives, every message logged
//! with its time, replay that re-runs the tasks on the logged inputs; why the crate itself is
//! not used is in `docs/teleop/core.md`, section 6.1.
//!
//! Modes: *live* (nothing kept but latencies), *record* (every boundary's message written to
//! an MCAP file, [`record`]), *replay* (sources give back their recorded messages, every other
//! stage runs and its output must equal the recording byte for byte, else an error names the
//! topic and tick). The MediaPipe-to-uHand paper (Sec. 5) compares human and robot angle
//! traces of four subjects; replay is what lets such a run be examined again exactly.

pub mod latency;
pub mod record;

use std::marker::PhantomData;
use std::path::Path;
use std::time::Duration;

use serde::Serialize;
use serde::de::DeserializeOwned;
use thiserror::Error;

use crate::clock::{Clock, Time};
use latency::{LatencyBook, LatencyReport};
use record::{RecordError, Recorder, Recording, TICK_TOPIC};

/// One processing step with private state.
pub trait Stage {
    type Input;
    type Output;

    /// Turns one input into one output at the clock's time.
    fn process(&mut self, clock: &dyn Clock, input: Self::Input) -> Self::Output;

    /// Latency that the stage's output carries by the stage's nature, beyond its compute
    /// time (a filter's modelled lag, a frame's time on the wire); zero unless said.
    fn attached_latency(&self) -> Duration {
        Duration::ZERO
    }
}

impl<S: Stage + ?Sized> Stage for Box<S> {
    type Input = S::Input;
    type Output = S::Output;

    fn process(&mut self, clock: &dyn Clock, input: S::Input) -> S::Output {
        (**self).process(clock, input)
    }

    fn attached_latency(&self) -> Duration {
        (**self).attached_latency()
    }
}

/// A value that can cross a recorded boundary (JSON through serde).
pub trait Message: Serialize + DeserializeOwned {}

impl<T: Serialize + DeserializeOwned> Message for T {}

/// A typed handle on one stage boundary of one runner.
#[derive(Debug)]
pub struct Port<T> {
    index: usize,
    _type: PhantomData<fn() -> T>,
}

impl<T> Clone for Port<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Port<T> {}

#[derive(Debug, Error)]
pub enum RuntimeError {
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error("topic `{topic}` is declared twice (or is the reserved `{TICK_TOPIC}`)")]
    DuplicateTopic { topic: String },
    #[error("port {index} does not belong to this runner")]
    ForeignPort { index: usize },
    #[error("tick {tick}: topic `{topic}`: cannot encode the message: {source}")]
    Encode {
        topic: String,
        tick: u32,
        source: serde_json::Error,
    },
    #[error(
        "tick {tick}: topic `{topic}`: the message does not survive its encoding (a NaN or infinity?): {source}"
    )]
    NotRepresentable {
        topic: String,
        tick: u32,
        source: serde_json::Error,
    },
    #[error("{path}: topic `{topic}`, message {index}: cannot decode: {source}")]
    Decode {
        path: String,
        topic: String,
        index: usize,
        source: serde_json::Error,
    },
    #[error("a stage ran outside a tick (call begin_tick first)")]
    NoTick,
    #[error("more than {max} ticks", max = u32::MAX)]
    TooManyTicks,
    #[error("replay tick {tick}: topic `{topic}` has no more recorded messages")]
    Exhausted { topic: String, tick: u32 },
    #[error(
        "replay tick {tick}: topic `{topic}` differs: recorded {recorded} at {recorded_ns} ns, replayed {replayed} at {replayed_ns} ns"
    )]
    Mismatch {
        topic: String,
        tick: u32,
        recorded: String,
        recorded_ns: u64,
        replayed: String,
        replayed_ns: u64,
    },
    #[error("replay: topic `{topic}` has {left} recorded messages that the replay did not produce")]
    Unconsumed { topic: String, left: usize },
    #[error("{path}: no pipeline configuration stored")]
    NoConfig { path: String },
    #[error("{path}: the stored pipeline configuration does not parse: {source}")]
    Config {
        path: String,
        source: serde_json::Error,
    },
    #[error("cannot encode the pipeline configuration: {source}")]
    EncodeConfig { source: serde_json::Error },
}

enum Mode {
    Live,
    Record(Box<Recorder>),
    Replay(Recording),
}

struct Topic {
    name: String,
    /// MCAP channel when recording.
    channel: u16,
    /// Next recorded message when replaying.
    cursor: usize,
}

/// What a finished run reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunReport {
    pub ticks: u64,
    pub latency: LatencyReport,
}

/// Runs the stages of one pipeline run: stamps ticks, records or checks every boundary, and
/// times each stage on its timing clock (the host's monotonic clock in use; a simulated one
/// makes compute time what the stages sleep on it).
pub struct Runner<'t> {
    mode: Mode,
    timer: &'t dyn Clock,
    topics: Vec<Topic>,
    tick_channel: u16,
    tick_cursor: usize,
    tick: Option<u32>,
    latency: LatencyBook,
    scratch: Vec<u8>,
}

fn clip(bytes: &[u8]) -> String {
    const MAX: usize = 200;
    let s = String::from_utf8_lossy(bytes);
    if s.chars().count() > MAX {
        format!("{}...", s.chars().take(MAX).collect::<String>())
    } else {
        s.into_owned()
    }
}

impl<'t> Runner<'t> {
    fn with_mode(mode: Mode, timer: &'t dyn Clock) -> Self {
        Runner {
            mode,
            timer,
            topics: Vec::new(),
            tick_channel: 0,
            tick_cursor: 0,
            tick: None,
            latency: LatencyBook::default(),
            scratch: Vec::new(),
        }
    }

    /// A run that keeps nothing but latencies.
    pub fn live(timer: &'t dyn Clock) -> Self {
        Self::with_mode(Mode::Live, timer)
    }

    /// A run recorded to `path`, with the pipeline's `config` stored in the file.
    pub fn record(
        path: &Path,
        config: &impl Serialize,
        timer: &'t dyn Clock,
    ) -> Result<Self, RuntimeError> {
        let mut rec = Recorder::create(path)?;
        let json = serde_json::to_string(config)
            .map_err(|source| RuntimeError::EncodeConfig { source })?;
        rec.write_config(&json)?;
        let tick_channel = rec.add_topic(TICK_TOPIC, "u32")?;
        let mut r = Self::with_mode(Mode::Record(Box::new(rec)), timer);
        r.tick_channel = tick_channel;
        Ok(r)
    }

    /// A replay of `recording`.
    pub fn replay(recording: Recording, timer: &'t dyn Clock) -> Self {
        Self::with_mode(Mode::Replay(recording), timer)
    }

    /// The configuration stored in a recording.
    pub fn stored_config<C: DeserializeOwned>(recording: &Recording) -> Result<C, RuntimeError> {
        let path = recording.path().display().to_string();
        let json = recording
            .config_json()
            .ok_or_else(|| RuntimeError::NoConfig { path: path.clone() })?;
        serde_json::from_str(json).map_err(|source| RuntimeError::Config { path, source })
    }

    /// Declares a boundary. Declare the ports in the order the stages run: the latency
    /// report lists them so.
    pub fn port<T: Message>(&mut self, topic: &str) -> Result<Port<T>, RuntimeError> {
        if topic == TICK_TOPIC || self.topics.iter().any(|t| t.name == topic) {
            return Err(RuntimeError::DuplicateTopic {
                topic: topic.to_owned(),
            });
        }
        let channel = match &mut self.mode {
            Mode::Record(rec) => rec.add_topic(topic, std::any::type_name::<T>())?,
            Mode::Live | Mode::Replay(_) => 0,
        };
        self.topics.push(Topic {
            name: topic.to_owned(),
            channel,
            cursor: 0,
        });
        let index = self.latency.add_stage(topic);
        Ok(Port {
            index,
            _type: PhantomData,
        })
    }

    /// Starts the next tick at the clock's time. In a replay the clock must be at the
    /// recorded tick's time ([`Recording::tick_times`]).
    pub fn begin_tick(&mut self, clock: &dyn Clock) -> Result<u32, RuntimeError> {
        let tick = match self.tick {
            None => 0,
            Some(t) => t.checked_add(1).ok_or(RuntimeError::TooManyTicks)?,
        };
        self.tick = Some(tick);
        self.latency.begin_tick();
        let now = clock.now();
        let data = tick.to_string();
        match &mut self.mode {
            Mode::Live => {}
            Mode::Record(rec) => rec.write(self.tick_channel, tick, now, data.as_bytes())?,
            Mode::Replay(rec) => {
                let recorded = rec.topic(TICK_TOPIC).get(self.tick_cursor);
                let Some(m) = recorded else {
                    return Err(RuntimeError::Exhausted {
                        topic: TICK_TOPIC.to_owned(),
                        tick,
                    });
                };
                if m.data != data.as_bytes() || m.time != now {
                    return Err(RuntimeError::Mismatch {
                        topic: TICK_TOPIC.to_owned(),
                        tick,
                        recorded: clip(&m.data),
                        recorded_ns: m.time.as_nanos(),
                        replayed: data,
                        replayed_ns: now.as_nanos(),
                    });
                }
                self.tick_cursor += 1;
            }
        }
        Ok(tick)
    }

    fn current_tick(&self) -> Result<u32, RuntimeError> {
        self.tick.ok_or(RuntimeError::NoTick)
    }

    fn topic_name(&self, index: usize) -> Result<&str, RuntimeError> {
        self.topics
            .get(index)
            .map(|t| t.name.as_str())
            .ok_or(RuntimeError::ForeignPort { index })
    }

    /// A stage whose input comes from outside the pipeline (a camera, a socket, a seeded
    /// generator): live and recording runs call `live`; a replay returns the recorded message
    /// instead.
    pub fn source<T: Message>(
        &mut self,
        port: &Port<T>,
        clock: &dyn Clock,
        live: impl FnOnce(&dyn Clock) -> T,
    ) -> Result<T, RuntimeError> {
        let tick = self.current_tick()?;
        let name = self.topic_name(port.index)?.to_owned();
        if let Mode::Replay(rec) = &self.mode {
            let topic = &self.topics[port.index];
            let Some(m) = rec.topic(&topic.name).get(topic.cursor) else {
                return Err(RuntimeError::Exhausted { topic: name, tick });
            };
            let value = serde_json::from_slice(&m.data).map_err(|source| RuntimeError::Decode {
                path: rec.path().display().to_string(),
                topic: name.clone(),
                index: topic.cursor,
                source,
            })?;
            let now = clock.now();
            if m.time != now {
                return Err(RuntimeError::Mismatch {
                    topic: name,
                    tick,
                    recorded: clip(&m.data),
                    recorded_ns: m.time.as_nanos(),
                    replayed: clip(&m.data),
                    replayed_ns: now.as_nanos(),
                });
            }
            self.topics[port.index].cursor += 1;
            self.latency
                .record(port.index, Duration::ZERO, Duration::ZERO);
            return Ok(value);
        }
        let t0 = self.timer.now();
        let value = live(clock);
        let compute = self.timer.now().saturating_since(t0);
        self.latency.record(port.index, compute, Duration::ZERO);
        self.observe(port.index, tick, clock.now(), &value)?;
        Ok(value)
    }

    /// Runs `stage` on `input` and passes its output through the boundary `port`.
    pub fn step<S>(
        &mut self,
        port: &Port<S::Output>,
        stage: &mut S,
        clock: &dyn Clock,
        input: S::Input,
    ) -> Result<S::Output, RuntimeError>
    where
        S: Stage + ?Sized,
        S::Output: Message,
    {
        let tick = self.current_tick()?;
        self.topic_name(port.index)?;
        let t0 = self.timer.now();
        let out = stage.process(clock, input);
        let compute = self.timer.now().saturating_since(t0);
        self.latency
            .record(port.index, compute, stage.attached_latency());
        self.observe(port.index, tick, clock.now(), &out)?;
        Ok(out)
    }

    /// Records or checks one boundary message.
    fn observe<T: Message>(
        &mut self,
        index: usize,
        tick: u32,
        now: Time,
        value: &T,
    ) -> Result<(), RuntimeError> {
        if matches!(self.mode, Mode::Live) {
            return Ok(());
        }
        let topic = &mut self.topics[index];
        self.scratch.clear();
        serde_json::to_writer(&mut self.scratch, value).map_err(|source| RuntimeError::Encode {
            topic: topic.name.clone(),
            tick,
            source,
        })?;
        // serde_json writes a NaN or infinity as `null`, which does not read back as a number.
        serde_json::from_slice::<T>(&self.scratch).map_err(|source| {
            RuntimeError::NotRepresentable {
                topic: topic.name.clone(),
                tick,
                source,
            }
        })?;
        match &mut self.mode {
            Mode::Live => Ok(()),
            Mode::Record(rec) => Ok(rec.write(topic.channel, tick, now, &self.scratch)?),
            Mode::Replay(rec) => {
                let Some(m) = rec.topic(&topic.name).get(topic.cursor) else {
                    return Err(RuntimeError::Exhausted {
                        topic: topic.name.clone(),
                        tick,
                    });
                };
                if m.data != self.scratch || m.time != now || m.sequence != tick {
                    return Err(RuntimeError::Mismatch {
                        topic: topic.name.clone(),
                        tick,
                        recorded: clip(&m.data),
                        recorded_ns: m.time.as_nanos(),
                        replayed: clip(&self.scratch),
                        replayed_ns: now.as_nanos(),
                    });
                }
                topic.cursor += 1;
                Ok(())
            }
        }
    }

    /// The latency breakdown so far.
    pub fn latency(&self) -> LatencyReport {
        self.latency.report()
    }

    /// Ends the run: closes the recording, or checks that the replay consumed all of it.
    pub fn finish(self) -> Result<RunReport, RuntimeError> {
        let ticks = self.tick.map_or(0, |t| u64::from(t) + 1);
        let latency = self.latency.report();
        match self.mode {
            Mode::Live => {}
            Mode::Record(rec) => rec.finish()?,
            Mode::Replay(rec) => {
                let left = rec.topic(TICK_TOPIC).len().saturating_sub(self.tick_cursor);
                if left > 0 {
                    return Err(RuntimeError::Unconsumed {
                        topic: TICK_TOPIC.to_owned(),
                        left,
                    });
                }
                for t in &self.topics {
                    let left = rec.topic(&t.name).len().saturating_sub(t.cursor);
                    if left > 0 {
                        return Err(RuntimeError::Unconsumed {
                            topic: t.name.clone(),
                            left,
                        });
                    }
                }
                if let Some(extra) = rec.topics().find(|name| {
                    *name != TICK_TOPIC && !self.topics.iter().any(|t| t.name == *name)
                }) {
                    let left = rec.topic(extra).len();
                    return Err(RuntimeError::Unconsumed {
                        topic: extra.to_owned(),
                        left,
                    });
                }
            }
        }
        Ok(RunReport { ticks, latency })
    }
}

#[cfg(test)]
mod tests;
