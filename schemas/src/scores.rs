//! `pdm_scores` and `step2_verdicts`: step 2, every vocabulary trajectory simulated and scored.
//!
//! One `pdm_scores` row holds, for one scenario, the PDM sub-scores of all k trajectories of
//! the vocabulary as `FixedSizeList<Float64, k>` columns (entry i is vocabulary entry i), the
//! same numbers for the PDM-Closed reference the batch was normalised with (`[PDM-Closed,
//! trajectory 0 … k−1]`, NAVSIM's batch scoring as Hydra does it), and the aggregation the run
//! used. Totals (the multiplicative product, EP and the PDM score) are not stored: they are a
//! pure function of these columns (`operators::score_totals` in Rust, the `pdm_totals` DuckDB
//! macro of `docs/sql/pdm_totals.sql`), so a row costs 6 tensors instead of 9 and a new formula
//! never disagrees with a stored total.
//!
//! Runs with NAVSIM v2's extended score (`scorer.formula = "navsim_v2_epdms"`) add four
//! tensors, traffic-light compliance, lane keeping, history comfort and two-frame extended
//! comfort; they are NULL in rows of v1 formulas (not scored), and EC is NULL where the scene has
//! no previous frame (its weight then drops out of the total, as NAVSIM's one-stage scoring does).

use std::sync::Arc;

use arrow::array::{Array, ArrayRef, BooleanArray, FixedSizeListArray, Float64Array, StringArray, UInt32Array};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};
use parquet::basic::Encoding;
use parquet::file::properties::WriterPropertiesBuilder;
use parquet::schema::types::ColumnPath;

use crate::arrays::{Columns, item_field};
use crate::{RecordBatch, SchemaError, Table};

/// The six sub-scores kept per trajectory, generic over one value (`f64`) or all k (`Vec<f64>`).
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
    /// Progress along the route centerline in metres before the multiplicative mask.
    pub progress_raw_m: T,
}

const METRIC_NAMES: [&str; 6] = [
    "no_at_fault_collisions",
    "drivable_area_compliance",
    "driving_direction_compliance",
    "time_to_collision_within_bound",
    "comfort",
    "progress_raw_m",
];

/// The one continuous tensor: its doubles compress best split into byte planes (Parquet's
/// BYTE_STREAM_SPLIT: sign and exponent bytes of progress in metres repeat, the mantissa's
/// low bytes do not), 53 KB instead of 64 KB per row at k = 8192 after zstd, losslessly.
/// The discrete sub-scores take three values at most: dictionary and run-length encoding keep
/// each under 1 KB per row, as a byte would.
const CONTINUOUS_METRIC: &str = "progress_raw_m";

/// NAVSIM v2's sub-scores, generic like [`Metrics`]; each is 1 or 0.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ExtendedMetrics<T> {
    /// TLC: the ego stays off every red on-route connector.
    pub traffic_light_compliance: T,
    /// LK: the ego is not off the centerline by more than 0.5 m for 2 s outside intersections.
    pub lane_keeping: T,
    /// HC: v2's comfort checks on the recorded ego past followed by the plan.
    pub history_comfort: T,
    /// EC: the plan against the same plan made 0.5 s earlier; `None` where the scene has no
    /// previous frame (and always for PDM-Closed, whose earlier plan is not made).
    pub two_frame_extended_comfort: Option<T>,
}

const EXTENDED_NAMES: [&str; 4] =
    ["traffic_light_compliance", "lane_keeping", "history_comfort", "two_frame_extended_comfort"];

