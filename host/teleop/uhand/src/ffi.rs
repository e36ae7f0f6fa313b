//! The crate's only `unsafe` code: the firmware's host entry points (`firmware/firmware_host.c`,
//! linked by `build.rs`) and owning handles around them. Everything above this module is safe.

use std::ptr::NonNull;

/// Longest TWI transaction the host shim records (`UH_HOST_TWI_DATA_MAX`).
pub(crate) const TWI_DATA_MAX: usize = 32;
/// Longest output of one parser byte (`UH_FRAME_MAX`).
const PARSER_OUT_MAX: usize = 21;

/// `struct uh_twi_record` of `hal_host.h`.
#[repr(C)]
#[derive(Clone, Copy)]
pub(crate) struct TwiRecord {
    pub t_us: u64,
    pub t_end_us: u64,
    pub addr: u8,
    pub len: u8,
    pub acked: u8,
    pub result: u8,
    pub data: [u8; TWI_DATA_MAX],
}

#[repr(C)]
struct UhHost {
    _opaque: [u8; 0],
}

#[repr(C)]
struct UhParser {
    _opaque: [u8; 0],
}

unsafe extern "C" {
    fn uh_host_create(device_addr: i16) -> *mut UhHost;
    fn uh_host_destroy(h: *mut UhHost);
    fn uh_host_inject(h: *mut UhHost, reg: u16, kind: u8, at: u8, count: u32) -> u8;
    #[allow(clippy::too_many_arguments)]
    fn uh_host_boot(
        h: *mut UhHost,
        min_deg: *const u8,
        max_deg: *const u8,
        invert_mask: u8,
        watchdog_detach: u8,
        watchdog_ms: u16,
        osc_hz: u32,
        pwm_hz: u16,
        pca_addr: u8,
    );
    fn uh_host_send(h: *mut UhHost, data: *const u8, len: usize);
    fn uh_host_run_until(h: *mut UhHost, t_us: u64);
    fn uh_host_now(h: *const UhHost) -> u64;
    fn uh_host_tx_take(h: *mut UhHost, out: *mut u8, cap: usize) -> usize;
    fn uh_host_twi_count(h: *const UhHost) -> usize;
    fn uh_host_twi_records(h: *const UhHost) -> *const TwiRecord;
    fn uh_host_twi_clear(h: *mut UhHost);
    fn uh_host_parser_create() -> *mut UhParser;
    fn uh_host_parser_destroy(p: *mut UhParser);
    fn uh_host_parser_push(p: *mut UhParser, byte: u8, out: *mut u8, cap: usize) -> usize;
    fn uh_host_parser_flush(p: *mut UhParser, out: *mut u8, cap: usize) -> usize;
    fn uh_host_parser_counters(p: *const UhParser, out: *mut u16);
    fn uh_pca_prescale(osc_hz: u32, pwm_hz: u16) -> u8;
    fn uh_pca_ticks(osc_hz: u32, prescale: u8, pulse_us: u16) -> u16;
}

/// The firmware's settings in the form `uh_host_boot` takes.
pub(crate) struct BootArgs {
    pub min_deg: [u8; 6],
    pub max_deg: [u8; 6],
    pub invert_mask: u8,
    pub watchdog_detach: bool,
    pub watchdog_ms: u16,
    pub osc_hz: u32,
    pub pwm_hz: u16,
    pub pca_addr: u8,
}

/// One host firmware instance (`struct uh_host`), freed on drop.
pub(crate) struct Host(NonNull<UhHost>);

// SAFETY: the instance is reached only through this owning handle (no aliasing), and the C code
// keeps no global or thread-local state, so moving it to another thread is sound.
unsafe impl Send for Host {}

impl Host {
    /// `None` when the allocation failed.
    pub fn new(device_addr: Option<u8>) -> Option<Self> {
        let addr = device_addr.map_or(-1, i16::from);
        // SAFETY: plain call; the result is checked for NULL.
        NonNull::new(unsafe { uh_host_create(addr) }).map(Host)
    }

    /// Adds a fault rule; `false` when the rule table is full.
    pub fn inject(&mut self, reg: u16, kind: u8, at: u8, count: u32) -> bool {
        // SAFETY: `self.0` is a live instance owned by this handle.
        unsafe { uh_host_inject(self.0.as_ptr(), reg, kind, at, count) != 0 }
    }

    pub fn boot(&mut self, a: &BootArgs) {
        // SAFETY: live instance; both arrays hold the 6 bytes the C side copies.
        unsafe {
            uh_host_boot(
                self.0.as_ptr(),
                a.min_deg.as_ptr(),
                a.max_deg.as_ptr(),
                a.invert_mask,
                u8::from(a.watchdog_detach),
                a.watchdog_ms,
                a.osc_hz,
                a.pwm_hz,
                a.pca_addr,
            );
        }
    }

