//! The serial link from the host to a robot's microcontroller (MediaPipe-to-uHand paper,
//! Sec. 3.1 and 3.2: the PC sends the servo commands to an Arduino Uno over USB serial at
//! 115200 baud), over `serialport` without libudev: a real port by path in use, a
//! pseudo-terminal pair in the tests.
//!
//! The link is a state machine ticked by the pipeline on its clock, so nothing here blocks
//! for the Uno's reset: after opening, it waits `boot_wait` (2 s for the Uno, whose
//! bootloader runs after the DTR reset that opening the port causes), then pings until the
//! firmware answers, and only then streams frames. The ping frame and the reply check come
//! from the caller ([`Handshake`]), so the robot's protocol stays in its own crate. A missing
//! or unplugged port, a write timeout or a partial write closes the port and reopens it after
//! an exponential backoff on the clock. At most one frame waits to be sent: a newer frame
//! replaces an unsent one, since a servo command that is late is worth nothing. See
//! `docs/teleop/core.md`, section 5.6.

use std::io::{self, Read, Write};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use serialport::SerialPort;
use thiserror::Error;

use crate::clock::{Clock, Time};

/// Why the link is not configured.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum SerialConfigError {
    #[error("serial baud rate must be over 0")]
    ZeroBaud,
    #[error("serial `{field}` must be over zero")]
    Zero { field: &'static str },
    #[error("serial backoff_max ({max:?}) is shorter than backoff_initial ({initial:?})")]
    BackoffOrder { initial: Duration, max: Duration },
}

/// A link fault; the link reconnects after each.
#[derive(Debug, Error)]
pub enum SerialError {
    #[error("cannot open serial port {port}: {source}")]
    Open {
        port: String,
        source: serialport::Error,
    },
    #[error("reading the serial port failed: {source}")]
    Read { source: io::Error },
    #[error("the serial peer hung up")]
    HungUp,
    #[error("writing the serial port failed after {written} of {len} bytes: {source}")]
    Write {
        written: usize,
        len: usize,
        source: io::Error,
    },
    #[error("serial write timed out with none of {len} bytes written")]
    WriteTimeout { len: usize },
    #[error("serial write stopped after {written} of {len} bytes")]
    PartialWrite { written: usize, len: usize },
    #[error("no reply to {pings} pings")]
    NoReply { pings: u32 },
    #[error("the link was not ready within {waited:?}")]
    NotReady { waited: Duration },
}

/// The link's times, validated. All waits are on the pipeline's clock except `write_timeout`,
/// which is how long one write may block in the kernel (real time).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SerialConfig {
    boot_wait: Duration,
    ping_interval: Duration,
    max_pings: u32,
    backoff_initial: Duration,
    backoff_max: Duration,
    write_timeout: Duration,
    max_received: usize,
}

/// The unvalidated fields of a [`SerialConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SerialSpec {
    /// Wait after opening before the first ping.
    pub boot_wait: Duration,
    /// Wait for a reply before pinging again.
    pub ping_interval: Duration,
    /// Pings without a reply before the port is reopened.
    pub max_pings: u32,
    /// First reconnect delay; doubled after each further failure.
    pub backoff_initial: Duration,
    /// Longest reconnect delay.
    pub backoff_max: Duration,
    pub write_timeout: Duration,
    /// Received bytes kept until taken; older ones are dropped beyond that.
    pub max_received: usize,
}

impl SerialSpec {
    /// The Arduino Uno's: 2 s boot wait, 100 ms ping interval, 20 pings, backoff from 100 ms
    /// to 5 s, 50 ms write timeout (an 17-byte frame takes 1.5 ms at 115200 baud).
    pub fn arduino_uno() -> Self {
        SerialSpec {
            boot_wait: Duration::from_secs(2),
            ping_interval: Duration::from_millis(100),
            max_pings: 20,
            backoff_initial: Duration::from_millis(100),
            backoff_max: Duration::from_secs(5),
            write_timeout: Duration::from_millis(50),
            max_received: 4096,
        }
    }
}

