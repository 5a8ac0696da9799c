//! `collisiongen inspect OUT`: what an output holds, without reading the score tensors.

use std::collections::BTreeMap;

use anyhow::Result;
use clap::Args;
use schemas::{DatasetRow, ErrorRow, Step1VerdictRow, Step2VerdictRow};

use crate::summary::TextTable;

/// Print what an output holds: the command that wrote it, every table's rows, parts and
/// bytes, the pass counts of step 1 and step 2, the dataset splits, the sectors of the ego
/// the kept collision scenarios' strikers touch, the slots no region could realise (per
/// prompt set, with their most common reasons) and the errors by stage.
///
/// Reads manifest.json and the small tables (verdicts, datasets, errors); never the score
/// tensors, so it answers at once on a paper-scale run.
///
/// Example: collisiongen inspect out/demo-run
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct InspectArgs {
    pub out: String,
}

/// The parts the manifest lists that are not whole on the store (two 4-byte reads each).
fn unwhole_parts(output: &schemas::Output, manifest: &schemas::manifest::Manifest) -> Result<Vec<(String, String)>> {
    let mut unwhole = Vec::new();
    for summary in manifest.tables.values() {
        for part in &summary.parts {
            match output.part_state(part)? {
                schemas::store::PartState::Whole => {}
                schemas::store::PartState::Missing => unwhole.push((part.clone(), "missing".to_string())),
                schemas::store::PartState::Damaged(why) => unwhole.push((part.clone(), why)),
            }
        }
    }
    Ok(unwhole)
}

fn megabytes(bytes: u64) -> String {
    format!("{:.2}", bytes as f64 / 1e6)
}

pub fn run(args: InspectArgs) -> Result<()> {
    let output = schemas::Output::open_text(&args.out)?;
    let manifest = output.read_manifest()?;
    println!("{}", output.location());
    println!("  written by: {}", manifest.command_line.join(" "));
    println!("  code: {}, schema version {}", manifest.code_version, manifest.schema_version);
    println!("  wall time: {:.2} s; {} earlier steps in the history", manifest.wall_time_s, manifest.history.len());
    if let Some(run) = manifest.config.get("run") {
        println!("  run: {run}");
    }
    println!();
    let mut tables = TextTable::new(&["table", "rows", "parts", "MB on store"]);
    for (table, summary) in &manifest.tables {
        let sizes = output.list_part_sizes(table)?;
        tables.row(vec![
            table.clone(),
            summary.rows.to_string(),
            summary.parts.len().to_string(),
            megabytes(sizes.iter().map(|(_, s)| s).sum()),
        ]);
    }
    print!("{}", tables.render());
    let unwhole = unwhole_parts(&output, &manifest)?;
    if !unwhole.is_empty() {
        println!("\n{} of the parts the manifest lists are missing or damaged:", unwhole.len());
        for (part, why) in unwhole.iter().take(20) {
            println!("  {part}: {why}");
        }
        if unwhole.len() > 20 {
            println!("  … and {} more", unwhole.len() - 20);
        }
        anyhow::bail!(
            "{}: {} parts are missing or damaged (listed above). Run the job again with the same spec and \
             output: it writes them again and keeps the whole ones",
            output.location(),
            unwhole.len()
        );
    }

    if manifest.tables.contains_key("step1_verdicts") {
        let verdicts = output.read_table::<Step1VerdictRow>()?;
        let passed = verdicts.iter().filter(|v| v.passed).count();
        let at = verdicts.first().map_or(String::new(), |v| {
            format!(
                " at D_thres = {} m, Θ_thres = {}°, {}",
                v.lane_deviation_threshold_m, v.heading_deviation_threshold_deg, v.involvement
            )
        });
        println!("\nstep 1: {passed} of {} candidates pass{at}", verdicts.len());
    }
    if manifest.tables.contains_key("step2_verdicts") {
        let verdicts = output.read_table::<Step2VerdictRow>()?;
        let mut by_dataset: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
        for v in &verdicts {
            let entry = by_dataset.entry(v.dataset.as_str()).or_default();
            entry.0 += 1;
            entry.1 += usize::from(v.kept);
        }
        for (dataset, (n, kept)) in by_dataset {
            let rule = verdicts.first().map_or("", |v| v.rule.as_str());
            println!("step 2 ({dataset}): {kept} of {n} scored scenarios have a trajectory satisfying {rule}");
        }
    }
    if manifest.tables.contains_key("datasets") {
        let members = output.read_table::<DatasetRow>()?;
        let mut splits: BTreeMap<(&str, &str, &str), usize> = BTreeMap::new();
        for m in &members {
            *splits.entry((m.dataset.as_str(), m.origin.as_str(), m.split.as_str())).or_default() += 1;
        }
        let mut table = TextTable::new(&["dataset", "origin", "split", "scenarios"]);
        for ((dataset, origin, split), n) in splits {
            table.row(vec![dataset.into(), origin.into(), split.into(), n.to_string()]);
        }
        println!();
        print!("{}", table.render());
    }
    if manifest.tables.contains_key("datasets") && manifest.tables.contains_key("step1_measures") {
        print_impact_sectors(&output)?;
    }
    if manifest.tables.contains_key("errors") {
        let errors = output.read_table::<ErrorRow>()?;
        print_unrealised(&errors);
        let mut stages: BTreeMap<&str, usize> = BTreeMap::new();
        for e in &errors {
            *stages.entry(e.stage.as_str()).or_default() += 1;
        }
        let listed: Vec<String> = stages.iter().map(|(s, n)| format!("{s} {n}")).collect();
        println!("\nerrors: {} ({})", errors.len(), if listed.is_empty() { "none".into() } else { listed.join(", ") });
    }
    Ok(())
}

