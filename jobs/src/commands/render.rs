//! `collisiongen render`: pictures of regions and scenes.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use operators::render::Picture;
use operators::render::Rgba;
use operators::render::draw::{Frame, MapLayers, Overlay, draw_region, draw_scene};
use schemas::{CrosswalkRow, DrivableAreaRow, LaneRow, RegionRow, SceneRow};

/// Draw a region, a scene or a map's regions to PNG and SVG.
///
/// Reads the tables of OUT (an ingest output, with `regions` for region pictures). Draws the
/// drivable area, lane centerlines with direction arrows (intersection lanes in orange), boxes
/// over time with fading history (ego red, agents blue, static objects grey) and a scale bar.
/// Writes each picture twice: PATH.png and PATH.svg.
///
/// Examples:
///   collisiongen render out/demo --scene av2_sensor:3b3570b4-7b0b-3268-a571-b0889dbf40b6 --step 80
///   collisiongen render out/demo --map commonroad:USA_Lanker-1_11_T-1 --kind intersection
///   collisiongen render out/demo --all --to out/demo/pictures
///   collisiongen render out/demo-run --scenario 0123456789abcdef
///   collisiongen render out/demo-run --scenario 0123456789abcdef --animate --to out/crash
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct RenderArgs {
    /// Output location holding the tables.
    pub out: String,
    /// Draw this region (id from the `regions` table).
    #[arg(long, conflicts_with_all = ["scene", "map", "all"])]
    pub region: Option<String>,
    /// Draw this scene (id from the `scenes` table).
    #[arg(long, conflicts_with_all = ["map", "all"])]
    pub scene: Option<String>,
    /// Draw a scored scenario of a `collisiongen run` output (a candidate's `scenario_id` or a
    /// regular sample's `sample_id`) at its start, with the best and the worst vocabulary
    /// trajectory of its step-2 scores and the ego's nominal (logged or decoded) path; a
    /// collision candidate beside the frame of its striker's first contact, the contact point
    /// marked.
    #[arg(long, conflicts_with_all = ["scene", "region", "map", "all"])]
    pub scenario: Option<String>,
    /// With --scenario: the whole 5 s instead of a still, in one fixed view with the first
    /// contact marked (and held for a second): PATH.png (an animated PNG, one frame per step)
    /// and PATH.html (a self-contained player). The review app draws the same frames.
    #[arg(long, requires = "scenario")]
    pub animate: bool,
    /// Step of the scene to draw (default: its middle).
    #[arg(long, requires = "scene")]
    pub step: Option<usize>,
    /// Draw the first region of this kind on this map.
    #[arg(long, conflicts_with = "all")]
    pub map: Option<String>,
    #[arg(long, value_enum, default_value_t = RegionKind::Intersection)]
    pub kind: RegionKind,
    /// Draw every scene and, per map, its first intersection and open-road region.
    #[arg(long)]
    pub all: bool,
    /// Where to write: a file path without extension, or a folder (one that exists, or a path
    /// ending in /) to write <name>.png and .svg in; with --all always a folder. Default:
    /// render/<name> in the current folder.
    #[arg(long)]
    pub to: Option<PathBuf>,
    /// Picture width and height, pixels.
    #[arg(long, default_value_t = 800)]
    pub size: u32,
    /// Half of the visible square, metres.
    #[arg(long, default_value_t = 50.0)]
    pub extent: f64,
    /// Seconds of fading history behind each box in scene pictures.
    #[arg(long, default_value_t = 3.0)]
    pub history: f64,
    /// With --scene: plan from --step with these planners and draw their 4 s trajectories
    /// (with their NAVSIM PDM score against the log) and the logged ego future.
    #[arg(long, value_enum, value_delimiter = ',', requires = "scene")]
    pub plan: Vec<PlannerArg>,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlannerArg {
    /// NAVSIM's PDM-Closed: 15 IDM proposals on 3 paths, simulated, scored, best chosen.
    PdmClosed,
    /// One IDM policy at the speed limit along the route centerline.
    Idm,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RegionKind {
    Intersection,
    OpenRoad,
}

struct Tables {
    lanes: Vec<LaneRow>,
    areas: Vec<DrivableAreaRow>,
    crosswalks: Vec<CrosswalkRow>,
}

impl Tables {
    fn layers(&self, map_id: &str) -> (Vec<LaneRow>, Vec<DrivableAreaRow>, Vec<CrosswalkRow>) {
        (
            self.lanes.iter().filter(|l| l.map_id == map_id).cloned().collect(),
            self.areas.iter().filter(|a| a.map_id == map_id).cloned().collect(),
            self.crosswalks.iter().filter(|c| c.map_id == map_id).cloned().collect(),
        )
    }
}

fn file_name(id: &str) -> String {
    id.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
}

/// The path (without extension) a picture named `name` is written to under `--to`: `to` itself,
/// or `to/<name>` where `to` is a folder (it exists as one, or is written with a trailing
/// separator: `--to out/pictures/` is a folder still to be made), `render/<name>` without it.
fn picture_path(to: Option<&Path>, name: &str) -> PathBuf {
    match to {
        None => PathBuf::from("render").join(file_name(name)),
        Some(to) if to.is_dir() || to.as_os_str().to_string_lossy().ends_with(std::path::MAIN_SEPARATOR) => {
            to.join(file_name(name))
        }
        Some(to) => to.to_path_buf(),
    }
}

/// Plans from `step` of a scene and returns the trajectories to draw, each labelled with its
/// NAVSIM PDM score (pairwise with PDM-Closed, against the logged future).
fn plan_overlays(scene: &SceneRow, step: usize, planners: &[PlannerArg], tables: &Tables) -> Result<Vec<Overlay>> {
    use operators::pdm_scene::{MapContext, scene_at};
    use pdm::pdm_closed::{PdmClosedConfig, idm_planner, plan};
    use pdm::scene::{Normalisation, evaluate, to_proposal};
    let (lanes, areas, _) = tables.layers(&scene.map_id);
    let context = MapContext::new(&lanes, &areas);
    let scoring = scene_at(scene, scene.ego_index as usize, step, &context).map_err(anyhow::Error::msg)?;
    let config = PdmClosedConfig::default();
    let closed = plan(&scoring, &config);
    let observation = scoring.logged_observation();
    let mut overlays = Vec::new();
    let ego = &scene.tracks[scene.ego_index as usize];
    let logged: Vec<[f64; 2]> =
        (step..ego.valid.len().min(step + 41)).filter(|k| ego.valid[*k]).map(|k| [ego.x[k], ego.y[k]]).collect();
    overlays.push(Overlay { points: logged, color: Rgba::rgb(60, 60, 60), label: Some("logged ego future".into()) });
    for planner in planners {
        let (states, name, color) = match planner {
            PlannerArg::PdmClosed => (closed.states_41, "PDM-Closed", Rgba::rgb(44, 160, 44)),
            PlannerArg::Idm => (idm_planner(&scoring, &config), "IDM", Rgba::rgb(255, 127, 14)),
        };
        let proposal = to_proposal(&scoring.ego, &states);
        let evaluation = evaluate(
            &scoring,
            &observation,
            &closed.states_41,
            &[proposal],
            Default::default(),
            Normalisation::Pairwise,
        );
        let score = evaluation.scores.score[0];
        let p = &evaluation.scores.proposals[0];
        println!(
            "{name}: PDM score {score:.3} (NC {} DAC {} TTC {} C {} EP {:.3})",
            p.no_at_fault_collisions,
            p.drivable_area_compliance,
            p.time_to_collision_within_bound,
            p.comfort,
            evaluation.scores.ego_progress[0]
        );
        // Rear-axle path, drawn in the map frame.
        let points = states.iter().map(|s| [s[0], s[1]]).collect();
        overlays.push(Overlay { points, color, label: Some(format!("{name}: PDM score {score:.3}")) });
    }
    Ok(overlays)
}

/// A scored scenario's scene, its start step, and the best / worst vocabulary trajectories
/// (ego frame → map frame through the scoring scene's ego pose) and the nominal ego path.
fn scenario_overlays(output: &schemas::Output, id: &str) -> Result<(SceneRow, usize, Vec<Overlay>)> {
    use schemas::{CandidateRow, RegularSampleRow, Step2VerdictRow, VocabularyRow};
    let verdicts =
        output.read_table::<Step2VerdictRow>().context("reading step2_verdicts (a `collisiongen run` output)")?;
    let verdict = verdicts.iter().find(|v| v.scenario_id == id).with_context(|| {
        format!("no scored scenario `{id}` in {}; `collisiongen inspect` lists what the run holds", output.location())
    })?;
    let (scene, ego, step) = if verdict.dataset == "collision" {
        let candidate = output.read_table::<CandidateRow>()?.into_iter().find(|c| c.scenario_id == id);
        let candidate = candidate.with_context(|| format!("scenario `{id}` has a verdict but no candidate row"))?;
        (operators::pdm_scene::candidate_scene(&candidate), 0, 0)
    } else {
        let sample = output.read_table::<RegularSampleRow>()?.into_iter().find(|s| s.sample_id == id);
        let sample = sample.with_context(|| format!("sample `{id}` has a verdict but no regular_samples row"))?;
        let scene = output.read_table::<SceneRow>()?.into_iter().find(|s| s.scene_id == sample.scene_id);
        (scene.context("the sample's scene")?, sample.ego_track_index as usize, sample.step as usize)
    };
    let mut scene = scene;
    scene.ego_index = ego as i32;
    let vocabulary = output.read_table::<VocabularyRow>()?;
    println!(
        "{id} ({}): {} of {} trajectories satisfy {}; best #{} PDM score {:.3}, worst #{} {:.3}",
        verdict.dataset,
        verdict.feasible_trajectories,
        vocabulary.len(),
        verdict.rule,
        verdict.best_index,
        verdict.best_score,
        verdict.worst_index,
        verdict.worst_score
    );
    let overlays = trajectory_overlays(&scene, ego, step, verdict, &vocabulary);
    Ok((scene, step, overlays))
}

/// The nominal ego path (logged or decoded) and the best and worst vocabulary trajectories of a
/// scored scenario, from the ego's pose at `step` (ego frame → map frame), in the map frame.
pub fn trajectory_overlays(
    scene: &SceneRow,
    ego: usize,
    step: usize,
    verdict: &schemas::Step2VerdictRow,
    vocabulary: &[schemas::VocabularyRow],
) -> Vec<Overlay> {
    let track = &scene.tracks[ego];
    let r = pdm::state::Vehicle::PACIFICA.rear_axle_to_center();
    let (x0, y0, h0) = (track.x[step], track.y[step], track.heading[step]);
    let (ax, ay) = (x0 - r * h0.cos(), y0 - r * h0.sin());
    let to_map = |entry: u32| -> Vec<[f64; 2]> {
        let poses = vocabulary.iter().find(|v| v.entry == entry).map_or(&[][..], |v| v.poses_xyh.as_slice());
        std::iter::once([ax, ay])
            .chain(
                poses.iter().map(|p| [ax + p[0] * h0.cos() - p[1] * h0.sin(), ay + p[0] * h0.sin() + p[1] * h0.cos()]),
            )
            .collect()
    };
    let nominal: Vec<[f64; 2]> = (step..track.valid.len().min(step + 41))
        .filter(|k| track.valid[*k])
        .map(|k| [track.x[k], track.y[k]])
        .collect();
    vec![
        Overlay { points: nominal, color: Rgba::rgb(60, 60, 60), label: Some("nominal ego path".into()) },
        Overlay {
            points: to_map(verdict.best_index),
            color: Rgba::rgb(44, 160, 44),
            label: Some(format!("best #{}: PDM score {:.3}", verdict.best_index, verdict.best_score)),
        },
        Overlay {
            points: to_map(verdict.worst_index),
            color: Rgba::rgb(214, 39, 40),
            label: Some(format!("worst #{}: PDM score {:.3}", verdict.worst_index, verdict.worst_score)),
        },
    ]
}

/// A candidate's first frame beside its striker's first contact (from its step-1 measures:
/// (first collision step, contact point in the ego's frame) per track), with the overlays.
pub fn collision_picture(
    candidate: &schemas::CandidateRow,
    contacts: &[(Option<usize>, Option<[f64; 2]>)],
    layers: &MapLayers,
    frame: Frame,
    overlays: &[Overlay],
) -> Picture {
    let scene = operators::pdm_scene::candidate_scene(candidate);
    let impact = candidate.striker_index.and_then(|s| contacts.get(s as usize)).and_then(|(step, point)| {
        let (step, local) = ((*step)?, (*point)?);
        let label = format!(
            "first contact at t = {:.1} s (intended: {})",
            step as f64 * candidate.dt_s,
            candidate.intended_side.as_deref().unwrap_or("none")
        );
        operators::render::draw::Impact::in_ego_frame(&candidate.tracks[0], step, local, label)
    });
    operators::render::draw::draw_collision(&scene, layers, frame, impact.as_ref(), overlays)
}

/// Writes PATH.png and PATH.svg.
pub fn save(picture: &Picture, path: &Path) -> Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    }
    let png = path.with_extension("png");
    let svg = path.with_extension("svg");
    std::fs::write(&png, picture.to_png()?).with_context(|| format!("writing {}", png.display()))?;
    std::fs::write(&svg, picture.to_svg()).with_context(|| format!("writing {}", svg.display()))?;
    println!("wrote {} and {}", png.display(), svg.display());
    Ok(())
}

