//! The microcontroller's flash image (Fast Reactive Grasping section III-C: the STM32H753 "holds one weight
//! set per object class" and streams it to the FPGA during every inference; design.md sections 1
//! and 4): a header, an object table and one 43-record weight stream per object class, each
//! stream with its CRC-32.
//!
//! Layout (all integers little-endian):
//!
//! | offset | bytes | field |
//! |---|---|---|
//! | 0 | 8 | magic `INHFLASH` |
//! | 8 | 2 | format version ([`VERSION`]) |
//! | 10 | 2 | object count `n` |
//! | 12 | 4 | image length in bytes |
//! | 16 | 4 | CRC-32 of bytes 0..16 and of the object table |
//! | 20 | 48 n | object table: per object its name (32 bytes, UTF-8, NUL-padded), stream offset (u32), stream length (u32), stream CRC-32 (u32), mask threshold (i8), 3 zero bytes |
//! | ... | 4,816 n | the streams, in table order |
//!
//! The CRC is CRC-32/ISO-HDLC (the IEEE 802.3 polynomial, as in zlib and the Ethernet FCS).
//! Building refuses duplicate object names, names that do not fit the table or hold control
//! characters, and images over the flash size (2 MiB on the STM32H753 by default); parsing
//! refuses any header, table or stream whose length, bounds or CRC does not check, names with
//! control characters, non-zero reserved bytes and two entries sharing stream bytes, naming
//! the entry and the byte offset.

use quant::network::{Network, RECORD_BYTES};
use quant::package::Package;
use quant::record::RecordStream;
use thiserror::Error;

/// The first 8 bytes of every image.
pub const MAGIC: &[u8; 8] = b"INHFLASH";
/// Format version this code writes and reads.
pub const VERSION: u16 = 1;
/// Bytes of the fixed header.
pub const HEADER_BYTES: usize = 20;
/// Bytes of one object-table entry.
pub const ENTRY_BYTES: usize = 48;
/// Longest object name, bytes.
pub const NAME_BYTES: usize = 32;
/// The STM32H753's flash: 2 MiB.
pub const STM32H753_FLASH_BYTES: usize = 2 * 1024 * 1024;

/// Why a flash image could not be built or read.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum FlashError {
    #[error("object name `{name}` appears twice (objects {first} and {second})")]
    DuplicateName {
        name: String,
        first: usize,
        second: usize,
    },
    #[error("object name `{name}` is {len} bytes; the table holds at most {NAME_BYTES}")]
    NameTooLong { name: String, len: usize },
    #[error("object name is empty (object {index})")]
    EmptyName { index: usize },
    #[error("object {index}: name has the control character U+{code:04X} at byte {at} of the name")]
    ControlInName { index: usize, code: u32, at: usize },
    #[error("no objects: a flash image needs at least one weight stream")]
    NoObjects,
    #[error("too many objects: {count} (the table holds at most {max})")]
    TooManyObjects { count: usize, max: usize },
    #[error("image is {size} bytes but the flash holds {flash} bytes: over by {over}")]
    TooLarge {
        size: usize,
        flash: usize,
        over: usize,
    },
    #[error("truncated image: {field} needs bytes {start}..{end} but the image has {len}")]
    Truncated {
        field: String,
        start: usize,
        end: usize,
        len: usize,
    },
    #[error("bad magic {found:02x?}: not an inhand flash image")]
    Magic { found: Vec<u8> },
    #[error("unsupported flash format version {found} (this build reads {VERSION})")]
    Version { found: u16 },
    #[error("header says the image is {header} bytes but it is {actual}")]
    Length { header: usize, actual: usize },
    #[error("header/table CRC-32 is {stored:#010x} but the bytes give {computed:#010x}")]
    TableCrc { stored: u32, computed: u32 },
    #[error(
        "object {index} (`{name}`): reserved bytes at offset {offset} are {found:02x?}, must be zero"
    )]
    Reserved {
        index: usize,
        name: String,
        offset: usize,
        found: [u8; 3],
    },
    #[error(
        "object {index} (`{name}`): stream at offset {offset} overlaps the stream of object {other} (`{other_name}`) at {other_offset}"
    )]
    SharedStream {
        index: usize,
        name: String,
        offset: usize,
        other: usize,
        other_name: String,
        other_offset: usize,
    },
    #[error("object {index}: {field} is invalid: {detail}")]
    Entry {
        index: usize,
        field: &'static str,
        detail: String,
    },
    #[error("object `{name}`: stream CRC-32 is {stored:#010x} but the bytes give {computed:#010x}")]
    StreamCrc {
        name: String,
        stored: u32,
        computed: u32,
    },
    #[error("object `{name}`: stream does not decode: {detail}")]
    Stream { name: String, detail: String },
}

