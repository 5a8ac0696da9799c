//! `pdm_scores` and `step2_verdicts`: step 2, every vocabulary trajectory simulated and scored.
//!
//! One `pdm_scores` row holds, for one scenario, the PDM sub-metrics of all k trajectories of
//! the vocabulary as `FixedSizeList<Float64, k>` columns (entry i is vocabulary entry i), the
//! raw progress and the multiplicative product so that EP and the total can be re-derived under
//! another formula, and the same numbers for the PDM-Closed reference that the batch was
//! normalised with (`[PDM-Closed, trajectory 0 … k−1]`, NAVSIM's batch scoring as Hydra does it).

use std::sync::Arc;

use arrow::array::{Array, ArrayRef, FixedSizeListArray, Float64Array, StringArray, UInt32Array};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};

use crate::arrays::{Columns, item_field};
use crate::{RecordBatch, SchemaError, Table};

/// The nine numbers kept per trajectory, generic over one value (`f64`) or all k (`Vec<f64>`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Metrics<T> {
    /// NC: 1, 0.5 (collision with a static object or at fault while stopped) or 0.
    pub no_at_fault_collisions: T,
    /// DAC: 1 or 0.
    pub drivable_area_compliance: T,
    /// DDC: 1, 0.5 or 0.
    pub driving_direction_compliance: T,
    /// TTC within bound: 1 or 0.
    pub time_to_collision_within_bound: T,
    /// Comfort: 1 or 0.
    pub comfort: T,
    /// NC · DAC (· DDC when the formula multiplies it).
    pub multiplicative_product: T,
    /// Progress along the route centerline in metres before the multiplicative mask.
    pub progress_raw_m: T,
    /// EP: masked progress divided by the batch's best (or 0/1 below the progress threshold).
    pub ego_progress: T,
    /// The PDM score under the run's formula.
    pub score: T,
}