/// Writes PATH.png (APNG) and PATH.html of a scored scenario's animation.
fn save_animation(output: &schemas::Output, id: &str, size_px: u32, path: &Path) -> Result<()> {
    let catalog = crate::review::catalog::Catalog::load(output)?;
    let entry = catalog.entries.iter().find(|e| e.scenario_id == id).with_context(|| {
        format!("no scenario `{id}` in {}; `collisiongen inspect` lists what the run holds", output.location())
    })?;
    let animation =
        catalog.animation(entry, size_px).with_context(|| format!("scenario `{id}` has no scene to draw"))?;
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    }
    let (png, html) = (path.with_extension("png"), path.with_extension("html"));
    std::fs::write(&png, animation.to_apng()?).with_context(|| format!("writing {}", png.display()))?;
    let title =
        format!("{id}: {} ({}), {:.1} s", entry.dataset, entry.origin, animation.frames.len() as f64 * animation.dt_s);
    std::fs::write(&html, animation.to_html(&title)).with_context(|| format!("writing {}", html.display()))?;
    let impact = animation.impact_frame.map_or("no contact".to_string(), |i| format!("first contact at frame {i}"));
    println!("wrote {} ({} frames, {impact}) and {}", png.display(), animation.frames.len(), html.display());
    Ok(())
}

