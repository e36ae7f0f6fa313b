//! A three-slot test pipeline (seeded noisy source -> filter chosen by configuration ->
//! quantiser to integer pulse widths), recorded and replayed.

use std::time::Duration;

use inhand_rng::Rng;
use proptest::prelude::*;
use serde::{Deserialize, Serialize};

use super::record::Recording;
use super::*;
use crate::clock::SimClock;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
enum FilterKind {
    None,
    Ema { alpha: f64 },
    Median3,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Config {
    seed: u64,
    filter: FilterKind,
    period_us: u64,
}

struct Pass;

impl Stage for Pass {
    type Input = f64;
    type Output = f64;
    fn process(&mut self, _: &dyn Clock, x: f64) -> f64 {
        x
    }
}

struct Ema {
    alpha: f64,
    y: Option<f64>,
}

impl Stage for Ema {
    type Input = f64;
    type Output = f64;
    fn process(&mut self, _: &dyn Clock, x: f64) -> f64 {
        let y = self.y.map_or(x, |y| y + self.alpha * (x - y));
        self.y = Some(y);
        y
    }
}

struct Median3 {
    last: [f64; 3],
    n: usize,
}

impl Stage for Median3 {
    type Input = f64;
    type Output = f64;
    fn process(&mut self, clock: &dyn Clock, x: f64) -> f64 {
        // A stand-in for compute time, on the clock: 100 us per call.
        clock.sleep(Duration::from_micros(100));
        self.last = [self.last[1], self.last[2], x];
        self.n += 1;
        if self.n < 3 {
            return x;
        }
        let mut s = self.last;
        s.sort_by(f64::total_cmp);
        s[1]
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
struct Command {
    pulse_us: u16,
    clamped: bool,
}

/// [-1, 1] -> 500..=2500 us; 17 bytes at 115200 baud 8N1 on the wire.
struct Quantise;

impl Stage for Quantise {
    type Input = f64;
    type Output = Command;
    fn process(&mut self, _: &dyn Clock, x: f64) -> Command {
        let c = x.clamp(-1.0, 1.0);
        Command {
            pulse_us: (1500.0 + 1000.0 * c).round() as u16,
            clamped: c != x,
        }
    }
    fn attached_latency(&self) -> Duration {
        Duration::from_nanos(17 * 10 * 1_000_000_000 / 115_200)
    }
}

/// The slots of the test pipeline, filled from the configuration.
struct Pipeline {
    rng: Rng,
    filter: Box<dyn Stage<Input = f64, Output = f64>>,
    quantise: Quantise,
    source: Port<f64>,
    filtered: Port<f64>,
    command: Port<Command>,
}

impl Pipeline {
    fn new(config: Config, runner: &mut Runner) -> Result<Self, RuntimeError> {
        let filter: Box<dyn Stage<Input = f64, Output = f64>> = match config.filter {
            FilterKind::None => Box::new(Pass),
            FilterKind::Ema { alpha } => Box::new(Ema { alpha, y: None }),
            FilterKind::Median3 => Box::new(Median3 {
                last: [0.0; 3],
                n: 0,
            }),
        };
        Ok(Pipeline {
            rng: Rng::new(config.seed),
            filter,
            quantise: Quantise,
            source: runner.port("/source")?,
            filtered: runner.port("/filter")?,
            command: runner.port("/command")?,
        })
    }

    /// One tick, in the one order: source, filter, quantise.
    fn tick(
        &mut self,
        runner: &mut Runner,
        clock: &dyn Clock,
    ) -> Result<(f64, f64, Command), RuntimeError> {
        runner.begin_tick(clock)?;
        let rng = &mut self.rng;
        let x = runner.source(&self.source, clock, |c| {
            let t = c.now().as_nanos() as f64 * 1e-9;
            let outlier = if rng.chance(0.02) { 3.0 } else { 0.0 };
            (t * std::f64::consts::TAU * 0.5).sin() * 0.9 + 0.05 * f64::from(rng.normal()) + outlier
        })?;
        let y = runner.step(&self.filtered, &mut self.filter, clock, x)?;
        let cmd = runner.step(&self.command, &mut self.quantise, clock, y)?;
        Ok((x, y, cmd))
    }
}

type Trace = Vec<(u64, u64, Command)>;

/// Runs `ticks` ticks from time zero; a tick every `period_us` on the simulated clock.
fn run(
    config: Config,
    ticks: u32,
    runner: &mut Runner,
    clock: &SimClock,
) -> Result<Trace, RuntimeError> {
    let mut p = Pipeline::new(config, runner)?;
    let mut trace = Vec::new();
    for i in 0..ticks {
        clock
            .set(Time::from_micros(u64::from(i) * config.period_us))
            .expect("time moves forward");
        let (x, y, c) = p.tick(runner, clock)?;
        trace.push((x.to_bits(), y.to_bits(), c));
    }
    Ok(trace)
}

/// Replays a recording with the configuration stored in it (or `config` when given).
fn replay(
    path: &std::path::Path,
    config: Option<Config>,
) -> Result<(Trace, RunReport), RuntimeError> {
    let rec = Recording::open(path)?;
    let config = match config {
        Some(c) => c,
        None => Runner::stored_config(&rec)?,
    };
    let times = rec.tick_times();
    let clock = SimClock::new(Time::ZERO);
    let mut runner = Runner::replay(rec, &clock);
    let mut p = Pipeline::new(config, &mut runner)?;
    let mut trace = Vec::new();
    for t in times {
        clock.set(t).expect("recorded ticks move forward");
        let (x, y, c) = p.tick(&mut runner, &clock)?;
        trace.push((x.to_bits(), y.to_bits(), c));
    }
    let report = runner.finish()?;
    Ok((trace, report))
}

fn config(filter: FilterKind) -> Config {
    Config {
        seed: 2025,
        filter,
        period_us: 41_667,
    }
}

fn record(
    dir: &std::path::Path,
    config: Config,
    ticks: u32,
) -> (std::path::PathBuf, Trace, RunReport) {
    let path = dir.join("run.mcap");
    let clock = SimClock::new(Time::ZERO);
    let mut runner = Runner::record(&path, &config, &clock).unwrap();
    let trace = run(config, ticks, &mut runner, &clock).unwrap();
    let report = runner.finish().unwrap();
    (path, trace, report)
}

#[test]
fn recorded_runs_replay_bit_for_bit_for_every_filter() {
    let dir = tempfile::tempdir().unwrap();
    for kind in [
        FilterKind::None,
        FilterKind::Ema { alpha: 0.3 },
        FilterKind::Median3,
    ] {
        let (path, recorded, report) = record(dir.path(), config(kind), 240);
        assert_eq!(report.ticks, 240);
        let (replayed, replay_report) = replay(&path, None).unwrap();
        assert_eq!(replayed, recorded, "{kind:?}");
        assert_eq!(replay_report.ticks, 240);
        // The noise and the outliers are really there (the test is not trivially equal).
        let clamped = recorded.iter().filter(|(_, _, c)| c.clamped).count();
        assert!(kind != FilterKind::None || clamped > 0);
    }
}

#[test]
fn a_live_run_gives_what_a_recorded_run_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let c = config(FilterKind::Ema { alpha: 0.3 });
    let (_, recorded, _) = record(dir.path(), c, 100);
    let clock = SimClock::new(Time::ZERO);
    let mut runner = Runner::live(&clock);
    assert_eq!(run(c, 100, &mut runner, &clock).unwrap(), recorded);
}

#[test]
fn replay_with_other_wiring_is_caught_at_the_first_difference() {
    let dir = tempfile::tempdir().unwrap();
    let (path, _, _) = record(dir.path(), config(FilterKind::Ema { alpha: 0.3 }), 50);
    match replay(&path, Some(config(FilterKind::Ema { alpha: 0.31 }))) {
        Err(RuntimeError::Mismatch { topic, tick, .. }) => {
            assert_eq!((topic.as_str(), tick), ("/filter", 1))
        }
        other => panic!("expected a mismatch, got {other:?}"),
    }
    match replay(&path, Some(config(FilterKind::Median3))) {
        // The median filter's compute sleep moves the clock: the time differs already at tick 0.
        Err(RuntimeError::Mismatch { topic, tick, .. }) => {
            assert_eq!((topic.as_str(), tick), ("/filter", 0))
        }
        other => panic!("expected a mismatch, got {other:?}"),
    }
}

#[test]
fn a_replay_that_stops_early_leaves_messages_unconsumed() {
    let dir = tempfile::tempdir().unwrap();
    let (path, _, _) = record(dir.path(), config(FilterKind::None), 20);
    let rec = Recording::open(&path).unwrap();
    let clock = SimClock::new(Time::ZERO);
    let mut runner = Runner::replay(rec, &clock);
    let c = config(FilterKind::None);
    run(c, 19, &mut runner, &clock).unwrap();
    assert!(
        matches!(runner.finish(), Err(RuntimeError::Unconsumed { topic, left: 1 }) if topic == "/tick")
    );
    // One tick too many: exhausted.
    let rec = Recording::open(&path).unwrap();
    let clock = SimClock::new(Time::ZERO);
    let mut runner = Runner::replay(rec, &clock);
    assert!(matches!(
        run(c, 21, &mut runner, &clock),
        Err(RuntimeError::Exhausted { tick: 20, .. })
    ));
}

#[test]
fn recorded_file_is_plain_mcap_with_json() {
    let dir = tempfile::tempdir().unwrap();
    let (path, recorded, _) = record(dir.path(), config(FilterKind::Ema { alpha: 0.5 }), 10);
    let rec = Recording::open(&path).unwrap();
    assert_eq!(
        rec.topics().collect::<Vec<_>>(),
        ["/command", "/filter", "/source", "/tick"]
    );
    let cmd: Command = serde_json::from_slice(&rec.topic("/command")[3].data).unwrap();
    assert_eq!(cmd, recorded[3].2);
    assert_eq!(rec.topic("/source")[3].time, Time::from_micros(3 * 41_667));
    assert_eq!(rec.topic("/source")[3].sequence, 3);
    let c: Config = Runner::stored_config(&rec).unwrap();
    assert_eq!(c.filter, FilterKind::Ema { alpha: 0.5 });
}

#[test]
fn nan_never_reaches_a_recording() {
    struct Broken;
    impl Stage for Broken {
        type Input = f64;
        type Output = f64;
        fn process(&mut self, _: &dyn Clock, _: f64) -> f64 {
            f64::NAN
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let clock = SimClock::new(Time::ZERO);
    let mut runner = Runner::record(&dir.path().join("nan.mcap"), &(), &clock).unwrap();
    let port = runner.port::<f64>("/broken").unwrap();
    runner.begin_tick(&clock).unwrap();
    let r = runner.step(&port, &mut Broken, &clock, 1.0);
    assert!(
        matches!(r, Err(RuntimeError::NotRepresentable { topic, tick: 0, .. }) if topic == "/broken")
    );
}

#[test]
fn ports_are_checked() {
    let clock = SimClock::new(Time::ZERO);
    let mut runner = Runner::live(&clock);
    let p = runner.port::<f64>("/a").unwrap();
    assert!(matches!(
        runner.port::<f64>("/a"),
        Err(RuntimeError::DuplicateTopic { .. })
    ));
    assert!(matches!(
        runner.port::<f64>("/tick"),
        Err(RuntimeError::DuplicateTopic { .. })
    ));
    assert!(matches!(
        runner.step(&p, &mut Pass, &clock, 1.0),
        Err(RuntimeError::NoTick)
    ));
}

#[test]
fn latency_breakdown_per_stage() {
    let dir = tempfile::tempdir().unwrap();
    let (_, _, report) = record(dir.path(), config(FilterKind::Median3), 50);
    let stages: Vec<&str> = report
        .latency
        .stages
        .iter()
        .map(|s| s.topic.as_str())
        .collect();
    assert_eq!(stages, ["/source", "/filter", "/command"]);
    let filter = &report.latency.stages[1];
    // The timing clock is the simulated one: compute time is exactly what the stage slept.
    assert_eq!(
        (filter.compute.median_ms, filter.compute.p99_ms),
        (0.1, 0.1)
    );
    let wire = &report.latency.stages[2];
    assert_eq!(wire.compute.max_ms, 0.0);
    assert_eq!(wire.attached.median_ms, 1.475694);
    assert_eq!(report.latency.per_tick.median_ms, 1.575694);
    assert_eq!(report.latency.per_tick.count, 50);
}

proptest! {
    /// The JSON encoding keeps every finite f64 and f32 bit for bit, which replay relies on.
    #[test]
    fn json_round_trips_finite_floats(bits in any::<u64>(), bits32 in any::<u32>()) {
        let x = f64::from_bits(bits);
        let y = f32::from_bits(bits32);
        prop_assume!(x.is_finite() && y.is_finite());
        let back: (f64, f32) = serde_json::from_str(&serde_json::to_string(&(x, y)).unwrap()).unwrap();
        prop_assert_eq!((back.0.to_bits(), back.1.to_bits()), (bits, bits32));
    }
}