impl SerialConfig {
    pub fn new(spec: SerialSpec) -> Result<Self, SerialConfigError> {
        for (field, d) in [
            ("ping_interval", spec.ping_interval),
            ("backoff_initial", spec.backoff_initial),
            ("write_timeout", spec.write_timeout),
        ] {
            if d.is_zero() {
                return Err(SerialConfigError::Zero { field });
            }
        }
        if spec.max_pings == 0 {
            return Err(SerialConfigError::Zero { field: "max_pings" });
        }
        if spec.max_received == 0 {
            return Err(SerialConfigError::Zero {
                field: "max_received",
            });
        }
        if spec.backoff_max < spec.backoff_initial {
            return Err(SerialConfigError::BackoffOrder {
                initial: spec.backoff_initial,
                max: spec.backoff_max,
            });
        }
        Ok(SerialConfig {
            boot_wait: spec.boot_wait,
            ping_interval: spec.ping_interval,
            max_pings: spec.max_pings,
            backoff_initial: spec.backoff_initial,
            backoff_max: spec.backoff_max,
            write_timeout: spec.write_timeout,
            max_received: spec.max_received,
        })
    }

    /// The reconnect delay after `failures` consecutive failures (1 = the first):
    /// `backoff_initial * 2^(failures-1)`, at most `backoff_max`.
    pub fn backoff(&self, failures: u32) -> Duration {
        let shift = failures.saturating_sub(1).min(31);
        self.backoff_initial
            .checked_mul(1u32 << shift)
            .map_or(self.backoff_max, |d| d.min(self.backoff_max))
    }
}

/// The robot protocol's part of connecting: the ping frame and the check of its reply.
pub trait Handshake {
    /// The bytes of one ping.
    fn ping(&self) -> &[u8];
    /// Forgets any partial reply; called before each ping.
    fn reset(&mut self);
    /// Takes bytes received after a ping; true once they complete a valid reply.
    fn feed(&mut self, bytes: &[u8]) -> bool;
}

/// A byte stream with a settable timeout: a serial port, or a test's stand-in.
pub trait Port: Read + Write {
    /// How long the next read or write may wait (zero: do not wait).
    fn set_io_timeout(&mut self, timeout: Duration) -> io::Result<()>;
}

impl Port for Box<dyn SerialPort> {
    fn set_io_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.set_timeout(timeout).map_err(io::Error::from)
    }
}

impl Port for serialport::TTYPort {
    fn set_io_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        SerialPort::set_timeout(self, timeout).map_err(io::Error::from)
    }
}

/// Opens the port, each time the link (re)connects.
pub trait Opener {
    type Port: Port;
    /// What is opened, for error messages.
    fn name(&self) -> String;
    fn open(&mut self) -> Result<Self::Port, serialport::Error>;
}

/// A real port by path at a baud rate, 8N1 without flow control.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PortPath {
    path: String,
    baud: u32,
}

impl PortPath {
    pub fn new(path: impl Into<String>, baud: u32) -> Result<Self, SerialConfigError> {
        if baud == 0 {
            return Err(SerialConfigError::ZeroBaud);
        }
        Ok(PortPath {
            path: path.into(),
            baud,
        })
    }
}

impl Opener for PortPath {
    type Port = Box<dyn SerialPort>;

    fn name(&self) -> String {
        self.path.clone()
    }

    fn open(&mut self) -> Result<Box<dyn SerialPort>, serialport::Error> {
        let port = serialport::new(&self.path, self.baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(Duration::ZERO)
            .open()?;
        Ok(port)
    }
}

/// Where the link is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LinkState {
    /// No port; the next open is tried at `retry_at`.
    Closed { retry_at: Time },
    /// Port open, waiting for the device to boot until `until`.
    Booting { until: Time },
    /// Pinging: `pings` sent, the next at `next_ping_at`.
    Handshaking { pings: u32, next_ping_at: Time },
    /// Answered: frames are written.
    Ready,
}

