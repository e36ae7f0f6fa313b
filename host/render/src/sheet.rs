//! Contact sheet: generated images beside their masks, for eyeballing a dataset.

use image::{Rgb, RgbImage};

use super::scene::{HEIGHT, WIDTH};

const SCALE: u32 = 2;
const GAP: u32 = 4;

/// Grid of `columns` cells; each cell is the image, each of its masks (white = object) and the
/// image with the last mask tinted red, all scaled 2x (nearest). A dataset sheet gives one mask
/// per image (image | mask | overlay); a prediction sheet gives truth, float and int8 masks.
pub fn contact_sheet(samples: &[(&RgbImage, &[&[bool]])], columns: u32) -> RgbImage {
    let columns = columns.max(1).min(samples.len().max(1) as u32);
    let rows = (samples.len() as u32).div_ceil(columns).max(1);
    let panels = samples.iter().map(|(_, m)| m.len()).max().unwrap_or(0) as u32 + 2;
    let (w, h) = (WIDTH * SCALE, HEIGHT * SCALE);
    let cell_w = panels * w + (panels - 1) * GAP;
    let sheet_w = columns * cell_w + (columns + 1) * 3 * GAP;
    let sheet_h = rows * h + (rows + 1) * GAP;
    let mut sheet = RgbImage::from_pixel(sheet_w, sheet_h, Rgb([40, 40, 44]));
    for (n, (img, masks)) in samples.iter().enumerate() {
        let (col, row) = (n as u32 % columns, n as u32 / columns);
        let x0 = 3 * GAP + col * (cell_w + 3 * GAP);
        let y0 = GAP + row * (h + GAP);
        let panel_x = |k: u32| x0 + k * (w + GAP);
        for y in 0..h {
            for x in 0..w {
                let (sx, sy) = (x / SCALE, y / SCALE);
                let i = (sy * WIDTH + sx) as usize;
                let p = *img.get_pixel(sx, sy);
                sheet.put_pixel(panel_x(0) + x, y0 + y, p);
                for (k, mask) in masks.iter().enumerate() {
                    let v = if mask[i] { 255 } else { 0 };
                    sheet.put_pixel(panel_x(k as u32 + 1) + x, y0 + y, Rgb([v, v, v]));
                }
                let tint = match masks.last() {
                    Some(m) if m[i] => Rgb([
                        (p[0] as u32 / 2 + 128) as u8,
                        (p[1] as u32 / 2) as u8,
                        (p[2] as u32 / 2) as u8,
                    ]),
                    _ => p,
                };
                sheet.put_pixel(panel_x(masks.len() as u32 + 1) + x, y0 + y, tint);
            }
        }
    }
    sheet
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sheet_has_the_grid_size_and_shows_masks() {
        let img = RgbImage::from_pixel(WIDTH, HEIGHT, Rgb([10, 20, 30]));
        let mut mask = vec![false; (WIDTH * HEIGHT) as usize];
        mask[0] = true;
        let masks = [mask.as_slice()];
        let samples = vec![(&img, &masks[..]); 5];
        let s = contact_sheet(&samples, 4);
        let cell_w = 3 * WIDTH * SCALE + 2 * GAP;
        assert_eq!(s.width(), 4 * cell_w + 5 * 3 * GAP);
        assert_eq!(s.height(), 2 * HEIGHT * SCALE + 3 * GAP);
        // The mask panel of the first cell: its top-left pixel is white, the next black.
        let mx = 3 * GAP + WIDTH * SCALE + GAP;
        assert_eq!(*s.get_pixel(mx, GAP), Rgb([255, 255, 255]));
        assert_eq!(*s.get_pixel(mx + SCALE, GAP), Rgb([0, 0, 0]));
    }
}
