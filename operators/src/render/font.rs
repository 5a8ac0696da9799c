//! Text for PNG pictures in a real typeface: DejaVu Sans, embedded in the binary (its licence
//! is `LICENSE-DejaVu.txt` beside it) so that a picture never depends on the fonts of the
//! machine; glyph outlines rasterised with ab_glyph and blended into tiny-skia's pixmap with
//! their coverage (tiny-skia draws no text). SVG pictures name the same family and let the
//! viewer draw it.

use std::sync::LazyLock;

use ab_glyph::{Font, FontRef, GlyphId, PxScale, ScaleFont, point};
use tiny_skia::{Pixmap, PremultipliedColorU8};

use super::Rgba;

/// The embedded DejaVu Sans (Book), for other renderers that take a font's bytes (the
/// report's plotters charts register it).
pub const DEJAVU_SANS_TTF: &[u8] = include_bytes!("DejaVuSans.ttf");

static FONT: LazyLock<FontRef<'static>> =
    LazyLock::new(|| FontRef::try_from_slice(DEJAVU_SANS_TTF).expect("the embedded DejaVu Sans parses"));

/// The family SVG pictures ask for (with generic fallbacks).
pub const SVG_FAMILY: &str = "DejaVu Sans, Verdana, sans-serif";

/// Pixel scale for a text size. ab_glyph's scale is the font's whole height (ascent − descent),
/// which for DejaVu Sans is 1.164 em; [`css_font_size`] gives the SVG `font-size` that draws
/// text of the same size.
fn scale(size: f32) -> PxScale {
    PxScale::from(size.max(1.0))
}

/// The CSS `font-size` (an em height) at which a viewer draws text as large as this module
/// draws `size`.
pub fn css_font_size(size: f32) -> f32 {
    size * FONT.units_per_em().unwrap_or(2048.0) / FONT.height_unscaled()
}

/// How wide `text` is at `size`, pixels (for placing, centring and wrapping labels).
pub fn text_width(text: &str, size: f32) -> f32 {
    let font = FONT.as_scaled(scale(size));
    let mut width = 0.0;
    let mut previous: Option<GlyphId> = None;
    for c in text.chars() {
        let id = font.glyph_id(c);
        if let Some(p) = previous {
            width += font.kern(p, id);
        }
        width += font.h_advance(id);
        previous = Some(id);
    }
    width
}

/// `text` broken into lines no wider than `max_width` at `size`: after spaces, underscores and
/// colons where it can, inside a word where a word alone is too wide. Nothing is dropped.
pub fn wrap(text: &str, size: f32, max_width: f32) -> Vec<String> {
    // Pieces that end at a break opportunity, the separator kept with the piece before it.
    let mut pieces: Vec<String> = Vec::new();
    let mut piece = String::new();
    for c in text.chars() {
        piece.push(c);
        if matches!(c, ' ' | '_' | ':') {
            pieces.push(std::mem::take(&mut piece));
        }
    }
    if !piece.is_empty() {
        pieces.push(piece);
    }
    let mut lines: Vec<String> = Vec::new();
    let mut line = String::new();
    for piece in pieces {
        if !line.is_empty() && text_width(&format!("{line}{piece}"), size) > max_width {
            lines.push(std::mem::take(&mut line).trim_end().to_string());
        }
        for c in piece.chars() {
            if !line.is_empty() && text_width(&format!("{line}{c}"), size) > max_width {
                lines.push(std::mem::take(&mut line));
            }
            line.push(c);
        }
    }
    if !line.trim().is_empty() {
        lines.push(line.trim_end().to_string());
    }
    lines
}

/// Draws `text` with its baseline starting at pixel (`x`, `y`); `size` is the em height.
pub fn draw_text(pixmap: &mut Pixmap, x: f32, y: f32, text: &str, size: f32, color: Rgba) {
    let (width, height) = (pixmap.width() as i32, pixmap.height() as i32);
    let pixels = pixmap.pixels_mut();
    rasterize(x, y, text, size, |px, py, coverage| {
        if px < 0 || py < 0 || px >= width || py >= height {
            return;
        }
        let pixel = &mut pixels[(py * width + px) as usize];
        *pixel = blend_over(*pixel, color, coverage);
    });
}

