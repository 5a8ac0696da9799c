//! Training examples from a collisiongen output: tokens, per-entry PDM sub-score labels and the
//! imitation target, for the members of D_R and D_C.
//!
//! `pdm_scores` is streamed part by part and record batch by record batch: at k = 8192 a row
//! holds nine 8192-long tensors, and only the `data.vocabulary_size` chosen entries of six of
//! them are kept, as f32.

use std::collections::HashMap;
use std::sync::Mutex;

use anyhow::{Context, Result};
use schemas::Output;
use schemas::{PdmScoreRow, Table, VocabularyRow};

use crate::config::{DataConfig, HalfLevel, TrainConfig};
use crate::features::{Tokens, imitation_target, tokens};
use crate::scenes::{DatasetKind, MapLayers, Member, for_each_scene, members, read};

/// The six heads, in label order: NC, DAC, DDC, TTC, EP, C.
pub const HEADS: [&str; 6] = ["NC", "DAC", "DDC", "TTC", "EP", "C"];

/// One scene ready for the model.
#[derive(Debug, Clone)]
pub struct Example {
    pub member: Member,
    pub tokens: Tokens,
    /// `[6 × k]`, head-major. NC maps 0.5 → 0 ("three2two", `docs/spec/hydra.md` §4); DDC keeps its
    /// 0.5 as a soft target unless `data.ddc_half_level = "zero"`; EP is a soft target in [0, 1].
    pub labels: Vec<f32>,
    /// The imitation soft target over the k entries (D_R only).
    pub imitation: Option<Vec<f32>>,
}

/// The vocabulary a planner scores: a subset of the run's.
#[derive(Debug, Clone, PartialEq)]
pub struct Vocabulary {
    pub vocabulary_id: String,
    /// Positions in the run's vocabulary (and in every `pdm_scores` list).
    pub entries: Vec<u32>,
    pub poses: Vec<[[f64; 3]; 40]>,
}

