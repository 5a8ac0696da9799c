//! `regions`: the map crops the generator shards over, as LCTGen builds them.
//!
//! A region is a square of `2 · half_size_m` around a centre pose on a lane. Its lane vectors
//! are pieces of about `vector_length_m` of the lane centerlines, in the **region frame**: origin
//! at the centre pose, x along its heading, y to the left (metres). Vectors are sorted by the
//! squared distance of their start point to the origin, nearest first, and capped at `S`.

use std::sync::Arc;

use arrow::array::{ArrayRef, BooleanArray, Float64Array, Int64Array, StringArray, UInt32Array};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};

use crate::arrays::{Columns, bool_list_array, i64_list_array, list_type, polyline_array, polyline_type};
use crate::{RecordBatch, SchemaError, Table};

/// One lane vector `(x1, y1, x2, y2)` in the region frame, metres, in driving direction.
pub type LaneVector = [f64; 4];

#[derive(Debug, Clone, PartialEq)]
pub struct RegionRow {
    /// 16 hex digits: the first 8 bytes of the BLAKE3 hash of the map id, centre pose and
    /// lane vectors, so identical crops share an id.
    pub region_id: String,
    pub map_id: String,
    /// Centre pose in the map frame: metres and radians.
    pub center_x: f64,
    pub center_y: f64,
    pub center_heading: f64,
    /// Lane the centre pose was taken on.
    pub center_lane_id: i64,
    pub half_size_m: f64,
    pub vector_length_m: f64,
    /// Whether any kept vector belongs to an intersection lane.
    pub has_intersection: bool,
    pub lane_vectors: Vec<LaneVector>,
    /// Lane each vector was cut from (parallel to `lane_vectors`).
    pub lane_vector_lane_ids: Vec<i64>,
    /// Whether that lane is an intersection lane (parallel to `lane_vectors`).
    pub lane_vector_in_intersection: Vec<bool>,
}

impl Table for RegionRow {
    const NAME: &'static str = "regions";
    const ROW_GROUP_ROWS: usize = 1024;
    fn schema() -> SchemaRef {
        Arc::new(Schema::new(vec![
            Field::new("region_id", DataType::Utf8, false),
            Field::new("map_id", DataType::Utf8, false),
            Field::new("center_x", DataType::Float64, false),
            Field::new("center_y", DataType::Float64, false),
            Field::new("center_heading", DataType::Float64, false),
            Field::new("center_lane_id", DataType::Int64, false),
            Field::new("half_size_m", DataType::Float64, false),
            Field::new("vector_length_m", DataType::Float64, false),
            Field::new("has_intersection", DataType::Boolean, false),
            Field::new("num_lane_vectors", DataType::UInt32, false),
            Field::new("lane_vectors", polyline_type(4), false),
            Field::new("lane_vector_lane_ids", list_type(DataType::Int64), false),
            Field::new("lane_vector_in_intersection", list_type(DataType::Boolean), false),
        ]))
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let f = |g: fn(&RegionRow) -> f64| -> ArrayRef { Arc::new(Float64Array::from_iter_values(rows.iter().map(g))) };
        let columns: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from_iter_values(rows.iter().map(|r| &r.region_id))),
            Arc::new(StringArray::from_iter_values(rows.iter().map(|r| &r.map_id))),
            f(|r| r.center_x),
            f(|r| r.center_y),
            f(|r| r.center_heading),
            Arc::new(Int64Array::from_iter_values(rows.iter().map(|r| r.center_lane_id))),
            f(|r| r.half_size_m),
            f(|r| r.vector_length_m),
            Arc::new(BooleanArray::from_iter(rows.iter().map(|r| Some(r.has_intersection)))),
            Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.lane_vectors.len() as u32))),
            polyline_array::<4>(&rows.iter().map(|r| r.lane_vectors.as_slice()).collect::<Vec<_>>()),
            i64_list_array(&rows.iter().map(|r| r.lane_vector_lane_ids.as_slice()).collect::<Vec<_>>()),
            bool_list_array(&rows.iter().map(|r| r.lane_vector_in_intersection.as_slice()).collect::<Vec<_>>()),
        ];
        Ok(RecordBatch::try_new(Self::schema(), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let (id, map_id) = (c.str("region_id")?, c.str("map_id")?);
        let (x, y, h) = (c.f64("center_x")?, c.f64("center_y")?, c.f64("center_heading")?);
        let (lane, half, vlen) = (c.i64("center_lane_id")?, c.f64("half_size_m")?, c.f64("vector_length_m")?);
        let inter = c.bool("has_intersection")?;
        let vectors = c.polylines::<4>("lane_vectors")?;
        let lane_ids = c.i64_lists("lane_vector_lane_ids")?;
        let in_inter = c.bool_lists("lane_vector_in_intersection")?;
        Ok(vectors
            .into_iter()
            .zip(lane_ids)
            .zip(in_inter)
            .enumerate()
            .map(|(i, ((lane_vectors, lane_vector_lane_ids), lane_vector_in_intersection))| RegionRow {
                region_id: id.value(i).to_string(),
                map_id: map_id.value(i).to_string(),
                center_x: x.value(i),
                center_y: y.value(i),
                center_heading: h.value(i),
                center_lane_id: lane.value(i),
                half_size_m: half.value(i),
                vector_length_m: vlen.value(i),
                has_intersection: inter.value(i),
                lane_vectors,
                lane_vector_lane_ids,
                lane_vector_in_intersection,
            })
            .collect())
    }
}
