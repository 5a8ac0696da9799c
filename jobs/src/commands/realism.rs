//! `collisiongen realism`: LCTGen's reconstruction test of the decoder on real logs.

use std::collections::BTreeMap;

use anyhow::{Context, Result};
use clap::Args;
use operators::decode::{LaneDecoder, SceneDecoder, real_vehicle_sizes};
use operators::interpret::Interpretation;
use operators::lane_index::LaneIndex;
use operators::realism::{
    WindowRealism, encode_window, lane_drifts, mmd, naive_baseline, real_windows, window_realism, window_region,
};
use operators::regions::{MapVectors, RegionParams, is_vehicle_lane};
use operators::retrieval::region_map_vector;
use operators::z::Bins;
use schemas::{LaneRow, SceneRow};

use crate::summary::TextTable;
use operators::scr::{AgentBoxes, scenario_collision_rate};
use schemas::lanes_by_map;

/// Measure how real decoded scenes look: encode real log windows into z, decode them again
/// on the region around the real ego, and compare with the real agents.
///
/// Reads `scenes` and `lanes` of OUT. Cuts every 10 Hz scene into 5 s windows, each seen from
/// up to --viewpoints vehicles observed throughout it (the scene's ego first; most logs here
/// were filmed from above, so any fully observed vehicle is a fair centre), keeps the vehicles
/// within 50 m, and encodes each window into z (LCTGen's action labels, 5 m text
/// bins). It decodes z with the lane decoder, with the lane decoder without its motion modes,
/// and with a naive baseline (uniform lane placement, constant velocity). The lane decoder's
/// mixtures and modes are held out: scenes are dealt into --folds folds and a scene's windows
/// are decoded with a fit on the other folds (--in-sample fits on all).
///
/// It prints, lower being better:
/// * MMD of position, heading, velocity and size at the first frame (LCTGen's kernel, mean over
///   windows);
/// * mADE / mFDE (Hungarian matching of frame-0 positions, mean over matched pairs);
/// * MMD of lane drift: how the moving vehicles besides the ego drift across their lane over
///   4 s, every 0.5 s (what the motion modes model), pooled over windows;
/// * LCTGen's scenario collision rate (SCR: the share of agents whose padded box overlaps
///   another's with IoU > 0.1 at some frame), beside the real logs'.
///
/// Writes nothing.
///
/// Example: collisiongen realism out/demo --seed 1
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct RealismArgs {
    pub out: String,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Scenes are dealt into this many folds by a hash of their id; a scene's windows are
    /// decoded with the mixtures and motion modes fitted on the other folds.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(2..))]
    pub folds: u64,
    /// Fit the decoder's mixtures and motion modes on every scene, the evaluated ones included
    /// (--folds is then ignored).
    #[arg(long)]
    pub in_sample: bool,
    /// Vehicles each window is seen from: the scene's ego, then other vehicles observed for
    /// the whole window. 1 is LCTGen's protocol (the logging vehicle only).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..))]
    pub viewpoints: u64,
    /// Also decode with the learned generator of this checkpoint (`safefusion generator
    /// train`). Every row is then measured on the windows of the fold the checkpoint held out
    /// (its `data.folds` replace --folds), so the three decoders see the same unseen windows.
    #[arg(long, value_name = "CHECKPOINT")]
    pub learned: Option<std::path::PathBuf>,
}

/// The fold a scene's windows are held out in.
fn fold_of(scene: &SceneRow, folds: u64) -> u64 {
    operators::realism::fold_of(&scene.scene_id, folds)
}

/// The decoder a fold's windows are decoded with, and the same without its motion modes.
fn fold_decoders(
    scenes: &[SceneRow],
    lanes_by_map: &BTreeMap<String, Vec<LaneRow>>,
    held_out: impl Fn(&SceneRow) -> bool,
) -> (LaneDecoder, LaneDecoder) {
    let fitted_on: Vec<SceneRow> = scenes.iter().filter(|s| !held_out(s)).cloned().collect();
    let decoder = LaneDecoder::fitted_on(&fitted_on, lanes_by_map);
    // The ablation row: the same draws without the motion modes' drift.
    let without_modes = decoder.clone().with_motion_modes(None);
    (decoder, without_modes)
}