impl<T> Metrics<T> {
    /// Column names in table order, with the field each one holds.
    pub fn named(&self) -> [(&'static str, &T); 9] {
        [
            ("no_at_fault_collisions", &self.no_at_fault_collisions),
            ("drivable_area_compliance", &self.drivable_area_compliance),
            ("driving_direction_compliance", &self.driving_direction_compliance),
            ("time_to_collision_within_bound", &self.time_to_collision_within_bound),
            ("comfort", &self.comfort),
            ("multiplicative_product", &self.multiplicative_product),
            ("progress_raw_m", &self.progress_raw_m),
            ("ego_progress", &self.ego_progress),
            ("score", &self.score),
        ]
    }

    fn from_fn(mut value: impl FnMut(&'static str) -> Result<T, SchemaError>) -> Result<Self, SchemaError> {
        Ok(Self {
            no_at_fault_collisions: value("no_at_fault_collisions")?,
            drivable_area_compliance: value("drivable_area_compliance")?,
            driving_direction_compliance: value("driving_direction_compliance")?,
            time_to_collision_within_bound: value("time_to_collision_within_bound")?,
            comfort: value("comfort")?,
            multiplicative_product: value("multiplicative_product")?,
            progress_raw_m: value("progress_raw_m")?,
            ego_progress: value("ego_progress")?,
            score: value("score")?,
        })
    }
}

const METRIC_NAMES: [&str; 9] = [
    "no_at_fault_collisions",
    "drivable_area_compliance",
    "driving_direction_compliance",
    "time_to_collision_within_bound",
    "comfort",
    "multiplicative_product",
    "progress_raw_m",
    "ego_progress",
    "score",
];

fn metric_index(name: &str) -> usize {
    METRIC_NAMES.iter().position(|m| *m == name).expect("a metric name")
}

/// Step-2 scores of one scenario (`pdm_scores`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PdmScoreRow {
    /// A candidate's `scenario_id` or a regular sample's `sample_id`.
    pub scenario_id: String,
    /// `collision` (a generated candidate) or `regular` (a real logged scene).
    pub dataset: String,
    /// Digest of the vocabulary's poses (16 hex digits): rows of one vocabulary compare.
    pub vocabulary_id: String,
    /// The scorer formula: `navsim_v1_1`, `navsim_v1_0` or `paper`.
    pub scorer: String,
    /// The PDM-Closed reference trajectory's numbers (`pdm_closed_<metric>` columns).
    pub pdm_closed: Metrics<f64>,
    /// Every vocabulary trajectory's numbers, k values per column.
    pub trajectories: Metrics<Vec<f64>>,
}

impl PdmScoreRow {
    pub fn vocabulary_size(&self) -> usize {
        self.trajectories.score.len()
    }
}

fn score_schema(k: i32) -> SchemaRef {
    let mut fields = vec![
        Field::new("scenario_id", DataType::Utf8, false),
        Field::new("dataset", DataType::Utf8, false),
        Field::new("vocabulary_id", DataType::Utf8, false),
        Field::new("scorer", DataType::Utf8, false),
        Field::new("vocabulary_size", DataType::UInt32, false),
    ];
    fields.extend(METRIC_NAMES.iter().map(|m| Field::new(format!("pdm_closed_{m}"), DataType::Float64, false)));
    fields.extend(
        METRIC_NAMES
            .iter()
            .map(|m| Field::new(*m, DataType::FixedSizeList(item_field(DataType::Float64, false), k), false)),
    );
    Arc::new(Schema::new(fields))
}

impl Table for PdmScoreRow {
    const NAME: &'static str = "pdm_scores";
    // A row of the 8192 vocabulary holds 9 × 8192 doubles (0.6 MB): keep row groups small.
    const ROW_GROUP_ROWS: usize = 64;
    /// The schema of an empty part; a part with rows takes k from them (every row of a part
    /// has the same k, `to_batch` checks it).
    fn schema() -> SchemaRef {
        score_schema(0)
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let k = rows.first().map_or(0, |r| r.vocabulary_size());
        for row in rows {
            for (name, values) in row.trajectories.named() {
                if values.len() != k {
                    return Err(SchemaError::Shape {
                        table: Self::NAME,
                        message: format!(
                            "scenario {}: column {name} has {} values, the part's vocabulary has {k}",
                            row.scenario_id,
                            values.len()
                        ),
                    });
                }
            }
        }
        let s =
            |g: fn(&PdmScoreRow) -> &str| -> ArrayRef { Arc::new(StringArray::from_iter_values(rows.iter().map(g))) };
        let mut columns: Vec<ArrayRef> = vec![
            s(|r| &r.scenario_id),
            s(|r| &r.dataset),
            s(|r| &r.vocabulary_id),
            s(|r| &r.scorer),
            Arc::new(UInt32Array::from_iter_values(rows.iter().map(|_| k as u32))),
        ];
        for m in 0..METRIC_NAMES.len() {
            columns.push(Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| *r.pdm_closed.named()[m].1))));
        }
        for m in 0..METRIC_NAMES.len() {
            let values =
                Float64Array::from_iter_values(rows.iter().flat_map(|r| r.trajectories.named()[m].1.iter().copied()));
            columns.push(Arc::new(FixedSizeListArray::try_new(
                item_field(DataType::Float64, false),
                k as i32,
                Arc::new(values),
                None,
            )?));
        }
        Ok(RecordBatch::try_new(score_schema(k as i32), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let (id, dataset, vocabulary, scorer) =
            (c.str("scenario_id")?, c.str("dataset")?, c.str("vocabulary_id")?, c.str("scorer")?);
        let closed: Vec<&Float64Array> =
            METRIC_NAMES.iter().map(|m| c.f64(&format!("pdm_closed_{m}"))).collect::<Result<_, _>>()?;
        let lists: Vec<(&FixedSizeListArray, &Float64Array)> = METRIC_NAMES
            .iter()
            .map(|m| {
                let bad = || SchemaError::Column { table: Self::NAME, column: m.to_string() };
                let list = batch
                    .column_by_name(m)
                    .and_then(|a| a.as_any().downcast_ref::<FixedSizeListArray>())
                    .ok_or_else(bad)?;
                let values = list.values().as_any().downcast_ref::<Float64Array>().ok_or_else(bad)?;
                Ok((list, values))
            })
            .collect::<Result<_, SchemaError>>()?;
        (0..batch.num_rows())
            .map(|i| {
                let pdm_closed = Metrics::from_fn(|name| Ok(closed[metric_index(name)].value(i)))?;
                let trajectories = Metrics::from_fn(|name| {
                    let (list, values) = lists[metric_index(name)];
                    let k = list.value_length() as usize;
                    let start = (list.offset() + i) * k;
                    Ok(values.values()[start..start + k].to_vec())
                })?;
                Ok(PdmScoreRow {
                    scenario_id: id.value(i).to_string(),
                    dataset: dataset.value(i).to_string(),
                    vocabulary_id: vocabulary.value(i).to_string(),
                    scorer: scorer.value(i).to_string(),
                    pdm_closed,
                    trajectories,
                })
            })
            .collect()
    }
}

/// The step-2 verdict of one scenario (`step2_verdicts`).
#[derive(Debug, Clone, PartialEq)]
pub struct Step2VerdictRow {
    pub scenario_id: String,
    pub dataset: String,
    /// The feasibility rule, e.g. `nc_and_dac` (NC = 1 and DAC = 1).
    pub rule: String,
    /// How many vocabulary trajectories satisfy the rule.
    pub feasible_trajectories: u32,
    /// Vocabulary index of the best and worst total score (lowest index on ties).
    pub best_index: u32,
    pub best_score: f64,
    pub worst_index: u32,
    pub worst_score: f64,
    /// Whether the PDM-Closed reference itself satisfies the rule.
    pub pdm_closed_feasible: bool,
    /// At least one trajectory avoids the collision: the scenario joins its dataset.
    pub kept: bool,
}

