//! The landmark frame format: MediaPipe's hand landmarker output as one JSON object per frame
//! (docs/teleop/core.md section 2.1), its serde types ([`RawFrame`], [`RawHand`]) and the
//! validated [`Frame`] that holds only finite, 21-point hands.

use serde::{Deserialize, Serialize};

/// Landmarks per hand (MediaPipe's hand model).
pub const LANDMARKS: usize = 21;
/// The largest frame accepted, bytes of JSON (two hands with depth take about 8 KiB).
pub const MAX_FRAME_BYTES: usize = 32 * 1024;
/// The most hands in one frame.
pub const MAX_HANDS: usize = 4;

/// A frame as it is on the wire. Unknown fields are refused, so a bridge cannot drift
/// silently from this format.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFrame {
    /// Capture time stamp, milliseconds (the camera frame's, not the arrival's).
    pub t_ms: f64,
    /// Camera frame counter; receivers drop frames older than the last one.
    pub frame: u64,
    /// The detected hands, none when no hand is seen.
    pub hands: Vec<RawHand>,
}

/// One hand as it is on the wire.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawHand {
    /// "Left" or "Right" (MediaPipe's label, which assumes a mirrored image).
    pub handedness: String,
    /// Handedness classification score, [0, 1].
    pub score: f64,
    /// Hand presence score, [0, 1], when the bridge gives one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub presence: Option<f64>,
    /// 21 x [x, y, z]: x and y normalised by image width and height, z relative to the wrist
    /// in the scale of x (smaller = nearer the camera).
    pub landmarks: Vec<Vec<f64>>,
    /// 21 x [X, Y, Z] in metres, origin near the hand's centre.
    pub world: Vec<Vec<f64>>,
    /// Depth of each landmark from a depth camera, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth_m: Option<Vec<f64>>,
}

/// MediaPipe's handedness label.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Handedness {
    Left,
    Right,
}

impl Handedness {
    pub fn label(self) -> &'static str {
        match self {
            Handedness::Left => "Left",
            Handedness::Right => "Right",
        }
    }

    pub fn flipped(self) -> Handedness {
        match self {
            Handedness::Left => Handedness::Right,
            Handedness::Right => Handedness::Left,
        }
    }
}

impl From<crate::operator::Side> for Handedness {
    fn from(s: crate::operator::Side) -> Handedness {
        match s {
            crate::operator::Side::Left => Handedness::Left,
            crate::operator::Side::Right => Handedness::Right,
        }
    }
}

/// One validated hand: 21 finite landmarks and world points, scores in [0, 1].
#[derive(Clone, Debug, PartialEq)]
pub struct Hand {
    handedness: Handedness,
    score: f64,
    presence: Option<f64>,
    landmarks: [[f64; 3]; LANDMARKS],
    world: [[f64; 3]; LANDMARKS],
    depth_m: Option<[f64; LANDMARKS]>,
}

/// One validated frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    t_ms: f64,
    frame: u64,
    hands: Vec<Hand>,
}

/// Why a frame was refused. Each has a [`DropKind`] under which stream readers count it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FrameError {
    #[error("frame of {len} bytes is over the {limit}-byte limit")]
    Oversize { len: usize, limit: usize },
    #[error("bad JSON at line {line} column {column}: {message}")]
    Json {
        line: usize,
        column: usize,
        message: String,
    },
    #[error("hand {hand}: {field} has {count} entries, not {expected}")]
    Count {
        hand: usize,
        field: String,
        count: usize,
        expected: usize,
    },
    #[error("{field} is not finite")]
    NonFinite { field: String },
    #[error("{field} = {value}: {reason}")]
    Range {
        field: String,
        value: String,
        reason: &'static str,
    },
}

/// The kinds under which dropped frames are counted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DropKind {
    /// Line or datagram over [`MAX_FRAME_BYTES`].
    Oversize,
    /// Not JSON, or not this format (missing, unknown or mistyped fields).
    Json,
    /// A point list of the wrong length.
    Count,
    /// NaN or infinity.
    NonFinite,
    /// A value out of its range (score, time, handedness, number of hands).
    Range,
    /// Older than a frame already delivered.
    Stale,
}

impl FrameError {
    pub fn kind(&self) -> DropKind {
        match self {
            FrameError::Oversize { .. } => DropKind::Oversize,
            FrameError::Json { .. } => DropKind::Json,
            FrameError::Count { .. } => DropKind::Count,
            FrameError::NonFinite { .. } => DropKind::NonFinite,
            FrameError::Range { .. } => DropKind::Range,
        }
    }
}