impl<T> ExtendedMetrics<T> {
    /// Column names in table order, with the field each one holds (EC may be absent).
    pub fn named(&self) -> [(&'static str, Option<&T>); 4] {
        [
            ("traffic_light_compliance", Some(&self.traffic_light_compliance)),
            ("lane_keeping", Some(&self.lane_keeping)),
            ("history_comfort", Some(&self.history_comfort)),
            ("two_frame_extended_comfort", self.two_frame_extended_comfort.as_ref()),
        ]
    }
}

impl<T> Metrics<T> {
    /// Column names in table order, with the field each one holds.
    pub fn named(&self) -> [(&'static str, &T); 6] {
        [
            ("no_at_fault_collisions", &self.no_at_fault_collisions),
            ("drivable_area_compliance", &self.drivable_area_compliance),
            ("driving_direction_compliance", &self.driving_direction_compliance),
            ("time_to_collision_within_bound", &self.time_to_collision_within_bound),
            ("comfort", &self.comfort),
            ("progress_raw_m", &self.progress_raw_m),
        ]
    }

    fn from_fn(mut value: impl FnMut(usize) -> T) -> Self {
        Self {
            no_at_fault_collisions: value(0),
            drivable_area_compliance: value(1),
            driving_direction_compliance: value(2),
            time_to_collision_within_bound: value(3),
            comfort: value(4),
            progress_raw_m: value(5),
        }
    }
}

/// How a row's sub-scores combine into totals: the run's formula with its overrides applied,
/// stored beside the tensors so that a reader derives exactly the run's totals.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Aggregation {
    pub progress_weight: f64,
    pub ttc_weight: f64,
    pub comfort_weight: f64,
    /// Weight of DDC in the weighted average (used only where DDC is not multiplicative).
    pub ddc_weight: f64,
    /// DDC multiplies the score (NAVSIM v1.0, the paper) instead of being weighted.
    pub ddc_multiplicative: bool,
    /// Below this best masked progress (metres) EP is 1 for every admissible trajectory.
    pub ep_threshold_m: f64,
    /// NAVSIM v2's aggregation (EPDMS): the product NC·DAC·TLC·DDC, EP clipped to [0, 1], the
    /// weighted sum of EP, TTC, LK, HC and EC (C and `ddc_weight` unused).
    pub extended: bool,
    pub lane_keeping_weight: f64,
    pub history_comfort_weight: f64,
    pub two_frame_extended_comfort_weight: f64,
}

const AGGREGATION_WEIGHTS: [&str; 8] = [
    "progress_weight",
    "ttc_weight",
    "comfort_weight",
    "ddc_weight",
    "ep_threshold_m",
    "lane_keeping_weight",
    "history_comfort_weight",
    "two_frame_extended_comfort_weight",
];

impl Aggregation {
    fn weights(&self) -> [f64; 8] {
        [
            self.progress_weight,
            self.ttc_weight,
            self.comfort_weight,
            self.ddc_weight,
            self.ep_threshold_m,
            self.lane_keeping_weight,
            self.history_comfort_weight,
            self.two_frame_extended_comfort_weight,
        ]
    }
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
    /// The scorer formula the sub-scores were simulated under: `navsim_v1_1`, `navsim_v1_0` or
    /// `paper` (v1.0's DDC differs in simulation; the others only in aggregation).
    pub scorer: String,
    /// How the totals are derived.
    pub aggregation: Aggregation,
    /// The PDM-Closed reference trajectory's sub-scores (`pdm_closed_<metric>` columns).
    pub pdm_closed: Metrics<f64>,
    /// PDM-Closed's PDM score in its batch under the run's aggregation: derivable from the
    /// other columns (`operators::score_totals`), stored because it is one number per row and
    /// readers comparing a scenario with its reference want it without the derivation.
    pub pdm_closed_score: f64,
    /// Every vocabulary trajectory's sub-scores, k values per column.
    pub trajectories: Metrics<Vec<f64>>,
    /// v2's sub-scores of PDM-Closed and of every trajectory (EPDMS runs only).
    pub pdm_closed_extended: Option<ExtendedMetrics<f64>>,
    pub extended: Option<ExtendedMetrics<Vec<f64>>>,
}

impl PdmScoreRow {
    pub fn vocabulary_size(&self) -> usize {
        self.trajectories.progress_raw_m.len()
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
    fields.extend(AGGREGATION_WEIGHTS.iter().map(|w| Field::new(*w, DataType::Float64, false)));
    fields.push(Field::new("ddc_multiplicative", DataType::Boolean, false));
    fields.push(Field::new("extended_metrics", DataType::Boolean, false));
    fields.extend(METRIC_NAMES.iter().map(|m| Field::new(format!("pdm_closed_{m}"), DataType::Float64, false)));
    fields.extend(EXTENDED_NAMES.iter().map(|m| Field::new(format!("pdm_closed_{m}"), DataType::Float64, true)));
    fields.push(Field::new("pdm_closed_score", DataType::Float64, false));
    let list = || DataType::FixedSizeList(item_field(DataType::Float64, false), k);
    fields.extend(METRIC_NAMES.iter().map(|m| Field::new(*m, list(), false)));
    fields.extend(EXTENDED_NAMES.iter().map(|m| Field::new(*m, list(), true)));
    Arc::new(Schema::new(fields))
}

impl Table for PdmScoreRow {
    const NAME: &'static str = "pdm_scores";
    // A row of the 8192 vocabulary holds 6 × 8192 doubles (0.4 MB): keep row groups small.
    const ROW_GROUP_ROWS: usize = 64;
    /// The schema of an empty part; a part with rows takes k from them (every row of a part
    /// has the same k, `to_batch` checks it).
    fn schema() -> SchemaRef {
        score_schema(0)
    }
    fn tune_writer(builder: WriterPropertiesBuilder) -> WriterPropertiesBuilder {
        let path = ColumnPath::from(vec![CONTINUOUS_METRIC.to_string(), "list".into(), "item".into()]);
        builder
            .set_column_dictionary_enabled(path.clone(), false)
            .set_column_encoding(path, Encoding::BYTE_STREAM_SPLIT)
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let k = rows.first().map_or(0, |r| r.vocabulary_size());
        for row in rows {
            let extended = row.extended.iter().flat_map(|e| e.named()).filter_map(|(name, v)| Some((name, v?)));
            for (name, values) in row.trajectories.named().into_iter().chain(extended) {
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
        for w in 0..AGGREGATION_WEIGHTS.len() {
            columns.push(Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.aggregation.weights()[w]))));
        }
        columns.push(Arc::new(BooleanArray::from_iter(rows.iter().map(|r| Some(r.aggregation.ddc_multiplicative)))));
        columns.push(Arc::new(BooleanArray::from_iter(rows.iter().map(|r| Some(r.aggregation.extended)))));
        for m in 0..METRIC_NAMES.len() {
            columns.push(Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| *r.pdm_closed.named()[m].1))));
        }
        for m in 0..EXTENDED_NAMES.len() {
            columns.push(Arc::new(Float64Array::from_iter(
                rows.iter().map(|r| r.pdm_closed_extended.as_ref().and_then(|e| e.named()[m].1.copied())),
            )));
        }
        columns.push(Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.pdm_closed_score))));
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
        for m in 0..EXTENDED_NAMES.len() {
            // A row without the tensor is a null list; its k slots are filled with NaN, unread.
            fn tensor(r: &PdmScoreRow, m: usize) -> Option<&Vec<f64>> {
                r.extended.as_ref().and_then(|e| e.named()[m].1)
            }
            let values = Float64Array::from_iter_values(rows.iter().flat_map(|r| match tensor(r, m) {
                Some(values) => values.clone(),
                None => vec![f64::NAN; k],
            }));
            let validity =
                arrow::buffer::NullBuffer::from(rows.iter().map(|r| tensor(r, m).is_some()).collect::<Vec<_>>());
            columns.push(Arc::new(FixedSizeListArray::try_new(
                item_field(DataType::Float64, false),
                k as i32,
                Arc::new(values),
                Some(validity),
            )?));
        }
        Ok(RecordBatch::try_new(score_schema(k as i32), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let (id, dataset, vocabulary, scorer) =
            (c.str("scenario_id")?, c.str("dataset")?, c.str("vocabulary_id")?, c.str("scorer")?);
        let weights: Vec<&Float64Array> = AGGREGATION_WEIGHTS.iter().map(|w| c.f64(w)).collect::<Result<_, _>>()?;
        let multiplicative = c.bool("ddc_multiplicative")?;
        let extended = c.bool("extended_metrics")?;
        let closed: Vec<&Float64Array> =
            METRIC_NAMES.iter().map(|m| c.f64(&format!("pdm_closed_{m}"))).collect::<Result<_, _>>()?;
        let closed_extended: Vec<&Float64Array> =
            EXTENDED_NAMES.iter().map(|m| c.f64(&format!("pdm_closed_{m}"))).collect::<Result<_, _>>()?;
        let closed_score = c.f64("pdm_closed_score")?;
        let lists: Vec<(&FixedSizeListArray, &Float64Array)> = METRIC_NAMES
            .iter()
            .chain(EXTENDED_NAMES.iter())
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
        let tensor = |m: usize, i: usize| -> Option<Vec<f64>> {
            let (list, values) = lists[m];
            let k = list.value_length() as usize;
            let start = (list.offset() + i) * k;
            list.is_valid(i).then(|| values.values()[start..start + k].to_vec())
        };
        let scalar = |m: usize, i: usize| closed_extended[m].is_valid(i).then(|| closed_extended[m].value(i));
        let extended_of = |i: usize| -> Result<Option<ExtendedPair>, SchemaError> {
            if !extended.value(i) {
                return Ok(None);
            }
            let n = METRIC_NAMES.len();
            let missing = |column: &str| SchemaError::Shape {
                table: Self::NAME,
                message: format!("row {i}: an extended (EPDMS) row without `{column}`"),
            };
            let closed = ExtendedMetrics {
                traffic_light_compliance: scalar(0, i).ok_or_else(|| missing("pdm_closed_traffic_light_compliance"))?,
                lane_keeping: scalar(1, i).ok_or_else(|| missing("pdm_closed_lane_keeping"))?,
                history_comfort: scalar(2, i).ok_or_else(|| missing("pdm_closed_history_comfort"))?,
                two_frame_extended_comfort: scalar(3, i),
            };
            let trajectories = ExtendedMetrics {
                traffic_light_compliance: tensor(n, i).ok_or_else(|| missing("traffic_light_compliance"))?,
                lane_keeping: tensor(n + 1, i).ok_or_else(|| missing("lane_keeping"))?,
                history_comfort: tensor(n + 2, i).ok_or_else(|| missing("history_comfort"))?,
                two_frame_extended_comfort: tensor(n + 3, i),
            };
            Ok(Some((closed, trajectories)))
        };
        (0..batch.num_rows())
            .map(|i| {
                let (pdm_closed_extended, extended_tensors) = extended_of(i)?.unzip();
                Ok(PdmScoreRow {
                    scenario_id: id.value(i).to_string(),
                    dataset: dataset.value(i).to_string(),
                    vocabulary_id: vocabulary.value(i).to_string(),
                    scorer: scorer.value(i).to_string(),
                    aggregation: Aggregation {
                        progress_weight: weights[0].value(i),
                        ttc_weight: weights[1].value(i),
                        comfort_weight: weights[2].value(i),
                        ddc_weight: weights[3].value(i),
                        ep_threshold_m: weights[4].value(i),
                        ddc_multiplicative: multiplicative.value(i),
                        extended: extended.value(i),
                        lane_keeping_weight: weights[5].value(i),
                        history_comfort_weight: weights[6].value(i),
                        two_frame_extended_comfort_weight: weights[7].value(i),
                    },
                    pdm_closed: Metrics::from_fn(|m| closed[m].value(i)),
                    pdm_closed_score: closed_score.value(i),
                    trajectories: Metrics::from_fn(|m| tensor(m, i).unwrap_or_default()),
                    pdm_closed_extended,
                    extended: extended_tensors,
                })
            })
            .collect()
    }
}

