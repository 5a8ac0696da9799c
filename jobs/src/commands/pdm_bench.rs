//! `collisiongen pdm bench`: the time per proposal to simulate and to score, beside NAVSIM's.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use pdm::carry::{Next, VocabularyScorer};
use pdm::scene::{Normalisation, Proposal, evaluate, evaluate_vocabulary};
use pdm::scorer::{ScoringContext, aggregate, score_proposal};
use pdm::simulate::{SimulatorConfig, simulate};
use pdm::state::{NUM_STATES, State};
use pdm::trajectory::proposal_states;
use rayon::prelude::*;
use serde_json::Value;

use crate::summary::TextTable;

/// Time the PDM simulator and scorer per proposal, single-threaded, beside NAVSIM v1.1.
///
/// Reads the three bench scenes NAVSIM was timed on (bench_a0, bench_a10, bench_a30 in
/// --scenes, with navsim_v1_1_timings.json) and the planning vocabulary (--vocab). For each
/// scene it first reproduces NAVSIM's k = 1024 metrics (batch [PDM-Closed, 1024 proposals]),
/// then times batches of 1 + k vocabulary proposals: conversion to states, simulation, scoring,
/// each divided by 1 + k, on one thread; the whole batch as step 2 scores it ("streamed":
/// chunks converted, simulated and scored in turn, no states kept), and as step 2 scores it
/// after a scene with the same ego ("ego carried": only NC and TTC computed, `pdm::carry`);
/// and the largest batch with
/// every state kept (`evaluate`, as `pdm check` runs it) on one thread and on every core.
/// Then the same on real scenes: a logged Argoverse 2 scene (--real-scene) and, with
/// --from-run, the run's collision candidates with the most lane polygons in their scoring
/// scene (intersections, where scoring costs most; --run-choice first-by-id: a sample of the
/// pool instead) and, per log source, its regular sample with the most agents (dense logged
/// traffic). Prints tables; writes nothing.
///
/// With --export DIR the real scenes are also written as case documents, which
/// tests/pdm_speed/navsim_timing.py feeds to NAVSIM's own code on the same machine.
///
/// Example: collisiongen pdm bench --k 64,1024,8192
///          collisiongen pdm bench --real-only --from-run out/demo-run --k 8192
///          collisiongen pdm bench --real-only --from-run out/demo-run --run-choice first-by-id --run-scenes 8
///          collisiongen pdm bench --real-only --from-run out/demo-run --k 1024 --export /tmp/scenes
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct BenchArgs {
    /// Folder with bench_a*.inputs.json, proposals_4096.json and navsim_v1_1_timings.json.
    #[arg(long, default_value = "tests/pdm_speed")]
    pub scenes: PathBuf,
    /// Planning vocabulary, .npy [k, 40, 3].
    #[arg(long, default_value = "data/vocab/hydra_8192.npy")]
    pub vocab: PathBuf,
    /// Batch sizes k (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "64,256,1024,4096,8192")]
    pub k: Vec<usize>,
    /// Repetitions per measurement (the median is reported).
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Data folder to take the real scene from (ingested in memory).
    #[arg(long, default_value = "data")]
    pub data: PathBuf,
    /// A real logged scene to time as well: scene id and step.
    #[arg(long, default_value = "av2_sensor:3bffdcff-c3a7-38b6-a0f2-64196d130958")]
    pub real_scene: String,
    #[arg(long, default_value_t = 60)]
    pub real_step: usize,
    /// Time the real scenes only (skip NAVSIM's three synthetic bench scenes).
    #[arg(long)]
    pub real_only: bool,
    /// A `collisiongen run` output whose collision candidates to time as well.
    #[arg(long)]
    pub from_run: Option<PathBuf>,
    /// How many of the run's candidates.
    #[arg(long, default_value_t = 3)]
    pub run_scenes: usize,
    /// Which of the run's candidates: those with the most lane polygons in their scoring scene
    /// (intersections, where the map costs most), or the first by id (ids are hashes: a
    /// sample of the pool as a run scores it).
    #[arg(long, value_enum, default_value_t = RunChoice::MostLanes)]
    pub run_choice: RunChoice,
    /// How many of the run's regular samples per log source (logged scenes, D_R: those with
    /// the most agents in their scoring scene, where NC and TTC cost most).
    #[arg(long, default_value_t = 1)]
    pub run_regular: usize,
    /// Also write every real scene timed as a case document (`<name>.inputs.json`, the layout
    /// of tests/pdm_cases) into this folder, for tests/pdm_speed/navsim_timing.py to time
    /// NAVSIM's own code on the same scenes.
    #[arg(long)]
    pub export: Option<PathBuf>,
    /// Also write the real scenes in NAVSIM v2's case layout (`<name>.v2.inputs.json`: the ego
    /// past, the previous frame, intersection areas, PDM-Closed under EPDMS) into this folder,
    /// for tests/pdm_cases/navsim_v2_cases.py to score with navsim v2's own code.
    #[arg(long)]
    pub export_v2: Option<PathBuf>,
}

