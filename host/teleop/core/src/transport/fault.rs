//! A seeded fault injector for datagram links: loss, duplication, reordering, delay and
//! corruption, each with its own rate, deterministic by seed on the simulated clock. It sits
//! between a sender and its socket ([`FaultyLink`]) or between any two stages that pass
//! datagrams. The faults are those a webcam-to-robot link sees in practice (the
//! MediaPipe-to-uHand paper, Sec. 3.2, paces its transmission to prevent data overflow and,
//! Sec. 6, names noisy detection as an error source); their behaviour in the receivers is
//! specified in `docs/teleop/core.md`, section 5.5.
//!
//! Per datagram the injector draws the same seven numbers whatever the rates are, so changing
//! one rate leaves every other fault decision of the same seed in place.

use std::collections::BTreeMap;
use std::time::Duration;

use inhand_rng::Rng;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::clock::Time;
use crate::transport::udp::{DatagramSink, UdpError};

#[derive(Debug, Error, Clone, PartialEq)]
pub enum FaultConfigError {
    #[error("fault rate `{field}` = {value} is not in [0, 1]")]
    Rate { field: &'static str, value: f32 },
    #[error("fault `delay` has rate {rate} but delay_max_us is 0")]
    ZeroDelay { rate: f32 },
    #[error("fault `reorder` has rate {rate} but reorder_hold_max_us is 0")]
    ZeroHold { rate: f32 },
}

/// Fault rates as written in a configuration file (unvalidated).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultSpec {
    pub seed: u64,
    /// Probability that a datagram is dropped.
    pub loss: f32,
    /// Probability that a datagram is delivered twice.
    pub duplicate: f32,
    /// Probability that a datagram is held back and delivered after the next one.
    pub reorder: f32,
    /// Longest hold of a reordered datagram when no next one comes, in microseconds.
    pub reorder_hold_max_us: u64,
    /// Probability that a datagram is delayed by a uniform time in (0, delay_max_us].
    pub delay: f32,
    pub delay_max_us: u64,
    /// Probability that one bit of a datagram is flipped.
    pub corrupt: f32,
}

/// A validated [`FaultSpec`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultConfig {
    spec: FaultSpec,
}

impl FaultConfig {
    pub fn new(spec: FaultSpec) -> Result<Self, FaultConfigError> {
        for (field, value) in [
            ("loss", spec.loss),
            ("duplicate", spec.duplicate),
            ("reorder", spec.reorder),
            ("delay", spec.delay),
            ("corrupt", spec.corrupt),
        ] {
            if !(0.0..=1.0).contains(&value) {
                return Err(FaultConfigError::Rate { field, value });
            }
        }
        if spec.delay > 0.0 && spec.delay_max_us == 0 {
            return Err(FaultConfigError::ZeroDelay { rate: spec.delay });
        }
        if spec.reorder > 0.0 && spec.reorder_hold_max_us == 0 {
            return Err(FaultConfigError::ZeroHold { rate: spec.reorder });
        }
        Ok(FaultConfig { spec })
    }

    /// No faults at all.
    pub fn none() -> Self {
        FaultConfig {
            spec: FaultSpec::default(),
        }
    }

    pub fn spec(&self) -> FaultSpec {
        self.spec
    }
}

/// What the injector did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FaultStats {
    pub offered: u64,
    pub lost: u64,
    pub duplicated: u64,
    pub delayed: u64,
    pub corrupted: u64,
    /// Held datagrams released after a later one (truly reordered).
    pub reordered: u64,
    /// Held datagrams released at their deadline because no later one came.
    pub hold_expired: u64,
    pub released: u64,
}

#[derive(Debug, Clone)]
struct Held {
    deadline: Time,
    bytes: Vec<u8>,
}

/// The injector: offer datagrams with [`FaultInjector::offer`], take the due ones with
/// [`FaultInjector::release`].
#[derive(Debug, Clone)]
pub struct FaultInjector {
    config: FaultConfig,
    rng: Rng,
    queue: BTreeMap<(Time, u64), Vec<u8>>,
    next_id: u64,
    held: Option<Held>,
    stats: FaultStats,
}

/// Uniform integer in 1..=max (max > 0) from a 64-bit draw.
fn one_to(draw: u64, max: u64) -> u64 {
    ((u128::from(draw) * u128::from(max)) >> 64) as u64 + 1
}

impl FaultInjector {
    pub fn new(config: FaultConfig) -> Self {
        FaultInjector {
            config,
            rng: Rng::new(config.spec.seed),
            queue: BTreeMap::new(),
            next_id: 0,
            held: None,
            stats: FaultStats::default(),
        }
    }

    fn schedule(&mut self, at: Time, bytes: Vec<u8>) {
        self.queue.insert((at, self.next_id), bytes);
        self.next_id += 1;
    }

