//! The report's charts: one per column of Tables III and IV, every planner's collision-test and
//! regular-test mean as horizontal bars, ± one standard deviation over seeds as whiskers.
//!
//! Drawn with plotters twice from one function, into an RGB buffer (encoded as PNG) and into
//! SVG, in the embedded DejaVu Sans (`operators::render::font`), so a chart looks the same on
//! every machine. Bars are horizontal so that a planner's whole name, as the tables print it,
//! sits on one line beside its bars; a name too long for the label column wraps.

use std::sync::Once;

use anyhow::{Result, anyhow};
use operators::render::font::{DEJAVU_SANS_TTF, SVG_FAMILY, css_font_size, text_width, wrap};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::Summary;
use super::stats::MeanSd;
use super::typeset::TypesetBitmap;

/// A chart in both formats, drawn from the same display list.
pub struct Chart {
    pub png: Vec<u8>,
    pub svg: String,
}

/// What one chart shows.
pub struct ChartSpec<'a> {
    /// The column's header, as the tables print it (`Total (paper)`).
    pub column: &'a str,
    /// What the column measures, one line under the title.
    pub meaning: &'a str,
    pub collision: &'a [Summary],
    pub regular: &'a [Summary],
    /// The column's index in each summary's `means`.
    pub index: usize,
}

const COLLISION: RGBColor = RGBColor(200, 60, 50);
const REGULAR: RGBColor = RGBColor(50, 90, 200);
const INK: RGBColor = RGBColor(30, 30, 30);
const MUTED: RGBColor = RGBColor(90, 90, 90);

const WIDTH: u32 = 1000;
const ROW_PX: u32 = 58;
const CAPTION_PX: u32 = 92;
const X_AXIS_PX: u32 = 56;
const VALUE_MARGIN_PX: u32 = 130;
const LABEL_SIZE: f32 = 14.0;
const MAX_LABEL_PX: f32 = 360.0;

/// The family plotters looks the font up by. Registered under the SVG family list, so the SVG's
/// `font-family` asks a viewer for DejaVu Sans with the same fallbacks as the scene pictures.
const FAMILY: &str = SVG_FAMILY;

fn register_font() {
    static REGISTER: Once = Once::new();
    REGISTER.call_once(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, DEJAVU_SANS_TTF)
            .unwrap_or_else(|_| panic!("the embedded DejaVu Sans parses"));
    });
}

/// How a backend is given a text size. The bitmap backend sets text with
/// `operators::render::font` and takes the size as is; plotters' SVG backend writes the size
/// / 1.24 as `font-size`, an em height, so it is given the size that makes that
/// `font::css_font_size`, and a viewer draws the labels as large as the PNG has them.
#[derive(Clone, Copy)]
enum Em {
    Png,
    Svg,
}

impl Em {
    fn font(self, size: f32) -> FontDesc<'static> {
        let size = match self {
            Em::Png => size,
            Em::Svg => css_font_size(size) * 1.24,
        };
        FontDesc::new(FontFamily::Name(FAMILY), size as f64, FontStyle::Normal)
    }
}

/// One planner's row: its name's lines and its mean (± sd) on each test split.
struct Row {
    label: Vec<String>,
    collision: Option<(MeanSd, usize)>,
    regular: Option<(MeanSd, usize)>,
}

fn rows(spec: &ChartSpec) -> Vec<Row> {
    let mut planners: Vec<&str> = spec.collision.iter().map(|s| s.planner.as_str()).collect();
    for s in spec.regular {
        if !planners.contains(&s.planner.as_str()) {
            planners.push(&s.planner);
        }
    }
    let value = |set: &[Summary], planner: &str| {
        set.iter().find(|s| s.planner == planner).map(|s| (s.means[spec.index], s.seeds))
    };
    planners
        .into_iter()
        .map(|planner| Row {
            label: wrap(planner, LABEL_SIZE, MAX_LABEL_PX),
            collision: value(spec.collision, planner),
            regular: value(spec.regular, planner),
        })
        .collect()
}