/// Which of a run's candidates `pdm bench` times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RunChoice {
    MostLanes,
    FirstById,
}

/// A real scene to time: (name, scene, observation, PDM-Closed row).
type RealScene = (String, pdm::scene::Scene, pdm::observation::Observation, [State; NUM_STATES]);

/// A run's lanes and drivable areas, grouped by map.
type RunMaps = std::collections::BTreeMap<String, (Vec<schemas::LaneRow>, Vec<schemas::DrivableAreaRow>)>;

/// The lanes and drivable areas of a `collisiongen run` output, by map.
fn run_maps(output: &schemas::Output) -> Result<RunMaps> {
    let mut maps = RunMaps::new();
    for lane in output.read_table::<schemas::LaneRow>()? {
        maps.entry(lane.map_id.clone()).or_default().0.push(lane);
    }
    for area in output.read_table::<schemas::DrivableAreaRow>()? {
        maps.entry(area.map_id.clone()).or_default().1.push(area);
    }
    Ok(maps)
}

/// A scoring scene as a bench scene: its logged observation and its PDM-Closed row.
fn bench_scene(name: String, scene: pdm::scene::Scene) -> RealScene {
    let closed = pdm::pdm_closed::plan(&scene, &Default::default());
    let observation = scene.logged_observation();
    (name, scene, observation, closed.states_41)
}

/// The candidates of a run that `choice` picks, as bench scenes.
fn run_scenes(out: &std::path::Path, count: usize, choice: RunChoice) -> Result<Vec<RealScene>> {
    let output = schemas::Output::open_text(&out.display().to_string())?;
    let candidates: Vec<schemas::CandidateRow> = output
        .read_table()
        .with_context(|| format!("reading candidates of {} (a `collisiongen run` output)", out.display()))?;
    let maps = run_maps(&output)?;
    let mut scenes = Vec::new();
    for candidate in &candidates {
        let Some((map_lanes, map_areas)) = maps.get(&candidate.map_id) else { continue };
        let context = operators::pdm_scene::MapContext::new(map_lanes, map_areas);
        let row = operators::pdm_scene::candidate_scene(candidate);
        let Ok(scene) = operators::pdm_scene::scene_at(&row, 0, 0, &context) else { continue };
        let lane_polygons = scene.map_polygons.iter().filter(|p| p.layer.is_lane()).count();
        scenes.push((lane_polygons, candidate.scenario_id.clone(), scene));
    }
    match choice {
        // Most lane polygons first; the id breaks ties so that the choice is reproducible.
        RunChoice::MostLanes => scenes.sort_by(|a, b| b.0.cmp(&a.0).then_with(|| a.1.cmp(&b.1))),
        RunChoice::FirstById => scenes.sort_by(|a, b| a.1.cmp(&b.1)),
    }
    Ok(scenes
        .into_iter()
        .take(count)
        .map(|(lanes, id, scene)| {
            bench_scene(format!("cand {} ({lanes} lanes)", id.chars().take(8).collect::<String>()), scene)
        })
        .collect())
}

