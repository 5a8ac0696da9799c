//! The paper's evaluation tables from `evaluations` rows, as Markdown, and bar charts as PNG.
//!
//! * Collision test (Table III) and regular test (Table IV): every planner's mean sub-metrics,
//!   the paper's total as the headline column and NAVSIM v1.1's beside it ([`totals`]).
//! * Hard regular samples (Table V): regular test scenes on which the regular-only planner
//!   (`baseline`) has NC = 0 or TTC = 0 (with any of its seeds).
//! * Mixing ablations on both test sets (Tables VI and VII): the `ablations` planners.
//!
//! Planners trained with several seeds are named `learned:NAME@seedS`; the tables give the mean
//! ± standard deviation over seeds of each seed's mean, and [`compare`] a paired bootstrap 95 %
//! interval of the difference of two planners' paper totals.

mod charts;
mod epdms;
pub mod stats;
pub mod totals;
mod typeset;

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Result;
use schemas::EvaluationRow;

pub use stats::{Comparison, MeanSd, compare};
pub use totals::{COLUMNS, MEANINGS, PAPER_TOTAL, Scored, score_rows};

/// The name of planner `name` trained with `seed` (`safefusion@seed8`).
pub fn seeded(name: &str, seed: u64) -> String {
    format!("{name}{SEED_MARK}{seed}")
}

/// The planner a row belongs to, without its seed (`learned:safefusion@seed8` →
/// `learned:safefusion`).
pub fn planner_of(name: &str) -> &str {
    name.split_once(SEED_MARK).map_or(name, |(planner, _)| planner)
}

const SEED_MARK: &str = "@seed";

/// One planner's columns over a set of scenes: mean ± standard deviation over its seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub planner: String,
    pub seeds: usize,
    /// Scenes per seed.
    pub scenes: usize,
    pub means: Vec<MeanSd>,
}

/// Summaries of `planners` (seedless names) over the scored rows.
pub fn summarise<'a>(planners: &[String], rows: impl Iterator<Item = &'a Scored<'a>> + Clone) -> Vec<Summary> {
    planners
        .iter()
        .filter_map(|planner| {
            let mut by_seed: BTreeMap<&str, Vec<&Scored>> = BTreeMap::new();
            for s in rows.clone().filter(|s| planner_of(&s.row.planner) == planner) {
                by_seed.entry(s.row.planner.as_str()).or_default().push(s);
            }
            let first = by_seed.values().next()?;
            let scenes = first.len();
            let means = COLUMNS
                .iter()
                .map(|(_, column)| {
                    let per_seed: Vec<f64> = by_seed
                        .values()
                        .map(|rows| rows.iter().map(|s| column(s)).sum::<f64>() / rows.len() as f64)
                        .collect();
                    MeanSd::of(&per_seed)
                })
                .collect();
            Some(Summary { planner: planner.clone(), seeds: by_seed.len(), scenes, means })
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
    let headers: Vec<String> = COLUMNS
        .iter()
        .enumerate()
        .map(|(i, (name, _))| if i == PAPER_TOTAL { format!("**{name}**") } else { name.to_string() })
        .collect();
    let _ = writeln!(out, "| planner | seeds | scenes | {} |", headers.join(" | "));
    let _ = writeln!(out, "|---|---:|---:|{}", "---:|".repeat(COLUMNS.len()));
    for s in summaries {
        let cells: Vec<String> = s
            .means
            .iter()
            .enumerate()
            .map(|(i, v)| if i == PAPER_TOTAL { format!("**{}**", v.show(s.seeds)) } else { v.show(s.seeds) })
            .collect();
        let _ = writeln!(out, "| {} | {} | {} | {} |", s.planner, s.seeds, s.scenes, cells.join(" | "));
    }
    out.push('\n');
}

pub struct ReportOptions<'a> {
    /// Planners in table order, without seeds (the order they first appear when empty).
    pub planners: Vec<String>,
    pub baseline: Option<&'a str>,
    pub ablations: Vec<String>,
    /// Pairs `(candidate, baseline)` whose paper totals are compared with a bootstrap interval.
    pub comparisons: Vec<(String, String)>,
    pub title: String,
    pub settings: Vec<String>,
}

pub struct Report {
    pub markdown: String,
    pub collision: Vec<Summary>,
    pub regular: Vec<Summary>,
    pub hard: Vec<Summary>,
    /// Per test dataset (`collision`, `regular`), the comparisons asked for.
    pub comparisons: Vec<(String, Comparison)>,
}

const FORMULAS: &str = "Totals: **the paper's** NC · DAC · DDC · (5·TTC + 2·C + 5·EP) / 12 (it charges driving \
    into oncoming lanes, DDC) and NAVSIM v1.1's NC · DAC · (5·TTC + 2·C + 5·EP) / 12 beside it, both derived \
    from the same stored sub-scores with EP normalised over the pair [PDM-Closed, planner] under each formula; \
    the EP column is the paper's. Non-reactive, pairwise with PDM-Closed.";

