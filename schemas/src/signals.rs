//! `traffic_lights`: signal programs where a format records them, as NAVSIM v2's traffic-light
//! compliance reads them: per intersection lane (nuPlan's lane connector), the light that
//! governs entering it and its cycle.
//!
//! CommonRoad (2020a) gives each light a cycle of colours with durations in time steps, an
//! offset and a direction, and lanelets refer to the lights at their stop line; an intersection's
//! incoming lists its successors to the right, straight on and to the left. A light with
//! direction `left` governs the incoming lanelet's left successors, `straightRight` its straight
//! and right ones, `all` every successor (every successor, too, when the file has no
//! intersection element). Argoverse 2 and Lanelet2 files record no signal states: no rows, and
//! scoring sees no red light.

use std::sync::Arc;

use arrow::array::{
    Array, ArrayRef, BooleanArray, Float64Array, Int64Array, ListArray, ListBuilder, StringArray, StringBuilder,
};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};

use crate::arrays::{Columns, i64_list_array, list_type};
use crate::{RecordBatch, SchemaError, Table};

/// One light governing one intersection lane (`traffic_lights`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrafficLightRow {
    pub map_id: String,
    /// The intersection lane (`lanes.lane_id`) whose entry the light governs.
    pub lane_id: i64,
    /// The light's id in its file.
    pub light_id: i64,
    /// The incoming lane whose stop line holds the light.
    pub stop_lane_id: i64,
    /// CommonRoad's direction: `left`, `straight`, `right`, `leftStraight`, `straightRight`,
    /// `leftRight` or `all`.
    pub direction: String,
    /// The cycle's colours in order (`red`, `redYellow`, `green`, `yellow`, `inactive`) and
    /// their durations in time steps.
    pub cycle_colors: Vec<String>,
    pub cycle_durations_steps: Vec<i64>,
    /// The cycle starts at this time step (CommonRoad's `timeOffset`).
    pub time_offset_steps: i64,
    /// The file's time step, seconds.
    pub dt_s: f64,
    /// A light that is not active shows nothing.
    pub active: bool,
}

impl TrafficLightRow {
    /// The colour at time step `step`: commonroad-io's `get_state_at_time_step`, i.e. the
    /// element holding `(step − offset) mod cycle length`; `None` for an inactive light or an
    /// empty cycle.
    pub fn color_at_step(&self, step: i64) -> Option<&str> {
        let length: i64 = self.cycle_durations_steps.iter().sum();
        if !self.active || length <= 0 {
            return None;
        }
        let mut phase = (step - self.time_offset_steps).rem_euclid(length);
        for (color, duration) in self.cycle_colors.iter().zip(&self.cycle_durations_steps) {
            if phase < *duration {
                return Some(color);
            }
            phase -= duration;
        }
        None
    }

    /// Whether the light is red at `time_s` seconds of its scenario (red and red-yellow both
    /// mean stop; nuPlan has one RED status).
    pub fn is_red_at(&self, time_s: f64) -> bool {
        let step = (time_s / self.dt_s).round() as i64;
        matches!(self.color_at_step(step), Some("red" | "redYellow"))
    }
}

