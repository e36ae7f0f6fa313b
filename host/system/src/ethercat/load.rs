//! Bus load of in-hand processing against streaming the camera data (Fast Reactive Grasping section I and
//! III-A: the in-hand FPGA exists to avoid "high bandwidth raw data streaming via the robot's
//! real-time data bus").
//!
//! Every mode sends one frame per 1 ms cycle with the same EtherCAT framing as the process-
//! data frame ([`super::frame`]); a mode's extra payload is split into datagrams of at most
//! [`super::frame::MTU`] bytes per Ethernet frame. Two ways of sizing the image payload:
//! *sustained* spreads one camera period's bytes evenly over the cycles of the period (the
//! data then arrives up to a whole period late), *latency-matched* delivers them within the
//! time the in-hand FPGA takes for the five images (5 inferences), i.e. with no more delay than
//! in-hand processing adds. Loads above 100 % do not fit the line.

use serde::Serialize;

use super::frame::{
    self, DATAGRAM_HEADER, ECAT_HEADER, ETH_HEADER, FCS_BYTES, MIN_FRAME, MTU, WKC_BYTES,
};
use super::pdo::{INPUT_BYTES, OUTPUT_BYTES};

/// One row of the comparison.
#[derive(Clone, Debug, Serialize)]
pub struct LoadRow {
    pub mode: String,
    /// Payload bytes per camera period (all five cameras), beyond the process data.
    pub bytes_per_period: u64,
    /// Payload per 1 ms cycle and the frames it needs.
    pub bytes_per_cycle: u64,
    pub frames_per_cycle: u64,
    /// Bytes on the wire per cycle (preamble and gap included) and the line time.
    pub wire_bytes_per_cycle: u64,
    pub wire_us_per_cycle: f64,
    /// Share of the 1 ms cycle the line is busy, %.
    pub load_percent: f64,
}

/// Inputs of the comparison.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct LoadParams {
    pub cameras: u32,
    pub width: u32,
    pub height: u32,
    pub period_us: f64,
    pub cycle_us: f64,
    pub mbit_s: f64,
    /// Time of the five in-hand inferences, us (the latency-matched window).
    pub processing_us: f64,
}

/// Wire bytes of one cycle carrying the process data plus `extra` payload bytes.
fn cycle_wire(extra: u64) -> (u64, u64) {
    let pd =
        (DATAGRAM_HEADER + INPUT_BYTES + WKC_BYTES) + (DATAGRAM_HEADER + OUTPUT_BYTES + WKC_BYTES);
    let room = (MTU - ECAT_HEADER - pd - DATAGRAM_HEADER - WKC_BYTES) as u64;
    let frame_len = |payload: usize| (ETH_HEADER + payload).max(MIN_FRAME) + FCS_BYTES;
    let mut wire = 0u64;
    let mut frames = 1u64;
    // First frame: process data plus as much payload as fits.
    let first = extra.min(room);
    let first_payload = ECAT_HEADER
        + pd
        + if first > 0 {
            DATAGRAM_HEADER + first as usize + WKC_BYTES
        } else {
            0
        };
    wire += frame::wire_bytes(frame_len(first_payload)) as u64;
    let mut left = extra - first;
    let per = (MTU - ECAT_HEADER - DATAGRAM_HEADER - WKC_BYTES) as u64;
    while left > 0 {
        let n = left.min(per);
        wire += frame::wire_bytes(frame_len(
            ECAT_HEADER + DATAGRAM_HEADER + n as usize + WKC_BYTES,
        )) as u64;
        left -= n;
        frames += 1;
    }
    (wire, frames)
}

fn row(mode: &str, bytes_per_period: u64, window_us: f64, p: &LoadParams) -> LoadRow {
    let cycles = (window_us / p.cycle_us).max(1.0);
    let per_cycle = (bytes_per_period as f64 / cycles).ceil() as u64;
    let (wire, frames) = cycle_wire(per_cycle);
    let us = wire as f64 * 8.0 / p.mbit_s;
    LoadRow {
        mode: mode.into(),
        bytes_per_period,
        bytes_per_cycle: per_cycle,
        frames_per_cycle: frames,
        wire_bytes_per_cycle: wire,
        wire_us_per_cycle: us,
        load_percent: 100.0 * us / p.cycle_us,
    }
}

/// The comparison: process data only, masks (1 bit and 1 byte per pixel) and raw RGB888
/// images, sustained and latency-matched.
pub fn compare(p: &LoadParams) -> Vec<LoadRow> {
    let pixels = (p.cameras * p.width * p.height) as u64;
    let mut rows = vec![row("process data (in-hand CNN)", 0, p.period_us, p)];
    for (name, bytes) in [
        ("masks, 1 bit/pixel", pixels.div_ceil(8)),
        ("masks, 1 byte/pixel", pixels),
        ("raw RGB888 images", pixels * 3),
    ] {
        rows.push(row(&format!("{name}, sustained"), bytes, p.period_us, p));
        rows.push(row(
            &format!("{name}, latency-matched"),
            bytes,
            p.processing_us,
            p,
        ));
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> LoadParams {
        LoadParams {
            cameras: 5,
            width: 88,
            height: 72,
            period_us: 1e6 / 10.4,
            cycle_us: 1_000.0,
            mbit_s: 100.0,
            processing_us: 5.0 * 5_463.76,
        }
    }

    #[test]
    fn process_data_frame_matches_the_encoder_and_raw_images_cost_many_times_more() {
        let rows = compare(&params());
        // The process-data frame is 118 bytes, 138 on the wire: 11.04 us of each 1 ms.
        assert_eq!(rows[0].wire_bytes_per_cycle, 138);
        assert!((rows[0].load_percent - 1.104).abs() < 1e-9);
        let raw = rows
            .iter()
            .find(|r| r.mode == "raw RGB888 images, sustained")
            .unwrap();
        assert_eq!(raw.bytes_per_period, 95_040);
        assert_eq!(raw.bytes_per_cycle, 989);
        let fast = rows
            .iter()
            .find(|r| r.mode == "raw RGB888 images, latency-matched")
            .unwrap();
        // 95,040 bytes within 27.3 ms: 3,479 bytes, three frames per cycle.
        assert_eq!(fast.bytes_per_cycle, 3_479);
        assert_eq!(fast.frames_per_cycle, 3);
        assert!(fast.load_percent > 20.0 * rows[0].load_percent);
        let bits = rows
            .iter()
            .find(|r| r.mode == "masks, 1 bit/pixel, sustained")
            .unwrap();
        assert_eq!(bits.bytes_per_period, 3_960);
    }
}
