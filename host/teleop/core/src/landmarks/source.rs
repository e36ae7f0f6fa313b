//! The one interface of every landmark stream (docs/teleop/core.md section 2.2): `poll` gives
//! the next valid, fresh frame or `None`; bad and stale frames are counted by kind and
//! dropped, never passed on and never a panic.

use serde::Serialize;

use crate::landmarks::format::{DropKind, Frame};

/// A stream of validated landmark frames.
pub trait LandmarkSource {
    /// The next valid frame newer than the last one delivered; `None` when no frame is
    /// available now (a live source) or the stream has ended (a recording, a finished
    /// synthetic run: see [`LandmarkSource::ended`]).
    fn poll(&mut self) -> Option<Frame>;

    /// Whether the stream can give no more frames (never true for a live UDP source).
    fn ended(&self) -> bool;

    /// What came in and what was dropped.
    fn stats(&self) -> &SourceStats;
}

/// Frames dropped, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct DropCounts {
    pub oversize: u64,
    pub json: u64,
    pub count: u64,
    pub non_finite: u64,
    pub range: u64,
    pub stale: u64,
}

impl DropCounts {
    pub fn add(&mut self, kind: DropKind) {
        let c = match kind {
            DropKind::Oversize => &mut self.oversize,
            DropKind::Json => &mut self.json,
            DropKind::Count => &mut self.count,
            DropKind::NonFinite => &mut self.non_finite,
            DropKind::Range => &mut self.range,
            DropKind::Stale => &mut self.stale,
        };
        *c = c.saturating_add(1);
    }

    /// The count of one kind.
    pub fn get(&self, kind: DropKind) -> u64 {
        match kind {
            DropKind::Oversize => self.oversize,
            DropKind::Json => self.json,
            DropKind::Count => self.count,
            DropKind::NonFinite => self.non_finite,
            DropKind::Range => self.range,
            DropKind::Stale => self.stale,
        }
    }

    pub fn total(&self) -> u64 {
        [
            self.oversize,
            self.json,
            self.count,
            self.non_finite,
            self.range,
            self.stale,
        ]
        .iter()
        .fold(0u64, |a, b| a.saturating_add(*b))
    }
}

/// Counters of a source.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct SourceStats {
    /// Lines, datagrams or synthetic frames seen.
    pub received: u64,
    /// Frames delivered by `poll`.
    pub delivered: u64,
    pub dropped: DropCounts,
    /// Times the frame counter jumped back far enough to count as a restarted sender.
    pub restarts: u64,
    /// Read errors of the file or socket.
    pub io_errors: u64,
}

/// A frame counter going back by more than this is a restarted sender, not a stale frame
/// (10 s at 24 fps).
pub const RESTART_FRAMES: u64 = 240;

/// Keeps the last delivered frame counter and refuses older ones.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Freshness {
    last: Option<u64>,
}

impl Freshness {
    /// Whether `frame` may be delivered; updates `stats` (stale drop or restart).
    pub fn admit(&mut self, frame: u64, stats: &mut SourceStats) -> bool {
        match self.last {
            Some(last) if frame <= last && last - frame <= RESTART_FRAMES => {
                stats.dropped.add(DropKind::Stale);
                false
            }
            Some(last) if frame <= last => {
                stats.restarts = stats.restarts.saturating_add(1);
                self.last = Some(frame);
                true
            }
            _ => {
                self.last = Some(frame);
                true
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_frames_are_dropped_and_restarts_accepted() {
        let mut f = Freshness::default();
        let mut s = SourceStats::default();
        assert!(f.admit(10, &mut s));
        assert!(!f.admit(10, &mut s), "a duplicate");
        assert!(!f.admit(3, &mut s), "reordered");
        assert!(f.admit(12, &mut s));
        assert_eq!(s.dropped.stale, 2);
        assert!(f.admit(1000, &mut s));
        assert!(f.admit(0, &mut s), "a sender restarted from 0");
        assert_eq!(s.restarts, 1);
        assert_eq!(s.dropped.total(), 2);
    }
}
