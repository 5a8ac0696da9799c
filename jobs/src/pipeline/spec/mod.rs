//! The job spec of `collisiongen run`: one TOML file that says everything a run does.
//!
//! Every key has a default (the paper's where it gives one), so a spec names only what it
//! changes; unknown keys are an error naming the key, so a typo never runs silently with a
//! default. `--set section.key=value` overrides any key after the file is read.

use std::path::PathBuf;

use anyhow::{Result, bail};
use operators::prompts::PromptSet;
use operators::step1::{
    Alignment, DEFAULT_HEADING_DEVIATION_DEG, DEFAULT_LANE_DEVIATION_M, Involvement, Thresholds, ZConsistency,
};
use pdm::scorer::Formula;
use serde::{Deserialize, Serialize};

use crate::generation::Retrieval;

mod load;

/// The largest pool one run takes: slot indices are `u32`, and each region shard's candidates
/// are held in memory until the shard commits (187 × the paper's pool).
pub const MAX_CANDIDATES: usize = 10_000_000;

/// The most prompts drawn from one set's templates.
pub const MAX_PROMPTS_PER_SET: usize = 1_000_000;

/// The whole job.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JobSpec {
    /// A name for the run, shown in the summary and the manifest.
    pub name: String,
    /// The job seed every draw derives from (with the entity's key).
    pub seed: u64,
    pub inputs: Inputs,
    pub output: OutputSpec,
    pub prompts: Prompts,
    pub generator: Generator,
    pub filter: Filter,
    pub vocabulary: Vocabulary,
    pub scorer: Scorer,
    pub feasibility: Feasibility,
    pub regular: Regular,
    pub split: Split,
    pub run: RunSpec,
}

