//! File helpers shared by every reader and writer: inputs are read with a size limit, outputs
//! appear whole or not at all (written to a temporary file beside the target, then renamed), and
//! `.npy` dumps of feature maps.

use std::io::{Read, Write};

use npyz::WriterBuilder;
use std::path::Path;

use crate::error::{QuantError, Result};
use crate::tensor::Tensor3;

/// Size limits of the files the toolchain reads, each far above any valid file of its kind.
pub mod limits {
    /// Float weights (safetensors, npz, ONNX): a few thousand parameters plus an exporter's
    /// metadata.
    pub const WEIGHTS: u64 = 64 << 20;
    /// An inhand package (a 4,816-byte record stream plus its JSON manifest and report).
    pub const PACKAGE: u64 = 16 << 20;
    /// A PNG image or mask (88x72 RGBA is 25 KiB raw; `--resize` inputs may be larger).
    pub const IMAGE: u64 = 64 << 20;
    /// A text configuration such as a hardware TOML.
    pub const CONFIG: u64 = 1 << 20;
    /// The microcontroller's flash image (the flash is 2 MiB).
    pub const FLASH: u64 = 2 << 20;
}

/// Read all of `path`, refusing a file of more than `limit` bytes without reading past the
/// limit, so that a multi-gigabyte file or a device like `/dev/zero` costs at most `limit + 1`
/// bytes of memory. `what` names the kind of file in the error.
pub fn read_limited(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>> {
    let file = std::fs::File::open(path).map_err(|e| QuantError::io(path, e))?;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| QuantError::io(path, e))?;
    if bytes.len() as u64 > limit {
        return Err(QuantError::TooLarge {
            path: path.to_path_buf(),
            what,
            limit,
        });
    }
    Ok(bytes)
}

/// [`read_limited`] for UTF-8 text.
pub fn read_limited_text(path: &Path, limit: u64, what: &'static str) -> Result<String> {
    String::from_utf8(read_limited(path, limit, what)?).map_err(|e| QuantError::Corrupt {
        path: path.to_path_buf(),
        format: what,
        detail: format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
    })
}

/// Write `path` atomically: `fill` writes into a temporary file in the same folder, which is
/// renamed over `path` only when `fill` succeeded. On error nothing is left behind.
pub fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut builder = tempfile::Builder::new();
    builder.prefix(".inhand-").suffix(".part");
    // Outputs are ordinary files (rw-r--r--), not private temporary ones.
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o644));
    let mut tmp = builder
        .tempfile_in(dir)
        .map_err(|e| QuantError::io(path, e))?;
    {
        let mut buf = std::io::BufWriter::new(tmp.as_file_mut());
        fill(&mut buf).map_err(|e| QuantError::io(path, e))?;
        buf.flush().map_err(|e| QuantError::io(path, e))?;
    }
    tmp.as_file()
        .sync_all()
        .map_err(|e| QuantError::io(path, e))?;
    tmp.persist(path)
        .map_err(|e| QuantError::io(path, e.error))?;
    Ok(())
}

/// Element types a feature map can be dumped as.
pub trait NpyElement: npyz::Serialize + npyz::AutoSerialize + Copy {}
impl NpyElement for u8 {}
impl NpyElement for i8 {}
impl NpyElement for f32 {}
impl NpyElement for i32 {}

/// Write a `[C, H, W]` map as a NumPy `.npy` file.
pub fn write_npy<T: NpyElement>(path: &Path, t: &Tensor3<T>) -> Result<()> {
    let s = t.shape();
    write_atomic(path, |w| {
        let mut writer = npyz::WriteOptions::new()
            .default_dtype()
            .shape(&[s.c as u64, s.h as u64, s.w as u64])
            .writer(w)
            .begin_nd()?;
        writer.extend(t.data().iter().copied())?;
        writer.finish()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn read_limited_refuses_an_endless_device() {
        let err = read_limited(Path::new("/dev/zero"), 1 << 10, "test input").unwrap_err();
        assert!(
            matches!(err, QuantError::TooLarge { limit: 1024, .. }),
            "{err}"
        );
        assert_eq!(
            err.to_string(),
            "/dev/zero: larger than the 1024-byte limit for test input"
        );
    }

    #[test]
    fn read_limited_reads_a_file_at_the_limit() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f");
        std::fs::write(&p, [7u8; 16]).unwrap();
        assert_eq!(read_limited(&p, 16, "test input").unwrap(), [7u8; 16]);
        assert!(read_limited(&p, 15, "test input").is_err());
    }
}