#[derive(Default)]
struct Totals {
    windows: usize,
    scr_sum: f64,
    mmd_sums: [f64; 4],
    mmd_counts: [usize; 4],
    displacements: Vec<(f64, f64)>,
    /// Lane drifts of the real and the decoded moving vehicles, pooled over windows.
    drifts: [Vec<Vec<f64>>; 2],
}

impl Totals {
    fn add(&mut self, realism: WindowRealism, scr: f64, drifts: [Vec<Vec<f64>>; 2]) {
        self.windows += 1;
        for (pool, window) in self.drifts.iter_mut().zip(drifts) {
            pool.extend(window);
        }
        self.scr_sum += scr;
        for (i, value) in realism.mmd.iter().enumerate() {
            if value.is_finite() {
                self.mmd_sums[i] += value;
                self.mmd_counts[i] += 1;
            }
        }
        self.displacements.extend(realism.displacement);
    }

    fn row(&self, method: &str) -> Vec<String> {
        let mut row = vec![method.to_string(), self.windows.to_string()];
        for i in 0..4 {
            row.push(format!("{:.4}", self.mmd_sums[i] / self.mmd_counts[i].max(1) as f64));
        }
        let n = self.displacements.len().max(1) as f64;
        row.push(format!("{:.2}", self.displacements.iter().map(|d| d.0).sum::<f64>() / n));
        row.push(format!("{:.2}", self.displacements.iter().map(|d| d.1).sum::<f64>() / n));
        row.push(self.displacements.len().to_string());
        row.push(format!("{:.4}", mmd(&self.drifts[0], &self.drifts[1])));
        row.push(format!("{:.3}", self.scr_sum / self.windows.max(1) as f64));
        row
    }
}

fn decoded_scr(agents: &[operators::decode::DecodedAgent]) -> f64 {
    let boxes: Vec<AgentBoxes> = agents
        .iter()
        .map(|a| AgentBoxes {
            length_m: a.length_m,
            width_m: a.width_m,
            poses: (0..a.x.len()).map(|k| Some([a.x[k], a.y[k], a.heading[k]])).collect(),
        })
        .collect();
    scenario_collision_rate(&boxes)
}

fn real_scr(window: &operators::realism::RealWindow) -> f64 {
    let boxes: Vec<AgentBoxes> = window
        .agents
        .iter()
        .map(|a| AgentBoxes {
            length_m: a.length_m,
            width_m: a.width_m,
            poses: (0..a.x.len()).map(|k| a.valid[k].then(|| [a.x[k], a.y[k], a.heading[k]])).collect(),
        })
        .collect();
    scenario_collision_rate(&boxes)
}

