//! Assembling per-object observations into tracks on a scene's shared time grid.

use std::collections::BTreeMap;

use schemas::TrackRow;

use crate::geom::wrap_angle;

/// One observation of an object at one step of the grid.
#[derive(Debug, Clone, Copy)]
pub struct Observation {
    pub step: usize,
    pub x: f64,
    pub y: f64,
    pub heading: f64,
    /// Velocity in the map frame, when the source gives it.
    pub velocity: Option<(f64, f64)>,
}

/// Collects observations per track id, then lays them out on the grid.
#[derive(Debug, Default)]
pub struct TrackSet {
    tracks: BTreeMap<String, Pending>,
}

#[derive(Debug)]
struct Pending {
    object_type: &'static str,
    source_category: String,
    size: (f64, f64, f64),
    observations: Vec<Observation>,
}

impl TrackSet {
    /// Adds an observation; the size and type of a track are those of its first observation.
    pub fn observe(
        &mut self,
        track_id: &str,
        object_type: &'static str,
        source_category: &str,
        size: (f64, f64, f64),
        observation: Observation,
    ) {
        self.tracks
            .entry(track_id.to_string())
            .or_insert_with(|| Pending {
                object_type,
                source_category: source_category.to_string(),
                size,
                observations: Vec::new(),
            })
            .observations
            .push(observation);
    }

    pub fn len(&self) -> usize {
        self.tracks.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tracks.is_empty()
    }

    /// Lays every track out on a grid of `step_time_s.len()` steps, sorted by track id. Where the
    /// source gave no velocity it is the central difference of the neighbouring valid positions
    /// (one-sided at the ends of a valid run; 0 for a single observation).
    pub fn into_tracks(self, step_time_s: &[f64]) -> Vec<TrackRow> {
        let steps = step_time_s.len();
        self.tracks
            .into_iter()
            .map(|(track_id, pending)| {
                let mut row = TrackRow {
                    track_id,
                    object_type: pending.object_type.to_string(),
                    source_category: pending.source_category,
                    length_m: pending.size.0,
                    width_m: pending.size.1,
                    height_m: pending.size.2,
                    x: vec![0.0; steps],
                    y: vec![0.0; steps],
                    heading: vec![0.0; steps],
                    vx: vec![0.0; steps],
                    vy: vec![0.0; steps],
                    valid: vec![false; steps],
                };
                let mut given_velocity = vec![false; steps];
                for o in pending.observations.iter().filter(|o| o.step < steps) {
                    row.x[o.step] = o.x;
                    row.y[o.step] = o.y;
                    row.heading[o.step] = wrap_angle(o.heading);
                    row.valid[o.step] = true;
                    if let Some((vx, vy)) = o.velocity {
                        row.vx[o.step] = vx;
                        row.vy[o.step] = vy;
                        given_velocity[o.step] = true;
                    }
                }
                #[allow(clippy::needless_range_loop)] // k indexes several parallel series
                for k in 0..steps {
                    if !row.valid[k] || given_velocity[k] {
                        continue;
                    }
                    let prev = (k > 0 && row.valid[k - 1]).then(|| k - 1);
                    let next = (k + 1 < steps && row.valid[k + 1]).then_some(k + 1);
                    let (a, b) = match (prev, next) {
                        (Some(p), Some(n)) => (p, n),
                        (Some(p), None) => (p, k),
                        (None, Some(n)) => (k, n),
                        (None, None) => continue,
                    };
                    let dt = step_time_s[b] - step_time_s[a];
                    if dt > 0.0 {
                        row.vx[k] = (row.x[b] - row.x[a]) / dt;
                        row.vy[k] = (row.y[b] - row.y[a]) / dt;
                    }
                }
                row
            })
            .collect()
    }
}