/// Counters of a link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SerialStats {
    pub opens: u64,
    pub open_failures: u64,
    pub read_failures: u64,
    pub hangups: u64,
    pub write_failures: u64,
    pub write_timeouts: u64,
    pub partial_writes: u64,
    pub handshake_failures: u64,
    pub pings: u64,
    pub handshakes: u64,
    pub frames_sent: u64,
    /// Unsent frames replaced by a newer one.
    pub frames_replaced: u64,
    pub bytes_sent: u64,
    pub bytes_received: u64,
    /// Received bytes dropped because nobody took them.
    pub received_dropped: u64,
}

/// The link: submit frames, tick it on the pipeline's clock, take what the device sent.
pub struct SerialLink<O: Opener, H> {
    config: SerialConfig,
    opener: O,
    handshake: H,
    port: Option<O::Port>,
    state: LinkState,
    failures: u32,
    pending: Option<Vec<u8>>,
    received: Vec<u8>,
    scratch: Vec<u8>,
    last_error: Option<SerialError>,
    stats: SerialStats,
}

impl<O: Opener, H: Handshake> SerialLink<O, H> {
    /// A closed link that tries its first open at `now`.
    pub fn new(config: SerialConfig, opener: O, handshake: H, now: Time) -> Self {
        SerialLink {
            config,
            opener,
            handshake,
            port: None,
            state: LinkState::Closed { retry_at: now },
            failures: 0,
            pending: None,
            received: Vec::new(),
            scratch: vec![0; 512],
            last_error: None,
            stats: SerialStats::default(),
        }
    }

    /// Queues `frame` for the next write, replacing an unsent one.
    pub fn submit(&mut self, frame: Vec<u8>) {
        if self.pending.replace(frame).is_some() {
            self.stats.frames_replaced += 1;
        }
    }

    /// Whether a frame waits to be written.
    pub fn has_pending(&self) -> bool {
        self.pending.is_some()
    }

    /// Moves the link on at the clock's time: opens, waits, pings, reads, writes.
    pub fn tick(&mut self, clock: &dyn Clock) -> LinkState {
        let now = clock.now();
        // A few steps per tick: open -> (boot) -> ping -> answered -> write in one call when
        // the times allow.
        for _ in 0..4 {
            let before = self.state;
            if let Err(e) = self.step(now) {
                self.fail(now, e);
                break;
            }
            if self.state == before {
                break;
            }
        }
        self.state
    }

