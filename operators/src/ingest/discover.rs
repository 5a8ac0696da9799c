//! Finding the inputs of a data folder and running the right adapter on each.
//!
//! | file | adapter |
//! |---|---|
//! | `log_map_archive_*.json` | [`av2_map`] |
//! | a folder with `annotations*.feather` and `city_SE3_egovehicle.feather` | [`av2_log::parse_feather`] |
//! | `tracks_city_10hz.csv` | [`av2_log::parse_csv`] |
//! | `scenario_*.parquet` | [`av2_forecasting`] |
//! | `*.xml` | [`commonroad`] |
//! | `*.osm` | [`lanelet2`] |
//!
//! A log is tied to the map in its `map/` subfolder (sensor logs) or next to it (forecasting).

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use schemas::ErrorRow;

use super::{Ingested, MapData, Problems, av2_forecasting, av2_log, av2_map, commonroad, lanelet2};

/// Which source of an AV2 sensor log becomes its scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LogFormat {
    /// The original feather files (the CSV is used only when they are missing).
    #[default]
    Feather,
    /// The derived city-frame CSV (the feather files only when it is missing).
    Csv,
}

#[derive(Debug, Clone, Default)]
pub struct IngestOptions {
    pub log_format: LogFormat,
}

/// One unit of ingest work.
#[derive(Debug, Clone)]
enum Job {
    Av2Map(PathBuf),
    Av2SensorLog { dir: PathBuf, map: Option<PathBuf> },
    Av2Forecasting { file: PathBuf, map: Option<PathBuf> },
    CommonRoad(PathBuf),
    Lanelet2(PathBuf),
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)?.collect::<Result<_, _>>()?;
    entries.sort_by_key(|e| e.file_name());
    for entry in entries {
        let path = entry.path();
        if entry.file_type()?.is_dir() {
            walk(&path, out)?;
        } else {
            out.push(path);
        }
    }
    Ok(())
}

fn name(path: &Path) -> &str {
    path.file_name().and_then(|n| n.to_str()).unwrap_or("")
}

fn map_in(dir: &Path) -> Option<PathBuf> {
    let mut maps: Vec<PathBuf> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| name(p).starts_with("log_map_archive_") && name(p).ends_with(".json"))
        .collect();
    maps.sort();
    maps.into_iter().next()
}

fn plan(files: &[PathBuf]) -> Vec<Job> {
    let mut jobs = Vec::new();
    let mut log_dirs = Vec::new();
    for file in files {
        let n = name(file);
        let parent = file.parent().unwrap_or(Path::new("."));
        if n.starts_with("log_map_archive_") && n.ends_with(".json") {
            jobs.push(Job::Av2Map(file.clone()));
        } else if (n.starts_with("annotations") && n.ends_with(".feather")) || n == "tracks_city_10hz.csv" {
            if !log_dirs.contains(&parent.to_path_buf()) {
                log_dirs.push(parent.to_path_buf());
            }
        } else if n.starts_with("scenario_") && n.ends_with(".parquet") {
            jobs.push(Job::Av2Forecasting { file: file.clone(), map: map_in(parent) });
        } else if n.ends_with(".xml") {
            jobs.push(Job::CommonRoad(file.clone()));
        } else if n.ends_with(".osm") {
            jobs.push(Job::Lanelet2(file.clone()));
        }
    }
    for dir in log_dirs {
        let map = map_in(&dir.join("map")).or_else(|| map_in(&dir));
        jobs.push(Job::Av2SensorLog { dir, map });
    }
    jobs
}

/// What one job produced.
#[derive(Default)]
struct Piece {
    maps: Vec<MapData>,
    scenes: Vec<schemas::SceneRow>,
    errors: Vec<ErrorRow>,
}

struct Reader<'a> {
    root: &'a Path,
}

