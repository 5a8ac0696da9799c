//! `evaluations` and `training_log`: what the SafeFusion training crate writes.
//!
//! An evaluation row is one planner's trajectory on one test scene, simulated by the PDM
//! simulator and scored pairwise with PDM-Closed (NAVSIM's non-reactive evaluation). A training
//! log row is one optimiser step.

use std::sync::Arc;

use arrow::array::{ArrayRef, Float64Array, StringArray, UInt32Array};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};

use crate::arrays::Columns;
use crate::{RecordBatch, SchemaError, Table};

/// One planner on one test scene (`evaluations`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EvaluationRow {
    /// `learned:<run name>`, `pdm_closed`, `idm` or `constant_velocity`.
    pub planner: String,
    pub scenario_id: String,
    /// `collision` or `regular`.
    pub dataset: String,
    /// `train` or `test`.
    pub split: String,
    /// Prompt set or log source.
    pub origin: String,
    /// The vocabulary entry a learned planner chose; `None` for the rule-based planners.
    pub vocabulary_entry: Option<u32>,
    pub no_at_fault_collisions: f64,
    pub drivable_area_compliance: f64,
    pub driving_direction_compliance: f64,
    pub time_to_collision_within_bound: f64,
    /// EP normalised over the pair `[PDM-Closed, this planner]`.
    pub ego_progress: f64,
    pub comfort: f64,
    pub score: f64,
    /// The planner's progress along the route, metres, before any mask (NAVSIM's raw EP).
    /// With the `pdm_closed` row of the same scene it gives EP and the total under any formula
    /// (`pdm::scorer::totals` on the pair). `None` in evaluations written before it existed.
    pub progress_m: Option<f64>,
    /// NAVSIM v2's extended score of the same scene (`safefusion eval --epdms`), `None` otherwise.
    pub epdms: Option<EpdmsScores>,
}

/// A planner's NAVSIM v2 evaluation on one scene (`epdms_<metric>` columns and `epdms`): v2's
/// sub-scores in the pair `[PDM-Closed under EPDMS, planner]`, on a logged scene after navsim
/// v2.2's human-penalty filter, and the total NC·DAC·DDC·TLC·(5·EP + 5·TTC + 2·LK + 2·HC)/14
/// (no previous frame of the planner exists here: EC's weight drops out, as in navsim's
/// one-stage scoring).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EpdmsScores {
    pub no_at_fault_collisions: f64,
    pub drivable_area_compliance: f64,
    pub driving_direction_compliance: f64,
    pub traffic_light_compliance: f64,
    pub ego_progress: f64,
    pub time_to_collision_within_bound: f64,
    pub lane_keeping: f64,
    pub history_comfort: f64,
    pub score: f64,
}

/// The v2 columns of `evaluations`, in order (`epdms_` + sub-score, then the total `epdms`).
pub const EPDMS_COLUMNS: [&str; 9] = [
    "epdms_no_at_fault_collisions",
    "epdms_drivable_area_compliance",
    "epdms_driving_direction_compliance",
    "epdms_traffic_light_compliance",
    "epdms_ego_progress",
    "epdms_time_to_collision_within_bound",
    "epdms_lane_keeping",
    "epdms_history_comfort",
    "epdms",
];

impl EpdmsScores {
    fn values(&self) -> [f64; 9] {
        [
            self.no_at_fault_collisions,
            self.drivable_area_compliance,
            self.driving_direction_compliance,
            self.traffic_light_compliance,
            self.ego_progress,
            self.time_to_collision_within_bound,
            self.lane_keeping,
            self.history_comfort,
            self.score,
        ]
    }

    fn from_values(v: [f64; 9]) -> Self {
        Self {
            no_at_fault_collisions: v[0],
            drivable_area_compliance: v[1],
            driving_direction_compliance: v[2],
            traffic_light_compliance: v[3],
            ego_progress: v[4],
            time_to_collision_within_bound: v[5],
            lane_keeping: v[6],
            history_comfort: v[7],
            score: v[8],
        }
    }
}

