//! A decoded scenario as a `scenes` row in the map frame, for drawing and for the tables.

use schemas::{SceneRow, TrackRow};

use super::{DT_S, Role, STEPS, Scenario};
use crate::geom::{Pose2, wrap_angle};

/// The scenario's agents as tracks in the map frame: `ego`, `striker`, `agent_<i>`.
pub fn to_scene(scenario: &Scenario, frame: &Pose2, scene_id: &str, map_id: &str) -> SceneRow {
    let tracks = scenario
        .agents
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let global: Vec<[f64; 2]> = (0..STEPS).map(|k| frame.to_global([a.x[k], a.y[k]])).collect();
            let (c, s) = (frame.heading.cos(), frame.heading.sin());
            TrackRow {
                track_id: match a.role {
                    Role::Ego => "ego".into(),
                    Role::Striker => "striker".into(),
                    Role::Other => format!("agent_{i}"),
                },
                object_type: if a.role == Role::Ego { "EGO".into() } else { "VEHICLE".into() },
                source_category: "generated".into(),
                length_m: a.length_m,
                width_m: a.width_m,
                height_m: 1.6,
                x: global.iter().map(|p| p[0]).collect(),
                y: global.iter().map(|p| p[1]).collect(),
                heading: a.heading.iter().map(|h| wrap_angle(h + frame.heading)).collect(),
                vx: a.vx.iter().zip(&a.vy).map(|(vx, vy)| c * vx - s * vy).collect(),
                vy: a.vx.iter().zip(&a.vy).map(|(vx, vy)| s * vx + c * vy).collect(),
                valid: vec![true; STEPS],
            }
        })
        .collect();
    SceneRow {
        scene_id: scene_id.to_string(),
        map_id: map_id.to_string(),
        source: "collisiongen".into(),
        source_file: String::new(),
        dt_s: DT_S,
        num_steps: STEPS as u32,
        start_time_s: 0.0,
        step_time_s: (0..STEPS).map(|k| k as f64 * DT_S).collect(),
        ego_index: 0,
        tracks,
    }
}
