//! Float weights in a NumPy `.npz` archive, as `numpy.savez` and `numpy.savez_compressed`
//! write it from a PyTorch `state_dict`:
//! `numpy.savez(path, **{k: v.numpy() for k, v in model.state_dict().items()})`.
//!
//! # What is modelled
//! An `.npz` file is a zip archive (members stored or deflated) holding one `.npy` file per
//! array; the array `conv1.weight` is the member `conv1.weight.npy`. Each `.npy` member is read
//! here directly (format versions 1.0, 2.0 and 3.0: magic, version, header length, a Python
//! dict literal `{'descr': ..., 'fortran_order': ..., 'shape': (...), }` and the raw data), so
//! that a hostile header (absurd shapes, huge lengths, deep nesting) can never make the reader
//! allocate without bound or panic: the shape is compared with the network's before any data is
//! read, and only the bytes that shape needs are read.
//!
//! - Element types: `<f4`, `>f4`, `<f8` and `>f8`. Doubles are rounded to the nearest `f32`
//!   (a double outside the `f32` range becomes infinite and is then refused as non-finite).
//!   Any other type (integers, `float16`, complex, structured or object arrays) is refused
//!   with [`QuantError::TensorDtype`] naming the tensor.
//! - Both memory orders: Fortran-ordered arrays (`fortran_order: True`, as `numpy.asfortranarray`
//!   writes them) are transposed to C order on reading.
//! - A member that is not an array of the network (`conv1.weight` ... `conv5.bias`) is refused
//!   with [`QuantError::UnexpectedTensor`]; a missing one with [`QuantError::MissingTensor`]
//!   (via [`FloatWeights::from_named`], which also refuses NaN and infinities).
//! - A zip that is truncated or damaged, a member whose checksum does not match, a truncated
//!   `.npy` header or data, trailing bytes after the data, or the same array twice give
//!   [`QuantError::Corrupt`] naming the file and the member.
//!
//! [`to_bytes`] writes what `numpy.savez` writes (stored members, version 1.0 headers, little
//! endian `f32`, C order), with fixed member timestamps so the same weights give the same bytes.

use std::io::{Cursor, Read};
use std::path::Path;

use npyz::WriterBuilder;
use npyz::zip;

use crate::error::{QuantError, Result, clip_name};
use crate::float::{FloatWeights, NamedTensor, bias_name, weight_name};
use crate::io::write_atomic;
use crate::network::Network;

/// The `format` an `.npz` [`QuantError::Corrupt`] carries.
const FORMAT: &str = "npz";
/// Largest `.npy` header accepted (numpy itself refuses headers over 10,000 bytes by default).
const MAX_HEADER: usize = 1 << 16;
/// Nesting depth of the header's Python literal beyond which it is refused.
const MAX_DEPTH: usize = 16;

/// Parse `.npz` bytes read from `path`.
pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<FloatWeights> {
    parse(path, bytes).map_err(QuantError::bounded)
}

fn parse(path: &Path, bytes: &[u8]) -> Result<FloatWeights> {
    let corrupt = |detail: String| QuantError::Corrupt {
        path: path.into(),
        format: FORMAT,
        detail,
    };
    let expected = expected_shapes();
    let mut archive =
        zip::ZipArchive::new(Cursor::new(bytes)).map_err(|e| corrupt(format!("zip: {e}")))?;
    let mut tensors: Vec<NamedTensor> = Vec::new();
    for index in 0..archive.len() {
        let mut member = archive
            .by_index(index)
            .map_err(|e| corrupt(format!("zip member #{index}: {e}")))?;
        if member.is_dir() {
            continue;
        }
        let member_name = member.name().to_owned();
        let name = member_name
            .strip_suffix(".npy")
            .unwrap_or(&member_name)
            .to_owned();
        let Some((_, shape)) = expected.iter().find(|(n, _)| *n == name) else {
            return Err(QuantError::UnexpectedTensor {
                path: path.into(),
                name: clip_name(&name).into_owned(),
            });
        };
        if tensors.iter().any(|t| t.name == name) {
            return Err(corrupt(format!(
                "array `{name}` is stored twice (member `{member_name}`)"
            )));
        }
        let data = read_npy(&mut member, shape).map_err(|p| match p {
            NpyProblem::Corrupt(detail) => corrupt(format!("member `{member_name}`: {detail}")),
            NpyProblem::Dtype(found) => QuantError::TensorDtype {
                path: path.into(),
                name: name.clone(),
                found,
            },
            NpyProblem::Shape(found) => QuantError::TensorShape {
                path: path.into(),
                name: name.clone(),
                expected: shape.clone(),
                found,
            },
        })?;
        tensors.push(NamedTensor {
            name,
            shape: shape.clone(),
            data,
        });
    }
    FloatWeights::from_named(path, tensors)
}