    pub fn send(&mut self, bytes: &[u8]) {
        // SAFETY: live instance; the C side copies `len` bytes from the slice.
        unsafe { uh_host_send(self.0.as_ptr(), bytes.as_ptr(), bytes.len()) }
    }

    pub fn run_until(&mut self, t_us: u64) {
        // SAFETY: live instance.
        unsafe { uh_host_run_until(self.0.as_ptr(), t_us) }
    }

    pub fn now(&self) -> u64 {
        // SAFETY: live instance, read only.
        unsafe { uh_host_now(self.0.as_ptr()) }
    }

    /// The bytes transmitted since the last call.
    pub fn take_tx(&mut self) -> Vec<u8> {
        let mut out = Vec::new();
        let mut chunk = [0u8; 256];
        loop {
            // SAFETY: live instance; the C side writes at most `chunk.len()` bytes.
            let n = unsafe { uh_host_tx_take(self.0.as_ptr(), chunk.as_mut_ptr(), chunk.len()) };
            out.extend_from_slice(&chunk[..n]);
            if n < chunk.len() {
                return out;
            }
        }
    }

    /// The TWI transactions recorded since the last call.
    pub fn take_twi(&mut self) -> Vec<TwiRecord> {
        // SAFETY: live instance; the C side returns its record array and its length, valid until
        // the next call into the instance, and the records are copied out before that.
        let records = unsafe {
            let n = uh_host_twi_count(self.0.as_ptr());
            let p = uh_host_twi_records(self.0.as_ptr());
            if n == 0 || p.is_null() {
                Vec::new()
            } else {
                std::slice::from_raw_parts(p, n).to_vec()
            }
        };
        // SAFETY: live instance.
        unsafe { uh_host_twi_clear(self.0.as_ptr()) };
        records
    }
}

impl Drop for Host {
    fn drop(&mut self) {
        // SAFETY: the handle owns the instance and drops it exactly once.
        unsafe { uh_host_destroy(self.0.as_ptr()) }
    }
}

/// The firmware's frame parser alone (`struct uh_parser`), freed on drop.
pub(crate) struct Parser(NonNull<UhParser>);

// SAFETY: as for `Host`: exclusively owned, no shared state in the C code.
unsafe impl Send for Parser {}

impl Parser {
    pub fn new() -> Option<Self> {
        // SAFETY: plain call; the result is checked for NULL.
        NonNull::new(unsafe { uh_host_parser_create() }).map(Parser)
    }

    /// Feeds one byte; the frames it completed as `func, len, data...` records.
    pub fn push(&mut self, byte: u8) -> Vec<u8> {
        let mut out = [0u8; PARSER_OUT_MAX];
        // SAFETY: live parser; the C side writes at most `out.len()` bytes.
        let n = unsafe { uh_host_parser_push(self.0.as_ptr(), byte, out.as_mut_ptr(), out.len()) };
        out[..n].to_vec()
    }

    /// Gives up pending partial frames; the frames found behind them, as `push` returns them.
    pub fn flush(&mut self) -> Vec<u8> {
        let mut out = [0u8; PARSER_OUT_MAX];
        // SAFETY: live parser; the C side writes at most `out.len()` bytes.
        let n = unsafe { uh_host_parser_flush(self.0.as_ptr(), out.as_mut_ptr(), out.len()) };
        out[..n].to_vec()
    }

    /// frames, bad_checksum, bad_length, unknown_func, noise, ascii_errors, truncated.
    pub fn counters(&self) -> [u16; 7] {
        let mut out = [0u16; 7];
        // SAFETY: live parser; the C side writes exactly 7 counters.
        unsafe { uh_host_parser_counters(self.0.as_ptr(), out.as_mut_ptr()) };
        out
    }
}

impl Drop for Parser {
    fn drop(&mut self) {
        // SAFETY: the handle owns the parser and drops it exactly once.
        unsafe { uh_host_parser_destroy(self.0.as_ptr()) }
    }
}

/// The firmware's prescale arithmetic (`uh_pca_prescale`).
pub(crate) fn pca_prescale(osc_hz: u32, pwm_hz: u16) -> u8 {
    // SAFETY: pure function of its arguments.
    unsafe { uh_pca_prescale(osc_hz, pwm_hz) }
}

/// The firmware's microseconds-to-ticks arithmetic (`uh_pca_ticks`).
pub(crate) fn pca_ticks(osc_hz: u32, prescale: u8, pulse_us: u16) -> u16 {
    // SAFETY: pure function of its arguments.
    unsafe { uh_pca_ticks(osc_hz, prescale, pulse_us) }
}
