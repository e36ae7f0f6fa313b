//! Finger-camera images and masks as PNG files (88x72, RGB or RGBA; Fast Reactive Grasping section III-A).
//!
//! Images of any other size are refused with their size in the message; scaling happens only
//! when the caller asks for it explicitly ([`Resize::Nearest`] or [`Resize::Bilinear`]).
//!
//! # Which PNGs are read
//! The camera delivers one 8-bit RGB frame, so an image is read only when it is one: what
//! else a PNG can hold is either the same pixels in another encoding (converted, on purpose)
//! or something the network was not made for (refused, naming the kind):
//!
//! | PNG kind | images | masks |
//! |---|---|---|
//! | 8-bit RGB | read | read (each pixel black or white) |
//! | 8-bit RGBA | read, alpha dropped | read, alpha ignored |
//! | palette (1-8 bit) | palette expanded to RGB: the same pixels losslessly | expanded |
//! | grey, grey + alpha (1-8 bit) | refused: one plane is not a colour image (often a mask given as an image) | read (the format masks are written in) |
//! | 16 bits per sample | refused: reducing to 8 bits would round pixels | refused |
//! | animated (APNG, more than one frame) | refused: which frame is the image is not defined | refused |
//!
//! Decoder failures are reported in words: the PNG decoder's chunk descriptions are reduced to
//! the chunk's four-letter name, and the message is cut at
//! [`DETAIL_ECHO`](crate::error::DETAIL_ECHO) bytes.

use std::path::{Path, PathBuf};

use image::imageops::FilterType;

use crate::error::{QuantError, Result};
use crate::io::{limits, read_limited, write_atomic};
use crate::network::{IMAGE_HEIGHT, IMAGE_WIDTH, Shape};
use crate::tensor::Tensor3;

/// What to do with an image that is not 88x72.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Resize {
    /// Refuse it (the default: never resize silently).
    #[default]
    Refuse,
    Nearest,
    Bilinear,
}

/// What a PNG file is for: the kinds it may be differ (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Role {
    Image,
    Mask,
}

fn read(path: &Path) -> Result<Vec<u8>> {
    read_limited(path, limits::IMAGE, "PNG images")
}

/// Check PNG bytes read from `path` (named in the errors) against `role` (colour type, bit
/// depth, animation), then decode them.
fn decode(path: &Path, bytes: &[u8], role: Role) -> Result<image::DynamicImage> {
    let bad = |detail: String| {
        QuantError::Image {
            path: path.into(),
            detail,
        }
        .bounded()
    };
    let header = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .map_err(|e| bad(name_png_chunks(&e.to_string())))?;
    let info = header.info();
    use png::{BitDepth, ColorType};
    if info.bit_depth == BitDepth::Sixteen {
        return Err(bad(
            "16 bits per sample; the network takes 8-bit pixels (convert the PNG to 8 bits \
             explicitly)"
                .into(),
        ));
    }
    if let Some(frames) = info.animation_control.map(|a| a.num_frames)
        && frames > 1
    {
        return Err(bad(format!(
            "an animated PNG of {frames} frames; the network takes one still image"
        )));
    }
    if role == Role::Image
        && matches!(
            info.color_type,
            ColorType::Grayscale | ColorType::GrayscaleAlpha
        )
    {
        return Err(bad(
            "a greyscale PNG; the network takes RGB colour images (is this a mask?)".into(),
        ));
    }
    drop(header);
    image::load_from_memory_with_format(bytes, image::ImageFormat::Png)
        .map_err(|e| bad(name_png_chunks(&e.to_string())))
}

/// The PNG decoder's messages print chunk types as Rust `Debug` structs
/// (`ChunkType { type: IHDR, critical: true, .. }`); name the chunk instead (`` chunk `IHDR` ``).
fn name_png_chunks(text: &str) -> String {
    const OPEN: &str = "ChunkType { type: ";
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(start) = rest.find(OPEN) {
        out.push_str(&rest[..start]);
        let after = &rest[start + OPEN.len()..];
        let Some(end) = after.find(" }") else {
            out.push_str("chunk");
            rest = "";
            break;
        };
        let name = after[..end].split(", critical:").next().unwrap_or_default();
        out.push_str(&format!("chunk `{name}`"));
        rest = &after[end + 2..];
    }
    out.push_str(rest);
    out
}

/// Load an 8-bit RGB(A) or palette PNG as a `[3, 72, 88]` u8 map (alpha is dropped; other
/// kinds are refused, see the module docs).
pub fn load_image(path: &Path, resize: Resize) -> Result<Tensor3<u8>> {
    decode_image(path, &read(path)?, resize)
}

/// [`load_image`] of PNG bytes read from `path` (named in the errors).
pub fn decode_image(path: &Path, bytes: &[u8], resize: Resize) -> Result<Tensor3<u8>> {
    let img = decode(path, bytes, Role::Image)?;
    let (w, h) = (img.width(), img.height());
    let img = if (w as usize, h as usize) == (IMAGE_WIDTH, IMAGE_HEIGHT) {
        img
    } else {
        let filter = match resize {
            Resize::Refuse => {
                return Err(QuantError::ImageSize {
                    path: path.into(),
                    width: w,
                    height: h,
                });
            }
            Resize::Nearest => FilterType::Nearest,
            Resize::Bilinear => FilterType::Triangle,
        };
        img.resize_exact(IMAGE_WIDTH as u32, IMAGE_HEIGHT as u32, filter)
    };
    Ok(rgb_to_planes(&img.to_rgb8()))
}

