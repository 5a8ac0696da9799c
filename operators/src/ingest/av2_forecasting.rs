//! Argoverse 2 motion-forecasting scenarios (`scenario_*.parquet`): 11 s at 10 Hz, one row per
//! track and timestep, positions, headings and velocities in the city frame. The ego is the
//! track `AV`. The format has no box sizes; tracks get the typical size of their type
//! ([`default_size`]).

use arrow::array::{Array, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray};
use bytes::Bytes;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use schemas::{ErrorRow, SceneRow};

use super::object_types::{EGO, default_size, from_av2_forecasting};
use super::tracks::{Observation, TrackSet};
use super::{Problems, valid_coordinate};

/// Track id of the autonomous vehicle in AV2 forecasting scenarios.
pub const AV_TRACK_ID: &str = "AV";
/// AV2 forecasting scenarios are sampled at 10 Hz.
pub const DT_S: f64 = 0.1;
/// Timesteps above this are treated as corrupt (scenarios have 110).
const MAX_STEPS: i64 = 10_000;

fn column<'a, T: 'static>(batch: &'a RecordBatch, name: &str, file: &str) -> Result<&'a T, ErrorRow> {
    batch
        .column_by_name(name)
        .and_then(|c| c.as_any().downcast_ref::<T>())
        .ok_or_else(|| Problems::file_error(file, format!("missing column `{name}` or it has the wrong type")))
}

pub fn parse(bytes: &[u8], source_file: &str, map_id: &str) -> Result<(SceneRow, Vec<ErrorRow>), ErrorRow> {
    // The Parquet decoder is not guaranteed panic-free on corrupt input; a corrupt file must
    // become an `errors` row.
    std::panic::catch_unwind(|| parse_unguarded(bytes, source_file, map_id)).unwrap_or_else(|_| {
        Err(Problems::file_error(source_file, "corrupt Parquet file: the decoder failed on its structure"))
    })
}

fn parse_unguarded(bytes: &[u8], source_file: &str, map_id: &str) -> Result<(SceneRow, Vec<ErrorRow>), ErrorRow> {
    let file_error = |m: String| Problems::file_error(source_file, m);
    let reader = ParquetRecordBatchReaderBuilder::try_new(Bytes::copy_from_slice(bytes))
        .and_then(|b| b.build())
        .map_err(|e| file_error(format!("not a readable Parquet file: {e}")))?;
    let mut problems = Problems::new(source_file);
    let mut set = TrackSet::default();
    let mut scenario_id = None;
    let mut max_step = 0usize;
    for batch in reader {
        let batch = batch.map_err(|e| file_error(format!("cannot decode a row group: {e}")))?;
        let track = column::<StringArray>(&batch, "track_id", source_file)?;
        let kind = column::<StringArray>(&batch, "object_type", source_file)?;
        let step = column::<Int64Array>(&batch, "timestep", source_file)?;
        let f = |n| column::<Float64Array>(&batch, n, source_file);
        let (x, y, h, vx, vy) = (f("position_x")?, f("position_y")?, f("heading")?, f("velocity_x")?, f("velocity_y")?);
        let scenario = column::<StringArray>(&batch, "scenario_id", source_file)?;
        let _observed = column::<BooleanArray>(&batch, "observed", source_file).ok();
        for i in 0..batch.num_rows() {
            if scenario_id.is_none() && scenario.is_valid(i) {
                scenario_id = Some(scenario.value(i).to_string());
            }
            let key = format!("row {i}");
            if track.is_null(i) || kind.is_null(i) || step.is_null(i) {
                problems.report(key, "null track_id, object_type or timestep");
                continue;
            }
            let s = step.value(i);
            if !(0..MAX_STEPS).contains(&s) {
                problems.report(key, format!("timestep {s} out of range"));
                continue;
            }
            let values = [x.value(i), y.value(i), h.value(i), vx.value(i), vy.value(i)];
            if !values.iter().all(|v| valid_coordinate(*v)) {
                problems.report(format!("track {} step {s}", track.value(i)), "non-finite or out-of-range state");
                continue;
            }
            let id = track.value(i);
            let object_type = if id == AV_TRACK_ID { EGO } else { from_av2_forecasting(kind.value(i)) };
            max_step = max_step.max(s as usize);
            set.observe(
                id,
                object_type,
                kind.value(i),
                default_size(object_type),
                Observation {
                    step: s as usize,
                    x: values[0],
                    y: values[1],
                    heading: values[2],
                    velocity: Some((values[3], values[4])),
                },
            );
        }
    }
    if set.is_empty() {
        return Err(file_error("no valid track rows".into()));
    }
    let step_time_s: Vec<f64> = (0..=max_step).map(|k| k as f64 * DT_S).collect();
    let tracks = set.into_tracks(&step_time_s);
    let ego_index = tracks
        .iter()
        .position(|t| t.track_id == AV_TRACK_ID)
        .ok_or_else(|| file_error(format!("no `{AV_TRACK_ID}` track: cannot tell the ego")))?
        as i32;
    let name = scenario_id.unwrap_or_else(|| source_file.to_string());
    Ok((
        SceneRow {
            scene_id: format!("av2_forecasting:{name}"),
            map_id: map_id.to_string(),
            source: "av2_forecasting".into(),
            source_file: source_file.to_string(),
            dt_s: DT_S,
            num_steps: step_time_s.len() as u32,
            start_time_s: 0.0,
            step_time_s,
            ego_index,
            tracks,
        },
        problems.errors,
    ))
}