pub fn report(rows: &[EvaluationRow], options: &ReportOptions) -> Result<Report> {
    let test: Vec<EvaluationRow> = rows.iter().filter(|r| r.split == "test").cloned().collect();
    anyhow::ensure!(!test.is_empty(), "no test-split evaluation rows: run `safefusion eval` first");
    let scored = score_rows(&test)?;
    let mut evaluated: Vec<String> = Vec::new();
    for r in &test {
        let planner = planner_of(&r.planner).to_string();
        if !evaluated.contains(&planner) {
            evaluated.push(planner);
        }
    }
    for planner in
        options.planners.iter().chain(&options.ablations).chain(options.baseline.map(str::to_string).as_ref())
    {
        anyhow::ensure!(
            evaluated.contains(planner),
            "no test-split evaluation of planner `{planner}`; evaluated: {}",
            evaluated.join(", ")
        );
    }
    let planners = if options.planners.is_empty() { evaluated } else { options.planners.clone() };
    let of = |dataset: &'static str| scored.iter().filter(move |s| s.row.dataset == dataset);
    let collision = summarise(&planners, of("collision"));
    let regular = summarise(&planners, of("regular"));

    let mut markdown = format!("# {}\n\n", options.title);
    for line in &options.settings {
        let _ = writeln!(markdown, "- {line}");
    }
    if !options.settings.is_empty() {
        markdown.push('\n');
    }
    let _ = writeln!(markdown, "{FORMULAS}\n");
    table(&mut markdown, "Collision test (Table III)", "Mean over the collision test split.", &collision);
    table(&mut markdown, "Regular test (Table IV)", "Mean over the regular test split.", &regular);

    let mut comparisons = Vec::new();
    if !options.comparisons.is_empty() {
        let _ = writeln!(markdown, "## Differences in the paper's total\n");
        let _ = writeln!(
            markdown,
            "Candidate − baseline, per scene averaged over seeds; a paired bootstrap over scenes (10,000 \
             resamples) gives the 95 % interval.\n"
        );
        let _ =
            writeln!(markdown, "| test split | candidate | baseline | scenes | difference | 95 % interval | ratio |");
        let _ = writeln!(markdown, "|---|---|---|---:|---:|---|---:|");
        for dataset in ["collision", "regular"] {
            for (candidate, baseline) in &options.comparisons {
                let Some(c) = compare(of(dataset), candidate, baseline) else { continue };
                let _ = writeln!(
                    markdown,
                    "| {dataset} | {candidate} | {baseline} | {} | {:+.3} | [{:+.3}, {:+.3}] | {:.2}× |",
                    c.scenes, c.difference, c.low, c.high, c.ratio
                );
                comparisons.push((dataset.to_string(), c));
            }
        }
        markdown.push('\n');
    }

    let mut hard = Vec::new();
    if let Some(baseline) = options.baseline {
        let hard_ids: BTreeSet<&str> = of("regular")
            .filter(|s| {
                planner_of(&s.row.planner) == baseline
                    && (s.row.no_at_fault_collisions == 0.0 || s.row.time_to_collision_within_bound == 0.0)
            })
            .map(|s| s.row.scenario_id.as_str())
            .collect();
        hard = summarise(&planners, of("regular").filter(|s| hard_ids.contains(s.row.scenario_id.as_str())));
        let note = format!(
            "Regular test scenes on which `{baseline}` has NC = 0 or TTC = 0 (with any of its seeds): {} scenes.",
            hard_ids.len()
        );
        table(&mut markdown, "Hard regular samples (Table V)", &note, &hard);
    }
    if !options.ablations.is_empty() {
        let title = "Mixing ablations, collision test (Table VI)";
        table(&mut markdown, title, "", &summarise(&options.ablations, of("collision")));
        let title = "Mixing ablations, regular test (Table VII)";
        table(&mut markdown, title, "", &summarise(&options.ablations, of("regular")));
    }
    epdms::section(&mut markdown, &planners, &test);
    charts_section(&mut markdown);
    Ok(Report { markdown, collision, regular, hard, comparisons })
}

/// The file name of a column's chart without its extension: `bars_nc`, `bars_total_paper`
/// (`.png` and `.svg` are written).
pub fn chart_stem(column: &str) -> String {
    let slug: String = column
        .to_lowercase()
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect::<String>()
        .split('_')
        .filter(|p| !p.is_empty())
        .collect::<Vec<_>>()
        .join("_");
    format!("bars_{slug}")
}

/// The report's closing section: the two totals' charts inline, the sub-scores' linked.
fn charts_section(out: &mut String) {
    let _ = writeln!(out, "## Charts\n");
    for m in [PAPER_TOTAL, PAPER_TOTAL + 1] {
        let (header, _) = COLUMNS[m];
        let _ = writeln!(out, "![{header}, collision and regular test]({}.png)\n", chart_stem(header));
    }
    let links: Vec<String> = COLUMNS[..PAPER_TOTAL]
        .iter()
        .map(|(header, _)| {
            let stem = chart_stem(header);
            format!("[{header}]({stem}.png) ([SVG]({stem}.svg))")
        })
        .collect();
    let _ = writeln!(out, "Sub-scores: {}. Every chart is also written as SVG.\n", links.join(", "));
}

/// Writes `REPORT.md` and one bar chart per column (PNG and SVG) into `dir`.
pub fn write(dir: &Path, report: &Report) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut written = vec![dir.join("REPORT.md")];
    std::fs::write(&written[0], &report.markdown)?;
    for (index, ((column, _), meaning)) in COLUMNS.iter().zip(MEANINGS).enumerate() {
        let spec = charts::ChartSpec { column, meaning, collision: &report.collision, regular: &report.regular, index };
        let chart = charts::bar_chart(&spec)?;
        let stem = dir.join(chart_stem(column));
        for (path, bytes) in
            [(stem.with_extension("png"), chart.png), (stem.with_extension("svg"), chart.svg.into_bytes())]
        {
            std::fs::write(&path, bytes)?;
            written.push(path);
        }
    }
    Ok(written)
}