/// The regular samples of a run whose scoring scenes hold the most agents, as bench scenes.
fn run_regular_samples(out: &std::path::Path, count: usize) -> Result<Vec<RealScene>> {
    use schemas::{RegularSampleRow, SceneRow};
    if count == 0 {
        return Ok(Vec::new());
    }
    let output = schemas::Output::open_text(&out.display().to_string())?;
    let samples: Vec<RegularSampleRow> = output
        .read_table()
        .with_context(|| format!("reading regular_samples of {} (a `collisiongen run` output)", out.display()))?;
    let logged: std::collections::BTreeMap<String, SceneRow> =
        output.read_table::<SceneRow>()?.into_iter().map(|s| (s.scene_id.clone(), s)).collect();
    let maps = run_maps(&output)?;
    let contexts: std::collections::BTreeMap<&str, operators::pdm_scene::MapContext> = maps
        .iter()
        .map(|(map, (map_lanes, map_areas))| {
            (map.as_str(), operators::pdm_scene::MapContext::new(map_lanes, map_areas))
        })
        .collect();
    let mut scenes = Vec::new();
    for sample in &samples {
        let (Some(scene_row), Some(context)) = (logged.get(&sample.scene_id), contexts.get(sample.map_id.as_str()))
        else {
            continue;
        };
        let Ok(scene) =
            operators::pdm_scene::scene_at(scene_row, sample.ego_track_index as usize, sample.step as usize, context)
        else {
            continue;
        };
        scenes.push((scene.agents.len(), sample.sample_id.clone(), sample.source.clone(), scene));
    }
    // Per log source, most agents first; the id breaks ties so that the choice is reproducible.
    scenes.sort_by(|a, b| a.2.cmp(&b.2).then_with(|| b.0.cmp(&a.0)).then_with(|| a.1.cmp(&b.1)));
    let mut taken: std::collections::BTreeMap<String, usize> = Default::default();
    scenes.retain(|(_, _, source, _)| {
        let n = taken.entry(source.clone()).or_default();
        *n += 1;
        *n <= count
    });
    Ok(scenes
        .into_iter()
        .map(|(agents, id, source, scene)| {
            let id = id.chars().take(8).collect::<String>();
            bench_scene(format!("reg {source} {id} ({agents} agents)"), scene)
        })
        .collect())
}

/// The logged real scene as a bench scene.
fn real_scene(args: &BenchArgs) -> Result<RealScene> {
    let ingested = operators::ingest::ingest_dir(&scene_folder(args), &Default::default())
        .with_context(|| format!("ingesting {}", args.data.display()))?;
    let scene = ingested
        .scenes
        .iter()
        .find(|s| s.scene_id == args.real_scene)
        .with_context(|| format!("no scene {} in {}", args.real_scene, args.data.display()))?;
    let lanes: Vec<_> = ingested.lanes.iter().filter(|l| l.map_id == scene.map_id).cloned().collect();
    let areas: Vec<_> = ingested.drivable_areas.iter().filter(|a| a.map_id == scene.map_id).cloned().collect();
    let context = operators::pdm_scene::MapContext::new(&lanes, &areas);
    let scoring = operators::pdm_scene::scene_at(scene, scene.ego_index as usize, args.real_step, &context)
        .map_err(anyhow::Error::msg)?;
    let short = args.real_scene.split(':').next_back().unwrap_or(&args.real_scene).chars().take(8).collect::<String>();
    Ok(bench_scene(format!("av2 {short}@{}", args.real_step), scoring))
}

/// The folder to ingest for `--real-scene`: an AV2 sensor log's own folder when the data folder
/// holds it (the log and its map: a fraction of a second, where ingesting all of `data` parses
/// every CommonRoad scenario first), the whole data folder otherwise.
fn scene_folder(args: &BenchArgs) -> PathBuf {
    if let Some(log_id) = args.real_scene.strip_prefix("av2_sensor:") {
        let log_folder = args.data.join("av2/sensor_logs").join(log_id);
        if log_folder.is_dir() {
            return log_folder;
        }
    }
    args.data.clone()
}