fn unit_score(field: String, v: f64) -> Result<f64, FrameError> {
    if !v.is_finite() {
        return Err(FrameError::NonFinite { field });
    }
    if !(0.0..=1.0).contains(&v) {
        return Err(FrameError::Range {
            field,
            value: v.to_string(),
            reason: "must be in [0, 1]",
        });
    }
    Ok(v)
}

fn points(hand: usize, field: &str, v: &[Vec<f64>]) -> Result<[[f64; 3]; LANDMARKS], FrameError> {
    if v.len() != LANDMARKS {
        return Err(FrameError::Count {
            hand,
            field: field.to_string(),
            count: v.len(),
            expected: LANDMARKS,
        });
    }
    let mut out = [[0.0; 3]; LANDMARKS];
    for (i, p) in v.iter().enumerate() {
        if p.len() != 3 {
            return Err(FrameError::Count {
                hand,
                field: format!("{field}[{i}]"),
                count: p.len(),
                expected: 3,
            });
        }
        for (k, x) in p.iter().enumerate() {
            if !x.is_finite() {
                return Err(FrameError::NonFinite {
                    field: format!("hands[{hand}].{field}[{i}][{k}]"),
                });
            }
            out[i][k] = *x;
        }
    }
    Ok(out)
}

impl Hand {
    /// A hand from its parts, checked: every number finite, scores in [0, 1], depths >= 0.
    pub fn new(
        handedness: Handedness,
        score: f64,
        presence: Option<f64>,
        landmarks: [[f64; 3]; LANDMARKS],
        world: [[f64; 3]; LANDMARKS],
        depth_m: Option<[f64; LANDMARKS]>,
    ) -> Result<Hand, FrameError> {
        let raw = RawHand {
            handedness: handedness.label().to_string(),
            score,
            presence,
            landmarks: landmarks.iter().map(|p| p.to_vec()).collect(),
            world: world.iter().map(|p| p.to_vec()).collect(),
            depth_m: depth_m.map(|d| d.to_vec()),
        };
        Hand::from_raw(0, &raw)
    }

    /// Check the `hand`-th hand of a frame.
    pub fn from_raw(hand: usize, raw: &RawHand) -> Result<Hand, FrameError> {
        let handedness = match raw.handedness.as_str() {
            "Left" => Handedness::Left,
            "Right" => Handedness::Right,
            other => {
                return Err(FrameError::Range {
                    field: format!("hands[{hand}].handedness"),
                    value: format!("{:?}", other.chars().take(40).collect::<String>()),
                    reason: "must be \"Left\" or \"Right\"",
                });
            }
        };
        let score = unit_score(format!("hands[{hand}].score"), raw.score)?;
        let presence = raw
            .presence
            .map(|p| unit_score(format!("hands[{hand}].presence"), p))
            .transpose()?;
        let landmarks = points(hand, "landmarks", &raw.landmarks)?;
        let world = points(hand, "world", &raw.world)?;
        let depth_m = match &raw.depth_m {
            None => None,
            Some(d) => {
                if d.len() != LANDMARKS {
                    return Err(FrameError::Count {
                        hand,
                        field: "depth_m".into(),
                        count: d.len(),
                        expected: LANDMARKS,
                    });
                }
                let mut out = [0.0; LANDMARKS];
                for (i, x) in d.iter().enumerate() {
                    let field = format!("hands[{hand}].depth_m[{i}]");
                    if !x.is_finite() {
                        return Err(FrameError::NonFinite { field });
                    }
                    if *x < 0.0 {
                        return Err(FrameError::Range {
                            field,
                            value: x.to_string(),
                            reason: "must be >= 0",
                        });
                    }
                    out[i] = *x;
                }
                Some(out)
            }
        };
        Ok(Hand {
            handedness,
            score,
            presence,
            landmarks,
            world,
            depth_m,
        })
    }

    pub fn to_raw(&self) -> RawHand {
        RawHand {
            handedness: self.handedness.label().to_string(),
            score: self.score,
            presence: self.presence,
            landmarks: self.landmarks.iter().map(|p| p.to_vec()).collect(),
            world: self.world.iter().map(|p| p.to_vec()).collect(),
            depth_m: self.depth_m.map(|d| d.to_vec()),
        }
    }

    pub fn handedness(&self) -> Handedness {
        self.handedness
    }