/// One object class as stored.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FlashObject {
    pub name: String,
    /// The mask threshold of the package (mask = logit > threshold).
    pub threshold: i8,
    pub stream: RecordStream,
}

impl FlashObject {
    /// The object class of a package: its object name, mask threshold and weight stream.
    pub fn from_package(package: &Package) -> Self {
        Self {
            name: package.manifest.object.clone(),
            threshold: package.manifest.mask_threshold,
            stream: package.stream().clone(),
        }
    }
}

/// The first control character of a name: (byte offset, code point).
fn control_char(name: &str) -> Option<(usize, u32)> {
    name.char_indices()
        .find(|(_, c)| c.is_control())
        .map(|(at, c)| (at, c as u32))
}

/// A table entry as read back (for `inhand flash show`).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct EntryInfo {
    pub id: usize,
    pub name: String,
    pub offset: usize,
    pub bytes: usize,
    pub records: usize,
    pub crc32: u32,
    pub mask_threshold: i8,
}

/// A verified flash image.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FlashImage {
    objects: Vec<FlashObject>,
    crcs: Vec<u32>,
}

fn stream_bytes() -> usize {
    Network::inhand().record_count() * RECORD_BYTES
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn table_crc(bytes: &[u8], n: usize) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(&bytes[..16]);
    h.update(&bytes[HEADER_BYTES..HEADER_BYTES + n * ENTRY_BYTES]);
    h.finalize()
}

impl FlashImage {
    /// Build an image from object classes, checking names and the flash size.
    pub fn build(objects: Vec<FlashObject>, flash_bytes: usize) -> Result<Self, FlashError> {
        if objects.is_empty() {
            return Err(FlashError::NoObjects);
        }
        if objects.len() > u16::MAX as usize {
            return Err(FlashError::TooManyObjects {
                count: objects.len(),
                max: u16::MAX as usize,
            });
        }
        for (i, o) in objects.iter().enumerate() {
            if o.name.is_empty() {
                return Err(FlashError::EmptyName { index: i });
            }
            if let Some((at, code)) = control_char(&o.name) {
                return Err(FlashError::ControlInName { index: i, code, at });
            }
            if o.name.len() > NAME_BYTES {
                return Err(FlashError::NameTooLong {
                    name: o.name.clone(),
                    len: o.name.len(),
                });
            }
            if let Some(first) = objects[..i].iter().position(|p| p.name == o.name) {
                return Err(FlashError::DuplicateName {
                    name: o.name.clone(),
                    first,
                    second: i,
                });
            }
        }
        let size = Self::size_for(objects.len());
        if size > flash_bytes {
            return Err(FlashError::TooLarge {
                size,
                flash: flash_bytes,
                over: size - flash_bytes,
            });
        }
        let crcs = objects
            .iter()
            .map(|o| crc32fast::hash(&o.stream.to_bytes()))
            .collect();
        Ok(Self { objects, crcs })
    }

    /// Bytes of an image with `n` objects.
    pub fn size_for(n: usize) -> usize {
        HEADER_BYTES + n * (ENTRY_BYTES + stream_bytes())
    }

    /// Bytes of this image.
    pub fn size(&self) -> usize {
        Self::size_for(self.objects.len())
    }

    pub fn objects(&self) -> &[FlashObject] {
        &self.objects
    }

    /// The object table.
    pub fn entries(&self) -> Vec<EntryInfo> {
        let n = self.objects.len();
        let first = HEADER_BYTES + n * ENTRY_BYTES;
        self.objects
            .iter()
            .zip(&self.crcs)
            .enumerate()
            .map(|(id, (o, &crc32))| EntryInfo {
                id,
                name: o.name.clone(),
                offset: first + id * stream_bytes(),
                bytes: stream_bytes(),
                records: o.stream.records().len(),
                crc32,
                mask_threshold: o.threshold,
            })
            .collect()
    }

    /// Object id of `name`.
    pub fn id_of(&self, name: &str) -> Option<usize> {
        self.objects.iter().position(|o| o.name == name)
    }

