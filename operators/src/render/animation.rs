//! A scene over time: one background and a frame per step, written as an animated PNG (APNG)
//! and as a small self-contained HTML player, from the same display list as every picture.

use super::{Picture, RenderError};

/// A scene as an animation: one fixed view for every step, so the reader watches the agents move
/// rather than the camera; the map and the overlays drawn once as the background; per step the
/// boxes with half a second of fading history, the time, and from the first contact on its mark
/// (`draw::animate_scene` builds it). Frame pictures have a transparent background: each is
/// drawn over the background.
#[derive(Debug, Clone)]
pub struct Animation {
    pub background: Picture,
    pub frames: Vec<Picture>,
    /// Index in `frames` of the first contact, if there is one.
    pub impact_frame: Option<usize>,
    /// Seconds between frames.
    pub dt_s: f64,
}

/// How long the APNG holds the frame of first contact, so that a reader sees it.
const IMPACT_HOLD_S: f64 = 1.0;

const PLAYER_HTML: &str = include_str!("player.html");

/// The smallest rectangle `(x, y, width, height)` holding every pixel that differs between two
/// RGBA images of one size (a 1 × 1 one when none does: a frame needs a pixel).
fn changed_rectangle(before: &[u8], after: &[u8], width: u32, height: u32) -> (u32, u32, u32, u32) {
    let (mut min_x, mut min_y, mut max_x, mut max_y) = (u32::MAX, u32::MAX, 0, 0);
    for (i, (a, b)) in before.chunks_exact(4).zip(after.chunks_exact(4)).enumerate() {
        if a != b {
            let (x, y) = (i as u32 % width, i as u32 / width);
            (min_x, min_y, max_x, max_y) = (min_x.min(x), min_y.min(y), max_x.max(x), max_y.max(y));
        }
    }
    if min_x == u32::MAX || height == 0 { (0, 0, 1, 1) } else { (min_x, min_y, max_x - min_x + 1, max_y - min_y + 1) }
}

impl Animation {
    /// The background with frame `index` drawn over it, as one picture (a still, a thumbnail).
    pub fn still(&self, index: usize) -> Picture {
        let mut picture = self.background.clone();
        if let Some(frame) = self.frames.get(index) {
            picture.items.extend(frame.items.iter().cloned());
        }
        picture
    }

    /// An animated PNG: one frame per step at the scene's rate, the frame of first contact held
    /// for a second, looping. The same animation gives the same bytes.
    pub fn to_apng(&self) -> Result<Vec<u8>, RenderError> {
        let (width, height) = (self.background.view.width, self.background.view.height);
        let png_error = |e: png::EncodingError| RenderError::Png(e.to_string());
        let mut bytes = Vec::new();
        {
            let mut encoder = png::Encoder::new(&mut bytes, width, height);
            encoder.set_color(png::ColorType::Rgba);
            encoder.set_depth(png::BitDepth::Eight);
            // Most of a frame is the unchanged background: the slower deflate pays here.
            encoder.set_compression(png::Compression::High);
            encoder.set_animated(self.frames.len().max(1) as u32, 0).map_err(png_error)?;
            let mut writer = encoder.write_header().map_err(png_error)?;
            let delay_ms = |i: usize| {
                let seconds = if Some(i) == self.impact_frame { IMPACT_HOLD_S } else { self.dt_s };
                (seconds * 1000.0).round().clamp(1.0, 65_535.0) as u16
            };
            // Frame 0 whole; after it only the rectangle that changed, over the frame before
            // (dispose none, blend source): the background is stored once.
            let mut previous: Option<Vec<u8>> = None;
            for i in 0..self.frames.len().max(1) {
                let pixels = self.still(i).to_rgba()?;
                writer.set_frame_delay(delay_ms(i), 1000).map_err(png_error)?;
                let (x, y, w, h) = match &previous {
                    None => (0, 0, width, height),
                    Some(before) => changed_rectangle(before, &pixels, width, height),
                };
                writer.set_frame_position(0, 0).map_err(png_error)?;
                writer.set_frame_dimension(w, h).map_err(png_error)?;
                writer.set_frame_position(x, y).map_err(png_error)?;
                let row = |r: u32| &pixels[((r * width + x) * 4) as usize..((r * width + x + w) * 4) as usize];
                let region: Vec<u8> = (y..y + h).flat_map(|r| row(r).iter().copied()).collect();
                writer.write_image_data(&region).map_err(png_error)?;
                previous = Some(pixels);
            }
            writer.finish().map_err(png_error)?;
        }
        Ok(bytes)
    }

    /// A self-contained HTML page that plays the frames (inline SVG over the background), with
    /// play / pause, a scrubber and a button to the frame of first contact.
    pub fn to_html(&self, title: &str) -> String {
        let data = serde_json::json!({
            "title": title,
            "background": self.background.to_svg(),
            "frames": self.frames.iter().map(Picture::to_svg).collect::<Vec<_>>(),
            "impact_frame": self.impact_frame,
            "dt_s": self.dt_s,
            "size": self.background.view.width,
        });
        let json = serde_json::to_string(&data).expect("animation data serialises").replace("</", "<\\/");
        PLAYER_HTML.replace("/*TITLE*/", &title.replace('&', "&amp;").replace('<', "&lt;")).replace("/*DATA*/", &json)
    }
}