    pub fn score(&self) -> f64 {
        self.score
    }

    pub fn presence(&self) -> Option<f64> {
        self.presence
    }

    /// Normalised image landmarks [x, y, z] in MediaPipe's order.
    pub fn landmarks(&self) -> &[[f64; 3]; LANDMARKS] {
        &self.landmarks
    }

    /// World landmarks, metres.
    pub fn world(&self) -> &[[f64; 3]; LANDMARKS] {
        &self.world
    }

    pub fn depth_m(&self) -> Option<&[f64; LANDMARKS]> {
        self.depth_m.as_ref()
    }

    /// The landmarks in pixels of a `width` x `height` image: (x W, y H, z W), the
    /// MediaPipe-to-uHand paper's normalised-to-pixel step (Sec. 3.2).
    pub fn to_pixels(&self, width: f64, height: f64) -> [[f64; 3]; LANDMARKS] {
        self.landmarks
            .map(|[x, y, z]| [x * width, y * height, z * width])
    }

    /// Whether every landmark lies inside the image (MediaPipe gives values a little outside
    /// [0, 1] at the borders; such hands are valid but worth flagging).
    pub fn in_image(&self) -> bool {
        self.landmarks
            .iter()
            .all(|[x, y, _]| (0.0..=1.0).contains(x) && (0.0..=1.0).contains(y))
    }
}

fn too_many_hands(n: usize) -> FrameError {
    FrameError::Range {
        field: "hands".into(),
        value: n.to_string(),
        reason: "too many hands (at most 4)",
    }
}

impl Frame {
    /// A frame from its parts: `t_ms` finite and >= 0, at most [`MAX_HANDS`] hands.
    pub fn new(t_ms: f64, frame: u64, hands: Vec<Hand>) -> Result<Frame, FrameError> {
        if !t_ms.is_finite() {
            return Err(FrameError::NonFinite {
                field: "t_ms".into(),
            });
        }
        if t_ms < 0.0 {
            return Err(FrameError::Range {
                field: "t_ms".into(),
                value: t_ms.to_string(),
                reason: "must be >= 0",
            });
        }
        if hands.len() > MAX_HANDS {
            return Err(too_many_hands(hands.len()));
        }
        Ok(Frame { t_ms, frame, hands })
    }

    /// Check a wire frame.
    pub fn from_raw(raw: &RawFrame) -> Result<Frame, FrameError> {
        if raw.hands.len() > MAX_HANDS {
            return Err(too_many_hands(raw.hands.len()));
        }
        let hands = raw
            .hands
            .iter()
            .enumerate()
            .map(|(i, h)| Hand::from_raw(i, h))
            .collect::<Result<Vec<_>, _>>()?;
        Frame::new(raw.t_ms, raw.frame, hands)
    }

    /// Parse one JSON frame (a JSONL line or a datagram) of at most [`MAX_FRAME_BYTES`].
    pub fn parse(bytes: &[u8]) -> Result<Frame, FrameError> {
        if bytes.len() > MAX_FRAME_BYTES {
            return Err(FrameError::Oversize {
                len: bytes.len(),
                limit: MAX_FRAME_BYTES,
            });
        }
        let raw: RawFrame = serde_json::from_slice(bytes).map_err(|e| {
            let mut message = e.to_string();
            if message.len() > 160 {
                let cut = (0..=160)
                    .rev()
                    .find(|&i| message.is_char_boundary(i))
                    .unwrap_or(0);
                message.truncate(cut);
                message.push_str("...");
            }
            FrameError::Json {
                line: e.line(),
                column: e.column(),
                message,
            }
        })?;
        Frame::from_raw(&raw)
    }

    pub fn to_raw(&self) -> RawFrame {
        RawFrame {
            t_ms: self.t_ms,
            frame: self.frame,
            hands: self.hands.iter().map(Hand::to_raw).collect(),
        }
    }

    /// The frame as one line of JSON (no newline). Every number is finite, so this cannot fail.
    pub fn to_json(&self) -> String {
        serde_json::to_string(&self.to_raw()).expect("a validated frame holds finite numbers only")
    }

    /// Capture time stamp, milliseconds.
    pub fn t_ms(&self) -> f64 {
        self.t_ms
    }

    /// Camera frame counter.
    pub fn frame(&self) -> u64 {
        self.frame
    }

    /// The hands, in the order of the source (MediaPipe's order is not stable).
    pub fn hands(&self) -> &[Hand] {
        &self.hands
    }
}