pub fn run(args: RenderArgs) -> Result<()> {
    let output = schemas::Output::open_text(&args.out)?;
    let tables = Tables { lanes: output.read_table()?, areas: output.read_table()?, crosswalks: output.read_table()? };
    let frame = Frame { size_px: args.size, half_extent_m: args.extent };
    let region_picture = |region: &RegionRow| {
        let (lanes, areas, crosswalks) = tables.layers(&region.map_id);
        draw_region(region, &MapLayers { lanes: &lanes, drivable_areas: &areas, crosswalks: &crosswalks }, frame)
    };
    let scene_picture = |scene: &SceneRow, step: Option<usize>| {
        let (lanes, areas, crosswalks) = tables.layers(&scene.map_id);
        let step = step.unwrap_or(scene.num_steps as usize / 2);
        let history = (args.history / scene.dt_s.max(1e-3)).round() as usize;
        draw_scene(
            scene,
            &MapLayers { lanes: &lanes, drivable_areas: &areas, crosswalks: &crosswalks },
            step,
            history,
            frame,
            &[],
        )
    };
    let default_path = |name: &str| picture_path(args.to.as_deref(), name);

    if let (Some(id), true) = (&args.scenario, args.animate) {
        return save_animation(&output, id, args.size, &default_path(id));
    }
    if let Some(id) = &args.scenario {
        let (scene, step, overlays) = scenario_overlays(&output, id)?;
        let (lanes, areas, crosswalks) = tables.layers(&scene.map_id);
        let layers = MapLayers { lanes: &lanes, drivable_areas: &areas, crosswalks: &crosswalks };
        let path = default_path(id);
        let candidate = output.read_table::<schemas::CandidateRow>()?.into_iter().find(|c| &c.scenario_id == id);
        if let Some(candidate) = candidate {
            let mut contacts = vec![(None, None); candidate.tracks.len()];
            for m in output.read_table::<schemas::Step1MeasureRow>()?.into_iter().filter(|m| &m.scenario_id == id) {
                if let Some(slot) = contacts.get_mut(m.agent_index as usize) {
                    *slot = (
                        m.first_collision_step.map(|k| k as usize),
                        m.contact_x_m.zip(m.contact_y_m).map(|(x, y)| [x, y]),
                    );
                }
            }
            return save(&collision_picture(&candidate, &contacts, &layers, frame, &overlays), &path);
        }
        let picture = draw_scene(
            &scene,
            &MapLayers { lanes: &lanes, drivable_areas: &areas, crosswalks: &crosswalks },
            step,
            0,
            frame,
            &overlays,
        );
        return save(&picture, &path);
    }
    if let Some(id) = &args.scene {
        let scenes = output.read_table::<SceneRow>()?;
        let scene = scenes.iter().find(|s| &s.scene_id == id).with_context(|| {
            format!("no scene `{id}` in {}; `collisiongen render --all` draws them all", output.location())
        })?;
        if args.plan.is_empty() {
            return save(&scene_picture(scene, args.step), &default_path(id));
        }
        let step = args.step.unwrap_or(0);
        let overlays = plan_overlays(scene, step, &args.plan, &tables)?;
        let (lanes, areas, crosswalks) = tables.layers(&scene.map_id);
        let history = (args.history / scene.dt_s.max(1e-3)).round() as usize;
        let picture = draw_scene(
            scene,
            &MapLayers { lanes: &lanes, drivable_areas: &areas, crosswalks: &crosswalks },
            step,
            history,
            frame,
            &overlays,
        );
        return save(&picture, &default_path(&format!("{id}_plan")));
    }
    let regions = output.read_table::<RegionRow>().context("reading regions (run `collisiongen regions` first)")?;
    if let Some(id) = &args.region {
        let region = regions
            .iter()
            .find(|r| &r.region_id == id)
            .with_context(|| format!("no region `{id}` in {}", output.location()))?;
        return save(&region_picture(region), &default_path(id));
    }
    let pick = |map_id: &str, kind: RegionKind| {
        let mut of_map: Vec<&RegionRow> = regions
            .iter()
            .filter(|r| r.map_id == map_id && r.has_intersection == (kind == RegionKind::Intersection))
            .collect();
        // The most crowded region of its kind shows the most of the map.
        of_map.sort_by(|a, b| b.lane_vectors.len().cmp(&a.lane_vectors.len()).then(a.region_id.cmp(&b.region_id)));
        of_map.first().copied()
    };
    if let Some(map_id) = &args.map {
        let region = pick(map_id, args.kind).with_context(|| format!("map `{map_id}` has no region of that kind"))?;
        return save(&region_picture(region), &default_path(&format!("{map_id}_{}", region.region_id)));
    }
    if args.all {
        let dir = args.to.clone().unwrap_or_else(|| PathBuf::from("render"));
        let mut maps: Vec<&str> = regions.iter().map(|r| r.map_id.as_str()).collect();
        maps.sort();
        maps.dedup();
        for map_id in maps {
            for kind in [RegionKind::Intersection, RegionKind::OpenRoad] {
                if let Some(region) = pick(map_id, kind) {
                    let suffix = if kind == RegionKind::Intersection { "intersection" } else { "open_road" };
                    save(&region_picture(region), &dir.join(format!("region_{}_{suffix}", file_name(map_id))))?;
                }
            }
        }
        for scene in output.read_table::<SceneRow>()? {
            save(&scene_picture(&scene, None), &dir.join(format!("scene_{}", file_name(&scene.scene_id))))?;
        }
        return Ok(());
    }
    bail!("say what to draw: --scene ID, --region ID, --map ID or --all (see --help)")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn to_names_a_file_or_a_folder() {
        let dir = tempfile::tempdir().unwrap();
        let folder = dir.path().join("pictures");
        std::fs::create_dir(&folder).unwrap();
        assert_eq!(picture_path(None, "av2:scene 1"), Path::new("render/av2_scene_1"));
        assert_eq!(picture_path(Some(&folder), "0123abcd"), folder.join("0123abcd"));
        let to_make = format!("{}/", dir.path().join("new").display());
        assert_eq!(picture_path(Some(Path::new(&to_make)), "0123abcd"), dir.path().join("new").join("0123abcd"));
        let file = dir.path().join("crash");
        assert_eq!(picture_path(Some(&file), "0123abcd"), file);
    }
}