/// Planar `[3, H, W]` copy of an interleaved RGB image.
pub fn rgb_to_planes(rgb: &image::RgbImage) -> Tensor3<u8> {
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    let mut t = Tensor3::zeros(Shape::new(3, h, w));
    for (x, y, p) in rgb.enumerate_pixels() {
        for c in 0..3 {
            t.set(c, y as usize, x as usize, p[c]);
        }
    }
    t
}

/// Interleaved RGB image of a planar `[3, H, W]` map.
pub fn planes_to_rgb(t: &Tensor3<u8>) -> image::RgbImage {
    let s = t.shape();
    image::RgbImage::from_fn(s.w as u32, s.h as u32, |x, y| {
        image::Rgb([0, 1, 2].map(|c| t.get(c, y as usize, x as usize)))
    })
}

/// Load a binary mask PNG (8-bit grey or colour; 0 = background, 255 = object) of the given
/// size.
pub fn load_mask(path: &Path, width: u32, height: u32) -> Result<Vec<bool>> {
    decode_mask(path, &read(path)?, width, height)
}

/// [`load_mask`] of PNG bytes read from `path` (named in the errors).
pub fn decode_mask(path: &Path, bytes: &[u8], width: u32, height: u32) -> Result<Vec<bool>> {
    let img = decode(path, bytes, Role::Mask)?.to_luma8();
    if (img.width(), img.height()) != (width, height) {
        return Err(QuantError::MaskSize {
            path: path.into(),
            width,
            height,
            mask_width: img.width(),
            mask_height: img.height(),
        });
    }
    img.enumerate_pixels()
        .map(|(x, y, p)| match p[0] {
            0 => Ok(false),
            255 => Ok(true),
            value => Err(QuantError::MaskNotBinary {
                path: path.into(),
                x,
                y,
                value,
            }),
        })
        .collect()
}

/// Write a mask of `width x height` pixels as a black/white PNG, atomically; a mask of another
/// length is an error.
pub fn save_mask(path: &Path, mask: &[bool], width: u32, height: u32) -> Result<()> {
    if (width as u64).checked_mul(height as u64) != Some(mask.len() as u64) {
        return Err(QuantError::Shape {
            what: "mask",
            detail: format!("{} pixels for a {width}x{height} image", mask.len()),
        });
    }
    let img = image::GrayImage::from_fn(width, height, |x, y| {
        image::Luma([if mask[y as usize * width as usize + x as usize] {
            255
        } else {
            0
        }])
    });
    save_png(path, &image::DynamicImage::ImageLuma8(img))
}

/// Write any image as PNG, atomically.
pub fn save_png(path: &Path, img: &image::DynamicImage) -> Result<()> {
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(|e| QuantError::Image {
        path: path.into(),
        detail: e.to_string(),
    })?;
    write_atomic(path, |w| w.write_all(&bytes))
}

/// One image of a folder, with its ground-truth mask when the folder has one.
#[derive(Clone, Debug)]
pub struct Sample {
    pub path: PathBuf,
    pub image: Tensor3<u8>,
    pub mask: Option<Vec<bool>>,
}

/// The mask file that belongs to an image: `NAME_mask.png` beside `NAME.png`.
pub fn mask_path(image: &Path) -> PathBuf {
    let stem = image
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    image.with_file_name(format!("{stem}_mask.png"))
}

/// All `*.png` images of `dir` (sorted by name; `*_mask.png` files are masks, not images),
/// each with its mask when one exists. An empty folder is an error.
pub fn load_folder(dir: &Path, resize: Resize) -> Result<Vec<Sample>> {
    let entries = std::fs::read_dir(dir).map_err(|e| QuantError::io(dir, e))?;
    let mut paths = Vec::new();
    for e in entries {
        let p = e.map_err(|e| QuantError::io(dir, e))?.path();
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if name.ends_with(".png") && !name.ends_with("_mask.png") {
            paths.push(p);
        }
    }
    paths.sort();
    if paths.is_empty() {
        return Err(QuantError::EmptyImageFolder { dir: dir.into() });
    }
    paths
        .into_iter()
        .map(|path| {
            let image = load_image(&path, resize)?;
            let mp = mask_path(&path);
            let mask = if mp.exists() {
                Some(load_mask(&mp, IMAGE_WIDTH as u32, IMAGE_HEIGHT as u32)?)
            } else {
                None
            };
            Ok(Sample { path, image, mask })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chunk before IHDR: the decoder's text named the chunk as a Rust `Debug` struct
    /// (`fuzz/regressions/png_image/chunk-type-debug-text`).
    #[test]
    fn png_chunk_errors_name_the_chunk() {
        let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
        png.extend_from_slice(&[0, 0, 0, 0]);
        png.extend_from_slice(b"IDAT");
        png.extend_from_slice(&crc(b"IDAT"));
        let err = decode_image(Path::new("x.png"), &png, Resize::Refuse).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("chunk `IDAT`"), "{text}");
        assert!(!text.contains("ChunkType"), "{text}");
        assert_eq!(
            name_png_chunks("ChunkType { type: IHDR, critical: true, private: false } chunk"),
            "chunk `IHDR` chunk"
        );
    }

    /// The IEEE CRC-32 of a chunk's type and data.
    fn crc(bytes: &[u8]) -> [u8; 4] {
        let mut c = !0u32;
        for &b in bytes {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    (c >> 1) ^ 0xedb8_8320
                } else {
                    c >> 1
                };
            }
        }
        (!c).to_be_bytes()
    }
}
