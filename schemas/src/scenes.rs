//! `scenes`: real logged scenes, one row per scene with every track as a nested struct.
//!
//! All tracks of a scene share one time grid of `num_steps` steps; a track's per-step lists
//! have exactly `num_steps` entries and `valid` says where the object was observed. Positions
//! are box centres in the map frame of `map_id`.

use std::sync::Arc;

use arrow::array::{
    Array, ArrayRef, BooleanArray, Float64Array, Int32Array, ListArray, StringArray, StructArray, UInt32Array,
};
use arrow::buffer::OffsetBuffer;
use arrow::datatypes::{DataType, Field, Fields, Schema, SchemaRef};

use crate::arrays::{Columns, bool_list_array, f64_list_array, item_field, list_type, read_lists};
use crate::{RecordBatch, SchemaError, Table};

/// One object's track inside a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackRow {
    /// Id in the source (AV2 track uuid, CommonRoad obstacle id); the ego is `ego`.
    pub track_id: String,
    /// Canonical type, as nuPlan names them: `VEHICLE`, `PEDESTRIAN`, `BICYCLE`, `EGO`,
    /// `TRAFFIC_CONE`, `BARRIER`, `CZONE_SIGN`, `GENERIC_OBJECT`.
    pub object_type: String,
    /// The category string of the source (e.g. AV2 `BOX_TRUCK`, CommonRoad `car`).
    pub source_category: String,
    /// Box size in metres (the first observation's where the source varies it).
    pub length_m: f64,
    pub width_m: f64,
    pub height_m: f64,
    /// Box centre per step, map frame, metres. 0 where not valid.
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// Box heading per step, radians in (−π, π], counter-clockwise from the frame's x axis.
    pub heading: Vec<f64>,
    /// Velocity per step in the map frame, m/s (given by the source, or by central finite
    /// differences of positions where it gives none).
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub valid: Vec<bool>,
}

/// One logged scene (`scenes`).
#[derive(Debug, Clone, PartialEq)]
pub struct SceneRow {
    /// `<source>:<log or scenario name>`.
    pub scene_id: String,
    pub map_id: String,
    /// `av2_sensor_feather`, `av2_sensor_csv`, `av2_forecasting` or `commonroad`.
    pub source: String,
    pub source_file: String,
    /// Nominal step length in seconds (0.1 for 10 Hz logs).
    pub dt_s: f64,
    pub num_steps: u32,
    /// Time of step 0 in the source's clock, seconds (AV2: GPS-epoch ns / 1e9; CommonRoad: 0).
    pub start_time_s: f64,
    /// Time of each step relative to step 0, seconds (real log timestamps jitter around k·dt).
    pub step_time_s: Vec<f64>,
    /// Index into `tracks` of the ego: the recording vehicle where the log has one, otherwise the
    /// vehicle chosen at ingest (see the adapter's doc).
    pub ego_index: i32,
    pub tracks: Vec<TrackRow>,
}

fn track_fields() -> Fields {
    Fields::from(vec![
        Field::new("track_id", DataType::Utf8, false),
        Field::new("object_type", DataType::Utf8, false),
        Field::new("source_category", DataType::Utf8, false),
        Field::new("length_m", DataType::Float64, false),
        Field::new("width_m", DataType::Float64, false),
        Field::new("height_m", DataType::Float64, false),
        Field::new("x", list_type(DataType::Float64), false),
        Field::new("y", list_type(DataType::Float64), false),
        Field::new("heading", list_type(DataType::Float64), false),
        Field::new("vx", list_type(DataType::Float64), false),
        Field::new("vy", list_type(DataType::Float64), false),
        Field::new("valid", list_type(DataType::Boolean), false),
    ])
}

/// The `List<Struct<track>>` type of a `tracks` column (shared by `scenes` and `candidates`).
pub fn tracks_type() -> DataType {
    list_type(DataType::Struct(track_fields()))
}

/// Encodes one list of tracks per row as a `tracks` column.
pub fn tracks_list_array(rows: &[&[TrackRow]]) -> Result<ListArray, SchemaError> {
    let tracks: Vec<&TrackRow> = rows.iter().flat_map(|r| r.iter()).collect();
    let series =
        |f: fn(&TrackRow) -> &Vec<f64>| f64_list_array(&tracks.iter().map(|t| f(t).as_slice()).collect::<Vec<_>>());
    let track_columns: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from_iter_values(tracks.iter().map(|t| &t.track_id))),
        Arc::new(StringArray::from_iter_values(tracks.iter().map(|t| &t.object_type))),
        Arc::new(StringArray::from_iter_values(tracks.iter().map(|t| &t.source_category))),
        Arc::new(Float64Array::from_iter_values(tracks.iter().map(|t| t.length_m))),
        Arc::new(Float64Array::from_iter_values(tracks.iter().map(|t| t.width_m))),
        Arc::new(Float64Array::from_iter_values(tracks.iter().map(|t| t.height_m))),
        series(|t| &t.x),
        series(|t| &t.y),
        series(|t| &t.heading),
        series(|t| &t.vx),
        series(|t| &t.vy),
        bool_list_array(&tracks.iter().map(|t| t.valid.as_slice()).collect::<Vec<_>>()),
    ];
    let track_struct = StructArray::try_new(track_fields(), track_columns, None)?;
    Ok(ListArray::try_new(
        item_field(DataType::Struct(track_fields()), false),
        OffsetBuffer::from_lengths(rows.iter().map(|r| r.len())),
        Arc::new(track_struct),
        None,
    )?)
}