/// Writes the real scenes as case documents, one file per scene named after its table row.
fn export_scenes(folder: &std::path::Path, scenes: &[RealScene], v2: bool) -> Result<()> {
    std::fs::create_dir_all(folder).with_context(|| format!("creating {}", folder.display()))?;
    for (name, scene, _, reference) in scenes {
        let slug: String = name
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect::<String>()
            .split('_')
            .filter(|part| !part.is_empty())
            .collect::<Vec<_>>()
            .join("_");
        let document = if v2 {
            let mut scene = operators::pdm_scene::with_intersection_areas(scene.clone());
            // nuPlan's time points cannot be negative and the ego past lies before the scene's
            // start: the exported scene starts at 2 s, as navsim's own v2 cases do.
            scene.ego_time_us = 2_000_000;
            let config = pdm::pdm_closed::PdmClosedConfig {
                scorer: pdm::scorer::ScorerConfig::navsim_v2_epdms(),
                ..Default::default()
            };
            pdm::case::scene_document_v2(name, &scene, &pdm::pdm_closed::plan(&scene, &config).states_41)
        } else {
            pdm::case::scene_document(name, scene, reference)
        };
        let path = folder.join(format!("{slug}{}.inputs.json", if v2 { ".v2" } else { "" }));
        std::fs::write(&path, serde_json::to_vec(&document)?).with_context(|| format!("writing {}", path.display()))?;
        eprintln!("collisiongen pdm bench: wrote {}", path.display());
    }
    Ok(())
}

fn read_json(path: &PathBuf) -> Result<Value> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_slice(&bytes).with_context(|| format!("parsing {}", path.display()))
}

fn reference_row(doc: &Value) -> Result<[State; NUM_STATES]> {
    let rows: Vec<Vec<f64>> = serde_json::from_value(doc["pdm_closed"]["interpolated_states_41"].clone())
        .context("bench scene without pdm_closed.interpolated_states_41")?;
    if rows.len() != NUM_STATES || rows.iter().any(|r| r.len() != 11) {
        bail!("pdm_closed.interpolated_states_41 must be [41][11]");
    }
    Ok(std::array::from_fn(|t| std::array::from_fn(|k| rows[t][k])))
}

/// Seconds of to-states, simulation and scoring for one batch, streamed, and streamed on the
/// ego part carried from a scene with the same ego, on the calling thread.
fn time_batch(
    scene: &pdm::scene::Scene,
    observation: &pdm::observation::Observation,
    reference: &[State; NUM_STATES],
    proposals: &[Proposal],
) -> [f64; 5] {
    let simulator = SimulatorConfig::default();
    let t0 = Instant::now();
    let mut interpolated = Vec::with_capacity(proposals.len() + 1);
    interpolated.push(*reference);
    interpolated.extend(proposals.iter().map(|p| proposal_states(&scene.ego, scene.ego_time_us, p)));
    let t1 = Instant::now();
    let simulated: Vec<[State; NUM_STATES]> =
        interpolated.iter().map(|s| simulate(&scene.ego, s, &scene.vehicle, &simulator)).collect();
    let t2 = Instant::now();
    let map = scene.drivable_map_for(reference, proposals);
    let centerline = scene.centerline();
    let reach = pdm::reach::ObjectReach::new(observation);
    let ctx = ScoringContext {
        observation,
        map: &map,
        centerline: &centerline,
        vehicle: scene.vehicle,
        config: Default::default(),
        extended: &pdm::extended::ExtendedContext::NONE,
        start_progress: Some(pdm::scorer::start_progress(&centerline, &scene.ego, &scene.vehicle)),
        reach: reach.as_ref(),
    };
    let scores = aggregate(simulated.iter().map(|s| score_proposal(&ctx, s)).collect(), &ctx.config);
    let t3 = Instant::now();
    std::hint::black_box(scores);
    // As step 2 scores: chunks converted, simulated and scored in turn, no states kept, the
    // vocabulary prepared once for the whole run (so outside the timing), its fits for the
    // scene's sampling plan included.
    let vocabulary = pdm::vocab::Vocabulary::new(proposals.to_vec());
    vocabulary.reference_fits(&pdm::trajectory::SamplingPlan::at(scene.ego_time_us), &simulator);
    let t4 = Instant::now();
    std::hint::black_box(evaluate_vocabulary(
        scene,
        observation,
        reference,
        &vocabulary,
        ctx.config,
        Normalisation::Batch,
    ));
    let t5 = Instant::now();
    // As step 2 scores a scene after one with the same ego (`pdm::carry`): the scene itself
    // scored first, untimed, keeping its ego part.
    let mut carrier = VocabularyScorer::new(&vocabulary, ctx.config);
    carrier.score(&map, scene, observation, reference, Normalisation::Batch, Next::SameEgo);
    let t6 = Instant::now();
    std::hint::black_box(carrier.score(&map, scene, observation, reference, Normalisation::Batch, Next::Other));
    let t7 = Instant::now();
    let seconds = |a: Instant, b: Instant| (b - a).as_secs_f64();
    [seconds(t0, t1), seconds(t1, t2), seconds(t2, t3), seconds(t4, t5), seconds(t6, t7)]
}