    fn step(&mut self, now: Time) -> Result<(), SerialError> {
        match self.state {
            LinkState::Closed { retry_at } if now >= retry_at => {
                let port = self.opener.open().map_err(|source| SerialError::Open {
                    port: self.opener.name(),
                    source,
                })?;
                self.port = Some(port);
                self.stats.opens += 1;
                self.state = LinkState::Booting {
                    until: now.saturating_add(self.config.boot_wait),
                };
            }
            LinkState::Closed { .. } => {}
            LinkState::Booting { until } if now >= until => {
                // Whatever the bootloader printed is not a reply.
                self.read_available()?;
                self.received.clear();
                self.send_ping(now, 0)?;
            }
            LinkState::Booting { .. } => {}
            LinkState::Handshaking {
                pings,
                next_ping_at,
            } => {
                self.read_available()?;
                let bytes = std::mem::take(&mut self.received);
                if self.handshake.feed(&bytes) {
                    self.stats.handshakes += 1;
                    self.failures = 0;
                    self.state = LinkState::Ready;
                } else if now >= next_ping_at {
                    if pings >= self.config.max_pings {
                        self.stats.handshake_failures += 1;
                        return Err(SerialError::NoReply { pings });
                    }
                    self.send_ping(now, pings)?;
                }
            }
            LinkState::Ready => {
                self.read_available()?;
                if let Some(frame) = self.pending.take() {
                    match self.write_all(&frame) {
                        Ok(()) => self.stats.frames_sent += 1,
                        Err(e) => {
                            // Kept for the next connection unless a newer one replaces it.
                            self.pending = Some(frame);
                            return Err(e);
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn send_ping(&mut self, now: Time, pings: u32) -> Result<(), SerialError> {
        self.handshake.reset();
        let ping = self.handshake.ping().to_vec();
        self.write_all(&ping)?;
        self.stats.pings += 1;
        self.state = LinkState::Handshaking {
            pings: pings + 1,
            next_ping_at: now.saturating_add(self.config.ping_interval),
        };
        Ok(())
    }

    fn port(&mut self) -> Result<&mut O::Port, SerialError> {
        self.port.as_mut().ok_or(SerialError::HungUp)
    }

    /// Reads everything waiting, without blocking.
    fn read_available(&mut self) -> Result<(), SerialError> {
        let mut scratch = std::mem::take(&mut self.scratch);
        let result = self.read_into(&mut scratch);
        self.scratch = scratch;
        result
    }

    fn read_into(&mut self, scratch: &mut [u8]) -> Result<(), SerialError> {
        let max = self.config.max_received;
        loop {
            let port = self.port()?;
            port.set_io_timeout(Duration::ZERO)
                .map_err(|source| SerialError::Read { source })?;
            match port.read(scratch) {
                Ok(0) => {
                    self.stats.hangups += 1;
                    return Err(SerialError::HungUp);
                }
                Ok(n) => {
                    self.stats.bytes_received += n as u64;
                    self.received.extend_from_slice(&scratch[..n]);
                    if self.received.len() > max {
                        let extra = self.received.len() - max;
                        self.received.drain(..extra);
                        self.stats.received_dropped += extra as u64;
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock
                    ) =>
                {
                    return Ok(());
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) if e.kind() == io::ErrorKind::BrokenPipe => {
                    self.stats.hangups += 1;
                    return Err(SerialError::HungUp);
                }
                Err(source) => {
                    self.stats.read_failures += 1;
                    return Err(SerialError::Read { source });
                }
            }
        }
    }

    fn write_all(&mut self, bytes: &[u8]) -> Result<(), SerialError> {
        let timeout = self.config.write_timeout;
        let len = bytes.len();
        let mut written = 0;
        while written < len {
            let port = self.port()?;
            port.set_io_timeout(timeout)
                .map_err(|source| SerialError::Write {
                    written,
                    len,
                    source,
                })?;
            match port.write(&bytes[written..]) {
                Ok(0) => {
                    self.stats.partial_writes += 1;
                    return Err(SerialError::PartialWrite { written, len });
                }
                Ok(n) => {
                    written += n;
                    self.stats.bytes_sent += n as u64;
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock
                    ) =>
                {
                    if written == 0 {
                        self.stats.write_timeouts += 1;
                        return Err(SerialError::WriteTimeout { len });
                    }
                    self.stats.partial_writes += 1;
                    return Err(SerialError::PartialWrite { written, len });
                }
                Err(e) if e.kind() == io::ErrorKind::BrokenPipe => {
                    self.stats.hangups += 1;
                    return Err(SerialError::HungUp);
                }
                Err(source) => {
                    self.stats.write_failures += 1;
                    return Err(SerialError::Write {
                        written,
                        len,
                        source,
                    });
                }
            }
        }
        self.port()?.flush().map_err(|source| SerialError::Write {
            written,
            len,
            source,
        })
    }

    fn fail(&mut self, now: Time, e: SerialError) {
        if matches!(e, SerialError::Open { .. }) {
            self.stats.open_failures += 1;
        }
        self.port = None;
        self.received.clear();
        self.failures = self.failures.saturating_add(1);
        self.state = LinkState::Closed {
            retry_at: now.saturating_add(self.config.backoff(self.failures)),
        };
        self.last_error = Some(e);
    }

    /// Ticks the link every `poll` on `clock` until it is ready or `timeout` has passed.
    pub fn connect(
        &mut self,
        clock: &dyn Clock,
        timeout: Duration,
        poll: Duration,
    ) -> Result<(), SerialError> {
        let start = clock.now();
        loop {
            if self.tick(clock) == LinkState::Ready {
                return Ok(());
            }
            let waited = clock.now().saturating_since(start);
            if waited >= timeout {
                return Err(self
                    .last_error
                    .take()
                    .unwrap_or(SerialError::NotReady { waited }));
            }
            clock.sleep(poll);
        }
    }

    /// Takes the bytes the device sent since the last call (while ready).
    pub fn take_received(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.received)
    }

    pub fn state(&self) -> LinkState {
        self.state
    }

    /// Consecutive failures since the last successful handshake.
    pub fn failures(&self) -> u32 {
        self.failures
    }

    /// The fault that last closed the link.
    pub fn last_error(&self) -> Option<&SerialError> {
        self.last_error.as_ref()
    }

    pub fn stats(&self) -> SerialStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::SimClock;
    use serialport::TTYPort;
    use std::sync::mpsc;

    /// Ping `PING\n`, reply `PONG\n` (a stand-in for a robot protocol).
    #[derive(Default)]
    struct Pong {
        seen: Vec<u8>,
    }

    impl Handshake for Pong {
        fn ping(&self) -> &[u8] {
            b"PING\n"
        }
        fn reset(&mut self) {
            self.seen.clear();
        }
        fn feed(&mut self, bytes: &[u8]) -> bool {
            self.seen.extend_from_slice(bytes);
            self.seen.windows(5).any(|w| w == b"PONG\n")
        }
    }

    /// Hands out the ports a test plugs in; "no device" when none is waiting.
    struct Plugs<P>(mpsc::Receiver<P>);

    impl<P: Port> Opener for Plugs<P> {
        type Port = P;
        fn name(&self) -> String {
            "test port".into()
        }
        fn open(&mut self) -> Result<P, serialport::Error> {
            self.0
                .try_recv()
                .map_err(|_| serialport::Error::new(serialport::ErrorKind::NoDevice, "unplugged"))
        }
    }

    /// A port that answers the first ping and then takes only `room` more bytes, as a device whose
    /// buffers are full does; reads time out after the reply.
    struct Stuck {
        reply: Vec<u8>,
        room: usize,
        written: usize,
    }

    impl Read for Stuck {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            if self.reply.is_empty() || self.written == 0 {
                return Err(io::ErrorKind::TimedOut.into());
            }
            let n = buf.len().min(self.reply.len());
            buf[..n].copy_from_slice(&self.reply[..n]);
            self.reply.drain(..n);
            Ok(n)
        }
    }

    impl Write for Stuck {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if self.room == 0 {
                return Err(io::ErrorKind::TimedOut.into());
            }
            let n = buf.len().min(self.room);
            self.room -= n;
            self.written += n;
            Ok(n)
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    impl Port for Stuck {
        fn set_io_timeout(&mut self, _: Duration) -> io::Result<()> {
            Ok(())
        }
    }

    fn config() -> SerialConfig {
        SerialConfig::new(SerialSpec {
            backoff_max: Duration::from_millis(800),
            ..SerialSpec::arduino_uno()
        })
        .unwrap()
    }

    fn read_exact_real(master: &mut TTYPort, n: usize) -> Vec<u8> {
        master.set_timeout(Duration::from_secs(2)).unwrap();
        let mut out = vec![0; n];
        master.read_exact(&mut out).unwrap();
        out
    }

    fn nothing_waiting(master: &mut TTYPort) -> bool {
        master.set_timeout(Duration::from_millis(30)).unwrap();
        let mut b = [0u8; 64];
        matches!(master.read(&mut b), Err(e) if e.kind() == io::ErrorKind::TimedOut)
    }

    /// Ticks without moving simulated time until `done` or a real-time bound.
    fn tick_until<O: Opener, H: Handshake>(
        link: &mut SerialLink<O, H>,
        clock: &SimClock,
        done: impl Fn(LinkState) -> bool,
    ) -> LinkState {
        let start = std::time::Instant::now();
        loop {
            let s = link.tick(clock);
            if done(s) || start.elapsed() > Duration::from_secs(2) {
                return s;
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    /// Plays the firmware's side of the handshake on the master end.
    fn answer_ping(master: &mut TTYPort) {
        assert_eq!(read_exact_real(master, 5), b"PING\n");
        master.write_all(b"PONG\n").unwrap();
    }

    #[test]
    fn config_is_validated_and_backoff_doubles_to_its_cap() {
        let s = SerialSpec::arduino_uno();
        assert_eq!(
            SerialConfig::new(SerialSpec { max_pings: 0, ..s }),
            Err(SerialConfigError::Zero { field: "max_pings" })
        );
        assert_eq!(
            SerialConfig::new(SerialSpec {
                ping_interval: Duration::ZERO,
                ..s
            }),
            Err(SerialConfigError::Zero {
                field: "ping_interval"
            })
        );
        assert!(matches!(
            SerialConfig::new(SerialSpec {
                backoff_max: Duration::from_millis(1),
                ..s
            }),
            Err(SerialConfigError::BackoffOrder { .. })
        ));
        assert_eq!(
            PortPath::new("/dev/ttyACM0", 0),
            Err(SerialConfigError::ZeroBaud)
        );
        let c = config();
        let ms: Vec<u128> = (1..=6).map(|f| c.backoff(f).as_millis()).collect();
        assert_eq!(ms, [100, 200, 400, 800, 800, 800]);
        assert_eq!(c.backoff(u32::MAX), Duration::from_millis(800));
    }

    #[test]
    fn missing_port_retries_with_exponential_backoff_on_the_clock() {
        let clock = SimClock::new(Time::ZERO);
        let opener = PortPath::new("/dev/inhand-no-such-port", 115_200).unwrap();
        let mut link = SerialLink::new(config(), opener, Pong::default(), clock.now());
        let mut retries = Vec::new();
        for _ in 0..6 {
            match link.tick(&clock) {
                LinkState::Closed { retry_at } => {
                    retries.push(retry_at.saturating_since(clock.now()).as_millis());
                    // Just before the retry time nothing happens.
                    clock
                        .set(Time::from_nanos(retry_at.as_nanos() - 1))
                        .unwrap();
                    assert_eq!(link.tick(&clock), LinkState::Closed { retry_at });
                    clock.set(retry_at).unwrap();
                }
                s => panic!("unexpected {s:?}"),
            }
        }
        assert_eq!(retries, [100, 200, 400, 800, 800, 800]);
        assert_eq!(link.stats().open_failures, 6);
        assert!(
            matches!(link.last_error(), Some(SerialError::Open { port, .. }) if port == "/dev/inhand-no-such-port")
        );
    }

    #[test]
    fn boot_wait_then_ping_then_frames_newest_wins() {
        let clock = SimClock::new(Time::ZERO);
        let (tx, rx) = mpsc::channel();
        let (mut master, slave) = TTYPort::pair().unwrap();
        tx.send(slave).unwrap();
        let mut link = SerialLink::new(config(), Plugs(rx), Pong::default(), clock.now());
        assert_eq!(
            link.tick(&clock),
            LinkState::Booting {
                until: Time::from_millis(2000)
            }
        );
        link.submit(b"old\n".to_vec());
        clock.advance(Duration::from_nanos(1_999_999_999));
        assert_eq!(
            link.tick(&clock),
            LinkState::Booting {
                until: Time::from_millis(2000)
            }
        );
        assert!(
            nothing_waiting(&mut master),
            "nothing may be written during the boot wait"
        );
        clock.advance(Duration::from_nanos(1));
        assert!(matches!(
            link.tick(&clock),
            LinkState::Handshaking { pings: 1, .. }
        ));
        // No answer: a second ping after the interval.
        assert_eq!(read_exact_real(&mut master, 5), b"PING\n");
        clock.advance(Duration::from_millis(100));
        assert!(matches!(
            link.tick(&clock),
            LinkState::Handshaking { pings: 2, .. }
        ));
        answer_ping(&mut master);
        link.submit(b"new\n".to_vec());
        assert_eq!(
            tick_until(&mut link, &clock, |s| s == LinkState::Ready),
            LinkState::Ready
        );
        assert_eq!(read_exact_real(&mut master, 4), b"new\n");
        assert!(
            nothing_waiting(&mut master),
            "the replaced frame must never be sent"
        );
        // Round trip: the device talks back.
        master.write_all(b"STATUS ok").unwrap();
        let mut got = Vec::new();
        let start = std::time::Instant::now();
        while got.len() < 9 && start.elapsed() < Duration::from_secs(2) {
            link.tick(&clock);
            got.extend(link.take_received());
        }
        assert_eq!(got, b"STATUS ok");
        let s = link.stats();
        assert_eq!(
            (
                s.opens,
                s.pings,
                s.handshakes,
                s.frames_sent,
                s.frames_replaced
            ),
            (1, 2, 1, 1, 1)
        );
    }

    #[test]
    fn unanswered_pings_reopen_the_port() {
        let clock = SimClock::new(Time::ZERO);
        let (tx, rx) = mpsc::channel();
        let (_master, slave) = TTYPort::pair().unwrap();
        tx.send(slave).unwrap();
        let spec = SerialSpec {
            max_pings: 3,
            ..SerialSpec::arduino_uno()
        };
        let mut link = SerialLink::new(
            SerialConfig::new(spec).unwrap(),
            Plugs(rx),
            Pong::default(),
            clock.now(),
        );
        link.tick(&clock);
        clock.advance(Duration::from_secs(2));
        for _ in 0..3 {
            assert!(matches!(link.tick(&clock), LinkState::Handshaking { .. }));
            clock.advance(Duration::from_millis(100));
        }
        assert!(matches!(link.tick(&clock), LinkState::Closed { .. }));
        assert!(matches!(
            link.last_error(),
            Some(SerialError::NoReply { pings: 3 })
        ));
        assert_eq!(link.stats().handshake_failures, 1);
    }

    #[test]
    fn peer_closing_reconnects_with_backoff_and_keeps_one_frame() {
        let clock = SimClock::new(Time::ZERO);
        let (tx, rx) = mpsc::channel();
        let (mut master, slave) = TTYPort::pair().unwrap();
        tx.send(slave).unwrap();
        let mut link = SerialLink::new(config(), Plugs(rx), Pong::default(), clock.now());
        link.tick(&clock);
        clock.advance(Duration::from_secs(2));
        link.tick(&clock);
        answer_ping(&mut master);
        assert_eq!(
            tick_until(&mut link, &clock, |s| s == LinkState::Ready),
            LinkState::Ready
        );

        // Unplug: the peer closes its end.
        drop(master);
        let s = tick_until(&mut link, &clock, |s| matches!(s, LinkState::Closed { .. }));
        assert_eq!(
            s,
            LinkState::Closed {
                retry_at: clock.now().saturating_add(Duration::from_millis(100))
            }
        );
        assert!(matches!(link.last_error(), Some(SerialError::HungUp)));
        // Frames submitted while unplugged: only the newest survives.
        for i in 0..5u8 {
            link.submit(vec![b'0' + i, b'\n']);
        }
        // Still unplugged at the retries: 200 ms, then 400 ms.
        clock.advance(Duration::from_millis(100));
        assert_eq!(
            link.tick(&clock),
            LinkState::Closed {
                retry_at: clock.now().saturating_add(Duration::from_millis(200))
            }
        );
        clock.advance(Duration::from_millis(200));
        assert_eq!(
            link.tick(&clock),
            LinkState::Closed {
                retry_at: clock.now().saturating_add(Duration::from_millis(400))
            }
        );
        // Plugged in again: reopened at the next retry, boot wait, ping, the newest frame.
        let (mut master, slave) = TTYPort::pair().unwrap();
        tx.send(slave).unwrap();
        clock.advance(Duration::from_millis(400));
        assert!(matches!(link.tick(&clock), LinkState::Booting { .. }));
        clock.advance(Duration::from_secs(2));
        link.tick(&clock);
        answer_ping(&mut master);
        assert_eq!(
            tick_until(&mut link, &clock, |s| s == LinkState::Ready),
            LinkState::Ready
        );
        assert_eq!(read_exact_real(&mut master, 2), b"4\n");
        assert!(nothing_waiting(&mut master));
        let st = link.stats();
        assert_eq!(
            (
                st.opens,
                st.open_failures,
                st.hangups,
                st.frames_replaced,
                st.frames_sent
            ),
            (2, 2, 1, 4, 1)
        );
        assert_eq!(link.failures(), 0);
    }

    /// Brings a link on a [`Stuck`] port with `room` bytes after the ping to ready.
    fn stuck_link(room: usize) -> (SimClock, SerialLink<Plugs<Stuck>, Pong>) {
        let clock = SimClock::new(Time::ZERO);
        let (tx, rx) = mpsc::channel();
        tx.send(Stuck {
            reply: b"PONG\n".to_vec(),
            room: 5 + room,
            written: 0,
        })
        .unwrap();
        let mut link = SerialLink::new(config(), Plugs(rx), Pong::default(), clock.now());
        link.tick(&clock);
        clock.advance(Duration::from_secs(2));
        link.tick(&clock);
        assert_eq!(link.tick(&clock), LinkState::Ready);
        (clock, link)
    }

    #[test]
    fn write_timeout_closes_the_link_and_keeps_the_frame() {
        let (clock, mut link) = stuck_link(0);
        link.submit(vec![0x55; 17]);
        let s = link.tick(&clock);
        assert_eq!(
            s,
            LinkState::Closed {
                retry_at: clock.now().saturating_add(Duration::from_millis(100))
            }
        );
        assert!(matches!(
            link.last_error(),
            Some(SerialError::WriteTimeout { len: 17 })
        ));
        assert_eq!(link.stats().write_timeouts, 1);
        assert!(link.has_pending());
    }

    #[test]
    fn partial_write_closes_the_link() {
        let (clock, mut link) = stuck_link(3);
        link.submit(vec![0x55; 17]);
        assert!(matches!(link.tick(&clock), LinkState::Closed { .. }));
        assert!(matches!(
            link.last_error(),
            Some(SerialError::PartialWrite {
                written: 3,
                len: 17
            })
        ));
        let s = link.stats();
        assert_eq!((s.partial_writes, s.bytes_sent, s.frames_sent), (1, 8, 0));
    }

    #[test]
    fn a_real_port_by_path_on_a_pty() {
        let clock = SimClock::new(Time::ZERO);
        let (mut master, slave) = TTYPort::pair().unwrap();
        let path = slave.name().unwrap();
        let opener = PortPath::new(path, 115_200).unwrap();
        let mut link = SerialLink::new(config(), opener, Pong::default(), clock.now());
        assert!(
            matches!(link.tick(&clock), LinkState::Booting { .. }),
            "{:?}",
            link.last_error()
        );
        clock.advance(Duration::from_secs(2));
        link.tick(&clock);
        answer_ping(&mut master);
        link.submit(b"frame".to_vec());
        assert_eq!(
            tick_until(&mut link, &clock, |s| s == LinkState::Ready),
            LinkState::Ready
        );
        assert_eq!(read_exact_real(&mut master, 5), b"frame");
        drop(slave);
    }

    #[test]
    fn connect_waits_on_the_simulated_clock_and_names_its_failure() {
        let clock = SimClock::new(Time::ZERO);
        let opener = PortPath::new("/dev/inhand-no-such-port", 115_200).unwrap();
        let mut link = SerialLink::new(config(), opener, Pong::default(), clock.now());
        let r = link.connect(&clock, Duration::from_secs(3), Duration::from_millis(50));
        assert!(matches!(r, Err(SerialError::Open { .. })));
        assert_eq!(clock.now(), Time::from_millis(3000));
    }
}
