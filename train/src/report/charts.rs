//! The report's bar charts (PNG): for each planner, its collision-test and regular-test mean.

use anyhow::Result;
use operators::render::Rgba;
use operators::render::font::{draw_text, wrap};
use tiny_skia::{Paint, Pixmap, Rect, Transform};

use super::Summary;

/// Grouped bars: for each planner, its collision-test and regular-test mean of metric `m`.
pub fn bar_chart(metric: &str, collision: &[Summary], regular: &[Summary], m: usize) -> Result<Vec<u8>> {
    let mut planners: Vec<&str> = collision.iter().map(|s| s.planner.as_str()).collect();
    for s in regular {
        if !planners.contains(&s.planner.as_str()) {
            planners.push(&s.planner);
        }
    }
    let value = |set: &[Summary], p: &str| set.iter().find(|s| s.planner == p).map(|s| s.means[m].mean);
    let (width, height) = (160 * planners.len().max(1) as u32 + 120, 420u32);
    let mut pixmap = Pixmap::new(width, height).ok_or_else(|| anyhow::anyhow!("cannot allocate the chart"))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    let (left, top, bottom) = (60.0f32, 50.0f32, height as f32 - 90.0);
    let plot_height = bottom - top;
    let ink = Rgba(30, 30, 30, 255);
    draw_text(&mut pixmap, 10.0, 28.0, &format!("{metric}: collision test (red), regular test (blue)"), 14.0, ink);
    let mut paint = Paint::default();
    paint.set_color_rgba8(200, 200, 200, 255);
    for tick in 0..=4 {
        let y = bottom - plot_height * tick as f32 / 4.0;
        if let Some(r) = Rect::from_xywh(left, y, width as f32 - left - 20.0, 1.0) {
            pixmap.fill_rect(r, &paint, Transform::identity(), None);
        }
        draw_text(&mut pixmap, 10.0, y + 5.0, &format!("{:.2}", tick as f64 / 4.0), 10.0, ink);
    }
    for (i, planner) in planners.iter().enumerate() {
        let x0 = left + 20.0 + 160.0 * i as f32;
        for (j, (set, color)) in [(collision, (200u8, 60u8, 50u8)), (regular, (50, 90, 200))].into_iter().enumerate() {
            let Some(v) = value(set, planner) else { continue };
            let h = (plot_height * v.clamp(0.0, 1.0) as f32).max(1.0);
            paint.set_color_rgba8(color.0, color.1, color.2, 255);
            let x = x0 + 55.0 * j as f32;
            if let Some(r) = Rect::from_xywh(x, bottom - h, 50.0, h) {
                pixmap.fill_rect(r, &paint, Transform::identity(), None);
            }
            draw_text(&mut pixmap, x + 2.0, bottom - h - 4.0, &format!("{v:.2}"), 10.0, ink);
        }
        // The whole name, as the tables give it, on as many lines as it needs under its bars.
        for (line, text) in wrap(planner.trim_start_matches("learned:"), 12.0, 150.0).iter().enumerate() {
            draw_text(&mut pixmap, x0, bottom + 20.0 + 15.0 * line as f32, text, 12.0, ink);
        }
    }
    pixmap.encode_png().map_err(|e| anyhow::anyhow!("encoding the chart: {e}"))
}