impl Table for TrafficLightRow {
    const NAME: &'static str = "traffic_lights";
    fn schema() -> SchemaRef {
        Arc::new(Schema::new(vec![
            Field::new("map_id", DataType::Utf8, false),
            Field::new("lane_id", DataType::Int64, false),
            Field::new("light_id", DataType::Int64, false),
            Field::new("stop_lane_id", DataType::Int64, false),
            Field::new("direction", DataType::Utf8, false),
            Field::new("cycle_colors", list_type(DataType::Utf8), false),
            Field::new("cycle_durations_steps", list_type(DataType::Int64), false),
            Field::new("time_offset_steps", DataType::Int64, false),
            Field::new("dt_s", DataType::Float64, false),
            Field::new("active", DataType::Boolean, false),
        ]))
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let s = |g: fn(&Self) -> &str| -> ArrayRef { Arc::new(StringArray::from_iter_values(rows.iter().map(g))) };
        let i = |g: fn(&Self) -> i64| -> ArrayRef { Arc::new(Int64Array::from_iter_values(rows.iter().map(g))) };
        let mut colors =
            ListBuilder::new(StringBuilder::new()).with_field(crate::arrays::item_field(DataType::Utf8, false));
        for row in rows {
            for color in &row.cycle_colors {
                colors.values().append_value(color);
            }
            colors.append(true);
        }
        let durations: Vec<&[i64]> = rows.iter().map(|r| r.cycle_durations_steps.as_slice()).collect();
        let columns: Vec<ArrayRef> = vec![
            s(|r| &r.map_id),
            i(|r| r.lane_id),
            i(|r| r.light_id),
            i(|r| r.stop_lane_id),
            s(|r| &r.direction),
            Arc::new(colors.finish()),
            i64_list_array(&durations),
            i(|r| r.time_offset_steps),
            Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.dt_s))),
            Arc::new(BooleanArray::from_iter(rows.iter().map(|r| Some(r.active)))),
        ];
        Ok(RecordBatch::try_new(Self::schema(), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let (map_id, direction) = (c.str("map_id")?, c.str("direction")?);
        let (lane, light, stop) = (c.i64("lane_id")?, c.i64("light_id")?, c.i64("stop_lane_id")?);
        let (offset, dt, active) = (c.i64("time_offset_steps")?, c.f64("dt_s")?, c.bool("active")?);
        let durations = c.i64_lists("cycle_durations_steps")?;
        let colors: &ListArray = c.list("cycle_colors")?;
        let bad = || SchemaError::Column { table: Self::NAME, column: "cycle_colors".into() };
        let color_values = colors.values().as_any().downcast_ref::<StringArray>().ok_or_else(bad)?;
        let offsets = colors.value_offsets();
        Ok((0..batch.num_rows())
            .map(|r| TrafficLightRow {
                map_id: map_id.value(r).to_string(),
                lane_id: lane.value(r),
                light_id: light.value(r),
                stop_lane_id: stop.value(r),
                direction: direction.value(r).to_string(),
                cycle_colors: (offsets[r] as usize..offsets[r + 1] as usize)
                    .map(|k| color_values.value(k).to_string())
                    .collect(),
                cycle_durations_steps: durations[r].clone(),
                time_offset_steps: offset.value(r),
                dt_s: dt.value(r),
                active: active.value(r),
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{rows_from_parquet, rows_to_parquet};

    fn light(offset: i64) -> TrafficLightRow {
        TrafficLightRow {
            map_id: "commonroad:x".into(),
            lane_id: 7,
            light_id: 11,
            stop_lane_id: 3,
            direction: "all".into(),
            cycle_colors: vec!["green".into(), "yellow".into(), "red".into()],
            cycle_durations_steps: vec![2, 3, 2],
            time_offset_steps: offset,
            dt_s: 0.1,
            active: true,
        }
    }

    #[test]
    fn colours_follow_commonroad_io_cycles() {
        // commonroad-io's own unit test: cycle green 2, yellow 3, red 2.
        let l = light(0);
        assert_eq!(l.color_at_step(8), Some("green"));
        assert_eq!(
            (l.color_at_step(5), l.color_at_step(6), l.color_at_step(7)),
            (Some("red"), Some("red"), Some("green"))
        );
        // An offset delays the cycle; steps before it wrap around.
        let shifted = light(3);
        assert_eq!(shifted.color_at_step(3), Some("green"));
        assert_eq!(shifted.color_at_step(2), Some("red"));
        assert!(shifted.is_red_at(0.2) && !shifted.is_red_at(0.3));
        let off = TrafficLightRow { active: false, ..light(0) };
        assert_eq!(off.color_at_step(5), None);
    }

    #[test]
    fn traffic_lights_round_trip() {
        let rows = vec![light(0), TrafficLightRow { cycle_colors: vec![], cycle_durations_steps: vec![], ..light(4) }];
        assert_eq!(rows_from_parquet::<TrafficLightRow>(rows_to_parquet(&rows).unwrap()).unwrap(), rows);
    }
}
