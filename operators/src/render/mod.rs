//! Pictures of regions and scenes, as PNG and SVG from one display list.
//!
//! A [`Picture`] holds primitives in world coordinates (metres) and a view that maps them to
//! pixels; [`Picture::to_png`] rasterises it with tiny-skia, [`Picture::to_svg`] writes the same
//! items as SVG. [`draw`] builds pictures of the tables: drivable area, lane centerlines with
//! direction arrows, boxes over time with fading history (ego red, others blue, as in the
//! paper's figures) and a scale bar.

pub mod animation;
pub mod draw;
pub mod font;

use std::fmt::Write as _;

use schemas::Point2;

/// An sRGB colour with alpha, each 0–255.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgba(pub u8, pub u8, pub u8, pub u8);

impl Rgba {
    pub const fn rgb(r: u8, g: u8, b: u8) -> Self {
        Self(r, g, b, 255)
    }
    pub fn with_alpha(self, a: u8) -> Self {
        Self(self.0, self.1, self.2, a)
    }
    fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }
    fn opacity(self) -> f64 {
        self.3 as f64 / 255.0
    }
}

/// One drawing primitive. Points are in world metres; widths and text sizes in pixels.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    Polygon {
        points: Vec<Point2>,
        fill: Option<Rgba>,
        stroke: Option<(Rgba, f32)>,
    },
    Polyline {
        points: Vec<Point2>,
        color: Rgba,
        width: f32,
    },
    /// Text anchored at its lower-left corner, in pixel coordinates.
    Text {
        x: f32,
        y: f32,
        text: String,
        size: f32,
        color: Rgba,
    },
}

/// Maps world coordinates (x right, y up) to pixels (x right, y down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    pub center: Point2,
    pub pixels_per_metre: f64,
    pub width: u32,
    pub height: u32,
}

impl View {
    pub fn to_pixel(&self, p: Point2) -> (f32, f32) {
        let x = (p[0] - self.center[0]) * self.pixels_per_metre + self.width as f64 / 2.0;
        let y = self.height as f64 / 2.0 - (p[1] - self.center[1]) * self.pixels_per_metre;
        (x as f32, y as f32)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Picture {
    pub view: View,
    pub background: Rgba,
    pub items: Vec<Item>,
    /// Pictures drawn to the right of this one, each in its own panel (clipped to it).
    pub beside: Vec<Picture>,
}

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("picture size {0}×{1} is not drawable")]
    Size(u32, u32),
    #[error("PNG encoding failed: {0}")]
    Png(String),
}

impl Picture {
    pub fn new(view: View) -> Self {
        Self { view, background: Rgba::rgb(255, 255, 255), items: Vec::new(), beside: Vec::new() }
    }

    pub fn push(&mut self, item: Item) {
        self.items.push(item);
    }

    /// This picture and `right` side by side, each in its own panel.
    pub fn beside(mut self, right: Picture) -> Picture {
        self.beside.push(right);
        self
    }

    /// Width and height of the whole picture, panels included, pixels.
    pub fn size(&self) -> (u32, u32) {
        let width = self.view.width + self.beside.iter().map(|p| p.view.width).sum::<u32>();
        let height = self.beside.iter().map(|p| p.view.height).fold(self.view.height, u32::max);
        (width, height)
    }

    pub fn to_png(&self) -> Result<Vec<u8>, RenderError> {
        let mut pixmap = self.panel_pixmap()?;
        if !self.beside.is_empty() {
            let (w, h) = self.size();
            let mut whole = tiny_skia::Pixmap::new(w, h).ok_or(RenderError::Size(w, h))?;
            whole.fill(tiny_skia::Color::WHITE);
            let paint = tiny_skia::PixmapPaint::default();
            whole.draw_pixmap(0, 0, pixmap.as_ref(), &paint, tiny_skia::Transform::identity(), None);
            let mut x = self.view.width as i32;
            for panel in &self.beside {
                let drawn = panel.panel_pixmap()?;
                whole.draw_pixmap(x, 0, drawn.as_ref(), &paint, tiny_skia::Transform::identity(), None);
                x += panel.view.width as i32;
            }
            pixmap = whole;
        }
        pixmap.encode_png().map_err(|e| RenderError::Png(e.to_string()))
    }

    /// This picture's own panel as straight (not premultiplied) RGBA bytes, row by row.
    pub fn to_rgba(&self) -> Result<Vec<u8>, RenderError> {
        let pixmap = self.panel_pixmap()?;
        Ok(pixmap
            .pixels()
            .iter()
            .flat_map(|p| {
                let c = p.demultiply();
                [c.red(), c.green(), c.blue(), c.alpha()]
            })
            .collect())
    }