/// Draws `spec` as PNG and SVG.
pub fn bar_chart(spec: &ChartSpec) -> Result<Chart> {
    register_font();
    let rows = rows(spec);
    let label_px =
        rows.iter().flat_map(|r| r.label.iter()).map(|line| text_width(line, LABEL_SIZE)).fold(0.0f32, f32::max).ceil()
            as u32
            + 24;
    let height = CAPTION_PX + ROW_PX * rows.len().max(1) as u32 + X_AXIS_PX;

    let mut rgb = vec![0u8; (WIDTH * height * 3) as usize];
    {
        let root = TypesetBitmap(BitMapBackend::with_buffer(&mut rgb, (WIDTH, height))).into_drawing_area();
        draw(&root, spec, &rows, label_px, Em::Png).map_err(|e| anyhow!("drawing the {} chart: {e:?}", spec.column))?;
        root.present().map_err(|e| anyhow!("drawing the {} chart: {e:?}", spec.column))?;
    }
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        draw(&root, spec, &rows, label_px, Em::Svg).map_err(|e| anyhow!("drawing the {} chart: {e:?}", spec.column))?;
        root.present().map_err(|e| anyhow!("drawing the {} chart: {e:?}", spec.column))?;
    }
    Ok(Chart { png: encode_png(&rgb, WIDTH, height)?, svg })
}

fn encode_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>> {
    let mut pixmap = tiny_skia::Pixmap::new(width, height).ok_or_else(|| anyhow!("cannot allocate the chart"))?;
    for (pixel, source) in pixmap.data_mut().chunks_exact_mut(4).zip(rgb.chunks_exact(3)) {
        pixel[..3].copy_from_slice(source);
        pixel[3] = 255;
    }
    pixmap.encode_png().map_err(|e| anyhow!("encoding the chart: {e}"))
}

type Drawn<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// The display list both formats are drawn from: caption and legend, the axes, then the rows.
fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    spec: &ChartSpec,
    rows: &[Row],
    label_px: u32,
    em: Em,
) -> Drawn<DB> {
    root.fill(&WHITE)?;
    draw_caption(root, spec, em)?;

    let n = rows.len().max(1) as f64;
    let mut chart = ChartBuilder::on(root)
        .margin_top(CAPTION_PX)
        .margin_right(VALUE_MARGIN_PX)
        .margin_bottom(10)
        .x_label_area_size(X_AXIS_PX - 10)
        .y_label_area_size(label_px)
        .build_cartesian_2d(0f64..1f64, 0f64..n)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(0)
        .x_labels(11)
        .x_label_formatter(&|v| format!("{v:.1}"))
        .x_label_style(em.font(13.0).color(&INK))
        .x_desc(format!("{}, mean per test scene (a score from 0 to 1, higher is better)", spec.column))
        .axis_desc_style(em.font(14.0).color(&INK))
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(215, 215, 215))
        .axis_style(MUTED)
        .draw()?;

    for (i, row) in rows.iter().enumerate() {
        // Row i from the top occupies y in [n - i - 1, n - i].
        let top = n - i as f64;
        for (value, color, (y0, y1)) in
            [(row.collision, COLLISION, (top - 0.47, top - 0.13)), (row.regular, REGULAR, (top - 0.87, top - 0.53))]
        {
            let Some((value, seeds)) = value else { continue };
            let mean = value.mean.clamp(0.0, 1.0);
            chart.draw_series(std::iter::once(Rectangle::new([(0.0, y0), (mean, y1)], color.filled())))?;
            let centre = (y0 + y1) / 2.0;
            let mut end = mean;
            if seeds > 1 && value.sd > 0.0 {
                let (low, high) = ((mean - value.sd).max(0.0), (mean + value.sd).min(1.0));
                let whisker = MUTED.stroke_width(2);
                let tick = |x: f64| PathElement::new(vec![(x, y0 + 0.05), (x, y1 - 0.05)], whisker);
                chart.draw_series([
                    PathElement::new(vec![(low, centre), (high, centre)], whisker),
                    tick(low),
                    tick(high),
                ])?;
                end = high;
            }
            // The value right of the bar (or its whisker), outside the plot's clip.
            let (px, py) = chart.backend_coord(&(end, centre));
            let style = em.font(12.0).color(&INK).pos(Pos::new(HPos::Left, VPos::Center));
            root.draw(&Text::new(value.show(seeds), (px + 6, py), style))?;
        }
        let (px, py) = chart.backend_coord(&(0.0, top - 0.5));
        let style = em.font(LABEL_SIZE).color(&INK).pos(Pos::new(HPos::Right, VPos::Center));
        let lines = row.label.len() as i32;
        for (k, line) in row.label.iter().enumerate() {
            let dy = (2 * k as i32 - (lines - 1)) * 9;
            root.draw(&Text::new(line.clone(), (px - 10, py + dy), style.clone()))?;
        }
    }
    Ok(())
}