impl Table for EvaluationRow {
    const NAME: &'static str = "evaluations";
    fn schema() -> SchemaRef {
        let mut fields = vec![
            Field::new("planner", DataType::Utf8, false),
            Field::new("scenario_id", DataType::Utf8, false),
            Field::new("dataset", DataType::Utf8, false),
            Field::new("split", DataType::Utf8, false),
            Field::new("origin", DataType::Utf8, false),
            Field::new("vocabulary_entry", DataType::UInt32, true),
        ];
        fields.extend(EVALUATION_METRICS.iter().map(|m| Field::new(*m, DataType::Float64, false)));
        fields.push(Field::new("progress_m", DataType::Float64, true));
        fields.extend(EPDMS_COLUMNS.iter().map(|m| Field::new(*m, DataType::Float64, true)));
        Arc::new(Schema::new(fields))
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let s = |g: fn(&Self) -> &str| -> ArrayRef { Arc::new(StringArray::from_iter_values(rows.iter().map(g))) };
        let mut columns = vec![
            s(|r| &r.planner),
            s(|r| &r.scenario_id),
            s(|r| &r.dataset),
            s(|r| &r.split),
            s(|r| &r.origin),
            Arc::new(UInt32Array::from_iter(rows.iter().map(|r| r.vocabulary_entry))) as ArrayRef,
        ];
        columns.extend(
            EVALUATION_METRICS
                .iter()
                .map(|m| Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.metric(m)))) as ArrayRef),
        );
        columns.push(Arc::new(Float64Array::from_iter(rows.iter().map(|r| r.progress_m))) as ArrayRef);
        for m in 0..EPDMS_COLUMNS.len() {
            columns.push(Arc::new(Float64Array::from_iter(rows.iter().map(|r| r.epdms.map(|e| e.values()[m])))));
        }
        Ok(RecordBatch::try_new(Self::schema(), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let (planner, id, dataset, split, origin) =
            (c.str("planner")?, c.str("scenario_id")?, c.str("dataset")?, c.str("split")?, c.str("origin")?);
        let entry = c.u32("vocabulary_entry")?;
        let metrics: Vec<&Float64Array> = EVALUATION_METRICS.iter().map(|m| c.f64(m)).collect::<Result<_, _>>()?;
        // Added later as a nullable column: older evaluations read without it.
        let progress =
            if batch.schema().column_with_name("progress_m").is_some() { Some(c.f64("progress_m")?) } else { None };
        // Added later too: evaluations without EPDMS read with `epdms` None.
        let epdms: Option<Vec<&Float64Array>> = if batch.schema().column_with_name("epdms").is_some() {
            Some(EPDMS_COLUMNS.iter().map(|m| c.f64(m)).collect::<Result<_, _>>()?)
        } else {
            None
        };
        Ok((0..batch.num_rows())
            .map(|i| EvaluationRow {
                planner: planner.value(i).to_string(),
                scenario_id: id.value(i).to_string(),
                dataset: dataset.value(i).to_string(),
                split: split.value(i).to_string(),
                origin: origin.value(i).to_string(),
                vocabulary_entry: (!arrow::array::Array::is_null(entry, i)).then(|| entry.value(i)),
                no_at_fault_collisions: metrics[0].value(i),
                drivable_area_compliance: metrics[1].value(i),
                driving_direction_compliance: metrics[2].value(i),
                time_to_collision_within_bound: metrics[3].value(i),
                ego_progress: metrics[4].value(i),
                comfort: metrics[5].value(i),
                score: metrics[6].value(i),
                progress_m: progress.filter(|p| !arrow::array::Array::is_null(*p, i)).map(|p| p.value(i)),
                epdms: epdms
                    .as_ref()
                    .filter(|columns| arrow::array::Array::is_valid(columns[8], i))
                    .map(|columns| EpdmsScores::from_values(std::array::from_fn(|m| columns[m].value(i)))),
            })
            .collect())
    }
}

/// The metric columns of `evaluations`, in order.
pub const EVALUATION_METRICS: [&str; 7] = [
    "no_at_fault_collisions",
    "drivable_area_compliance",
    "driving_direction_compliance",
    "time_to_collision_within_bound",
    "ego_progress",
    "comfort",
    "score",
];

impl EvaluationRow {
    /// A metric by its column name (one of [`EVALUATION_METRICS`]).
    pub fn metric(&self, name: &str) -> f64 {
        match name {
            "no_at_fault_collisions" => self.no_at_fault_collisions,
            "drivable_area_compliance" => self.drivable_area_compliance,
            "driving_direction_compliance" => self.driving_direction_compliance,
            "time_to_collision_within_bound" => self.time_to_collision_within_bound,
            "ego_progress" => self.ego_progress,
            "comfort" => self.comfort,
            "score" => self.score,
            other => panic!("`{other}` is not an evaluation metric"),
        }
    }
}

