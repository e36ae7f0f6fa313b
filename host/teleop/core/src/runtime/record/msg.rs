//! The message types of the typed recording channels (`docs/teleop/core.md`, section 6.3), each
//! with its JSON Schema beside its serde derive. Plain values: a command fills one message per
//! channel and reuses it tick after tick, so recording allocates nothing per message once the
//! vectors have grown.

use std::borrow::Cow;

use serde::Serialize;
use serde_json::{Value, json};

use super::Schema;
use crate::clock::Time;

/// A schema for an array of exactly `n` numbers.
fn numbers(n: usize) -> Value {
    json!({"type": "array", "items": {"type": "number"}, "minItems": n, "maxItems": n})
}

/// An object schema with every property required and no others.
fn object(title: &str, properties: Value) -> Value {
    let required: Vec<String> = properties
        .as_object()
        .map(|o| o.keys().cloned().collect())
        .unwrap_or_default();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": properties,
        "required": required,
        "additionalProperties": false,
    })
}

/// Points of the operator side: hand landmarks, markers or fingertip points, in the unit and
/// frame the channel's metadata names (`unit`, `frame`); `names` there lists them in order.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Points {
    /// No point this tick (the hand was not found): `points` is empty.
    pub lost: bool,
    pub points: Vec<[f64; 3]>,
}

impl Schema for Points {
    const NAME: &'static str = "inhand.Points";
    fn json_schema() -> Value {
        object(
            Self::NAME,
            json!({
                "lost": {"type": "boolean"},
                "points": {"type": "array", "items": numbers(3)},
            }),
        )
    }
}

/// Joint values of a robot (the channel's metadata: `names`, comma-separated, and `unit`):
/// what it measured (a joint-state channel) or what it was told (a joint-command channel).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct JointState {
    pub position: Vec<f64>,
}

impl Schema for JointState {
    const NAME: &'static str = "inhand.JointState";
    fn json_schema() -> Value {
        object(
            Self::NAME,
            json!({"position": {"type": "array", "items": {"type": "number"}}}),
        )
    }
}

/// A decision of the pipeline's logic: the grasp, gesture or phase it chose and why.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Decision {
    pub label: Cow<'static, str>,
    pub reason: Cow<'static, str>,
}

impl Schema for Decision {
    const NAME: &'static str = "inhand.Decision";
    fn json_schema() -> Value {
        object(
            Self::NAME,
            json!({
                "label": {"type": "string", "minLength": 1},
                "reason": {"type": "string"},
            }),
        )
    }
}

/// Foxglove's time: seconds and nanoseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Timestamp {
    pub sec: u64,
    pub nsec: u32,
}

impl From<Time> for Timestamp {
    fn from(t: Time) -> Self {
        let ns = t.as_nanos();
        Timestamp {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// Foxglove's `foxglove.CompressedImage` in its JSON encoding: the image file's bytes in
/// base64, so Foxglove's Image panel shows the channel as video.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct CompressedImage {
    pub timestamp: Timestamp,
    pub frame_id: Cow<'static, str>,
    /// The file's bytes, base64 (standard alphabet, padded).
    pub data: String,
    /// `png`, `jpeg` or `webp`.
    pub format: Cow<'static, str>,
}

impl CompressedImage {
    /// Replaces the image with the file bytes `file` (reusing the base64 buffer).
    pub fn set_data(&mut self, file: &[u8]) {
        use base64::Engine;
        self.data.clear();
        base64::engine::general_purpose::STANDARD.encode_string(file, &mut self.data);
    }
}

impl Schema for CompressedImage {
    const NAME: &'static str = "foxglove.CompressedImage";
    /// Foxglove's published schema of the type (title, the four fields, `data` as base64).
    fn json_schema() -> Value {
        json!({
            "title": Self::NAME,
            "description": "A compressed image",
            "type": "object",
            "properties": {
                "timestamp": {
                    "type": "object",
                    "title": "time",
                    "properties": {
                        "sec": {"type": "integer", "minimum": 0},
                        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
                    },
                    "description": "Timestamp of image",
                },
                "frame_id": {
                    "type": "string",
                    "description": "Frame of reference for the image. The origin of the frame is the optical center of the camera. +x points to the right in the image, +y points down, and +z points into the plane of the image.",
                },
                "data": {
                    "type": "string",
                    "contentEncoding": "base64",
                    "description": "Compressed image data",
                },
                "format": {
                    "type": "string",
                    "description": "Image format\n\nSupported values: image media types supported by Chrome, such as `webp`, `jpeg`, `png`",
                },
            },
        })
    }
}

/// One fingertip image's segmentation result: the positive pixels the accelerator counted
/// (`None`: the inference was aborted).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PixelCount {
    pub finger: Cow<'static, str>,
    pub seq: u32,
    pub positive: Option<u32>,
    pub over_budget: bool,
    /// From the image in its bank to the result, microseconds.
    pub latency_us: f64,
}

impl Schema for PixelCount {
    const NAME: &'static str = "inhand.PixelCount";
    fn json_schema() -> Value {
        object(
            Self::NAME,
            json!({
                "finger": {"type": "string", "minLength": 1},
                "seq": {"type": "integer", "minimum": 0},
                "positive": {"type": ["integer", "null"], "minimum": 0},
                "over_budget": {"type": "boolean"},
                "latency_us": {"type": "number", "minimum": 0},
            }),
        )
    }
}

/// One finger's entry of the EtherCAT process data the hand sends.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FingerData {
    pub finger: Cow<'static, str>,
    pub positive: u16,
    pub flags: u8,
    pub age_ms: u8,
    pub seq: u16,
    pub capture_us: u32,
    pub latency_us: u16,
}