/// PDM-Closed's and the trajectories' v2 sub-scores of one row.
type ExtendedPair = (ExtendedMetrics<f64>, ExtendedMetrics<Vec<f64>>);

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
            aggregation: Aggregation {
                progress_weight: 5.0,
                ttc_weight: 5.0,
                comfort_weight: 2.0,
                ddc_weight: 0.0,
                ddc_multiplicative: true,
                ep_threshold_m: 0.1,
                ..Default::default()
            },
            pdm_closed: Metrics { comfort: 0.5, progress_raw_m: 31.5, ..Default::default() },
            pdm_closed_score: 0.75,
            trajectories: Metrics {
                no_at_fault_collisions: v(0.0),
                drivable_area_compliance: v(1.0),
                driving_direction_compliance: v(2.0),
                time_to_collision_within_bound: v(3.0),
                comfort: v(4.0),
                progress_raw_m: v(6.0).into_iter().map(|p| p / 3.0).collect(),
            },
            pdm_closed_extended: None,
            extended: None,
        }
    }

    /// A row of an EPDMS run, EC present or not.
    fn extended_row(id: &str, k: usize, with_previous_frame: bool) -> PdmScoreRow {
        let mut r = row(id, k);
        r.scorer = "navsim_v2_epdms".into();
        r.aggregation.extended = true;
        let v = |offset: f64| (0..k).map(|i| ((i as f64 + offset) % 2.0).floor()).collect::<Vec<_>>();
        r.pdm_closed_extended = Some(ExtendedMetrics {
            traffic_light_compliance: 1.0,
            lane_keeping: 0.0,
            history_comfort: 1.0,
            two_frame_extended_comfort: None,
        });
        r.extended = Some(ExtendedMetrics {
            traffic_light_compliance: v(0.0),
            lane_keeping: v(1.0),
            history_comfort: v(0.5),
            two_frame_extended_comfort: with_previous_frame.then(|| v(1.5)),
        });
        r
    }

    #[test]
    fn extended_tensors_round_trip_null_where_absent() {
        let rows = vec![extended_row("a", 6, true), extended_row("b", 6, false), row("c", 6)];
        let bytes = rows_to_parquet(&rows).unwrap();
        assert_eq!(rows_from_parquet::<PdmScoreRow>(bytes).unwrap(), rows);
        // An EPDMS row that lost a tensor is refused, not read as unscored.
        let mut broken = extended_row("d", 6, true);
        broken.aggregation.extended = true;
        broken.extended = None;
        let bytes = rows_to_parquet(&[broken]).unwrap();
        let error = rows_from_parquet::<PdmScoreRow>(bytes).unwrap_err();
        assert!(error.to_string().contains("traffic_light_compliance"), "{error}");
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
    fn progress_is_written_byte_stream_split_and_the_discrete_scores_dictionary_encoded() {
        use parquet::file::reader::{FileReader, SerializedFileReader};
        let bytes = rows_to_parquet(&[row("a", 300), row("b", 300)]).unwrap();
        let reader = SerializedFileReader::new(bytes).unwrap();
        let group = reader.metadata().row_group(0);
        let encodings = |column: &str| {
            let chunk = (0..group.num_columns())
                .map(|c| group.column(c))
                .find(|chunk| chunk.column_path().string() == format!("{column}.list.item"))
                .unwrap_or_else(|| panic!("no column {column}"));
            chunk.encodings().collect::<Vec<_>>()
        };
        let progress = encodings("progress_raw_m");
        assert!(progress.contains(&Encoding::BYTE_STREAM_SPLIT), "{progress:?}");
        assert!(!progress.contains(&Encoding::RLE_DICTIONARY), "{progress:?}");
        let nc = encodings("no_at_fault_collisions");
        assert!(nc.contains(&Encoding::RLE_DICTIONARY), "{nc:?}");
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