/// Serialize weights as an `.npz` archive of C-ordered little-endian `f32` arrays named as in
/// the `state_dict`, as `numpy.savez` writes it.
pub fn to_bytes(weights: &FloatWeights) -> Vec<u8> {
    let options = zip::write::FileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .last_modified_time(zip::DateTime::default());
    let mut npz = npyz::npz::NpzWriter::new(Cursor::new(Vec::new()));
    for t in weights.named_tensors() {
        let shape: Vec<u64> = t.shape.iter().map(|&d| d as u64).collect();
        let mut writer = npz
            .array::<f32>(&t.name, options)
            .and_then(|b| b.default_dtype().shape(&shape).begin_nd())
            .expect("writing an npz member into memory");
        writer
            .extend(t.data.iter().copied())
            .and_then(|()| writer.finish())
            .expect("writing an npz member into memory");
    }
    npz.zip_writer()
        .finish()
        .expect("finishing an in-memory zip")
        .into_inner()
}

/// Write weights as `.npz`, atomically.
pub fn save(path: &Path, weights: &FloatWeights) -> Result<()> {
    let bytes = to_bytes(weights);
    write_atomic(path, |w| w.write_all(&bytes))
}

/// The ten arrays of the network and their shapes.
fn expected_shapes() -> Vec<(String, Vec<usize>)> {
    Network::inhand()
        .convs()
        .iter()
        .flat_map(|s| {
            [
                (weight_name(s), vec![s.cout, s.cin, 3, 3]),
                (bias_name(s), vec![s.cout]),
            ]
        })
        .collect()
}

/// Why one `.npy` member cannot be used.
#[derive(Debug)]
enum NpyProblem {
    Corrupt(String),
    Dtype(String),
    Shape(Vec<usize>),
}

/// The element types accepted.
#[derive(Clone, Copy, Debug)]
enum Elem {
    F32 { big: bool },
    F64 { big: bool },
}

impl Elem {
    fn size(self) -> usize {
        match self {
            Elem::F32 { .. } => 4,
            Elem::F64 { .. } => 8,
        }
    }
}