fn draw_caption<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, spec: &ChartSpec, em: Em) -> Drawn<DB> {
    let left = 16;
    root.draw(&Text::new(
        format!("{}: collision test and regular test", spec.column),
        (left, 14),
        em.font(20.0).color(&INK),
    ))?;
    root.draw(&Text::new(spec.meaning.to_string(), (left, 44), em.font(14.0).color(&MUTED)))?;
    root.draw(&Text::new(
        "Whiskers: ± 1 standard deviation over a planner's seeds, where it was trained with several.".to_string(),
        (left, 64),
        em.font(12.0).color(&MUTED),
    ))?;
    // The legend, top right: the splits as the tables name them.
    let entries = [(COLLISION, "collision test (Table III)"), (REGULAR, "regular test (Table IV)")];
    let widest = entries.iter().map(|(_, text)| text_width(text, 14.0)).fold(0.0f32, f32::max);
    let x = WIDTH as i32 - 16 - widest.ceil() as i32 - 26;
    let mut y = 16;
    for (color, text) in entries {
        root.draw(&Rectangle::new([(x, y), (x + 18, y + 14)], color.filled()))?;
        root.draw(&Text::new(text.to_string(), (x + 26, y), em.font(14.0).color(&INK)))?;
        y += 24;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(planner: &str, seeds: usize, mean: f64, sd: f64) -> Summary {
        Summary { planner: planner.to_string(), seeds, scenes: 10, means: vec![MeanSd { mean, sd }; 8] }
    }

    fn chart(collision: &[Summary], regular: &[Summary]) -> Chart {
        let spec = ChartSpec { column: "Total (paper)", meaning: "the paper's total", collision, regular, index: 6 };
        bar_chart(&spec).unwrap()
    }

    #[test]
    fn every_planner_is_named_whole_in_both_formats_and_drawing_is_deterministic() {
        let long = "learned:regular_distillation_matched_with_a_name_far_longer_than_any_label_column_allows";
        let collision = [summary("learned:safefusion", 3, 0.527, 0.016), summary(long, 1, 0.3, 0.0)];
        let regular = [summary("learned:safefusion", 3, 0.617, 0.014), summary("pdm_closed", 1, 0.782, 0.0)];
        let first = chart(&collision, &regular);

        let decoder = png::Decoder::new(std::io::Cursor::new(&first.png));
        let info = decoder.read_info().unwrap().info().clone();
        assert_eq!(info.width, WIDTH);
        assert_eq!(info.height, CAPTION_PX + 3 * ROW_PX + X_AXIS_PX, "one row per planner of either split");

        // The long name wraps inside the label column and loses no character.
        let lines = wrap(long, LABEL_SIZE, MAX_LABEL_PX);
        assert!(lines.len() > 1);
        assert!(lines.iter().all(|l| text_width(l, LABEL_SIZE) <= MAX_LABEL_PX));
        assert_eq!(lines.concat().replace(' ', ""), long);
        for text in ["learned:safefusion", "pdm_closed", "collision test (Table III)", "regular test (Table IV)"] {
            assert!(first.svg.contains(text), "the SVG lacks {text}");
        }
        for line in &lines {
            assert!(first.svg.contains(line.as_str()), "the SVG lacks the label line {line}");
        }
        assert!(first.svg.contains("0.527 ± 0.016") && first.svg.contains("0.782"), "values with ± sd over seeds");
        assert!(first.svg.contains("mean per test scene"), "the x axis has its title");

        let second = chart(&collision, &regular);
        assert!(first.png == second.png && first.svg == second.svg, "the same summaries draw the same bytes");
        let other = chart(&collision[..1], &regular);
        assert!(other.png != first.png);
    }
}