impl Table for Step2VerdictRow {
    const NAME: &'static str = "step2_verdicts";
    fn schema() -> SchemaRef {
        Arc::new(Schema::new(vec![
            Field::new("scenario_id", DataType::Utf8, false),
            Field::new("dataset", DataType::Utf8, false),
            Field::new("rule", DataType::Utf8, false),
            Field::new("feasible_trajectories", DataType::UInt32, false),
            Field::new("best_index", DataType::UInt32, false),
            Field::new("best_score", DataType::Float64, false),
            Field::new("worst_index", DataType::UInt32, false),
            Field::new("worst_score", DataType::Float64, false),
            Field::new("pdm_closed_feasible", DataType::Boolean, false),
            Field::new("kept", DataType::Boolean, false),
        ]))
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let s = |g: fn(&Self) -> &str| -> ArrayRef { Arc::new(StringArray::from_iter_values(rows.iter().map(g))) };
        let u = |g: fn(&Self) -> u32| -> ArrayRef { Arc::new(UInt32Array::from_iter_values(rows.iter().map(g))) };
        let f = |g: fn(&Self) -> f64| -> ArrayRef { Arc::new(Float64Array::from_iter_values(rows.iter().map(g))) };
        let b = |g: fn(&Self) -> bool| -> ArrayRef {
            Arc::new(arrow::array::BooleanArray::from_iter(rows.iter().map(|r| Some(g(r)))))
        };
        let columns = vec![
            s(|r| &r.scenario_id),
            s(|r| &r.dataset),
            s(|r| &r.rule),
            u(|r| r.feasible_trajectories),
            u(|r| r.best_index),
            f(|r| r.best_score),
            u(|r| r.worst_index),
            f(|r| r.worst_score),
            b(|r| r.pdm_closed_feasible),
            b(|r| r.kept),
        ];
        Ok(RecordBatch::try_new(Self::schema(), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let (id, dataset, rule) = (c.str("scenario_id")?, c.str("dataset")?, c.str("rule")?);
        let (feasible, best, worst) = (c.u32("feasible_trajectories")?, c.u32("best_index")?, c.u32("worst_index")?);
        let (best_score, worst_score) = (c.f64("best_score")?, c.f64("worst_score")?);
        let (closed, kept) = (c.bool("pdm_closed_feasible")?, c.bool("kept")?);
        Ok((0..batch.num_rows())
            .map(|i| Step2VerdictRow {
                scenario_id: id.value(i).to_string(),
                dataset: dataset.value(i).to_string(),
                rule: rule.value(i).to_string(),
                feasible_trajectories: feasible.value(i),
                best_index: best.value(i),
                best_score: best_score.value(i),
                worst_index: worst.value(i),
                worst_score: worst_score.value(i),
                pdm_closed_feasible: closed.value(i),
                kept: kept.value(i),
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{rows_from_parquet, rows_to_parquet};

    fn row(id: &str, k: usize) -> PdmScoreRow {
        let v = |offset: f64| (0..k).map(|i| offset + i as f64 * 0.25).collect::<Vec<_>>();
        PdmScoreRow {
            scenario_id: id.into(),
            dataset: "collision".into(),
            vocabulary_id: "00ff".into(),
            scorer: "navsim_v1_1".into(),
            pdm_closed: Metrics { score: 0.75, progress_raw_m: 31.5, ..Default::default() },
            trajectories: Metrics {
                no_at_fault_collisions: v(0.0),
                drivable_area_compliance: v(1.0),
                driving_direction_compliance: v(2.0),
                time_to_collision_within_bound: v(3.0),
                comfort: v(4.0),
                multiplicative_product: v(5.0),
                progress_raw_m: v(6.0),
                ego_progress: v(7.0),
                score: v(8.0),
            },
        }
    }

    #[test]
    fn score_tensors_round_trip_as_fixed_size_lists() {
        // 70 rows: more than one row group, so list offsets inside a group are exercised.
        let rows: Vec<PdmScoreRow> = (0..70).map(|i| row(&format!("s{i}"), 5)).collect();
        let bytes = rows_to_parquet(&rows).unwrap();
        assert_eq!(rows_from_parquet::<PdmScoreRow>(bytes).unwrap(), rows);
        let empty = rows_to_parquet::<PdmScoreRow>(&[]).unwrap();
        assert!(rows_from_parquet::<PdmScoreRow>(empty).unwrap().is_empty());
    }

    #[test]
    fn a_part_refuses_rows_of_two_vocabulary_sizes() {
        let error = PdmScoreRow::to_batch(&[row("a", 4), row("b", 3)]).unwrap_err();
        assert!(error.to_string().contains("scenario b"), "{error}");
    }

    #[test]
    fn verdicts_round_trip() {
        let rows = vec![Step2VerdictRow {
            scenario_id: "a".into(),
            dataset: "regular".into(),
            rule: "nc_and_dac".into(),
            feasible_trajectories: 17,
            best_index: 3,
            best_score: 0.9,
            worst_index: 0,
            worst_score: 0.0,
            pdm_closed_feasible: true,
            kept: true,
        }];
        assert_eq!(rows_from_parquet::<Step2VerdictRow>(rows_to_parquet(&rows).unwrap()).unwrap(), rows);
    }
}