    /// The image's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let n = self.objects.len();
        let mut b = Vec::with_capacity(self.size());
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&(n as u16).to_le_bytes());
        b.extend_from_slice(&(self.size() as u32).to_le_bytes());
        b.extend_from_slice(&[0; 4]);
        for e in self.entries() {
            let mut name = [0u8; NAME_BYTES];
            name[..e.name.len()].copy_from_slice(e.name.as_bytes());
            b.extend_from_slice(&name);
            b.extend_from_slice(&(e.offset as u32).to_le_bytes());
            b.extend_from_slice(&(e.bytes as u32).to_le_bytes());
            b.extend_from_slice(&e.crc32.to_le_bytes());
            b.push(e.mask_threshold as u8);
            b.extend_from_slice(&[0; 3]);
        }
        let crc = table_crc(&b, n);
        b[16..20].copy_from_slice(&crc.to_le_bytes());
        for o in &self.objects {
            b.extend_from_slice(&o.stream.to_bytes());
        }
        debug_assert_eq!(b.len(), self.size());
        b
    }

    /// Parse and verify an image: header, table CRC, bounds and every stream's CRC.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, FlashError> {
        let need = |field: &str, start: usize, end: usize| {
            if end > bytes.len() {
                Err(FlashError::Truncated {
                    field: field.into(),
                    start,
                    end,
                    len: bytes.len(),
                })
            } else {
                Ok(())
            }
        };
        need("header", 0, HEADER_BYTES)?;
        if &bytes[..8] != MAGIC {
            return Err(FlashError::Magic {
                found: bytes[..8].to_vec(),
            });
        }
        let version = u16_at(bytes, 8);
        if version != VERSION {
            return Err(FlashError::Version { found: version });
        }
        let n = u16_at(bytes, 10) as usize;
        if n == 0 {
            return Err(FlashError::NoObjects);
        }
        need("object table", HEADER_BYTES, HEADER_BYTES + n * ENTRY_BYTES)?;
        let stored = u32_at(bytes, 16);
        let computed = table_crc(bytes, n);
        if stored != computed {
            return Err(FlashError::TableCrc { stored, computed });
        }
        let header_len = u32_at(bytes, 12) as usize;
        if header_len != bytes.len() {
            if header_len > bytes.len() {
                return Err(FlashError::Truncated {
                    field: "image".into(),
                    start: 0,
                    end: header_len,
                    len: bytes.len(),
                });
            }
            return Err(FlashError::Length {
                header: header_len,
                actual: bytes.len(),
            });
        }
        let mut objects: Vec<FlashObject> = Vec::with_capacity(n);
        let mut crcs = Vec::with_capacity(n);
        let mut ranges: Vec<(usize, usize)> = Vec::with_capacity(n);
        for index in 0..n {
            let e = &bytes[HEADER_BYTES + index * ENTRY_BYTES..][..ENTRY_BYTES];
            let bad = |field, detail: String| FlashError::Entry {
                index,
                field,
                detail,
            };
            let raw = &e[..NAME_BYTES];
            let len = raw.iter().position(|&c| c == 0).unwrap_or(NAME_BYTES);
            if raw[len..].iter().any(|&c| c != 0) {
                return Err(bad("name", "bytes after the terminating NUL".into()));
            }
            let name = std::str::from_utf8(&raw[..len])
                .map_err(|e| bad("name", format!("not UTF-8: {e}")))?
                .to_string();
            if name.is_empty() {
                return Err(FlashError::EmptyName { index });
            }
            if let Some((at, code)) = control_char(&name) {
                return Err(bad(
                    "name",
                    format!(
                        "control character U+{code:04X} at offset {}",
                        HEADER_BYTES + index * ENTRY_BYTES + at
                    ),
                ));
            }
            if e[45..48] != [0; 3] {
                return Err(FlashError::Reserved {
                    index,
                    name,
                    offset: HEADER_BYTES + index * ENTRY_BYTES + 45,
                    found: [e[45], e[46], e[47]],
                });
            }
            let offset = u32_at(e, 32) as usize;
            let length = u32_at(e, 36) as usize;
            let crc = u32_at(e, 40);
            let threshold = e[44] as i8;
            if length != stream_bytes() {
                return Err(bad(
                    "stream length",
                    format!("{length} bytes, expected {}", stream_bytes()),
                ));
            }
            let end = offset
                .checked_add(length)
                .ok_or_else(|| bad("stream offset", format!("{offset} overflows")))?;
            if offset < HEADER_BYTES + n * ENTRY_BYTES {
                return Err(bad(
                    "stream offset",
                    format!("{offset} points into the header or table"),
                ));
            }
            if let Some(other) = ranges.iter().position(|&(o, e)| offset < e && o < end) {
                return Err(FlashError::SharedStream {
                    index,
                    name,
                    offset,
                    other,
                    other_name: objects[other].name.clone(),
                    other_offset: ranges[other].0,
                });
            }
            need(&format!("stream of `{name}`"), offset, end)?;
            let data = &bytes[offset..end];
            let computed = crc32fast::hash(data);
            if computed != crc {
                return Err(FlashError::StreamCrc {
                    name,
                    stored: crc,
                    computed,
                });
            }
            let stream = RecordStream::from_bytes(data).map_err(|e| FlashError::Stream {
                name: name.clone(),
                detail: e.to_string(),
            })?;
            if let Some(first) = objects.iter().position(|o: &FlashObject| o.name == name) {
                return Err(FlashError::DuplicateName {
                    name,
                    first,
                    second: index,
                });
            }
            objects.push(FlashObject {
                name,
                threshold,
                stream,
            });
            crcs.push(crc);
            ranges.push((offset, end));
        }
        let image = Self { objects, crcs };
        if image.size() != bytes.len() {
            return Err(FlashError::Length {
                header: image.size(),
                actual: bytes.len(),
            });
        }
        Ok(image)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use quant::network::TAPS;
    use quant::record::WeightRecord;

    /// A valid stream whose weights depend on `seed`.
    pub fn stream(seed: u8) -> RecordStream {
        let mut records = Vec::new();
        for conv in Network::inhand().convs() {
            for f in 0..conv.cout {
                let mut r = WeightRecord::default();
                for c in 0..conv.cin {
                    for t in 0..TAPS {
                        r.weights[c * TAPS + t] =
                            ((c * 7 + t * 3 + f) as u8).wrapping_add(seed) as i8 >> 3;
                    }
                }
                r.bias = seed as i16 * 5 - 100;
                r.bias_shift = 2;
                r.out_shift = 9;
                records.push(r);
            }
        }
        RecordStream::new(records).unwrap()
    }

    pub fn object(name: &str, seed: u8) -> FlashObject {
        FlashObject {
            name: name.into(),
            threshold: 0,
            stream: stream(seed),
        }
    }

    #[test]
    fn round_trip_and_layout() {
        let img = FlashImage::build(
            vec![object("ruler", 1), object("drill", 2), object("pencil", 3)],
            STM32H753_FLASH_BYTES,
        )
        .unwrap();
        let b = img.to_bytes();
        assert_eq!(b.len(), 20 + 3 * (48 + 4_816));
        assert_eq!(&b[..8], MAGIC);
        assert_eq!(FlashImage::from_bytes(&b).unwrap(), img);
        let e = img.entries();
        assert_eq!(e[1].offset, 20 + 3 * 48 + 4_816);
        assert_eq!(e[1].crc32, crc32fast::hash(&stream(2).to_bytes()));
        assert_eq!(img.id_of("pencil"), Some(2));
        assert_eq!(img.id_of("cup"), None);
    }

    #[test]
    fn refusals_when_building() {
        let dup = FlashImage::build(vec![object("a", 1), object("a", 2)], 1 << 21);
        assert_eq!(
            dup.unwrap_err(),
            FlashError::DuplicateName {
                name: "a".into(),
                first: 0,
                second: 1
            }
        );
        // 435 objects fill 2,114,360 bytes of a 2,097,152-byte flash.
        let many = (0..435).map(|i| object(&format!("o{i}"), 1)).collect();
        match FlashImage::build(many, STM32H753_FLASH_BYTES).unwrap_err() {
            FlashError::TooLarge { size, over, .. } => {
                assert_eq!(size, 20 + 435 * 4_864);
                assert_eq!(over, size - 2_097_152);
            }
            e => panic!("{e}"),
        }
        let fits = (0..431).map(|i| object(&format!("o{i}"), 1)).collect();
        assert!(FlashImage::build(fits, STM32H753_FLASH_BYTES).is_ok());
        let long = "x".repeat(33);
        assert!(matches!(
            FlashImage::build(vec![object(&long, 1)], 1 << 21),
            Err(FlashError::NameTooLong { len: 33, .. })
        ));
    }

    #[test]
    fn corrupt_and_truncated_images_are_refused_with_the_field() {
        let img = FlashImage::build(vec![object("ruler", 1), object("drill", 2)], 1 << 21).unwrap();
        let good = img.to_bytes();
        for cut in [0, 10, 19, 60, 20 + 2 * 48 + 100, good.len() - 1] {
            assert!(
                matches!(
                    FlashImage::from_bytes(&good[..cut]),
                    Err(FlashError::Truncated { .. })
                ),
                "cut at {cut}: {:?}",
                FlashImage::from_bytes(&good[..cut])
            );
        }
        let mut b = good.clone();
        b[0] = b'X';
        assert!(matches!(
            FlashImage::from_bytes(&b),
            Err(FlashError::Magic { .. })
        ));
        let mut b = good.clone();
        b[8] = 9;
        assert_eq!(
            FlashImage::from_bytes(&b),
            Err(FlashError::Version { found: 9 })
        );
        let mut b = good.clone();
        b[25] ^= 1; // a name byte
        assert!(matches!(
            FlashImage::from_bytes(&b),
            Err(FlashError::TableCrc { .. })
        ));
        let mut b = good.clone();
        let last = b.len() - 7; // a byte of the drill's stream
        b[last] ^= 0x40;
        match FlashImage::from_bytes(&b) {
            Err(FlashError::StreamCrc { name, .. }) => assert_eq!(name, "drill"),
            e => panic!("{e:?}"),
        }
        let mut b = good.clone();
        b.push(0);
        assert!(matches!(
            FlashImage::from_bytes(&b),
            Err(FlashError::Length { .. })
        ));
    }

    /// `good` with its object table edited by `edit` and the table CRC made to match again.
    fn patched(good: &[u8], edit: impl FnOnce(&mut [u8])) -> Vec<u8> {
        let mut b = good.to_vec();
        edit(&mut b);
        let n = u16_at(&b, 10) as usize;
        let crc = table_crc(&b, n);
        b[16..20].copy_from_slice(&crc.to_le_bytes());
        b
    }

    #[test]
    fn hostile_tables_are_refused_naming_the_entry_and_offset() {
        let img = FlashImage::build(vec![object("ruler", 1), object("drill", 2)], 1 << 21).unwrap();
        let good = img.to_bytes();
        let second = HEADER_BYTES + ENTRY_BYTES;
        // Both entries point at the ruler's stream (offset and CRC copied).
        let shared = patched(&good, |b| {
            let (first, rest) = b.split_at_mut(second);
            rest[32..36].copy_from_slice(&first[HEADER_BYTES + 32..HEADER_BYTES + 36]);
            rest[40..44].copy_from_slice(&first[HEADER_BYTES + 40..HEADER_BYTES + 44]);
        });
        let err = FlashImage::from_bytes(&shared).unwrap_err();
        assert_eq!(
            err,
            FlashError::SharedStream {
                index: 1,
                name: "drill".into(),
                offset: 116,
                other: 0,
                other_name: "ruler".into(),
                other_offset: 116,
            }
        );
        assert_eq!(
            err.to_string(),
            "object 1 (`drill`): stream at offset 116 overlaps the stream of object 0 (`ruler`) at 116"
        );
        // A stream starting inside the previous one.
        let inside = patched(&good, |b| {
            b[second + 32..second + 36].copy_from_slice(&(116u32 + 100).to_le_bytes())
        });
        assert!(matches!(
            FlashImage::from_bytes(&inside),
            Err(FlashError::SharedStream {
                index: 1,
                offset: 216,
                other: 0,
                ..
            })
        ));
        let reserved = patched(&good, |b| b[second + 46] = 7);
        let err = FlashImage::from_bytes(&reserved).unwrap_err();
        assert_eq!(
            err.to_string(),
            "object 1 (`drill`): reserved bytes at offset 113 are [00, 07, 00], must be zero"
        );
        let bell = patched(&good, |b| b[second + 2] = 0x07);
        let err = FlashImage::from_bytes(&bell).unwrap_err();
        assert_eq!(
            err.to_string(),
            "object 1: name is invalid: control character U+0007 at offset 70"
        );
        let escape = FlashImage::build(vec![object("ru\x1b[2Jler", 1)], 1 << 21).unwrap_err();
        assert_eq!(
            escape,
            FlashError::ControlInName {
                index: 0,
                code: 0x1b,
                at: 2
            }
        );
    }
}
