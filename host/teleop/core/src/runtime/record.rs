//! Recordings of pipeline runs as MCAP files (the robotics log format that Foxglove and the
//! `mcap` command-line tool read). Two kinds of channel:
//!
//! - the runtime's boundaries ([`Recorder::add_topic`]): schemaless JSON, the message's log time
//!   the pipeline clock's time in nanoseconds, its sequence number the tick; a `/tick` channel
//!   marks each tick and a `pipeline` metadata record holds the configuration, so a replay
//!   rebuilds the same wiring;
//! - typed channels ([`Recorder::channel`]): JSON messages of a [`Schema`] type, each channel
//!   with its JSON Schema (schema encoding `jsonschema`), the way Foxglove shows them; the
//!   commands' `--record FILE.mcap` writes these ([`msg`] holds the shared message types).
//!
//! The file is written as the run goes, in chunks of at most [`CHUNK_BYTES`] (uncompressed: the
//! crate is built without zstd and lz4), so a run that is interrupted leaves every finished
//! chunk readable ([`Recording::recover`]); [`Recorder::finish`] adds the summary and footer.
//! [`Recorder::create`] creates the file at once, so a path that cannot be written fails before
//! a run starts. See `docs/teleop/core.md`, section 6.3.

pub mod msg;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use serde::Serialize;
use thiserror::Error;

use crate::clock::Time;

/// The message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";
/// The schema encoding of the typed channels.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// The channel that marks the start of each tick.
pub const TICK_TOPIC: &str = "/tick";
/// The metadata record holding the pipeline's configuration (key `config`, JSON).
pub const CONFIG_METADATA: &str = "pipeline";
/// The MCAP profile field of our files.
pub const PROFILE: &str = "inhand-teleop";
/// The largest recording read back (a run of hours at 1 kHz fits).
pub const MAX_RECORDING_BYTES: u64 = 4 << 30;
/// A chunk is closed once it holds this many bytes: what an interrupted run can lose at most.
pub const CHUNK_BYTES: u64 = 256 << 10;

#[derive(Debug, Error)]
pub enum RecordError {
    /// The file could not be read back, or is too large.
    #[error(transparent)]
    File(#[from] inhand_fsio::FileError),
    /// The file could not be created (a missing directory, no permission, a directory).
    #[error("{}: cannot write the recording: {source}", path.display())]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: MCAP: {source}", path.display())]
    Mcap {
        path: PathBuf,
        source: mcap::McapError,
    },
    /// A message that serde could not write as JSON.
    #[error("{}: topic `{topic}`: {source}", path.display())]
    Encode {
        path: PathBuf,
        topic: String,
        source: serde_json::Error,
    },
}

/// A message type of a typed channel: its schema's name and its JSON Schema (draft 2020-12),
/// written beside the serde derive of the type.
pub trait Schema: Serialize {
    /// The schema name Foxglove shows (`foxglove.CompressedImage`, `inhand.JointState`, ...).
    const NAME: &'static str;
    /// The JSON Schema every serialised message satisfies.
    fn json_schema() -> serde_json::Value;
}

/// A typed channel of one recorder: its id and the next sequence number.
#[derive(Debug)]
pub struct Channel<M> {
    id: u16,
    topic: &'static str,
    sequence: u32,
    _type: PhantomData<fn(&M)>,
}

impl<M> Channel<M> {
    pub fn topic(&self) -> &'static str {
        self.topic
    }

    /// Messages written so far.
    pub fn count(&self) -> u32 {
        self.sequence
    }
}

/// Writes a recording as the run goes (chunk by chunk).
pub struct Recorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    /// The serialised message, reused.
    buf: Vec<u8>,
}

