//! The classical detector: the LP's top is the only white surface in the scene (albedo
//! 0.95 against at most 0.63 for the ground and 0.16 for the chassis), so its pixels are
//! those above a threshold set from the frame's known exposure gain. The largest
//! 8-connected blob of them, with the blobs touching its box (the marker's black ring
//! splits the white into an inner and an outer part), is the LP. Its box is the blobs'
//! box; its centre their centroid, which is sub-pixel and, the marker being symmetric,
//! the LP's centre. Close up, when the LP fills the image, the white no longer says where
//! the centre is, but the black marker does: the dark blobs inside the white box that
//! touch neither the image's edge nor the box's (the H, and the ring when all of it is in
//! view; both symmetric about the centre) give it.

use landing_sim::camera::{Frame, PixelBox};

use crate::detection::{Detection, Detector};

/// Grey level, at gain 1, between the brightest ground (0.63 x 0.956 of full scale
/// under the default light) and the LP's white (0.95 x 0.956).
const THRESHOLD_AT_UNIT_GAIN: f32 = 0.76 * 255.0;
/// Grey level, at gain 1, below which a pixel inside the LP's box is the black marker
/// (0.05 x 0.956 of full scale) rather than its white (0.91) or the ground (0.27 and up).
const DARK_AT_UNIT_GAIN: f32 = 0.2 * 255.0;
/// Blobs smaller than this are noise.
const MIN_PIXELS: u32 = 3;
/// Blobs whose boxes come this close to the largest one's are part of the LP: a few
/// pixels, or, close up, a share of its size (the black ring and the H's legs are 5 and
/// 7.5 % of the LP's length wide).
const MERGE_GAP_PX: i32 = 2;
const MERGE_GAP_SHARE: f32 = 0.2;

#[derive(Clone, Copy, Debug)]
struct Blob {
    pixels: u32,
    sum_x: f64,
    sum_y: f64,
    x0: i32,
    y0: i32,
    x1: i32,
    y1: i32,
}

#[derive(Debug, Default)]
pub struct MarkerDetector {
    /// Per pixel: 0 dark, 1 bright and unvisited, 2 visited.
    mask: Vec<u8>,
    stack: Vec<u32>,
    blobs: Vec<Blob>,
}

impl MarkerDetector {
    pub fn new() -> Self {
        Self::default()
    }

    /// The centroid of the marker's dark blobs inside `lp` that touch neither the image's
    /// edge nor the box's, if there are any.
    fn marker_center(&mut self, frame: &Frame, lp: &Blob) -> Option<[f32; 2]> {
        let (w, h) = (frame.width_px, frame.height_px);
        let dark = DARK_AT_UNIT_GAIN * frame.gain;
        self.mask.clear();
        self.mask.extend(frame.pixels.iter().enumerate().map(|(i, &p)| {
            let (x, y) = ((i as u32 % w) as i32, (i as u32 / w) as i32);
            let inside = x >= lp.x0 && x <= lp.x1 && y >= lp.y0 && y <= lp.y1;
            u8::from(inside && (p as f32) < dark)
        }));
        let (mut n, mut sx, mut sy) = (0u32, 0.0f64, 0.0f64);
        for i in 0..w * h {
            if self.mask[i as usize] != 1 {
                continue;
            }
            let b = self.flood(w, h, i);
            let touches_image =
                b.x0 == 0 || b.y0 == 0 || b.x1 == w as i32 - 1 || b.y1 == h as i32 - 1;
            let touches_box = b.x0 <= lp.x0 || b.y0 <= lp.y0 || b.x1 >= lp.x1 || b.y1 >= lp.y1;
            if b.pixels >= MIN_PIXELS && !touches_image && !touches_box {
                n += b.pixels;
                sx += b.sum_x;
                sy += b.sum_y;
            }
        }
        (n > 0).then(|| [(sx / n as f64) as f32 + 0.5, (sy / n as f64) as f32 + 0.5])
    }

    fn flood(&mut self, w: u32, h: u32, start: u32) -> Blob {
        let mut b = Blob {
            pixels: 0,
            sum_x: 0.0,
            sum_y: 0.0,
            x0: i32::MAX,
            y0: i32::MAX,
            x1: i32::MIN,
            y1: i32::MIN,
        };
        self.stack.clear();
        self.stack.push(start);
        self.mask[start as usize] = 2;
        while let Some(i) = self.stack.pop() {
            let (x, y) = ((i % w) as i32, (i / w) as i32);
            b.pixels += 1;
            b.sum_x += x as f64;
            b.sum_y += y as f64;
            (b.x0, b.y0, b.x1, b.y1) = (b.x0.min(x), b.y0.min(y), b.x1.max(x), b.y1.max(y));
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as i32 || ny >= h as i32 {
                        continue;
                    }
                    let j = ny as u32 * w + nx as u32;
                    if self.mask[j as usize] == 1 {
                        self.mask[j as usize] = 2;
                        self.stack.push(j);
                    }
                }
            }
        }
        b
    }
}

impl Detector for MarkerDetector {
    fn detect(&mut self, frame: &Frame) -> Option<Detection> {
        let (w, h) = (frame.width_px, frame.height_px);
        let threshold = THRESHOLD_AT_UNIT_GAIN * frame.gain;
        self.mask.clear();
        self.mask.extend(frame.pixels.iter().map(|&p| u8::from(p as f32 >= threshold)));
        self.blobs.clear();
        for i in 0..w * h {
            if self.mask[i as usize] == 1 {
                let blob = self.flood(w, h, i);
                if blob.pixels >= MIN_PIXELS {
                    self.blobs.push(blob);
                }
            }
        }
        let largest = *self.blobs.iter().max_by_key(|b| b.pixels)?;
        let size = (largest.x1 - largest.x0).max(largest.y1 - largest.y0) + 1;
        let gap = MERGE_GAP_PX.max((MERGE_GAP_SHARE * size as f32) as i32);
        let mut lp = largest;
        lp.pixels = 0;
        lp.sum_x = 0.0;
        lp.sum_y = 0.0;
        for b in &self.blobs {
            let near = b.x0 <= largest.x1 + gap
                && b.x1 >= largest.x0 - gap
                && b.y0 <= largest.y1 + gap
                && b.y1 >= largest.y0 - gap;
            if near {
                lp.pixels += b.pixels;
                lp.sum_x += b.sum_x;
                lp.sum_y += b.sum_y;
                (lp.x0, lp.y0, lp.x1, lp.y1) =
                    (lp.x0.min(b.x0), lp.y0.min(b.y0), lp.x1.max(b.x1), lp.y1.max(b.y1));
            }
        }
        let n = lp.pixels as f64;
        let clipped = lp.x0 == 0 || lp.y0 == 0 || lp.x1 == w as i32 - 1 || lp.y1 == h as i32 - 1;
        let marker = if clipped { self.marker_center(frame, &lp) } else { None };
        let white_center = [(lp.sum_x / n) as f32 + 0.5, (lp.sum_y / n) as f32 + 0.5];
        Some(Detection {
            box_px: PixelBox {
                x_min_px: lp.x0 as f32,
                y_min_px: lp.y0 as f32,
                x_max_px: (lp.x1 + 1) as f32,
                y_max_px: (lp.y1 + 1) as f32,
            },
            center_px: marker.unwrap_or(white_center),
            whole_center: marker.is_some(),
            // Saturating in the blob's size; a rational function, so the same bits in wasm32.
            confidence: lp.pixels as f32 / (lp.pixels as f32 + 8.0),
        })
    }

    fn name(&self) -> &'static str {
        "marker"
    }
}
