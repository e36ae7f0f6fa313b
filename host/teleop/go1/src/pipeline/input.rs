//! Where the run's landmark frames come from (docs/teleop/go1.md section 1): the core's
//! synthetic operator (with its ground truth, from which the depth camera renders the depth at
//! the keypoints), a recording in the core's JSONL format, or live datagrams on the core's UDP
//! source. Recorded and live frames carry no ground truth: their depth is the frames' own
//! `depth_m` at the keypoints (a user's depth camera), lifted on the same path, or none.

use std::net::SocketAddr;
use std::path::Path;

use inhand_teleop::landmarks::{
    Frame, JsonlReader, LandmarkError, LandmarkSource, SourceStats, SyntheticSource, UdpSource,
};
use inhand_teleop::operator::{HandTruth, Profile, Script};

/// The longest pause between two recorded frames the run waits through, seconds.
pub const MAX_GAP_S: f64 = 1.0;

/// The input's settings.
#[derive(Clone, Debug)]
pub enum InputConfig {
    /// The synthetic operator with a gesture script.
    Operator { profile: Profile, script: Script },
    /// Frames of a recording, played at their timestamps (`name` for messages).
    Recorded { name: String, frames: Vec<Frame> },
    /// Frames received on this loopback address.
    Udp { addr: SocketAddr },
}

impl InputConfig {
    /// Reads a JSONL recording whole; the first bad line is an error naming the file and the
    /// line (a recording is a file the user can fix, not a stream to survive).
    pub fn recording(path: &Path) -> Result<InputConfig, LandmarkError> {
        let mut reader = JsonlReader::open(path)?;
        let mut frames = Vec::new();
        while let Some(f) = reader.next_checked() {
            frames.push(f?);
        }
        Ok(InputConfig::Recorded {
            name: path.display().to_string(),
            frames,
        })
    }
}

/// One step's frame: the frame, and for the synthetic operator its truth.
pub struct Arrival {
    pub frame: Frame,
    pub truth: Option<HandTruth>,
}

/// The running input.
pub enum Input {
    Synthetic(Box<SyntheticSource>),
    Recorded {
        frames: Vec<Frame>,
        cursor: usize,
        stats: SourceStats,
    },
    Live(Box<UdpSource>),
}

impl Input {
    /// The next step, for a frame period of `frame_s`: its frame (a live input may have none
    /// this step) and the time to the step after it, seconds; `None` at the end of the input.
    pub fn next(&mut self, frame_s: f64) -> Option<(Option<Arrival>, f64)> {
        match self {
            Input::Synthetic(src) => src.next_frame().map(|sf| {
                let arrival = Arrival {
                    frame: sf.frame,
                    truth: Some(sf.truth),
                };
                (Some(arrival), frame_s)
            }),
            Input::Recorded {
                frames,
                cursor,
                stats,
            } => {
                let frame = frames.get(*cursor).cloned()?;
                *cursor += 1;
                stats.received += 1;
                stats.delivered += 1;
                // The time to the next frame; the last frame holds for one frame period, and a
                // pause in the recording longer than MAX_GAP_S is shortened to it.
                let dt_s = frames
                    .get(*cursor)
                    .map_or(frame_s, |f| (f.t_ms() - frame.t_ms()) / 1000.0);
                Some((
                    Some(Arrival { frame, truth: None }),
                    dt_s.clamp(0.0, MAX_GAP_S),
                ))
            }
            Input::Live(src) => {
                // The newest frame that arrived since the last step.
                let mut newest = None;
                while let Some(f) = src.poll() {
                    newest = Some(f);
                }
                Some((newest.map(|frame| Arrival { frame, truth: None }), frame_s))
            }
        }
    }

    /// What came in and what was dropped.
    pub fn stats(&self) -> SourceStats {
        match self {
            Input::Synthetic(src) => *src.stats(),
            Input::Recorded { stats, .. } => *stats,
            Input::Live(src) => *src.stats(),
        }
    }
}