/// Kept collision scenarios by the sector their striker touches, and how many of them touch the
/// intended one (the striker's `impact_side` is not among its `z_mismatches`).
fn print_impact_sectors(output: &schemas::Output) -> Result<()> {
    let kept: std::collections::BTreeSet<String> = output
        .read_table::<DatasetRow>()?
        .into_iter()
        .filter(|d| d.dataset == "collision")
        .map(|d| d.scenario_id)
        .collect();
    let mut sectors: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    for m in output.read_table::<schemas::Step1MeasureRow>()? {
        if m.role != "striker" || !kept.contains(&m.scenario_id) {
            continue;
        }
        let entry = sectors.entry(m.impact_side.unwrap_or_else(|| "none".into())).or_default();
        entry.0 += 1;
        entry.1 += usize::from(!m.z_mismatches.iter().any(|f| f == "impact_side"));
    }
    if sectors.is_empty() {
        return Ok(());
    }
    let total: usize = sectors.values().map(|(n, _)| n).sum();
    let mut table = TextTable::new(&["striker touches", "kept", "share of D_C", "the intended sector"]);
    for (sector, (n, intended)) in sectors {
        table.row(vec![
            sector,
            n.to_string(),
            format!("{:.1} %", 100.0 * n as f64 / total as f64),
            intended.to_string(),
        ]);
    }
    println!();
    print!("{}", table.render());
    Ok(())
}

/// Slots whose striker no region could realise (`generate` errors), per prompt set, and their
/// most common reasons (numbers and ids left out).
fn print_unrealised(errors: &[ErrorRow]) {
    let unrealised: Vec<&ErrorRow> = errors.iter().filter(|e| e.stage == "generate").collect();
    if unrealised.is_empty() {
        return;
    }
    let mut sets: BTreeMap<&str, usize> = BTreeMap::new();
    let mut reasons: BTreeMap<String, usize> = BTreeMap::new();
    for e in &unrealised {
        *sets.entry(e.record_key.split(':').next().unwrap_or("")).or_default() += 1;
        let reason = e.message.split(": cannot realise the striker: ").nth(1).unwrap_or(&e.message);
        let reason = reason.split(" (and ").next().unwrap_or(reason);
        *reasons.entry(without_numbers(reason)).or_default() += 1;
    }
    let listed: Vec<String> = sets.iter().map(|(s, n)| format!("{s} {n}")).collect();
    println!("\nunrealised slots: {} ({})", unrealised.len(), listed.join(", "));
    let mut common: Vec<(String, usize)> = reasons.into_iter().collect();
    common.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    for (reason, n) in common.into_iter().take(5) {
        println!("  {n:>6}  {reason}");
    }
}

/// A reason with every number (and a leading lane id) as `N`, so that reasons group.
fn without_numbers(reason: &str) -> String {
    let mut out = String::with_capacity(reason.len());
    let mut in_number = false;
    for c in reason.chars() {
        let digit = c.is_ascii_digit() || (in_number && c == '.');
        if digit && !in_number {
            out.push('N');
        } else if !digit {
            out.push(c);
        }
        in_number = digit;
    }
    out.replace("lane N: ", "")
}