/// Decodes a `tracks` column into one list of tracks per row.
pub fn read_tracks_list(table: &'static str, list: &ListArray) -> Result<Vec<Vec<TrackRow>>, SchemaError> {
    let bad = |column: &str| SchemaError::Column { table, column: column.into() };
    let st = list.values().as_any().downcast_ref::<StructArray>().ok_or_else(|| bad("tracks"))?;
    let sub = RecordBatch::from(st.clone());
    let t = Columns::new(table, &sub);
    let (tid, ty, cat) = (t.str("track_id")?, t.str("object_type")?, t.str("source_category")?);
    let (len, wid, hei) = (t.f64("length_m")?, t.f64("width_m")?, t.f64("height_m")?);
    let (x, y, h, vx, vy) =
        (t.f64_lists("x")?, t.f64_lists("y")?, t.f64_lists("heading")?, t.f64_lists("vx")?, t.f64_lists("vy")?);
    let valid =
        read_lists::<BooleanArray, bool>(t.list("valid")?, |a, i| a.value(i)).ok_or_else(|| bad("tracks.valid"))?;
    let mut all_tracks: Vec<TrackRow> = Vec::with_capacity(st.len());
    let mut series = x.into_iter().zip(y).zip(h).zip(vx).zip(vy).zip(valid);
    for i in 0..st.len() {
        let (((((x, y), heading), vx), vy), valid) = series.next().ok_or_else(|| bad("tracks"))?;
        all_tracks.push(TrackRow {
            track_id: tid.value(i).to_string(),
            object_type: ty.value(i).to_string(),
            source_category: cat.value(i).to_string(),
            length_m: len.value(i),
            width_m: wid.value(i),
            height_m: hei.value(i),
            x,
            y,
            heading,
            vx,
            vy,
            valid,
        });
    }
    let offsets = list.value_offsets();
    let base = offsets[0] as usize;
    Ok((0..list.len())
        .map(|i| all_tracks[offsets[i] as usize - base..offsets[i + 1] as usize - base].to_vec())
        .collect())
}

impl Table for SceneRow {
    const NAME: &'static str = "scenes";
    const ROW_GROUP_ROWS: usize = 64;
    fn schema() -> SchemaRef {
        Arc::new(Schema::new(vec![
            Field::new("scene_id", DataType::Utf8, false),
            Field::new("map_id", DataType::Utf8, false),
            Field::new("source", DataType::Utf8, false),
            Field::new("source_file", DataType::Utf8, false),
            Field::new("dt_s", DataType::Float64, false),
            Field::new("num_steps", DataType::UInt32, false),
            Field::new("start_time_s", DataType::Float64, false),
            Field::new("step_time_s", list_type(DataType::Float64), false),
            Field::new("ego_index", DataType::Int32, false),
            Field::new("tracks", tracks_type(), false),
        ]))
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let tracks_list = tracks_list_array(&rows.iter().map(|r| r.tracks.as_slice()).collect::<Vec<_>>())?;
        let columns: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from_iter_values(rows.iter().map(|r| &r.scene_id))),
            Arc::new(StringArray::from_iter_values(rows.iter().map(|r| &r.map_id))),
            Arc::new(StringArray::from_iter_values(rows.iter().map(|r| &r.source))),
            Arc::new(StringArray::from_iter_values(rows.iter().map(|r| &r.source_file))),
            Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.dt_s))),
            Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.num_steps))),
            Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.start_time_s))),
            f64_list_array(&rows.iter().map(|r| r.step_time_s.as_slice()).collect::<Vec<_>>()),
            Arc::new(Int32Array::from_iter_values(rows.iter().map(|r| r.ego_index))),
            Arc::new(tracks_list),
        ];
        Ok(RecordBatch::try_new(Self::schema(), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let bad = |column: &str| SchemaError::Column { table: Self::NAME, column: column.into() };
        let (scene_id, map_id, source, file) =
            (c.str("scene_id")?, c.str("map_id")?, c.str("source")?, c.str("source_file")?);
        let (dt, steps, start) = (c.f64("dt_s")?, c.u32("num_steps")?, c.f64("start_time_s")?);
        let step_time = c.f64_lists("step_time_s")?;
        let ego = batch
            .column_by_name("ego_index")
            .and_then(|a| a.as_any().downcast_ref::<Int32Array>())
            .ok_or_else(|| bad("ego_index"))?;
        let mut tracks = read_tracks_list(Self::NAME, c.list("tracks")?)?.into_iter();
        let mut rows = Vec::with_capacity(batch.num_rows());
        for (i, step_time_s) in step_time.into_iter().enumerate() {
            rows.push(SceneRow {
                scene_id: scene_id.value(i).to_string(),
                map_id: map_id.value(i).to_string(),
                source: source.value(i).to_string(),
                source_file: file.value(i).to_string(),
                dt_s: dt.value(i),
                num_steps: steps.value(i),
                start_time_s: start.value(i),
                step_time_s,
                ego_index: ego.value(i),
                tracks: tracks.next().ok_or_else(|| bad("tracks"))?,
            });
        }
        Ok(rows)
    }
}
