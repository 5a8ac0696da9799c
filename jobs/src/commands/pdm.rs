//! `collisiongen pdm`: the PDM simulator and scorer on their own — check against NAVSIM's
//! reference cases, and benchmark.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use pdm::scene::Normalisation;

use crate::summary::TextTable;

/// The PDM simulator and scorer (NAVSIM v1.1 by default) on their own.
#[derive(Args)]
pub struct PdmArgs {
    #[command(subcommand)]
    pub command: PdmCommand,
}

#[derive(Subcommand)]
pub enum PdmCommand {
    Check(CheckArgs),
    Bench(super::pdm_bench::BenchArgs),
}

/// Compute a reference case from its inputs alone and compare with NAVSIM's outputs.
///
/// Reads CASE.json in the layout of NAVSIM's reference cases (inputs: ego state, map polygons,
/// route lanes, centerline, 2 Hz agents, proposals; optional expected outputs). Runs PDM-Closed,
/// interpolates and simulates every proposal, scores them in one batch and/or pairwise with
/// PDM-Closed, with the scorer of the case's navsim_version (v1.0, v1.1, or v2.x for NAVSIM
/// v2's EPDMS) and scorer_config. A v2 case also gives the ego past (history comfort), the red
/// lights of its route connectors per step (traffic-light compliance) and the previous frame's
/// ego (two-frame extended comfort); its outputs add those sub-scores, EPDMS with and without
/// EC, and the previous frame's simulated states.
///
/// Writes JSON with the case's keys (pdm_closed, intermediate with the simulated states,
/// outputs.batch, outputs.pairwise_with_pdm_closed) to stdout, or to --out. When the case holds
/// expected outputs, prints the largest difference per key to stderr and exits with status 1
/// if any exceeds its tolerance (discrete sub-scores exact; states, EP and score 1e-9).
///
/// Example: collisiongen pdm check tests/pdm_cases/static_obstacle.v1.1.json --mode batch --out /tmp/ours.json
///          collisiongen pdm check tests/pdm_cases/v2/red_light_ahead.v2.json --mode batch
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct CheckArgs {
    pub case: PathBuf,
    /// Which normalisation of EP to run (default: both).
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// Write the JSON here instead of stdout.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print only the comparison, not the JSON.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Mode {
    /// One call over [PDM-Closed, proposals…], as vocabulary scoring does.
    Batch,
    /// Each proposal with PDM-Closed alone, as NAVSIM evaluation does.
    Pairwise,
}

pub fn run(args: PdmArgs) -> Result<()> {
    match args.command {
        PdmCommand::Check(a) => check(a),
        PdmCommand::Bench(a) => super::pdm_bench::run(a),
    }
}

fn check(args: CheckArgs) -> Result<()> {
    let case = pdm::case::read(&args.case).with_context(|| format!("reading case {}", args.case.display()))?;
    let modes = match args.mode {
        Some(Mode::Batch) => vec![Normalisation::Batch],
        Some(Mode::Pairwise) => vec![Normalisation::Pairwise],
        None => vec![Normalisation::Batch, Normalisation::Pairwise],
    };
    let report = pdm::check::check(&case, &modes);
    let text = serde_json::to_string(&report.output)?;
    match (&args.out, args.quiet) {
        (Some(path), _) => std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?,
        (None, false) => println!("{text}"),
        (None, true) => {}
    }
    if report.differences.is_empty() {
        eprintln!("{}: no expected outputs in the case; nothing to compare", args.case.display());
        return Ok(());
    }
    let mut table = TextTable::new(&["key", "max |difference|", "tolerance", "ok"]);
    for d in &report.differences {
        table.row(vec![
            d.key.clone(),
            d.max_abs.map_or("shape differs".to_string(), |v| format!("{v:.3e}")),
            format!("{:.0e}", d.tolerance),
            if d.ok() { "yes" } else { "NO" }.to_string(),
        ]);
    }
    eprint!("{}", table.render());
    let failed = report.differences.iter().filter(|d| !d.ok()).count();
    eprintln!(
        "{} ({} {}): {} keys compared, {} beyond tolerance",
        args.case.display(),
        case.name,
        case.navsim_version,
        report.differences.len(),
        failed
    );
    if failed > 0 {
        std::process::exit(1);
    }
    Ok(())
}