impl Vocabulary {
    /// Every ⌊i·n/size⌋-th entry of the run's `vocabulary` table (all of them when it has no
    /// more than `size`).
    pub fn load(output: &Output, size: usize) -> Result<Self> {
        let mut rows = read::<VocabularyRow>(output)?;
        anyhow::ensure!(!rows.is_empty(), "the output has no `vocabulary` table: was step 2 run?");
        rows.sort_by_key(|r| r.entry);
        let n = rows.len();
        let keep: Vec<usize> = if n <= size { (0..n).collect() } else { (0..size).map(|i| i * n / size).collect() };
        let mut poses = Vec::with_capacity(keep.len());
        for &i in &keep {
            let row = &rows[i];
            let entry: [[f64; 3]; 40] = row.poses_xyh.as_slice().try_into().map_err(|_| {
                anyhow::anyhow!("vocabulary entry {} has {} poses; an entry is 40", row.entry, row.poses_xyh.len())
            })?;
            poses.push(entry);
        }
        Ok(Self {
            vocabulary_id: rows[0].vocabulary_id.clone(),
            entries: keep.iter().map(|&i| rows[i].entry).collect(),
            poses,
        })
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

/// Examples of both datasets and what they were read from.
pub struct TrainingData {
    pub vocabulary: Vocabulary,
    pub examples: Vec<Example>,
    /// Members that could not be used, with the reason.
    pub skipped: Vec<(String, String)>,
    /// BLAKE3 over the part names and sizes of the tables read: a checkpoint records it.
    pub digest: String,
}

impl TrainingData {
    /// Indices of the examples of one dataset and split, in `datasets` order.
    pub fn indices(&self, dataset: DatasetKind, split: &str) -> Vec<usize> {
        (0..self.examples.len())
            .filter(|&i| self.examples[i].member.dataset == dataset && self.examples[i].member.split == split)
            .collect()
    }
}

/// A digest of the tables a model is trained or evaluated on.
pub fn data_digest(output: &Output) -> Result<String> {
    let mut hasher = blake3::Hasher::new();
    for table in ["datasets", "pdm_scores", "vocabulary", "candidates", "regular_samples", "scenes", "lanes"] {
        for (key, size) in output.list_part_sizes(table)? {
            hasher.update(key.as_bytes());
            hasher.update(&size.to_le_bytes());
        }
    }
    Ok(hasher.finalize().to_hex()[..16].to_string())
}

/// A member's tokens and imitation target, before its labels arrive.
type BuiltScene = (Tokens, Option<Vec<f32>>);

/// Loads the members of `splits` (e.g. `["train"]`) with their labels.
pub fn load(output: &Output, config: &TrainConfig, splits: &[&str], progress: bool) -> Result<TrainingData> {
    let vocabulary = Vocabulary::load(output, config.data.vocabulary_size)?;
    let all = members(output)?;
    let chosen: Vec<&Member> = all.iter().filter(|m| splits.contains(&m.split.as_str())).collect();
    let wanted: HashMap<&str, &Member> = chosen.iter().map(|m| (m.scenario_id.as_str(), *m)).collect();

    let bar = progress::Progress::started(
        "safefusion",
        progress,
        "reading scenes and scores",
        chosen.len() as u64 * 2,
        "items",
    );
    let layers = MapLayers::load(output)?;
    let contexts = layers.contexts();
    let built: Mutex<HashMap<String, BuiltScene>> = Mutex::new(HashMap::new());
    let data_config: &DataConfig = &config.data;
    let scene_errors = for_each_scene(output, &contexts, &wanted, |scene| {
        let map = &contexts[scene.map_id.as_str()];
        let t = tokens(&scene.scene, map, data_config);
        let imitation = scene
            .logged_future_xyh
            .as_ref()
            .filter(|f| f.len() == 40)
            .map(|f| imitation_target(&vocabulary.poses, f, config.optim.imitation_sigma));
        built.lock().unwrap().insert(scene.member.scenario_id.clone(), (t, imitation));
        bar.inc(1);
    })?;
    let mut built = built.into_inner().unwrap();

    let mut labels: HashMap<String, Vec<f32>> = HashMap::new();
    for key in output.list_parts(PdmScoreRow::NAME)? {
        for batch in output.read_part_batches::<PdmScoreRow>(&key)? {
            for row in PdmScoreRow::from_batch(&batch).with_context(|| format!("reading {key}"))? {
                if !wanted.contains_key(row.scenario_id.as_str()) {
                    continue;
                }
                anyhow::ensure!(
                    row.vocabulary_id == vocabulary.vocabulary_id,
                    "{key}: scenario {} was scored on vocabulary {}, the `vocabulary` table is {}",
                    row.scenario_id,
                    row.vocabulary_id,
                    vocabulary.vocabulary_id
                );
                labels
                    .insert(row.scenario_id.clone(), label_row(&row, &vocabulary.entries, config.data.ddc_half_level));
                bar.inc(1);
            }
        }
    }
    bar.finish();

    let mut examples = Vec::with_capacity(chosen.len());
    let mut skipped: Vec<(String, String)> =
        scene_errors.into_iter().map(|e| (e.scenario_id, e.reason)).filter(|(id, _)| !id.is_empty()).collect();
    for member in chosen {
        let Some((tokens, imitation)) = built.remove(&member.scenario_id) else {
            if !skipped.iter().any(|(id, _)| *id == member.scenario_id) {
                skipped.push((member.scenario_id.clone(), "no scene row".into()));
            }
            continue;
        };
        let Some(labels) = labels.remove(&member.scenario_id) else {
            skipped.push((member.scenario_id.clone(), "no `pdm_scores` row".into()));
            continue;
        };
        examples.push(Example { member: member.clone(), tokens, labels, imitation });
    }
    Ok(TrainingData { vocabulary, examples, skipped, digest: data_digest(output)? })
}

/// The six label rows of the chosen entries.
fn label_row(row: &PdmScoreRow, entries: &[u32], ddc_half: HalfLevel) -> Vec<f32> {
    let t = &row.trajectories;
    // EP is a total of the batch: derived from the stored sub-scores under the run's aggregation.
    let ego_progress = operators::score_totals::totals(row).ego_progress.split_off(1);
    let three2two = |v: f64| if v < 1.0 { 0.0 } else { 1.0 };
    let columns: [(&Vec<f64>, bool); 6] = [
        (&t.no_at_fault_collisions, true),
        (&t.drivable_area_compliance, false),
        (&t.driving_direction_compliance, ddc_half == HalfLevel::Zero),
        (&t.time_to_collision_within_bound, false),
        (&ego_progress, false),
        (&t.comfort, false),
    ];
    let mut out = Vec::with_capacity(6 * entries.len());
    for (column, binarise) in columns {
        out.extend(entries.iter().map(|&e| {
            let v = column[e as usize];
            (if binarise { three2two(v) } else { v }) as f32
        }));
    }
    out
}