impl Recorder {
    /// Creates (or truncates) `path` and writes the file's header.
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Create {
            path: path.to_owned(),
            source,
        })?;
        let writer = mcap::WriteOptions::new()
            .compression(None)
            .profile(PROFILE)
            .chunk_size(Some(CHUNK_BYTES))
            .create(BufWriter::new(file))
            .map_err(|source| RecordError::Mcap {
                path: path.to_owned(),
                source,
            })?;
        Ok(Recorder {
            path: path.to_owned(),
            writer,
            buf: Vec::new(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Adds a channel of `M` messages on `topic` with `M`'s JSON Schema; `metadata` goes into
    /// the channel record (joint names, units).
    pub fn channel<M: Schema>(
        &mut self,
        topic: &'static str,
        metadata: &[(&str, &str)],
    ) -> Result<Channel<M>, RecordError> {
        let schema =
            serde_json::to_vec(&M::json_schema()).map_err(|source| RecordError::Encode {
                path: self.path.clone(),
                topic: topic.to_owned(),
                source,
            })?;
        let r = self.writer.add_schema(M::NAME, SCHEMA_ENCODING, &schema);
        let schema_id = self.mcap(r)?;
        let meta = metadata
            .iter()
            .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
            .collect();
        let r = self
            .writer
            .add_channel(schema_id, topic, MESSAGE_ENCODING, &meta);
        Ok(Channel {
            id: self.mcap(r)?,
            topic,
            sequence: 0,
            _type: PhantomData,
        })
    }

    /// Writes `msg` on `channel` at `time` (sequence numbers count up per channel).
    pub fn log<M: Schema>(
        &mut self,
        channel: &mut Channel<M>,
        time: Time,
        msg: &M,
    ) -> Result<(), RecordError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg).map_err(|source| RecordError::Encode {
            path: self.path.clone(),
            topic: channel.topic.to_owned(),
            source,
        })?;
        let header = mcap::records::MessageHeader {
            channel_id: channel.id,
            sequence: channel.sequence,
            log_time: time.as_nanos(),
            publish_time: time.as_nanos(),
        };
        let r = self.writer.write_to_known_channel(&header, &self.buf);
        self.mcap(r)?;
        channel.sequence += 1;
        Ok(())
    }

    fn mcap<T>(&self, r: mcap::McapResult<T>) -> Result<T, RecordError> {
        r.map_err(|source| RecordError::Mcap {
            path: self.path.clone(),
            source,
        })
    }

    /// Adds a schemaless JSON channel; `type_name` goes into the channel's metadata.
    pub fn add_topic(&mut self, topic: &str, type_name: &str) -> Result<u16, RecordError> {
        let meta = BTreeMap::from([("type".to_owned(), type_name.to_owned())]);
        let r = self.writer.add_channel(0, topic, MESSAGE_ENCODING, &meta);
        self.mcap(r)
    }

    pub fn write(
        &mut self,
        channel: u16,
        sequence: u32,
        time: Time,
        data: &[u8],
    ) -> Result<(), RecordError> {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence,
            log_time: time.as_nanos(),
            publish_time: time.as_nanos(),
        };
        let r = self.writer.write_to_known_channel(&header, data);
        self.mcap(r)
    }

    /// Stores the pipeline configuration (JSON).
    pub fn write_config(&mut self, json: &str) -> Result<(), RecordError> {
        let m = mcap::records::Metadata {
            name: CONFIG_METADATA.to_owned(),
            metadata: BTreeMap::from([("config".to_owned(), json.to_owned())]),
        };
        let r = self.writer.write_metadata(&m);
        self.mcap(r)
    }

    /// Writes the last chunk, the summary and the footer and flushes the file.
    pub fn finish(mut self) -> Result<(), RecordError> {
        let r = self.writer.finish().map(|_| ());
        self.mcap(r)?;
        let mut file = self.writer.into_inner();
        file.flush()
            .and_then(|()| file.get_ref().sync_all())
            .map_err(|source| RecordError::Create {
                path: self.path.clone(),
                source,
            })
    }
}

/// One recorded message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedMessage {
    pub sequence: u32,
    pub time: Time,
    pub data: Vec<u8>,
}

/// A channel as the file declares it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    pub message_encoding: String,
    /// Schema name, encoding and text (`None` for a schemaless channel).
    pub schema: Option<(String, String, String)>,
    pub metadata: BTreeMap<String, String>,
}

/// A recording read back: the messages of each topic in file order, the channels and the
/// metadata.
#[derive(Debug, Clone)]
pub struct Recording {
    path: PathBuf,
    topics: BTreeMap<String, Vec<RecordedMessage>>,
    channels: BTreeMap<String, ChannelInfo>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
}

impl Recording {
    pub fn open(path: &Path) -> Result<Self, RecordError> {
        let bytes = inhand_fsio::read_limited(path, MAX_RECORDING_BYTES, "MCAP recordings")?;
        Self::from_bytes(&bytes, path)
    }

