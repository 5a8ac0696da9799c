//! The paper's evaluation tables from `evaluations` rows, as Markdown, and a bar chart per
//! sub-metric as PNG.
//!
//! * Collision test (Table III) and regular test (Table IV): every planner's mean sub-metrics.
//! * Hard regular samples (Table V): regular test scenes on which the regular-only planner
//!   (`baseline`) has NC = 0 or TTC = 0.
//! * Mixing ablations on both test sets (Tables VI and VII): the `ablations` planners.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Result;
use operators::render::Rgba;
use operators::render::font::draw_text;
use schemas::EvaluationRow;
use schemas::training::EVALUATION_METRICS;
use tiny_skia::{Paint, Pixmap, Rect, Transform};

const HEADERS: [&str; 7] = ["NC", "DAC", "DDC", "TTC", "EP", "C", "Score"];

/// Mean metrics of one planner over a set of scenes.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub planner: String,
    pub scenes: usize,
    pub means: [f64; 7],
}

pub fn summarise<'a>(planners: &[String], rows: impl Iterator<Item = &'a EvaluationRow> + Clone) -> Vec<Summary> {
    planners
        .iter()
        .filter_map(|planner| {
            let chosen: Vec<&EvaluationRow> = rows.clone().filter(|r| &r.planner == planner).collect();
            (!chosen.is_empty()).then(|| Summary {
                planner: planner.clone(),
                scenes: chosen.len(),
                means: std::array::from_fn(|m| {
                    chosen.iter().map(|r| r.metric(EVALUATION_METRICS[m])).sum::<f64>() / chosen.len() as f64
                }),
            })
        })
        .collect()
}

fn table(out: &mut String, title: &str, note: &str, summaries: &[Summary]) {
    let _ = writeln!(out, "## {title}\n");
    if !note.is_empty() {
        let _ = writeln!(out, "{note}\n");
    }
    if summaries.is_empty() {
        let _ = writeln!(out, "(no scenes)\n");
        return;
    }
    let _ = writeln!(out, "| planner | scenes | {} |", HEADERS.join(" | "));
    let _ = writeln!(out, "|---|---:|{}", "---:|".repeat(HEADERS.len()));
    for s in summaries {
        let cells: Vec<String> = s.means.iter().map(|v| format!("{:.3}", v)).collect();
        let _ = writeln!(out, "| {} | {} | {} |", s.planner, s.scenes, cells.join(" | "));
    }
    out.push('\n');
}

pub struct ReportOptions<'a> {
    /// Planners in table order (the order they first appear when empty).
    pub planners: Vec<String>,
    pub baseline: Option<&'a str>,
    pub ablations: Vec<String>,
    pub title: String,
    pub settings: Vec<String>,
}

pub struct Report {
    pub markdown: String,
    pub collision: Vec<Summary>,
    pub regular: Vec<Summary>,
    pub hard: Vec<Summary>,
}

pub fn report(rows: &[EvaluationRow], options: &ReportOptions) -> Result<Report> {
    let test: Vec<&EvaluationRow> = rows.iter().filter(|r| r.split == "test").collect();
    anyhow::ensure!(!test.is_empty(), "no test-split evaluation rows: run `safefusion eval` first");
    let mut planners = options.planners.clone();
    if planners.is_empty() {
        for r in &test {
            if !planners.contains(&r.planner) {
                planners.push(r.planner.clone());
            }
        }
    }
    let of = |dataset: &'static str| test.iter().copied().filter(move |r| r.dataset == dataset);
    let collision = summarise(&planners, of("collision"));
    let regular = summarise(&planners, of("regular"));

    let mut markdown = format!("# {}\n\n", options.title);
    for line in &options.settings {
        let _ = writeln!(markdown, "- {line}");
    }
    if !options.settings.is_empty() {
        markdown.push('\n');
    }
    table(
        &mut markdown,
        "Collision test (Table III)",
        "Mean over the collision test split; non-reactive, pairwise with PDM-Closed.",
        &collision,
    );
    table(&mut markdown, "Regular test (Table IV)", "Mean over the regular test split.", &regular);

    let mut hard = Vec::new();
    if let Some(baseline) = options.baseline {
        let hard_ids: BTreeSet<&str> = of("regular")
            .filter(|r| {
                r.planner == baseline && (r.no_at_fault_collisions == 0.0 || r.time_to_collision_within_bound == 0.0)
            })
            .map(|r| r.scenario_id.as_str())
            .collect();
        hard = summarise(&planners, of("regular").filter(|r| hard_ids.contains(r.scenario_id.as_str())));
        let note =
            format!("Regular test scenes on which `{baseline}` has NC = 0 or TTC = 0: {} scenes.", hard_ids.len());
        table(&mut markdown, "Hard regular samples (Table V)", &note, &hard);
    }
    if !options.ablations.is_empty() {
        table(
            &mut markdown,
            "Mixing ablations, collision test (Table VI)",
            "",
            &summarise(&options.ablations, of("collision")),
        );
        table(
            &mut markdown,
            "Mixing ablations, regular test (Table VII)",
            "",
            &summarise(&options.ablations, of("regular")),
        );
    }
    Ok(Report { markdown, collision, regular, hard })
}

/// Writes `REPORT.md` and one `bars_<metric>.png` per sub-metric into `dir`.
pub fn write(dir: &Path, report: &Report) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut written = vec![dir.join("REPORT.md")];
    std::fs::write(&written[0], &report.markdown)?;
    for (m, header) in HEADERS.iter().enumerate() {
        let png = bar_chart(header, &report.collision, &report.regular, m)?;
        let path = dir.join(format!("bars_{}.png", header.to_lowercase()));
        std::fs::write(&path, png)?;
        written.push(path);
    }
    Ok(written)
}

/// Grouped bars: for each planner, its collision-test and regular-test mean of metric `m`.
fn bar_chart(metric: &str, collision: &[Summary], regular: &[Summary], m: usize) -> Result<Vec<u8>> {
    let mut planners: Vec<&str> = collision.iter().map(|s| s.planner.as_str()).collect();
    for s in regular {
        if !planners.contains(&s.planner.as_str()) {
            planners.push(&s.planner);
        }
    }
    let value = |set: &[Summary], p: &str| set.iter().find(|s| s.planner == p).map(|s| s.means[m]);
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
        let label: String = planner.trim_start_matches("learned:").chars().take(18).collect();
        draw_text(&mut pixmap, x0, bottom + 22.0, &label, 10.0, ink);
    }
    pixmap.encode_png().map_err(|e| anyhow::anyhow!("encoding the chart: {e}"))
}