    /// This panel alone, rasterised.
    fn panel_pixmap(&self) -> Result<tiny_skia::Pixmap, RenderError> {
        use tiny_skia::{FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};
        let mut pixmap = Pixmap::new(self.view.width, self.view.height)
            .ok_or(RenderError::Size(self.view.width, self.view.height))?;
        let Rgba(r, g, b, a) = self.background;
        pixmap.fill(tiny_skia::Color::from_rgba8(r, g, b, a));
        let paint = |c: Rgba| {
            let mut p = Paint::default();
            p.set_color_rgba8(c.0, c.1, c.2, c.3);
            p.anti_alias = true;
            p
        };
        let path = |points: &[Point2], close: bool| {
            let mut pb = PathBuilder::new();
            for (i, p) in points.iter().enumerate() {
                let (x, y) = self.view.to_pixel(*p);
                if i == 0 { pb.move_to(x, y) } else { pb.line_to(x, y) }
            }
            if close {
                pb.close();
            }
            pb.finish()
        };
        for item in &self.items {
            match item {
                Item::Polygon { points, fill, stroke } => {
                    let Some(p) = path(points, true) else {
                        continue;
                    };
                    if let Some(f) = fill {
                        pixmap.fill_path(&p, &paint(*f), FillRule::EvenOdd, Transform::identity(), None);
                    }
                    if let Some((c, w)) = stroke {
                        pixmap.stroke_path(
                            &p,
                            &paint(*c),
                            &Stroke { width: *w, ..Stroke::default() },
                            Transform::identity(),
                            None,
                        );
                    }
                }
                Item::Polyline { points, color, width } => {
                    let Some(p) = path(points, false) else {
                        continue;
                    };
                    let stroke = Stroke { width: *width, line_cap: tiny_skia::LineCap::Round, ..Stroke::default() };
                    pixmap.stroke_path(&p, &paint(*color), &stroke, Transform::identity(), None);
                }
                Item::Text { x, y, text, size, color } => font::draw_text(&mut pixmap, *x, *y, text, *size, *color),
            }
        }
        Ok(pixmap)
    }

    pub fn to_svg(&self) -> String {
        let (w, h) = self.size();
        let mut svg = String::new();
        let _ =
            writeln!(svg, r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}">"#);
        self.panel_svg(&mut svg, 0);
        let mut x = self.view.width;
        for panel in &self.beside {
            panel.panel_svg(&mut svg, x);
            x += panel.view.width;
        }
        svg.push_str("</svg>\n");
        svg
    }

    /// This panel as a nested `<svg>` at `x` pixels (nested SVG viewports clip their content).
    fn panel_svg(&self, svg: &mut String, x: u32) {
        let (w, h) = (self.view.width, self.view.height);
        let _ = writeln!(svg, r#"<svg x="{x}" y="0" width="{w}" height="{h}" viewBox="0 0 {w} {h}">"#);
        if self.background.3 > 0 {
            let _ = writeln!(svg, r#"<rect width="{w}" height="{h}" fill="{}"/>"#, self.background.hex());
        }
        let points = |pts: &[Point2]| {
            pts.iter()
                .map(|p| {
                    let (x, y) = self.view.to_pixel(*p);
                    format!("{x:.2},{y:.2}")
                })
                .collect::<Vec<_>>()
                .join(" ")
        };
        for item in &self.items {
            match item {
                Item::Polygon { points: pts, fill, stroke } => {
                    let fill_attr = match fill {
                        Some(c) => {
                            format!(r#"fill="{}" fill-opacity="{:.3}""#, c.hex(), c.opacity())
                        }
                        None => r#"fill="none""#.to_string(),
                    };
                    let stroke_attr = match stroke {
                        Some((c, width)) => format!(
                            r#" stroke="{}" stroke-opacity="{:.3}" stroke-width="{width}""#,
                            c.hex(),
                            c.opacity()
                        ),
                        None => String::new(),
                    };
                    let _ = writeln!(
                        svg,
                        r#"<polygon points="{}" {fill_attr}{stroke_attr} fill-rule="evenodd"/>"#,
                        points(pts)
                    );
                }
                Item::Polyline { points: pts, color, width } => {
                    let _ = writeln!(
                        svg,
                        r#"<polyline points="{}" fill="none" stroke="{}" stroke-opacity="{:.3}" stroke-width="{width}" stroke-linecap="round"/>"#,
                        points(pts),
                        color.hex(),
                        color.opacity()
                    );
                }
                Item::Text { x, y, text, size, color } => {
                    let escaped = text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;");
                    let _ = writeln!(
                        svg,
                        r#"<text x="{x:.1}" y="{y:.1}" font-family="{}" font-size="{:.2}" fill="{}">{escaped}</text>"#,
                        font::SVG_FAMILY,
                        font::css_font_size(*size),
                        color.hex()
                    );
                }
            }
        }
        svg.push_str("</svg>\n");
    }
}