    /// Parses an MCAP file's bytes; `path` names it in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, RecordError> {
        let (rec, error) = Self::read(bytes, path, false)?;
        match error {
            Some(source) => Err(RecordError::Mcap {
                path: path.to_owned(),
                source,
            }),
            None => Ok(rec),
        }
    }

    /// What a file cut short holds (a run that was interrupted): every message up to the
    /// first record that does not read (the chunk being written), and that record's error
    /// (`None` for a whole file). A file that is not MCAP at all is an error.
    pub fn recover(
        bytes: &[u8],
        path: &Path,
    ) -> Result<(Self, Option<mcap::McapError>), RecordError> {
        Self::read(bytes, path, true)
    }

    fn read(
        bytes: &[u8],
        path: &Path,
        cut_short: bool,
    ) -> Result<(Self, Option<mcap::McapError>), RecordError> {
        let options = || {
            if cut_short {
                mcap::read::Options::IgnoreEndMagic.into()
            } else {
                Default::default()
            }
        };
        let err = |source| RecordError::Mcap {
            path: path.to_owned(),
            source,
        };
        let mut topics: BTreeMap<String, Vec<RecordedMessage>> = BTreeMap::new();
        let mut channels = BTreeMap::new();
        let mut error = None;
        for m in mcap::MessageStream::new_with_options(bytes, options()).map_err(err)? {
            let m = match m {
                Ok(m) => m,
                Err(e) => {
                    error = Some(e);
                    break;
                }
            };
            let topic = &m.channel.topic;
            if !channels.contains_key(topic) {
                let schema = m.channel.schema.as_ref().map(|s| {
                    (
                        s.name.clone(),
                        s.encoding.clone(),
                        String::from_utf8_lossy(&s.data).into_owned(),
                    )
                });
                channels.insert(
                    topic.clone(),
                    ChannelInfo {
                        message_encoding: m.channel.message_encoding.clone(),
                        schema,
                        metadata: m.channel.metadata.clone(),
                    },
                );
            }
            topics
                .entry(topic.clone())
                .or_default()
                .push(RecordedMessage {
                    sequence: m.sequence,
                    time: Time::from_nanos(m.log_time),
                    data: m.data.into_owned(),
                });
        }
        let mut metadata = BTreeMap::new();
        for r in mcap::read::LinearReader::new_with_options(bytes, options()).map_err(err)? {
            match r {
                Ok(mcap::records::Record::Metadata(m)) => {
                    metadata.insert(m.name, m.metadata);
                }
                Ok(_) => {}
                Err(e) => {
                    error.get_or_insert(e);
                    break;
                }
            }
        }
        Ok((
            Recording {
                path: path.to_owned(),
                topics,
                channels,
                metadata,
            },
            error,
        ))
    }

    /// The channel of `topic` as declared (for a topic with messages).
    pub fn channel(&self, topic: &str) -> Option<&ChannelInfo> {
        self.channels.get(topic)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The messages of `topic` (empty for a topic with none).
    pub fn topic(&self, topic: &str) -> &[RecordedMessage] {
        self.topics.get(topic).map_or(&[], Vec::as_slice)
    }

    /// The topics that have messages.
    pub fn topics(&self) -> impl Iterator<Item = &str> {
        self.topics.keys().map(String::as_str)
    }

    /// A metadata record by name.
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata.get(name)
    }

    /// The stored pipeline configuration (JSON text).
    pub fn config_json(&self) -> Option<&str> {
        self.metadata(CONFIG_METADATA)
            .and_then(|m| m.get("config"))
            .map(String::as_str)
    }

    /// The clock time of each tick, in order.
    pub fn tick_times(&self) -> Vec<Time> {
        self.topic(TICK_TOPIC).iter().map(|m| m.time).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_then_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mcap");
        let mut r = Recorder::create(&path).unwrap();
        let a = r.add_topic("/a", "f64").unwrap();
        let b = r.add_topic("/b", "u16").unwrap();
        r.write_config(r#"{"k":1}"#).unwrap();
        r.write(a, 0, Time::from_nanos(5), b"1.5").unwrap();
        r.write(b, 0, Time::from_nanos(6), b"7").unwrap();
        r.write(a, 1, Time::from_nanos(9), b"-0.0").unwrap();
        r.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[..8], b"\x89MCAP0\r\n");
        let rec = Recording::open(&path).unwrap();
        assert_eq!(rec.topics().collect::<Vec<_>>(), ["/a", "/b"]);
        assert_eq!(
            rec.topic("/a"),
            [
                RecordedMessage {
                    sequence: 0,
                    time: Time::from_nanos(5),
                    data: b"1.5".to_vec()
                },
                RecordedMessage {
                    sequence: 1,
                    time: Time::from_nanos(9),
                    data: b"-0.0".to_vec()
                }
            ]
        );
        assert!(rec.topic("/none").is_empty());
        assert_eq!(rec.config_json(), Some(r#"{"k":1}"#));
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.stats.unwrap().message_count, 3);
        assert_eq!(summary.channels.len(), 2);
    }

    #[test]
    fn broken_files_are_errors_naming_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.mcap");
        std::fs::write(&path, b"\x89MCAP0\r\nnot really").unwrap();
        let e = Recording::open(&path).unwrap_err();
        assert!(e.to_string().contains("bad.mcap"), "{e}");
        let missing = dir.path().join("missing.mcap");
        assert!(matches!(
            Recording::open(&missing),
            Err(RecordError::File(inhand_fsio::FileError::Io { .. }))
        ));
    }

    #[test]
    fn typed_channels_carry_their_json_schema_and_count_their_messages() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.mcap");
        let mut r = Recorder::create(&path).unwrap();
        let mut joints = r
            .channel::<msg::JointState>("/joints", &[("names", "a,b")])
            .unwrap();
        let mut m = msg::JointState::default();
        for k in 0..3u64 {
            m.position.clear();
            m.position.extend([k as f64, 0.5]);
            r.log(&mut joints, Time::from_millis(k), &m).unwrap();
        }
        assert_eq!(joints.count(), 3);
        r.finish().unwrap();
        let rec = Recording::open(&path).unwrap();
        let info = rec.channel("/joints").unwrap();
        let (name, encoding, text) = info.schema.clone().unwrap();
        assert_eq!(
            (name.as_str(), encoding.as_str()),
            ("inhand.JointState", "jsonschema")
        );
        let schema: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(schema, msg::JointState::json_schema());
        assert_eq!(info.metadata["names"], "a,b");
        let got = rec.topic("/joints");
        assert_eq!(got.len(), 3);
        assert_eq!(got[2].sequence, 2);
        assert_eq!(got[2].data, br#"{"position":[2.0,0.5]}"#);
    }

    #[test]
    fn a_path_that_cannot_be_written_is_refused_at_create() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no/such/dir/r.mcap");
        let e = Recorder::create(&path).err().unwrap();
        assert!(matches!(e, RecordError::Create { .. }), "{e}");
        assert!(e.to_string().contains("no/such/dir/r.mcap"), "{e}");
        let e = Recorder::create(dir.path()).err().unwrap();
        assert!(matches!(e, RecordError::Create { .. }), "{e}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    /// A run cut short leaves a file without its summary: every chunk before the cut reads.
    #[test]
    fn a_file_cut_short_gives_back_every_finished_chunk() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cut.mcap");
        let mut r = Recorder::create(&path).unwrap();
        let mut ch = r.channel::<msg::Decision>("/d", &[]).unwrap();
        let reason = "x".repeat(200);
        let n = 5_000u64;
        for k in 0..n {
            let m = msg::Decision {
                label: format!("tick {k}").into(),
                reason: reason.clone().into(),
            };
            r.log(&mut ch, Time::from_millis(k), &m).unwrap();
        }
        r.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        // More than four chunks' worth.
        assert!(bytes.len() as u64 > 4 * CHUNK_BYTES, "{}", bytes.len());
        let whole = Recording::open(&path).unwrap();
        assert_eq!(whole.topic("/d").len() as u64, n);
        assert!(Recording::from_bytes(&bytes[..bytes.len() / 2], &path).is_err());
        let (cut, error) = Recording::recover(&bytes[..bytes.len() / 2], &path).unwrap();
        assert!(error.is_some());
        let got = cut.topic("/d");
        // The chunks wholly inside the first half: at least one chunk less than half.
        let per_chunk = n * CHUNK_BYTES / bytes.len() as u64;
        assert!(got.len() as u64 >= n / 2 - 2 * per_chunk, "{}", got.len());
        assert!((got.len() as u64) < n / 2 + per_chunk);
        assert_eq!(got, &whole.topic("/d")[..got.len()]);
        let (all, none) = Recording::recover(&bytes, &path).unwrap();
        assert!(none.is_none());
        assert_eq!(all.topic("/d").len() as u64, n);
    }
}