impl Default for JobSpec {
    fn default() -> Self {
        Self {
            name: "collisiongen".into(),
            seed: 7,
            inputs: Inputs::default(),
            output: OutputSpec::default(),
            prompts: Prompts::default(),
            generator: Generator::default(),
            filter: Filter::default(),
            vocabulary: Vocabulary::default(),
            scorer: Scorer::default(),
            feasibility: Feasibility::default(),
            regular: Regular::default(),
            split: Split::default(),
            run: RunSpec::default(),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Inputs {
    /// Folder of real maps and logs (the layout of `data/`), ingested in memory; relative
    /// paths are relative to the working directory.
    pub data: PathBuf,
}

impl Default for Inputs {
    fn default() -> Self {
        Self { data: "data".into() }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// A folder, file:///abs/path or s3://bucket/prefix.
    pub location: String,
    /// Number of region shards (step 1) and of scenario buckets (step 2). Each shard and bucket
    /// is one committed part per table, the unit of resumption; the rows do not depend on it
    /// being larger or smaller than the worker count.
    pub parts: u32,
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self { location: "out/run".into(), parts: 16 }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Prompts {
    /// Prompt sets of the paper's Table II: `crash_report`, `concise`, `ours`.
    pub sets: Vec<PromptSet>,
    /// Distinct prompts drawn from each set's templates.
    pub per_set: usize,
    /// Text to z: `rules` (the offline interpreter) or `llm` (an OpenAI-compatible endpoint; see
    /// `collisiongen prompt --help`).
    pub interpreter: InterpreterKind,
}

/// Which interpreter turns a run's prompts into z.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InterpreterKind {
    /// The offline, deterministic `rules` interpreter.
    Rules,
    /// An OpenAI-compatible endpoint from `COLLISIONGEN_LLM_BASE_URL` / `_MODEL` / `_API_KEY`,
    /// answers cached in `COLLISIONGEN_LLM_CACHE`.
    Llm,
}

impl Default for Prompts {
    fn default() -> Self {
        Self { sets: PromptSet::ALL.to_vec(), per_set: 240, interpreter: InterpreterKind::Rules }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Generator {
    /// Pool size: candidate slots, split evenly over the prompt sets; slot i of a set decodes
    /// prompt i mod per_set as its sample i div per_set.
    pub candidates: usize,
    pub retrieval: Retrieval,
    /// How many best-matching regions a prompt's samples are drawn from.
    pub regions_per_prompt: usize,
    /// A sample the decoder cannot realise on its region is tried on the next regions of its
    /// prompt's pool, at most this many in all, before it becomes an `errors` row.
    pub region_tries: usize,
    /// S: lane vectors per region, nearest first.
    pub max_vectors: usize,
    /// Half the side of a region's square, metres.
    pub region_half_size_m: f64,
    /// T and fps: the decoder writes 50 steps at 10 Hz; other values are refused.
    pub steps: usize,
    pub fps: usize,
    /// `lane` (the data-driven decoder fitted on the logs, the default) or `learned` (a trained
    /// generator, `generator.checkpoint`, for every agent besides the ego and the striker).
    #[serde(skip_serializing_if = "DecoderKind::is_lane")]
    pub decoder: DecoderKind,
    /// The checkpoint folder `safefusion generator train` wrote, for `decoder = "learned"`
    /// (relative paths are read from the directory `run` is started in).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub checkpoint: Option<PathBuf>,
}

/// Which decoder turns z into scenes (`generator.decoder`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DecoderKind {
    #[default]
    Lane,
    Learned,
}

impl DecoderKind {
    /// Lane runs serialise their generator section as before the choice existed, so their
    /// generation key (and every candidate id) is unchanged.
    fn is_lane(&self) -> bool {
        *self == DecoderKind::Lane
    }
}

impl Default for Generator {
    fn default() -> Self {
        Self {
            candidates: 53_510,
            retrieval: Retrieval::MapVector,
            regions_per_prompt: 10,
            region_tries: 8,
            max_vectors: 384,
            region_half_size_m: 50.0,
            steps: operators::decode::STEPS,
            fps: 10,
            decoder: DecoderKind::Lane,
            checkpoint: None,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Filter {
    /// D_thres, metres.
    pub lane_deviation_m: f64,
    /// Θ_thres, degrees.
    pub heading_deviation_deg: f64,
    /// `striker` (the intended striker must touch the ego) or `any_agent`.
    pub involvement: Involvement,
    /// The heading measure Θ_thres judges: `followed` (against the lane the vehicle follows,
    /// the default: head-ons over the centre line and cars following their lane through a
    /// junction pass) or `nearest` (the paper's literal nearest segment).
    pub alignment: Alignment,
    /// How closely a kept scene must show its z: `striker` (the default: the striker touches
    /// the intended sector and starts where, heading where and as fast as z says), `impact`,
    /// `striker_all` (also its distance bin and actions), `all_agents`, or `off`.
    pub z_consistency: ZConsistency,
}

impl Default for Filter {
    fn default() -> Self {
        Self {
            lane_deviation_m: DEFAULT_LANE_DEVIATION_M,
            heading_deviation_deg: DEFAULT_HEADING_DEVIATION_DEG,
            involvement: Involvement::Striker,
            alignment: Alignment::Followed,
            z_consistency: ZConsistency::Striker,
        }
    }
}

impl Filter {
    pub fn thresholds(&self) -> Thresholds {
        Thresholds {
            lane_deviation_m: self.lane_deviation_m,
            heading_deviation_deg: self.heading_deviation_deg,
            involvement: self.involvement,
            alignment: self.alignment,
            z_consistency: self.z_consistency,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Vocabulary {
    /// A `.npy [n, 40, 3]` of ego-frame poses (the Hydra 8192 file, or one `collisiongen vocab` wrote).
    pub path: PathBuf,
    /// Keep this many evenly spaced entries (entry i is row ⌊i·n/subset⌋); 0 keeps all.
    pub subset: usize,
}

impl Default for Vocabulary {
    fn default() -> Self {
        Self { path: "data/vocab/hydra_8192.npy".into(), subset: 0 }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scorer {
    /// The base formula: `navsim_v1_1` (default), `navsim_v1_0`, `paper`, or `navsim_v2_epdms`
    /// (NAVSIM v2's extended score: TLC, LK, HC and EC tensors are written beside the others).
    pub formula: Formula,
    /// Overrides of the base formula's aggregation (absent: the base's). These change only
    /// totals, which are re-derived from the stored sub-scores without simulating again.
    pub progress_weight: Option<f64>,
    pub ttc_weight: Option<f64>,
    pub comfort_weight: Option<f64>,
    /// Weight of DDC in the weighted average (used when DDC is not multiplicative).
    pub ddc_weight: Option<f64>,
    pub ddc_multiplicative: Option<bool>,
    /// Below this best masked progress (metres), EP is 1 for every admissible trajectory.
    pub ep_threshold_m: Option<f64>,
    /// `navsim_v2_epdms` only: the weights of lane keeping, history comfort and two-frame
    /// extended comfort (2 each).
    pub lane_keeping_weight: Option<f64>,
    pub history_comfort_weight: Option<f64>,
    pub ec_weight: Option<f64>,
}

impl Default for Scorer {
    fn default() -> Self {
        Self {
            formula: Formula::NavsimV1_1,
            progress_weight: None,
            ttc_weight: None,
            comfort_weight: None,
            ddc_weight: None,
            ddc_multiplicative: None,
            ep_threshold_m: None,
            lane_keeping_weight: None,
            history_comfort_weight: None,
            ec_weight: None,
        }
    }
}

impl Scorer {
    pub fn config(&self) -> Result<pdm::scorer::ScorerConfig> {
        let mut config = self.formula.config();
        let weights = [
            (&mut config.progress_weight, self.progress_weight, "progress_weight"),
            (&mut config.ttc_weight, self.ttc_weight, "ttc_weight"),
            (&mut config.comfortable_weight, self.comfort_weight, "comfort_weight"),
            (&mut config.driving_direction_weight, self.ddc_weight, "ddc_weight"),
            (&mut config.progress_distance_threshold, self.ep_threshold_m, "ep_threshold_m"),
            (&mut config.lane_keeping_weight, self.lane_keeping_weight, "lane_keeping_weight"),
            (&mut config.history_comfort_weight, self.history_comfort_weight, "history_comfort_weight"),
            (&mut config.two_frame_extended_comfort_weight, self.ec_weight, "ec_weight"),
        ];
        for (field, value, name) in weights {
            if let Some(value) = value {
                if !(value.is_finite() && value >= 0.0) {
                    bail!("scorer.{name} = {value}: a finite number ≥ 0");
                }
                *field = value;
            }
        }
        if let Some(multiplicative) = self.ddc_multiplicative {
            config.ddc_multiplicative = multiplicative;
        }
        let v2_only = [
            ("lane_keeping_weight", self.lane_keeping_weight.is_some()),
            ("history_comfort_weight", self.history_comfort_weight.is_some()),
            ("ec_weight", self.ec_weight.is_some()),
        ];
        if config.extended {
            if self.comfort_weight.is_some() || self.ddc_weight.is_some() || self.ddc_multiplicative.is_some() {
                bail!(
                    "scorer: navsim_v2_epdms has no comfort_weight, ddc_weight or ddc_multiplicative (DDC multiplies; \
                     C is reported, not weighted): set lane_keeping_weight, history_comfort_weight or ec_weight"
                );
            }
            let sum =
                config.progress_weight + config.ttc_weight + config.lane_keeping_weight + config.history_comfort_weight;
            if sum <= 0.0 {
                bail!("scorer: the progress, TTC, lane-keeping and history-comfort weights sum to 0");
            }
        } else {
            if let Some((name, _)) = v2_only.iter().find(|(_, set)| *set) {
                bail!("scorer.{name} weights a NAVSIM v2 metric: it needs scorer.formula = \"navsim_v2_epdms\"");
            }
            if config.progress_weight + config.ttc_weight + config.comfortable_weight <= 0.0 {
                bail!("scorer: the progress, TTC and comfort weights sum to 0");
            }
        }
        Ok(config)
    }

    /// What a trajectory's sub-scores depend on in the configuration (not the aggregation):
    /// stored rows with the same simulation key are reused, their totals re-derived.
    pub fn simulation_key(&self) -> Result<String> {
        let c = self.config()?;
        let base = format!(
            "{}:{}:{}:{}:{}",
            c.driving_direction_horizon,
            c.driving_direction_compliance_threshold,
            c.driving_direction_violation_threshold,
            c.stopped_speed_threshold,
            c.ddc_v10_window_bug
        );
        // v2 changes DDC and TTC in simulation and adds metrics; v1 keys stay as they were.
        Ok(if c.extended {
            format!(
                "{base}:v2:{}:{}:{}",
                c.lane_keeping_deviation_limit, c.lane_keeping_horizon_window, c.future_collision_horizon_window
            )
        } else {
            base
        })
    }

    /// A name of the whole configuration, for part keys.
    pub fn formula_key(&self) -> Result<String> {
        Ok(serde_json::to_string(&self.config()?).expect("serialisable"))
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Feasibility {
    /// Which trajectories avoid the collision: `nc_and_dac` (NC = 1 and DAC = 1, the default),
    /// `nc` (NC = 1), or `nc_dac_ddc` (NC = DAC = DDC = 1).
    pub rule: FeasibilityRule,
    /// Also require a total score of at least this much (0 = no requirement).
    pub min_score: f64,
}

impl Default for Feasibility {
    fn default() -> Self {
        Self { rule: FeasibilityRule::NcAndDac, min_score: 0.0 }
    }
}

/// Which trajectories count as avoiding the collision in step 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeasibilityRule {
    /// NC = 1 and DAC = 1 (the default).
    NcAndDac,
    /// NC = 1.
    Nc,
    /// NC = DAC = DDC = 1.
    NcDacDdc,
}

impl FeasibilityRule {
    /// The name specs and `step2_verdicts.rule` use.
    pub fn name(self) -> &'static str {
        match self {
            FeasibilityRule::NcAndDac => "nc_and_dac",
            FeasibilityRule::Nc => "nc",
            FeasibilityRule::NcDacDdc => "nc_dac_ddc",
        }
    }

    /// Whether a trajectory's sub-scores avoid the collision under this rule.
    pub fn avoids(self, nc: f64, dac: f64, ddc: f64) -> bool {
        match self {
            FeasibilityRule::NcAndDac => nc == 1.0 && dac == 1.0,
            FeasibilityRule::Nc => nc == 1.0,
            FeasibilityRule::NcDacDdc => nc == 1.0 && dac == 1.0 && ddc == 1.0,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Regular {
    /// Score real logged scenes as D_R.
    pub enabled: bool,
    /// Start a sample every this many steps along each log (10 Hz logs: 20 = every 2 s).
    pub stride_steps: usize,
    /// At most this many samples, drawn evenly by a seeded hash when more are eligible.
    pub max_samples: usize,
    /// Leave out vehicles that travel less than this over the 4 s future (parked cars), metres.
    pub min_travel_m: f64,
}

impl Default for Regular {
    fn default() -> Self {
        Self { enabled: true, stride_steps: 20, max_samples: 2000, min_travel_m: 2.0 }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Split {
    /// Share of D_C held out for test (the paper: 200 of 1,902).
    pub collision_test_fraction: f64,
    /// Share of D_R held out for test.
    pub regular_test_fraction: f64,
}

impl Default for Split {
    fn default() -> Self {
        Self { collision_test_fraction: 200.0 / 1902.0, regular_test_fraction: 0.2 }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSpec {
    /// timely workers in this process (`-w` overrides).
    pub workers: usize,
    /// The last stage to run: `step2` (everything, the default) or `step1` (the pool and its
    /// first filter only: no scoring, no datasets).
    pub until: Stage,
}

/// The last stage a run runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// The pool and its first filter only: no scoring, no datasets.
    Step1,
    /// Everything (the default).
    Step2,
}

impl Default for RunSpec {
    fn default() -> Self {
        Self { workers: 1, until: Stage::Step2 }
    }
}

impl RunSpec {
    pub fn scores(&self) -> bool {
        self.until == Stage::Step2
    }
}