impl Reader<'_> {
    fn relative(&self, path: &Path) -> String {
        path.strip_prefix(self.root).unwrap_or(path).to_string_lossy().replace('\\', "/")
    }

    fn read(&self, path: &Path) -> Result<Vec<u8>, ErrorRow> {
        let bytes =
            std::fs::read(path).map_err(|e| Problems::file_error(&self.relative(path), format!("cannot read: {e}")))?;
        if bytes.is_empty() {
            return Err(Problems::file_error(&self.relative(path), "the file is empty"));
        }
        Ok(bytes)
    }

    fn map_id(&self, map: &Option<PathBuf>, log: &str) -> Result<String, ErrorRow> {
        map.as_ref().map(|m| av2_map::map_id_for(name(m))).ok_or_else(|| {
            Problems::file_error(
                log,
                "no log_map_archive_*.json next to this log (or in its map/ folder); its scene has no map",
            )
        })
    }

    fn run(&self, job: &Job, options: &IngestOptions) -> Piece {
        let mut piece = Piece::default();
        let outcome = (|| -> Result<(), ErrorRow> {
            match job {
                Job::Av2Map(path) => {
                    let file = self.relative(path);
                    let (map, errors) = av2_map::parse(&self.read(path)?, &file, &av2_map::map_id_for(name(path)))?;
                    piece.maps.push(map);
                    piece.errors.extend(errors);
                }
                Job::Av2Forecasting { file: path, map } => {
                    let file = self.relative(path);
                    let map_id = self.map_id(map, &file)?;
                    let (scene, errors) = av2_forecasting::parse(&self.read(path)?, &file, &map_id)?;
                    piece.scenes.push(scene);
                    piece.errors.extend(errors);
                }
                Job::Av2SensorLog { dir, map } => {
                    let log = name(dir).to_string();
                    let scene_id = format!("av2_sensor:{log}");
                    let dir_name = self.relative(dir);
                    let map_id = self.map_id(map, &dir_name)?;
                    let csv = dir.join("tracks_city_10hz.csv");
                    let poses = dir.join("city_SE3_egovehicle.feather");
                    let annotations = ["annotations_with_ego.feather", "annotations.feather"]
                        .iter()
                        .map(|n| dir.join(n))
                        .find(|p| p.exists());
                    let use_feather = match (options.log_format, &annotations, poses.exists(), csv.exists()) {
                        (_, Some(_), true, false) => true,
                        (LogFormat::Feather, Some(_), true, _) => true,
                        (_, _, _, true) => false,
                        _ => {
                            return Err(Problems::file_error(
                                &dir_name,
                                "a sensor log needs annotations*.feather with city_SE3_egovehicle.feather, or tracks_city_10hz.csv",
                            ));
                        }
                    };
                    let (scene, errors) = if use_feather {
                        let annotations = annotations.expect("checked above");
                        let poses = av2_log::parse_ego_poses(&self.read(&poses)?, &self.relative(&poses))?;
                        av2_log::parse_feather(
                            &self.read(&annotations)?,
                            &self.relative(&annotations),
                            &poses,
                            &scene_id,
                            &map_id,
                        )?
                    } else {
                        av2_log::parse_csv(&self.read(&csv)?, &self.relative(&csv), &scene_id, &map_id)?
                    };
                    piece.scenes.push(scene);
                    piece.errors.extend(errors);
                }
                Job::CommonRoad(path) => {
                    let file = self.relative(path);
                    let (map, scene, errors) = commonroad::parse(&self.read(path)?, &file)?;
                    piece.maps.push(map);
                    piece.scenes.extend(scene);
                    piece.errors.extend(errors);
                }
                Job::Lanelet2(path) => {
                    let file = self.relative(path);
                    let (map, errors) = lanelet2::parse(&self.read(path)?, &file)?;
                    piece.maps.push(map);
                    piece.errors.extend(errors);
                }
            }
            Ok(())
        })();
        if let Err(error) = outcome {
            piece.errors.push(error);
        }
        piece
    }
}

/// Ingests every recognised file under `root` (in parallel, deterministic output).
///
/// Fails only when `root` cannot be listed; every problem with a file or record is an
/// `errors` row in the result.
pub fn ingest_dir(root: &Path, options: &IngestOptions) -> std::io::Result<Ingested> {
    let mut files = Vec::new();
    walk(root, &mut files)?;
    ingest_files(root, &files, options)
}

/// Ingests the given files, naming them relative to `root`.
pub fn ingest_files(root: &Path, files: &[PathBuf], options: &IngestOptions) -> std::io::Result<Ingested> {
    let reader = Reader { root };
    let jobs = plan(files);
    let pieces: Vec<Piece> = jobs.par_iter().map(|job| reader.run(job, options)).collect();
    let mut out = Ingested::default();
    for piece in pieces {
        for map in piece.maps {
            out.add_map(map);
        }
        out.scenes.extend(piece.scenes);
        out.errors.extend(piece.errors);
    }
    // A map present twice (e.g. the same AV2 map file copied) keeps its first copy.
    let mut seen = std::collections::HashSet::new();
    out.maps.retain(|m| seen.insert(m.map_id.clone()));
    out.sort();
    Ok(out)
}