/// Read one `.npy` stream whose shape must be `expected`; returns its values in C order.
fn read_npy(r: &mut impl Read, expected: &[usize]) -> Result<Vec<f32>, NpyProblem> {
    let io = |what: &str, e: std::io::Error| {
        if e.kind() == std::io::ErrorKind::UnexpectedEof {
            NpyProblem::Corrupt(format!("truncated {what}"))
        } else {
            NpyProblem::Corrupt(format!("reading {what}: {e}"))
        }
    };
    let mut preamble = [0u8; 8];
    r.read_exact(&mut preamble)
        .map_err(|e| io(".npy preamble", e))?;
    if &preamble[..6] != b"\x93NUMPY" {
        return Err(NpyProblem::Corrupt(
            "not a .npy array (magic \\x93NUMPY missing)".into(),
        ));
    }
    let (major, minor) = (preamble[6], preamble[7]);
    let header_len = match major {
        1 => {
            let mut b = [0u8; 2];
            r.read_exact(&mut b)
                .map_err(|e| io(".npy header length", e))?;
            u16::from_le_bytes(b) as usize
        }
        2 | 3 => {
            let mut b = [0u8; 4];
            r.read_exact(&mut b)
                .map_err(|e| io(".npy header length", e))?;
            u32::from_le_bytes(b) as usize
        }
        _ => {
            return Err(NpyProblem::Corrupt(format!(
                "unsupported .npy format version {major}.{minor}"
            )));
        }
    };
    if header_len > MAX_HEADER {
        return Err(NpyProblem::Corrupt(format!(
            ".npy header of {header_len} bytes is larger than the {MAX_HEADER} accepted"
        )));
    }
    let mut header = vec![0u8; header_len];
    r.read_exact(&mut header)
        .map_err(|e| io(".npy header", e))?;
    let header = std::str::from_utf8(&header)
        .map_err(|_| NpyProblem::Corrupt(".npy header is not text".into()))?;
    let (elem, fortran, shape) = parse_header(header)?;
    if shape != expected {
        return Err(NpyProblem::Shape(shape));
    }
    let n: usize = shape.iter().product();
    let mut raw = vec![0u8; n * elem.size()];
    r.read_exact(&mut raw).map_err(|e| io("array data", e))?;
    let mut extra = [0u8; 1];
    match r.read(&mut extra) {
        Ok(0) => {}
        Ok(_) => {
            return Err(NpyProblem::Corrupt(format!(
                "bytes after the {n} values the header announces"
            )));
        }
        Err(e) => return Err(io("array data", e)),
    }
    let values: Vec<f32> = match elem {
        Elem::F32 { big } => raw
            .chunks_exact(4)
            .map(|c| {
                let b: [u8; 4] = c.try_into().expect("4 bytes");
                if big {
                    f32::from_be_bytes(b)
                } else {
                    f32::from_le_bytes(b)
                }
            })
            .collect(),
        Elem::F64 { big } => raw
            .chunks_exact(8)
            .map(|c| {
                let b: [u8; 8] = c.try_into().expect("8 bytes");
                (if big {
                    f64::from_be_bytes(b)
                } else {
                    f64::from_le_bytes(b)
                }) as f32
            })
            .collect(),
    };
    Ok(if fortran {
        fortran_to_c(&values, &shape)
    } else {
        values
    })
}

/// Reorder a Fortran-ordered (first index fastest) array into C order (last index fastest).
fn fortran_to_c(values: &[f32], shape: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(values.len());
    let mut index = vec![0usize; shape.len()];
    for _ in 0..values.len() {
        let mut offset = 0;
        for (i, d) in index.iter().zip(shape).rev() {
            offset = offset * d + i;
        }
        out.push(values[offset]);
        for (i, d) in index.iter_mut().zip(shape).rev() {
            *i += 1;
            if *i < *d {
                break;
            }
            *i = 0;
        }
    }
    out
}

/// Interpret the header dict: element type, Fortran order, shape.
fn parse_header(text: &str) -> Result<(Elem, bool, Vec<usize>), NpyProblem> {
    let bad = |d: String| NpyProblem::Corrupt(format!(".npy header {d}"));
    let mut p = Literal {
        s: text.as_bytes(),
        pos: 0,
    };
    let value = p.value(0).map_err(bad)?;
    p.skip_ws();
    if p.pos != p.s.len() {
        return Err(bad(format!("has text after the dict at byte {}", p.pos)));
    }
    let Py::Dict(entries) = value else {
        return Err(bad("is not a dict".into()));
    };
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    for (k, v) in entries {
        let Py::Str(k) = k else {
            return Err(bad("has a key that is not a string".into()));
        };
        let slot = match k.as_str() {
            "descr" => &mut descr,
            "fortran_order" => &mut fortran,
            "shape" => &mut shape,
            other => return Err(bad(format!("has the unknown key `{other}`"))),
        };
        if slot.replace(v).is_some() {
            return Err(bad(format!("has the key `{k}` twice")));
        }
    }
    let (Some(descr), Some(fortran), Some(shape)) = (descr, fortran, shape) else {
        return Err(bad(
            "lacks one of the keys `descr`, `fortran_order`, `shape`".into(),
        ));
    };
    let Py::Bool(fortran) = fortran else {
        return Err(bad("has a `fortran_order` that is not True or False".into()));
    };
    let Py::Tuple(dims) = shape else {
        return Err(bad("has a `shape` that is not a tuple".into()));
    };
    let shape = dims
        .into_iter()
        .map(|d| match d {
            Py::Int(v) => usize::try_from(v).map_err(|_| bad(format!("has a dimension {v}"))),
            _ => Err(bad("has a dimension that is not an integer".into())),
        })
        .collect::<Result<Vec<usize>, _>>()?;
    let elem = match descr {
        Py::Str(d) => match d.as_str() {
            "<f4" => Elem::F32 { big: false },
            ">f4" => Elem::F32 { big: true },
            "<f8" => Elem::F64 { big: false },
            ">f8" => Elem::F64 { big: true },
            _ => return Err(NpyProblem::Dtype(format!("`{d}`"))),
        },
        Py::List(fields) => {
            return Err(NpyProblem::Dtype(format!(
                "a structured dtype of {} fields",
                fields.len()
            )));
        }
        _ => return Err(bad("has a `descr` that is not a string".into())),
    };
    Ok((elem, fortran, shape))
}