/// One row of the per-proposal table: the medians of the runs' phases per proposal, beside
/// NAVSIM's sim + score ms per proposal where it was timed.
fn timing_row(name: &str, agents: usize, k: usize, runs: &[[f64; 5]], navsim_ms: Option<f64>) -> Vec<String> {
    let per = |i: usize| median(runs.iter().map(|r| r[i]).collect()) * 1e6 / (k + 1) as f64;
    let (conv, sim, score, streamed, carried) = (per(0), per(1), per(2), per(3), per(4));
    vec![
        name.to_string(),
        agents.to_string(),
        k.to_string(),
        format!("{conv:.2}"),
        format!("{sim:.2}"),
        format!("{score:.2}"),
        format!("{:.2}", sim + score),
        format!("{streamed:.2}"),
        format!("{carried:.2}"),
        navsim_ms.map_or("–".into(), |n| format!("{n:.3}")),
        navsim_ms.map_or("–".into(), |n| format!("{:.0}×", n * 1000.0 / (sim + score))),
    ]
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

pub fn run(args: BenchArgs) -> Result<()> {
    let vocab = pdm::vocab::from_npy(&args.vocab)?;
    let timings = read_json(&args.scenes.join("navsim_v1_1_timings.json"))?;
    let all_4096 = read_json(&args.scenes.join("proposals_4096.json"))?;
    let pool1 = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let mut table = TextTable::new(&[
        "scene",
        "agents",
        "k",
        "to_states µs/prop",
        "simulate µs/prop",
        "score µs/prop",
        "sim+score µs/prop",
        "streamed, all µs/prop",
        "streamed, ego carried µs/prop",
        "NAVSIM sim+score ms/prop",
        "speed-up",
    ]);
    let mut parallel = TextTable::new(&["scene", "k", "1 thread ms", "all threads ms", "threads", "speed-up"]);
    let synthetic: &[&str] = if args.real_only { &[] } else { &["bench_a0", "bench_a10", "bench_a30"] };
    for &name in synthetic {
        let doc = read_json(&args.scenes.join(format!("{name}.inputs.json")))?;
        let case = pdm::case::parse(doc.clone()).with_context(|| format!("{name}: bench scene"))?;
        let reference = reference_row(&doc)?;
        let observation = case.scene.logged_observation();

        // NAVSIM's k = 1024 metrics on its own proposals.
        let proposals_1024: Vec<Proposal> =
            serde_json::from_value::<Vec<Vec<[f64; 3]>>>(all_4096["proposals_local_xyh"].clone())?
                .into_iter()
                .take(1024)
                .map(|p| std::array::from_fn(|t| p[t]))
                .collect();
        let evaluation =
            evaluate(&case.scene, &observation, &reference, &proposals_1024, case.config, Normalisation::Batch);
        let ours = pdm::case::metrics_json(&evaluation.scores);
        let differences = pdm::case::compare_metrics(
            "k1024",
            &doc["reference_outputs_k1024"]["metrics"],
            &ours,
            pdm::check::TOLERANCE,
        );
        let failed: Vec<_> = differences.iter().filter(|d| !d.ok()).collect();
        println!(
            "{name}: NAVSIM's k = 1024 metrics {} ({} keys, largest continuous difference {:.1e})",
            if failed.is_empty() { "reproduced" } else { "NOT reproduced" },
            differences.len(),
            differences.iter().filter(|d| d.tolerance > 0.0).filter_map(|d| d.max_abs).fold(0.0, f64::max)
        );
        for d in &failed {
            println!("  {} differs by {:?}", d.key, d.max_abs);
        }
        let agents = case.scene.agents.len();
        // Warm caches, the allocator and the shared solver factors before timing.
        pool1.install(|| time_batch(&case.scene, &observation, &reference, &vocab[..256.min(vocab.len())]));
        for &k in &args.k {
            let k = k.min(vocab.len());
            let proposals = &vocab[..k];
            let runs: Vec<[f64; 5]> = (0..args.repeat.max(1))
                .map(|_| pool1.install(|| time_batch(&case.scene, &observation, &reference, proposals)))
                .collect();
            let navsim = timings.pointer(&format!("/scenes/{name}/by_k/{k}")).map(|t| {
                let f = |key: &str| {
                    t[key].as_str().and_then(|s| s.parse::<f64>().ok()).or_else(|| t[key].as_f64()).unwrap_or(f64::NAN)
                };
                f("simulate_ms_per_proposal") + f("score_ms_per_proposal")
            });
            table.row(timing_row(name, agents, k, &runs, navsim));
        }
        // One large batch, kept states and all (`evaluate`, what `pdm check` runs), on one
        // thread and then on every core: the same work both times, so the ratio is the threads'.
        let k = args.k.iter().copied().max().unwrap_or(1024).min(vocab.len());
        let proposals = &vocab[..k];
        let time_evaluate = || {
            let t = Instant::now();
            std::hint::black_box(evaluate(
                &case.scene,
                &observation,
                &reference,
                proposals,
                case.config,
                Normalisation::Batch,
            ));
            t.elapsed().as_secs_f64()
        };
        let single = median((0..args.repeat.max(1)).map(|_| pool1.install(time_evaluate)).collect());
        let all = median((0..args.repeat.max(1)).map(|_| time_evaluate()).collect());
        parallel.row(vec![
            name.to_string(),
            k.to_string(),
            format!("{:.1}", single * 1e3),
            format!("{:.1}", all * 1e3),
            rayon::current_num_threads().to_string(),
            format!("{:.2}×", single / all),
        ]);
    }
    // Real scenes: a logged Argoverse 2 scene with its nearby agents and the run's candidates
    // (no NAVSIM timing exists for them).
    let mut real = vec![real_scene(&args)?];
    if let Some(out) = &args.from_run {
        real.extend(run_scenes(out, args.run_scenes, args.run_choice)?);
        real.extend(run_regular_samples(out, args.run_regular)?);
    }
    if let Some(folder) = &args.export {
        export_scenes(folder, &real, false)?;
    }
    if let Some(folder) = &args.export_v2 {
        export_scenes(folder, &real, true)?;
    }
    for (name, scene, observation, reference) in &real {
        for &k in &args.k {
            let k = k.min(vocab.len());
            let runs: Vec<[f64; 5]> = (0..args.repeat.max(1))
                .map(|_| pool1.install(|| time_batch(scene, observation, reference, &vocab[..k])))
                .collect();
            table.row(timing_row(name, scene.agents.len(), k, &runs, None));
        }
    }
    println!(
        "\nsingle-threaded, per proposal (median of {} runs; NAVSIM v1.1 on one core of the same kind of machine):",
        args.repeat
    );
    print!("{}", table.render());
    if !synthetic.is_empty() {
        println!("\nthe largest batch, every state kept (`evaluate`), one thread against all:");
        print!("{}", parallel.render());
    }
    let _ = (0..1).into_par_iter();
    Ok(())
}
