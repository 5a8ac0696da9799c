//! Background agents: every row of z besides the ego and the striker, on a lane vector that
//! agrees with its quadrant, distance bin and direction, clear of every other agent.
//!
//! A placement whose box (padded as SCR pads it) would overlap another agent's at any step —
//! the ego, the striker, another background agent — is drawn again, a few times; an agent with
//! no clear placement is left out, never invented elsewhere.

use schemas::{Point2, RegionRow};

use super::attributes::MAX_LATERAL_OFFSET_M;
use super::motion::{SpeedPlan, agent, drive, smoothstep};
use super::path::LaneGraph;
use super::{DecodedAgent, Draws, LaneDecoder, Role, STEPS, desired_heading};
use crate::fit::motion::{MOVING_MPS, residual_at};
use crate::geom::box_corners;
use crate::z::{Action, AgentVector, Bins, Quadrant, Z};

/// Draws of one background agent before it is left out.
const ATTEMPTS: u64 = 6;
/// Starts closer than this to another agent's start are refused, metres.
const START_SPACING_M: f64 = 7.0;

/// Whether two agents' boxes, padded as SCR pads them, overlap at any step.
pub fn overlaps(a: &DecodedAgent, b: &DecodedAgent) -> bool {
    let pad = crate::scr::PADDING_M;
    (0..STEPS).any(|k| {
        let ca = box_corners(a.x[k], a.y[k], a.heading[k], a.length_m + pad, a.width_m + pad);
        let cb = box_corners(b.x[k], b.y[k], b.heading[k], b.length_m + pad, b.width_m + pad);
        pdm::geometry::convex_intersects(&ca, &cb)
    })
}

impl LaneDecoder {
    /// Places the background agent of z's row `row`, or none when no draw is clear.
    pub(super) fn background_agent(
        &self,
        row: usize,
        z: &Z,
        region: &RegionRow,
        graph: &LaneGraph,
        seed: u64,
        placed: &[DecodedAgent],
    ) -> Option<DecodedAgent> {
        let (a, bins) = (&z.agents[row], z.bins);
        let mut draws = Draws::new(seed, row as u64);
        let options = lane_vector_options(a, region, bins, placed);
        if options.is_empty() {
            return None; // nowhere to put it on this region
        }
        for _ in 0..ATTEMPTS {
            let Some(candidate) = self.draw_background(row, a, region, graph, bins, &options, &mut draws) else {
                continue;
            };
            if placed.iter().all(|other| !overlaps(&candidate, other)) {
                return Some(candidate);
            }
        }
        None
    }

    #[allow(clippy::too_many_arguments)]
    fn draw_background(
        &self,
        row: usize,
        a: &AgentVector,
        region: &RegionRow,
        graph: &LaneGraph,
        bins: Bins,
        options: &[usize],
        draws: &mut Draws,
    ) -> Option<DecodedAgent> {
        let pick = options[((draws.unit() * options.len() as f64) as usize).min(options.len() - 1)];
        let v = region.lane_vectors[pick];
        let lane = region.lane_vector_lane_ids[pick];
        let along = draws.range(0.1, 0.9);
        let point = [v[0] + along * (v[2] - v[0]), v[1] + along * (v[3] - v[1])];
        let turn = a.actions.iter().flatten().find(|x| matches!(x, Action::TurnLeft | Action::TurnRight)).copied();
        let across = self.across_lane_offset(draws);
        let speed = self.speed_in_bin(a.speed_bin, &bins, draws);
        let size = self.size(draws);
        // Drawn after the attributes, so a decoder without modes draws them the same.
        let mode = self.motion.as_ref().filter(|_| speed >= MOVING_MPS).map(|m| *m.pick(draws.unit()));
        let path = graph.path_from(lane, turn, 120.0, 0.0)?;
        let (s0, _) = path.project(point);
        let (left_offset, right_offset) = (graph.neighbour_offset(lane, true), graph.neighbour_offset(lane, false));
        let actions = a.actions;
        let plan = SpeedPlan::Actions { v0: speed, actions };
        let travel = plan.travel();
        let lateral = move |travelled_m: f64| {
            // The mode is followed along the agent's progress: a car that stops stops drifting.
            let drift = mode.map_or(0.0, |residual| residual_at(&residual, travelled_m / speed));
            let mut offset = (across + drift).clamp(-MAX_LATERAL_OFFSET_M, MAX_LATERAL_OFFSET_M);
            // A lane change of z's actions, in the second it is named, over two seconds.
            let t = travel.partition_point(|&s| s < travelled_m) as f64 * super::DT_S;
            for (second, action) in actions.iter().enumerate() {
                let shift = match action {
                    Some(Action::LeftLaneChange) => left_offset,
                    Some(Action::RightLaneChange) => right_offset,
                    _ => continue,
                };
                offset += shift * smoothstep((t - second as f64) / 2.0);
                break;
            }
            offset
        };
        Some(agent(Role::Other, size, drive(&path, s0, &plan, &lateral, false), Some(lane), Some(row)))
    }
}

/// The lane vectors a row's agent may start on: its quadrant, direction and distance bin (10 m
/// of slack when none fits exactly), away from the other agents' starts.
fn lane_vector_options(a: &AgentVector, region: &RegionRow, bins: Bins, placed: &[DecodedAgent]) -> Vec<usize> {
    let (lo, hi) = (a.distance_bin as f64 * bins.distance_m, (a.distance_bin + 1) as f64 * bins.distance_m);
    let heading = desired_heading(a.direction);
    let taken: Vec<Point2> = placed.iter().map(|a| [a.x[0], a.y[0]]).collect();
    let fits = |v: &[f64; 4], slack: f64| {
        let m = [(v[0] + v[2]) / 2.0, (v[1] + v[3]) / 2.0];
        let d = m[0].hypot(m[1]);
        let quadrant_ok = match a.quadrant {
            Some(Quadrant::FrontLeft) => m[0] > 0.0 && m[1] > 0.0,
            Some(Quadrant::BackLeft) => m[0] <= 0.0 && m[1] > 0.0,
            Some(Quadrant::BackRight) => m[0] <= 0.0 && m[1] <= 0.0,
            Some(Quadrant::FrontRight) => m[0] > 0.0 && m[1] <= 0.0,
            None => true,
        };
        let direction_ok =
            crate::geom::wrap_angle((v[3] - v[1]).atan2(v[2] - v[0]) - heading).abs() < std::f64::consts::FRAC_PI_4;
        quadrant_ok
            && direction_ok
            && d >= lo - slack
            && d < hi + slack
            && taken.iter().all(|t| (t[0] - m[0]).hypot(t[1] - m[1]) > START_SPACING_M)
    };
    let exact: Vec<usize> = (0..region.lane_vectors.len()).filter(|&i| fits(&region.lane_vectors[i], 0.0)).collect();
    if !exact.is_empty() {
        return exact;
    }
    (0..region.lane_vectors.len()).filter(|&i| fits(&region.lane_vectors[i], 10.0)).collect()
}