/// The Python literal values a `.npy` header is made of.
#[derive(Debug)]
enum Py {
    Str(String),
    Int(i64),
    Bool(bool),
    None,
    Tuple(Vec<Py>),
    List(Vec<Py>),
    Dict(Vec<(Py, Py)>),
}

/// A recursive-descent reader of the Python literal subset numpy writes (`ast.literal_eval`
/// of strings, integers, booleans, `None`, tuples, lists and dicts), with bounded depth.
struct Literal<'a> {
    s: &'a [u8],
    pos: usize,
}

impl Literal<'_> {
    fn skip_ws(&mut self) {
        while self.pos < self.s.len() && self.s[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
    }

    fn peek(&mut self) -> Option<u8> {
        self.skip_ws();
        self.s.get(self.pos).copied()
    }

    fn value(&mut self, depth: usize) -> Result<Py, String> {
        if depth > MAX_DEPTH {
            return Err(format!("nests deeper than {MAX_DEPTH} levels"));
        }
        let at = self.pos;
        match self.peek() {
            None => Err("ends early".into()),
            Some(b'{') => {
                self.pos += 1;
                let mut entries = Vec::new();
                loop {
                    if self.peek() == Some(b'}') {
                        self.pos += 1;
                        return Ok(Py::Dict(entries));
                    }
                    let k = self.value(depth + 1)?;
                    if self.peek() != Some(b':') {
                        return Err(format!("lacks `:` at byte {}", self.pos));
                    }
                    self.pos += 1;
                    let v = self.value(depth + 1)?;
                    entries.push((k, v));
                    match self.peek() {
                        Some(b',') => self.pos += 1,
                        Some(b'}') => {}
                        _ => return Err(format!("lacks `,` or `}}` at byte {}", self.pos)),
                    }
                }
            }
            Some(open @ (b'(' | b'[')) => {
                let close = if open == b'(' { b')' } else { b']' };
                self.pos += 1;
                let mut items = Vec::new();
                let mut trailing_comma = false;
                loop {
                    if self.peek() == Some(close) {
                        self.pos += 1;
                        break;
                    }
                    items.push(self.value(depth + 1)?);
                    trailing_comma = false;
                    match self.peek() {
                        Some(b',') => {
                            self.pos += 1;
                            trailing_comma = true;
                        }
                        Some(c) if c == close => {}
                        _ => return Err(format!("lacks `,` at byte {}", self.pos)),
                    }
                }
                if open == b'[' {
                    Ok(Py::List(items))
                } else if items.len() == 1 && !trailing_comma {
                    // `(x)` is a parenthesised value, not a tuple.
                    Ok(items.pop().expect("one item"))
                } else {
                    Ok(Py::Tuple(items))
                }
            }
            Some(q @ (b'\'' | b'"')) => {
                self.pos += 1;
                let start = self.pos;
                while self.pos < self.s.len() && self.s[self.pos] != q {
                    if self.s[self.pos] == b'\\' {
                        return Err(format!("has an escape sequence at byte {}", self.pos));
                    }
                    self.pos += 1;
                }
                if self.pos >= self.s.len() {
                    return Err(format!("has an unterminated string from byte {at}"));
                }
                let text = std::str::from_utf8(&self.s[start..self.pos])
                    .expect("a slice of a str between ASCII quotes")
                    .to_owned();
                self.pos += 1;
                Ok(Py::Str(text))
            }
            Some(c) if c == b'-' || c.is_ascii_digit() => {
                let start = self.pos;
                self.pos += 1;
                while self.pos < self.s.len() && self.s[self.pos].is_ascii_digit() {
                    self.pos += 1;
                }
                let digits = std::str::from_utf8(&self.s[start..self.pos]).expect("ASCII");
                let v: i64 = digits
                    .parse()
                    .map_err(|_| format!("has the integer `{digits}` out of range"))?;
                // Python 2 numpy wrote long integers as `3L`.
                if matches!(self.s.get(self.pos), Some(b'L' | b'l')) {
                    self.pos += 1;
                }
                Ok(Py::Int(v))
            }
            Some(c) if c.is_ascii_alphabetic() => {
                let start = self.pos;
                while self.pos < self.s.len() && self.s[self.pos].is_ascii_alphanumeric() {
                    self.pos += 1;
                }
                match &self.s[start..self.pos] {
                    b"True" => Ok(Py::Bool(true)),
                    b"False" => Ok(Py::Bool(false)),
                    b"None" => Ok(Py::None),
                    other => Err(format!(
                        "has the unknown word `{}`",
                        String::from_utf8_lossy(other)
                    )),
                }
            }
            Some(c) => Err(format!(
                "has the unexpected character `{}` at byte {}",
                c.escape_ascii(),
                self.pos
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_literal_forms() {
        let (e, f, s) =
            parse_header("{'descr': '<f4', 'fortran_order': False, 'shape': (12, 3, 3, 3), }   \n")
                .unwrap();
        assert!(matches!(e, Elem::F32 { big: false }));
        assert!(!f);
        assert_eq!(s, [12, 3, 3, 3]);
        let (_, _, s) =
            parse_header("{\"shape\": (6L,), \"fortran_order\": True, \"descr\": \">f8\"}")
                .unwrap();
        assert_eq!(s, [6]);
        let (_, _, s) =
            parse_header("{'descr': '<f4', 'fortran_order': False, 'shape': ()}").unwrap();
        assert!(s.is_empty());
        assert!(matches!(
            parse_header("{'descr': '<i8', 'fortran_order': False, 'shape': (1,)}"),
            Err(NpyProblem::Dtype(_))
        ));
        assert!(matches!(
            parse_header("{'descr': [('a', '<f4')], 'fortran_order': False, 'shape': (1,)}"),
            Err(NpyProblem::Dtype(_))
        ));
        for bad in [
            "",
            "{",
            "{'descr': '<f4'}",
            "{'descr': '<f4', 'fortran_order': 0, 'shape': (1,)}",
            "{'descr': '<f4', 'fortran_order': False, 'shape': (-1,)}",
            "{'descr': '<f4', 'fortran_order': False, 'shape': (1,), 'x': 1}",
            "{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999999999999,)}",
            "{'descr': '<f4', 'fortran_order': False, 'shape': (1,)} x",
        ] {
            assert!(
                matches!(parse_header(bad), Err(NpyProblem::Corrupt(_))),
                "{bad:?}"
            );
        }
        let deep = format!("{}{}", "[".repeat(100), "]".repeat(100));
        assert!(parse_header(&deep).is_err());
    }

    #[test]
    fn fortran_reorder() {
        // A 2x3 array [[0, 1, 2], [3, 4, 5]] stored column-major.
        let f = [0.0, 3.0, 1.0, 4.0, 2.0, 5.0];
        assert_eq!(fortran_to_c(&f, &[2, 3]), [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        let v: Vec<f32> = (0..24).map(|i| i as f32).collect();
        // Element (i, j, k) of a 2x3x4 Fortran array sits at i + 2 * (j + 3 * k).
        let c = fortran_to_c(&v, &[2, 3, 4]);
        // (i, j, k) = (1, 2, 3): C offset (1 * 3 + 2) * 4 + 3 = 23, Fortran offset 1 + 2 * 11 = 23.
        assert_eq!(c[23], 23.0);
        // (1, 0, 1): C offset 13, Fortran offset 1 + 2 * 3 = 7.
        assert_eq!(c[13], 7.0);
    }
}