/// The glyphs of `text` with its baseline starting at (`x`, `y`), as `plot(px, py, coverage)`
/// for every pixel they touch (coverage in 0..=1; pixels may lie outside any canvas), for
/// renderers other than tiny-skia's pixmap.
pub fn rasterize(x: f32, y: f32, text: &str, size: f32, mut plot: impl FnMut(i32, i32, f32)) {
    let font = FONT.as_scaled(scale(size));
    let mut caret = x;
    let mut previous: Option<GlyphId> = None;
    for c in text.chars() {
        let id = font.glyph_id(c);
        if let Some(p) = previous {
            caret += font.kern(p, id);
        }
        let glyph = id.with_scale_and_position(scale(size), point(caret, y));
        caret += font.h_advance(id);
        previous = Some(id);
        let Some(outline) = FONT.outline_glyph(glyph) else { continue };
        let bounds = outline.px_bounds();
        outline.draw(|gx, gy, coverage| {
            plot(bounds.min.x as i32 + gx as i32, bounds.min.y as i32 + gy as i32, coverage.clamp(0.0, 1.0))
        });
    }
}

/// The font's ascent above and descent below the baseline at `size`, pixels (descent < 0).
pub fn vertical_metrics(size: f32) -> (f32, f32) {
    let font = FONT.as_scaled(scale(size));
    (font.ascent(), font.descent())
}

/// `color` at `coverage` over a premultiplied pixel (source-over).
fn blend_over(below: PremultipliedColorU8, color: Rgba, coverage: f32) -> PremultipliedColorU8 {
    let alpha = color.3 as f32 / 255.0 * coverage;
    let keep = 1.0 - alpha;
    let channel = |src: u8, dst: u8| (src as f32 * alpha + dst as f32 * keep).round().clamp(0.0, 255.0) as u8;
    let a = (alpha * 255.0 + below.alpha() as f32 * keep).round().clamp(0.0, 255.0) as u8;
    let (r, g, b) = (channel(color.0, below.red()), channel(color.1, below.green()), channel(color.2, below.blue()));
    // Premultiplied channels never exceed alpha; rounding could, by one.
    PremultipliedColorU8::from_rgba(r.min(a), g.min(a), b.min(a), a).expect("channels within alpha")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_drawn_in_mixed_case_with_proportional_widths() {
        assert!(text_width("iiii", 14.0) < text_width("WWWW", 14.0));
        assert!(text_width("Regular distillation", 14.0) > text_width("Regular", 14.0));
        let mut pixmap = Pixmap::new(200, 40).unwrap();
        pixmap.fill(tiny_skia::Color::WHITE);
        draw_text(&mut pixmap, 4.0, 28.0, "Ag", 20.0, Rgba::rgb(0, 0, 0));
        let dark = pixmap.pixels().iter().filter(|p| p.red() < 128).count();
        assert!(dark > 40, "{dark} dark pixels");
        // Nothing is drawn outside the pixmap, and a second drawing gives the same pixels.
        let mut again = Pixmap::new(200, 40).unwrap();
        again.fill(tiny_skia::Color::WHITE);
        draw_text(&mut again, 4.0, 28.0, "Ag", 20.0, Rgba::rgb(0, 0, 0));
        assert_eq!(pixmap.data(), again.data());
        draw_text(&mut again, -50.0, 5.0, "clipped at every edge", 30.0, Rgba::rgb(0, 0, 0));
    }

    #[test]
    fn wrapping_keeps_every_character_and_fits_the_width() {
        for text in
            ["regular_distillation_only", "learned:safefusion random 10:1", "a", "averyveryverylongwordwithoutbreaks"]
        {
            let lines = wrap(text, 12.0, 90.0);
            assert_eq!(lines.concat().replace(' ', ""), text.replace(' ', ""), "{text}: {lines:?}");
            assert!(lines.iter().all(|l| text_width(l, 12.0) <= 90.0 || l.chars().count() == 1), "{lines:?}");
        }
        assert_eq!(wrap("regular_distillation", 12.0, 400.0), vec!["regular_distillation"]);
    }
}
