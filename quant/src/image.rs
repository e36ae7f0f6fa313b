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
//! the chunk's four-letter name, and the message is cut at [`DETAIL_ECHO`] bytes.

use std::path::{Path, PathBuf};

use image::imageops::FilterType;

use crate::error::{DETAIL_ECHO, QuantError, Result, clip};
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

/// Check the PNG's header against `role` (colour type, bit depth, animation), then decode it.
fn open(path: &Path, role: Role) -> Result<image::DynamicImage> {
    let bytes = read_limited(path, limits::IMAGE, "PNG images")?;
    let bad = |detail: String| QuantError::Image {
        path: path.into(),
        detail,
    };
    let header = png::Decoder::new(std::io::Cursor::new(&bytes[..]))
        .read_info()
        .map_err(|e| bad(decoder_message(&e.to_string())))?;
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
    image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
        .map_err(|e| bad(decoder_message(&e.to_string())))
}

/// A decoder message in words: the PNG decoder prints chunk types as Rust structs
/// (`ChunkType { type: IDAT, critical: true, ... }`), which become their name (`IDAT`); the
/// result is cut at [`DETAIL_ECHO`] bytes.
fn decoder_message(msg: &str) -> String {
    const OPEN: &str = "ChunkType { type: ";
    let mut out = String::with_capacity(msg.len());
    let mut rest = msg;
    while let Some(at) = rest.find(OPEN) {
        out.push_str(&rest[..at]);
        let after = &rest[at + OPEN.len()..];
        let name_end = after.find(',').unwrap_or(after.len());
        out.push_str(&after[..name_end]);
        rest = match after.find('}') {
            Some(close) => &after[close + 1..],
            None => "",
        };
    }
    out.push_str(rest);
    clip(&out, DETAIL_ECHO).into_owned()
}

/// Load an 8-bit RGB(A) or palette PNG as a `[3, 72, 88]` u8 map (alpha is dropped; other
/// kinds are refused, see the module docs).
pub fn load_image(path: &Path, resize: Resize) -> Result<Tensor3<u8>> {
    let img = open(path, Role::Image)?;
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
    let img = open(path, Role::Mask)?.to_luma8();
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
