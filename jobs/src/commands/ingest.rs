//! `collisiongen ingest`: real maps and logs into the canonical tables.

use schemas::store::IfPresent;
use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use operators::ingest::{IngestOptions, LogFormat, discover};
use schemas::{CrosswalkRow, DrivableAreaRow, ErrorRow, LaneRow, MapRow, SceneRow};
use serde_json::json;

use super::warn_errors;
use crate::provenance::{Run, digest_files, files_under};
use crate::summary::TextTable;

/// Read real maps and logs into the canonical tables.
///
/// Reads every recognised file under INPUT: Argoverse 2 maps (log_map_archive_*.json), sensor
/// logs (annotations*.feather + city_SE3_egovehicle.feather, or tracks_city_10hz.csv) and
/// forecasting scenarios (scenario_*.parquet), CommonRoad scenarios (*.xml or gzipped *.xml.gz,
/// formats 2017a, 2018a and 2020a) and Lanelet2 maps (*.osm). A map or scenario that repeats
/// one already read (the same recording in another format version) is read once; the repeat
/// becomes an `errors` row. `collisiongen data` prints what a folder holds without writing.
///
/// Writes the tables maps, lanes, drivable_areas, crosswalks, traffic_lights, scenes and errors as zstd Parquet
/// under OUT (one folder per table) and OUT/manifest.json. A bad record becomes a row of
/// `errors` naming the file, the record and the reason; the rest of the input still lands.
///
/// Example: collisiongen ingest data --out out/demo
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct IngestArgs {
    /// Folder to read (searched recursively).
    pub input: PathBuf,
    /// Output location: a folder, file:///path or s3://bucket/prefix.
    #[arg(long)]
    pub out: String,
    /// Which source becomes the scene of an AV2 sensor log that has both.
    #[arg(long, value_enum, default_value_t = LogFormatArg::Feather)]
    pub log_format: LogFormatArg,
    /// Print no summary tables.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum LogFormatArg {
    /// The original LZ4 feather files with the ego pose transform.
    Feather,
    /// The derived city-frame CSV.
    Csv,
}

pub fn run(args: IngestArgs) -> Result<()> {
    if !args.input.is_dir() {
        bail!("input folder {} does not exist or is not a folder", args.input.display());
    }
    let options = IngestOptions {
        log_format: match args.log_format {
            LogFormatArg::Feather => LogFormat::Feather,
            LogFormatArg::Csv => LogFormat::Csv,
        },
    };
    let mut run = Run::start(json!({
        "input": args.input.display().to_string(),
        "log_format": format!("{:?}", options.log_format),
    }));
    let files = files_under(&args.input)?;
    run.manifest.inputs = digest_files(&args.input, &files)?;
    let output = schemas::Output::open_text(&args.out)?;
    let ingested = discover::ingest_files(&args.input, &files, &options)?;
    run.record("maps", output.commit_part::<MapRow>(None, "ingest", &ingested.maps, IfPresent::Replace)?.summary());
    run.record("lanes", output.commit_part::<LaneRow>(None, "ingest", &ingested.lanes, IfPresent::Replace)?.summary());
    run.record(
        "drivable_areas",
        output.commit_part::<DrivableAreaRow>(None, "ingest", &ingested.drivable_areas, IfPresent::Replace)?.summary(),
    );
    run.record(
        "crosswalks",
        output.commit_part::<CrosswalkRow>(None, "ingest", &ingested.crosswalks, IfPresent::Replace)?.summary(),
    );
    run.record(
        "traffic_lights",
        output
            .commit_part::<schemas::TrafficLightRow>(None, "ingest", &ingested.traffic_lights, IfPresent::Replace)?
            .summary(),
    );
    run.record(
        "scenes",
        output.commit_part::<SceneRow>(None, "ingest", &ingested.scenes, IfPresent::Replace)?.summary(),
    );
    run.record(
        "errors",
        output.commit_part::<ErrorRow>(None, "ingest", &ingested.errors, IfPresent::Replace)?.summary(),
    );
    let wall = run.elapsed_s();
    run.finish(&output)?;

    if !args.quiet {
        print_summary(&ingested);
    }
    warn_errors(&ingested.errors, 10);
    println!(
        "ingested {} files into {}: {} maps, {} lanes, {} scenes, {} tracks, {} errors in {:.2} s",
        files.len(),
        output.location(),
        ingested.maps.len(),
        ingested.lanes.len(),
        ingested.scenes.len(),
        ingested.scenes.iter().map(|s| s.tracks.len()).sum::<usize>(),
        ingested.errors.len(),
        wall
    );
    Ok(())
}

fn print_summary(ingested: &operators::ingest::Ingested) {
    let mut per_map: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    for lane in &ingested.lanes {
        let e = per_map.entry(&lane.map_id).or_default();
        e.0 += 1;
        e.1 += lane.is_intersection as usize;
    }
    let mut maps = TextTable::new(&["map", "lanes", "intersection lanes", "drivable areas", "crosswalks"]);
    for map in &ingested.maps {
        let (lanes, intersection) = per_map.get(map.map_id.as_str()).copied().unwrap_or_default();
        let crosswalks = ingested.crosswalks.iter().filter(|c| c.map_id == map.map_id).count();
        maps.row(vec![
            map.map_id.clone(),
            lanes.to_string(),
            intersection.to_string(),
            map.drivable_area_count.to_string(),
            crosswalks.to_string(),
        ]);
    }
    println!("{}", maps.render());
    let mut scenes = TextTable::new(&["scene", "source", "tracks", "vehicles", "steps", "dt s", "duration s"]);
    for scene in &ingested.scenes {
        let vehicles = scene.tracks.iter().filter(|t| t.object_type == "VEHICLE").count();
        scenes.row(vec![
            scene.scene_id.clone(),
            scene.source.clone(),
            scene.tracks.len().to_string(),
            vehicles.to_string(),
            scene.num_steps.to_string(),
            format!("{:.2}", scene.dt_s),
            format!("{:.1}", scene.step_time_s.last().copied().unwrap_or(0.0)),
        ]);
    }
    println!("{}", scenes.render());
}