/// The decoded EtherCAT process data of one bus cycle: the PC's outputs (class, command,
/// cycle counter) and the hand's inputs as the master decoded them (`inputs` is `None` for a
/// cycle whose frame was lost or refused).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ProcessData {
    pub out_class: u8,
    pub out_command: Cow<'static, str>,
    pub out_cycle: u16,
    pub inputs: Option<HandInputs>,
}

/// The hand-to-PC half of the process data.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct HandInputs {
    pub cycle: u16,
    pub time_us: u32,
    pub class: u8,
    pub status: u8,
    pub errors: u16,
    pub fingers: Vec<FingerData>,
}

impl Schema for ProcessData {
    const NAME: &'static str = "inhand.ProcessData";
    fn json_schema() -> Value {
        let uint = |max: u64| json!({"type": "integer", "minimum": 0, "maximum": max});
        let finger = object(
            "finger",
            json!({
                "finger": {"type": "string", "minLength": 1},
                "positive": uint(u16::MAX.into()),
                "flags": uint(u8::MAX.into()),
                "age_ms": uint(u8::MAX.into()),
                "seq": uint(u16::MAX.into()),
                "capture_us": uint(u32::MAX.into()),
                "latency_us": uint(u16::MAX.into()),
            }),
        );
        let mut inputs = object(
            "inputs",
            json!({
                "cycle": uint(u16::MAX.into()),
                "time_us": uint(u32::MAX.into()),
                "class": uint(u8::MAX.into()),
                "status": uint(u8::MAX.into()),
                "errors": uint(u16::MAX.into()),
                "fingers": {"type": "array", "items": finger},
            }),
        );
        inputs["type"] = json!(["object", "null"]);
        object(
            Self::NAME,
            json!({
                "out_class": uint(u8::MAX.into()),
                "out_command": {"type": "string", "minLength": 1},
                "out_cycle": uint(u16::MAX.into()),
                "inputs": inputs,
            }),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn foxglove_time_splits_nanoseconds() {
        let t = Timestamp::from(Time::from_nanos(3_000_000_007));
        assert_eq!((t.sec, t.nsec), (3, 7));
        let t = Timestamp::from(Time::from_nanos(999_999_999));
        assert_eq!((t.sec, t.nsec), (0, 999_999_999));
    }

    #[test]
    fn images_are_base64_of_the_file_bytes() {
        let mut m = CompressedImage::default();
        m.set_data(b"\x89PNG");
        assert_eq!(m.data, "iVBORw==");
        m.set_data(b"ab");
        assert_eq!(m.data, "YWI=");
    }

    #[test]
    fn every_schema_requires_exactly_the_serialised_fields() {
        fn check<M: Schema>(m: &M) {
            let v = serde_json::to_value(m).unwrap();
            let s = M::json_schema();
            let props: Vec<&String> = s["properties"].as_object().unwrap().keys().collect();
            let fields: Vec<&String> = v.as_object().unwrap().keys().collect();
            let mut a = props.clone();
            let mut b = fields.clone();
            a.sort();
            b.sort();
            assert_eq!(a, b, "{}", M::NAME);
            assert_eq!(s["title"], M::NAME);
        }
        check(&Points::default());
        check(&JointState::default());
        check(&Decision::default());
        check(&CompressedImage::default());
        check(&PixelCount::default());
        check(&ProcessData::default());
    }
}