    /// Takes one datagram sent at `now`.
    pub fn offer(&mut self, now: Time, bytes: &[u8]) {
        let s = self.config.spec;
        self.stats.offered += 1;
        // Seven draws per datagram, always, in this order.
        let lose = self.rng.chance(s.loss);
        let corrupt = self.rng.chance(s.corrupt);
        let bit = self.rng.u64();
        let duplicate = self.rng.chance(s.duplicate);
        let delay = self.rng.chance(s.delay);
        let delay_draw = self.rng.u64();
        let reorder = self.rng.chance(s.reorder);
        if lose {
            self.stats.lost += 1;
            return;
        }
        let mut data = bytes.to_vec();
        if corrupt && !data.is_empty() {
            let bits = (data.len() as u64).saturating_mul(8);
            let b = one_to(bit, bits) - 1;
            data[(b / 8) as usize] ^= 1 << (b % 8);
            self.stats.corrupted += 1;
        }
        let mut at = now;
        if delay {
            at = at.saturating_add(Duration::from_nanos(one_to(
                delay_draw,
                s.delay_max_us.saturating_mul(1_000),
            )));
            self.stats.delayed += 1;
        }
        if reorder && self.held.is_none() {
            let deadline = now.saturating_add(Duration::from_micros(s.reorder_hold_max_us));
            if duplicate {
                self.stats.duplicated += 1;
                self.schedule(at, data.clone());
            }
            self.held = Some(Held {
                deadline: deadline.max(at),
                bytes: data,
            });
            return;
        }
        if duplicate {
            self.stats.duplicated += 1;
            self.schedule(at, data.clone());
        }
        self.schedule(at, data);
        if let Some(h) = self.held.take() {
            // Released just behind this later datagram.
            self.stats.reordered += 1;
            self.schedule(at, h.bytes);
        }
    }

    /// Appends every datagram due at `now` to `out`, in delivery order.
    pub fn release(&mut self, now: Time, out: &mut Vec<Vec<u8>>) {
        if self.held.as_ref().is_some_and(|h| h.deadline <= now)
            && let Some(h) = self.held.take()
        {
            self.stats.hold_expired += 1;
            self.schedule(h.deadline, h.bytes);
        }
        while let Some(entry) = self.queue.first_entry() {
            if entry.key().0 > now {
                break;
            }
            out.push(entry.remove());
            self.stats.released += 1;
        }
    }

    /// The earliest time something becomes due, if anything is pending.
    pub fn next_due(&self) -> Option<Time> {
        let q = self.queue.first_key_value().map(|(k, _)| k.0);
        let h = self.held.as_ref().map(|h| h.deadline);
        match (q, h) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Datagrams not yet released.
    pub fn pending(&self) -> usize {
        self.queue.len() + usize::from(self.held.is_some())
    }

    pub fn stats(&self) -> FaultStats {
        self.stats
    }
}

/// A [`DatagramSink`] with a fault injector in front: `send` offers to the injector and
/// passes on whatever is due; [`FaultyLink::pump`] passes on later-due datagrams.
#[derive(Debug)]
pub struct FaultyLink<S> {
    injector: FaultInjector,
    sink: S,
    due: Vec<Vec<u8>>,
}

impl<S: DatagramSink> FaultyLink<S> {
    pub fn new(config: FaultConfig, sink: S) -> Self {
        FaultyLink {
            injector: FaultInjector::new(config),
            sink,
            due: Vec::new(),
        }
    }

    /// Sends `bytes` at `now` through the injector.
    pub fn send(&mut self, now: Time, bytes: &[u8]) -> Result<usize, UdpError> {
        self.injector.offer(now, bytes);
        self.pump(now)
    }

    /// Passes every datagram due at `now` to the sink; returns how many. On a sink error the
    /// remaining due datagrams are dropped with it (a real link loses them too).
    pub fn pump(&mut self, now: Time) -> Result<usize, UdpError> {
        self.due.clear();
        self.injector.release(now, &mut self.due);
        let n = self.due.len();
        for d in self.due.drain(..) {
            self.sink.send_datagram(&d)?;
        }
        Ok(n)
    }

    pub fn injector(&self) -> &FaultInjector {
        &self.injector
    }

    pub fn sink(&self) -> &S {
        &self.sink
    }