/// One optimiser step (`training_log`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingLogRow {
    pub step: u32,
    pub epoch: u32,
    /// The batches the step's gradient came from: `regular`, `collision` or `mixed`.
    pub batch_source: String,
    pub learning_rate: f64,
    /// The weighted loss, averaged over the step's batches (`accumulate` sums their gradients).
    pub loss: f64,
    /// Unweighted per-head BCE: NC, DAC, DDC, TTC, EP, C, then the imitation cross-entropy
    /// (0 when the head is off or the batch has no logged future).
    pub loss_heads: [f64; 7],
    /// Seconds since the run (or its resume) started.
    pub elapsed_s: f64,
}

/// The per-head loss columns of `training_log`, in the order of [`TrainingLogRow::loss_heads`].
pub const LOSS_COLUMNS: [&str; 7] =
    ["loss_nc", "loss_dac", "loss_ddc", "loss_ttc", "loss_ep", "loss_c", "loss_imitation"];

impl Table for TrainingLogRow {
    const NAME: &'static str = "training_log";
    fn schema() -> SchemaRef {
        let mut fields = vec![
            Field::new("step", DataType::UInt32, false),
            Field::new("epoch", DataType::UInt32, false),
            Field::new("batch_source", DataType::Utf8, false),
            Field::new("learning_rate", DataType::Float64, false),
            Field::new("loss", DataType::Float64, false),
        ];
        fields.extend(LOSS_COLUMNS.iter().map(|m| Field::new(*m, DataType::Float64, false)));
        fields.push(Field::new("elapsed_s", DataType::Float64, false));
        Arc::new(Schema::new(fields))
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let f = |g: &dyn Fn(&Self) -> f64| -> ArrayRef { Arc::new(Float64Array::from_iter_values(rows.iter().map(g))) };
        let mut columns = vec![
            Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.step))) as ArrayRef,
            Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.epoch))) as ArrayRef,
            Arc::new(StringArray::from_iter_values(rows.iter().map(|r| &r.batch_source))) as ArrayRef,
            f(&|r| r.learning_rate),
            f(&|r| r.loss),
        ];
        columns.extend((0..LOSS_COLUMNS.len()).map(|h| f(&|r: &Self| r.loss_heads[h])));
        columns.push(f(&|r| r.elapsed_s));
        Ok(RecordBatch::try_new(Self::schema(), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let (step, epoch, source) = (c.u32("step")?, c.u32("epoch")?, c.str("batch_source")?);
        let (lr, loss, elapsed) = (c.f64("learning_rate")?, c.f64("loss")?, c.f64("elapsed_s")?);
        let heads: Vec<&Float64Array> = LOSS_COLUMNS.iter().map(|m| c.f64(m)).collect::<Result<_, _>>()?;
        Ok((0..batch.num_rows())
            .map(|i| TrainingLogRow {
                step: step.value(i),
                epoch: epoch.value(i),
                batch_source: source.value(i).to_string(),
                learning_rate: lr.value(i),
                loss: loss.value(i),
                loss_heads: std::array::from_fn(|h| heads[h].value(i)),
                elapsed_s: elapsed.value(i),
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{rows_from_parquet, rows_to_parquet};

    #[test]
    fn training_tables_round_trip() {
        let evaluations = vec![
            EvaluationRow {
                planner: "learned:safefusion".into(),
                scenario_id: "ab".into(),
                dataset: "collision".into(),
                split: "test".into(),
                origin: "ours".into(),
                vocabulary_entry: Some(17),
                no_at_fault_collisions: 1.0,
                drivable_area_compliance: 1.0,
                driving_direction_compliance: 0.5,
                time_to_collision_within_bound: 0.0,
                ego_progress: 0.75,
                comfort: 1.0,
                score: 0.48,
                progress_m: Some(12.5),
                epdms: Some(EpdmsScores {
                    no_at_fault_collisions: 1.0,
                    drivable_area_compliance: 1.0,
                    driving_direction_compliance: 1.0,
                    traffic_light_compliance: 0.0,
                    ego_progress: 0.5,
                    time_to_collision_within_bound: 1.0,
                    lane_keeping: 0.0,
                    history_comfort: 1.0,
                    score: 0.0,
                }),
            },
            EvaluationRow { planner: "idm".into(), vocabulary_entry: None, ..Default::default() },
        ];
        assert_eq!(rows_from_parquet::<EvaluationRow>(rows_to_parquet(&evaluations).unwrap()).unwrap(), evaluations);
        let log = vec![TrainingLogRow {
            step: 3,
            epoch: 1,
            batch_source: "collision".into(),
            learning_rate: 1e-4,
            loss: 2.5,
            loss_heads: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7],
            elapsed_s: 1.5,
        }];
        assert_eq!(rows_from_parquet::<TrainingLogRow>(rows_to_parquet(&log).unwrap()).unwrap(), log);
    }
}