pub fn run(mut args: RealismArgs) -> Result<()> {
    // The learned generator's held-out fold: the only fold measured when it is compared.
    let learned_fold = match &args.learned {
        Some(checkpoint) => {
            let state = learned::checkpoint::read_state(checkpoint)?;
            let Some(fold) = state.config.data.held_out_fold else {
                anyhow::bail!(
                    "--learned {}: it was trained on every scene (data.held_out_fold is unset), so no window is unseen; train one with a held-out fold",
                    checkpoint.display()
                );
            };
            anyhow::ensure!(!args.in_sample, "--learned measures held-out windows; leave out --in-sample");
            if state.config.data.folds != args.folds {
                eprintln!(
                    "note: using the checkpoint's {} folds (not --folds {})",
                    state.config.data.folds, args.folds
                );
                args.folds = state.config.data.folds;
            }
            Some(fold)
        }
        None => None,
    };
    let mut learned_decoder: Option<learned::LearnedDecoder> = None;
    let mut learned_totals = Totals::default();
    let output = schemas::Output::open_text(&args.out)?;
    let scenes = output.read_table::<SceneRow>().context("reading scenes (run `collisiongen ingest` first)")?;
    let lanes_by_map = lanes_by_map(output.read_table::<LaneRow>()?);
    let sizes = real_vehicle_sizes(&scenes);
    // Built once per fold, on first use.
    let mut decoders: BTreeMap<u64, (LaneDecoder, LaneDecoder)> = BTreeMap::new();
    let params = RegionParams::default();
    let (mut ours, mut ours_without_modes, mut baseline) = (Totals::default(), Totals::default(), Totals::default());
    let mut real = (0usize, 0.0f64);
    let mut skipped = 0usize;
    for scene in &scenes {
        let Some(lanes) = lanes_by_map.get(&scene.map_id) else { continue };
        let index = LaneIndex::build(lanes, is_vehicle_lane);
        let windows = real_windows(scene, params.half_size_m, args.viewpoints as usize);
        if windows.is_empty() {
            continue;
        }
        // Held out: a scene's windows are decoded with what the other folds teach.
        let fold = if args.in_sample { 0 } else { fold_of(scene, args.folds) };
        if learned_fold.is_some_and(|held_out| held_out != fold) {
            continue;
        }
        let (decoder, without_modes) = decoders.entry(fold).or_insert_with(|| {
            fold_decoders(&scenes, &lanes_by_map, |s| !args.in_sample && fold_of(s, args.folds) == fold)
        });
        let vectors = MapVectors::build(&scene.map_id, lanes, &params);
        for (w, window) in windows.into_iter().enumerate() {
            let Some(region) = window_region(&window, lanes, &index, &vectors, &params) else {
                skipped += 1;
                continue;
            };
            let z = encode_window(&window, region_map_vector(&region), Bins::TEXT);
            let interpretation = Interpretation {
                z: z.clone(),
                summary: format!(
                    "{} from step {}, seen from {}",
                    window.scene_id, window.start_step, window.viewpoint_track_id
                ),
                explanation: Vec::new(),
                striker: None,
                impact_side: None,
                impact_time_s: None,
                used: Vec::new(),
                unused: Vec::new(),
                defaults: Vec::new(),
            };
            let seed = operators::prompts::splitmix(args.seed, (w as u64) << 32 | window.start_step as u64);
            match decoder.decode(&interpretation, &region, lanes, seed) {
                Ok(scenario) => ours.add(
                    window_realism(&window, &scenario.agents),
                    decoded_scr(&scenario.agents),
                    lane_drifts(&window, &scenario.agents, &index),
                ),
                Err(_) => {
                    skipped += 1;
                    continue;
                }
            }
            if let Some(checkpoint) = &args.learned {
                if learned_decoder.is_none() {
                    learned_decoder = Some(learned::LearnedDecoder::load(checkpoint, decoder.clone())?);
                }
                let learned = learned_decoder.as_ref().expect("loaded above");
                if let Ok(scenario) = learned.decode(&interpretation, &region, lanes, seed) {
                    learned_totals.add(
                        window_realism(&window, &scenario.agents),
                        decoded_scr(&scenario.agents),
                        lane_drifts(&window, &scenario.agents, &index),
                    );
                }
            }
            if let Ok(scenario) = without_modes.decode(&interpretation, &region, lanes, seed) {
                ours_without_modes.add(
                    window_realism(&window, &scenario.agents),
                    decoded_scr(&scenario.agents),
                    lane_drifts(&window, &scenario.agents, &index),
                );
            }
            let naive = naive_baseline(&z, &region, &sizes, seed);
            baseline.add(window_realism(&window, &naive), decoded_scr(&naive), lane_drifts(&window, &naive, &index));
            real.0 += 1;
            real.1 += real_scr(&window);
        }
    }
    let mut table = TextTable::new(&[
        "method",
        "windows",
        "MMD position",
        "MMD heading",
        "MMD velocity",
        "MMD size",
        "mADE m",
        "mFDE m",
        "matched pairs",
        "MMD lane drift",
        "SCR",
    ]);
    if args.learned.is_some() {
        table.row(learned_totals.row("learned generator"));
    }
    table.row(ours.row("lane decoder"));
    table.row(ours_without_modes.row("  without motion modes"));
    table.row(baseline.row("naive baseline"));
    let mut logs = vec!["real logs".to_string(), real.0.to_string()];
    logs.extend(std::iter::repeat_n("-".to_string(), 8));
    logs.push(format!("{:.3}", real.1 / real.0.max(1) as f64));
    table.row(logs);
    print!("{}", table.render());
    if skipped > 0 {
        eprintln!("warning: {skipped} windows had no region or could not be decoded and were skipped");
    }
    Ok(())
}