    pub fn sink_mut(&mut self) -> &mut S {
        &mut self.sink
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::{Clock, SimClock};
    use crate::transport::envelope::{self, EnvelopeReceiver};

    impl DatagramSink for Vec<Vec<u8>> {
        fn send_datagram(&mut self, bytes: &[u8]) -> Result<(), UdpError> {
            self.push(bytes.to_vec());
            Ok(())
        }
    }

    fn spec() -> FaultSpec {
        FaultSpec {
            seed: 11,
            reorder_hold_max_us: 50_000,
            delay_max_us: 20_000,
            ..FaultSpec::default()
        }
    }

    /// Sends `n` envelopes at 1 ms steps through a link with `spec`, then drains it; returns
    /// the delivered datagrams and the injector's counters.
    fn run(spec: FaultSpec, n: u64) -> (Vec<Vec<u8>>, FaultStats) {
        let clock = SimClock::new(Time::ZERO);
        let mut link = FaultyLink::new(FaultConfig::new(spec).unwrap(), Vec::new());
        for seq in 0..n {
            let e = envelope::encode(seq, clock.now(), &seq.to_le_bytes(), 64).unwrap();
            link.send(clock.now(), &e).unwrap();
            clock.advance(Duration::from_millis(1));
        }
        while let Some(t) = link.injector().next_due() {
            clock.set(t.max(clock.now())).unwrap();
            link.pump(clock.now()).unwrap();
        }
        (link.sink().clone(), link.injector().stats())
    }

    fn receive_all(datagrams: &[Vec<u8>]) -> EnvelopeReceiver {
        let mut r = EnvelopeReceiver::new(64);
        for d in datagrams {
            let _ = r.receive(d);
        }
        r
    }

    #[test]
    fn config_is_validated() {
        let bad = FaultSpec {
            loss: 1.5,
            ..spec()
        };
        assert_eq!(
            FaultConfig::new(bad),
            Err(FaultConfigError::Rate {
                field: "loss",
                value: 1.5
            })
        );
        let nan = FaultSpec {
            corrupt: f32::NAN,
            ..spec()
        };
        assert!(matches!(
            FaultConfig::new(nan),
            Err(FaultConfigError::Rate {
                field: "corrupt",
                ..
            })
        ));
        let d = FaultSpec {
            delay: 0.1,
            delay_max_us: 0,
            ..spec()
        };
        assert_eq!(
            FaultConfig::new(d),
            Err(FaultConfigError::ZeroDelay { rate: 0.1 })
        );
        let r = FaultSpec {
            reorder: 0.1,
            reorder_hold_max_us: 0,
            ..spec()
        };
        assert_eq!(
            FaultConfig::new(r),
            Err(FaultConfigError::ZeroHold { rate: 0.1 })
        );
        let parsed: FaultSpec = toml::from_str("seed = 3\nloss = 0.25\n").unwrap();
        assert_eq!(FaultConfig::new(parsed).unwrap().spec().loss, 0.25);
        assert!(toml::from_str::<FaultSpec>("lost = 0.25\n").is_err());
    }

    #[test]
    fn same_seed_same_faults_other_seed_other_faults() {
        let all = FaultSpec {
            loss: 0.1,
            duplicate: 0.1,
            reorder: 0.1,
            delay: 0.1,
            corrupt: 0.1,
            ..spec()
        };
        let a = run(all, 2000);
        let b = run(all, 2000);
        assert_eq!(a, b);
        let c = run(FaultSpec { seed: 12, ..all }, 2000);
        assert_ne!(a.0, c.0);
    }

    #[test]
    fn rates_are_met() {
        let all = FaultSpec {
            loss: 0.1,
            duplicate: 0.05,
            reorder: 0.02,
            delay: 0.2,
            corrupt: 0.03,
            ..spec()
        };
        let n = 20_000;
        let (_, s) = run(all, n);
        // Within 5 standard deviations of the binomial mean.
        let near = |count: u64, p: f64| {
            let mean = n as f64 * p;
            (count as f64 - mean).abs() < 5.0 * (mean * (1.0 - p)).sqrt()
        };
        assert!(near(s.lost, 0.1), "{s:?}");
        let kept = 0.9;
        assert!(near(s.duplicated, 0.05 * kept), "{s:?}");
        assert!(near(s.delayed, 0.2 * kept), "{s:?}");
        assert!(near(s.corrupted, 0.03 * kept), "{s:?}");
        assert!(
            s.reordered + s.hold_expired > 0 && near(s.reordered + s.hold_expired, 0.02 * kept),
            "{s:?}"
        );
        assert_eq!(s.released, s.offered - s.lost + s.duplicated);
    }

    #[test]
    fn loss_is_seen_as_skipped_numbers() {
        let (d, s) = run(
            FaultSpec {
                loss: 0.2,
                ..spec()
            },
            1000,
        );
        let r = receive_all(&d).stats();
        assert!(s.lost > 100);
        assert_eq!(r.accepted, d.len() as u64);
        let seqs: Vec<u64> = d
            .iter()
            .map(|x| envelope::decode(x, 64).unwrap().seq)
            .collect();
        let (first, newest) = (seqs[0], *seqs.last().unwrap());
        assert_eq!(r.accepted, 1000 - s.lost);
        assert_eq!(r.skipped, newest - first + 1 - r.accepted);
    }

    #[test]
    fn duplicates_are_dropped_and_counted() {
        let (d, s) = run(
            FaultSpec {
                duplicate: 0.3,
                ..spec()
            },
            1000,
        );
        let r = receive_all(&d).stats();
        assert!(s.duplicated > 200);
        assert_eq!((r.duplicate, r.accepted), (s.duplicated, 1000));
    }

    #[test]
    fn reordered_are_dropped_as_stale() {
        let (d, s) = run(
            FaultSpec {
                reorder: 0.2,
                ..spec()
            },
            1000,
        );
        let r = receive_all(&d).stats();
        assert!(s.reordered > 100);
        assert_eq!(r.stale, s.reordered);
        assert_eq!(r.accepted + r.stale, 1000);
    }

    #[test]
    fn corrupted_are_refused_and_counted() {
        let (d, s) = run(
            FaultSpec {
                corrupt: 0.2,
                ..spec()
            },
            1000,
        );
        let r = receive_all(&d).stats();
        assert!(s.corrupted > 100);
        // A flipped header bit can make the envelope malformed instead of failing the CRC; a
        // flipped sequence bit that passes nothing else is still caught by the CRC.
        assert_eq!(r.corrupt + r.malformed, s.corrupted);
        assert_eq!(r.accepted, 1000 - s.corrupted);
    }

    #[test]
    fn delays_hold_back_and_reorder_by_time() {
        let (d, s) = run(
            FaultSpec {
                delay: 0.5,
                delay_max_us: 5_000,
                ..spec()
            },
            1000,
        );
        let r = receive_all(&d).stats();
        assert!(s.delayed > 400);
        // A delay longer than the 1 ms send period lets later datagrams overtake.
        assert!(r.stale > 0);
        assert_eq!(r.accepted + r.stale, 1000);
    }

    #[test]
    fn lone_reordered_datagram_is_released_at_its_deadline() {
        let clock = SimClock::new(Time::ZERO);
        let mut inj = FaultInjector::new(
            FaultConfig::new(FaultSpec {
                reorder: 1.0,
                ..spec()
            })
            .unwrap(),
        );
        inj.offer(clock.now(), b"x");
        let mut out = Vec::new();
        clock.advance(Duration::from_micros(49_999));
        inj.release(clock.now(), &mut out);
        assert!(out.is_empty());
        assert_eq!(inj.next_due(), Some(Time::from_micros(50_000)));
        clock.advance(Duration::from_micros(1));
        inj.release(clock.now(), &mut out);
        assert_eq!(out, vec![b"x".to_vec()]);
        assert_eq!(inj.stats().hold_expired, 1);
        assert_eq!(inj.pending(), 0);
    }

    #[test]
    fn over_real_loopback_udp() {
        use crate::transport::udp::{DatagramLimit, UdpReceiver, UdpSender};
        let limit = DatagramLimit::new(128).unwrap();
        let mut rx = UdpReceiver::bind(([127, 0, 0, 1], 0).into(), limit).unwrap();
        let tx = UdpSender::new(rx.local_addr(), limit).unwrap();
        let spec = FaultSpec {
            loss: 0.1,
            duplicate: 0.1,
            reorder: 0.1,
            corrupt: 0.1,
            ..spec()
        };
        let mut link = FaultyLink::new(FaultConfig::new(spec).unwrap(), tx);
        let clock = SimClock::new(Time::ZERO);
        let real = crate::clock::MonotonicClock::new();
        let mut decoder = EnvelopeReceiver::new(64);
        let mut buf = Vec::new();
        let mut delivered = 0u64;
        for seq in 0..300u64 {
            let e = envelope::encode(seq, clock.now(), b"p", 64).unwrap();
            let n = link.send(clock.now(), &e).unwrap() as u64;
            // Drain what was sent so the socket buffer never overflows.
            for _ in 0..n {
                assert!(
                    rx.recv_timeout(
                        &real,
                        Duration::from_millis(500),
                        Duration::from_micros(200),
                        &mut buf
                    )
                    .unwrap()
                );
                let _ = decoder.receive(&buf);
                delivered += 1;
            }
            clock.advance(Duration::from_millis(1));
        }
        let s = link.injector().stats();
        let r = decoder.stats();
        assert_eq!(link.sink().stats().sent, delivered);
        assert_eq!(delivered, s.released);
        // Every delivered datagram is accounted for exactly once, and each fault showed up.
        assert_eq!(
            r.accepted + r.stale + r.duplicate + r.corrupt + r.malformed,
            delivered
        );
        assert!(r.accepted <= 300 - s.lost);
        assert!(
            r.duplicate > 0 && r.stale > 0 && r.corrupt + r.malformed > 0 && r.skipped > 0,
            "{r:?}"
        );
    }
}
