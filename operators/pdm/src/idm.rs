//! The Intelligent Driver Model as NAVSIM's `BatchIDMPolicy` integrates it (`docs/spec/pdm.md` §5):
//! explicit Euler on (progress, velocity), acceleration exponent δ = 10, no clamp at v ≥ 0.

use crate::trig;
use serde::{Deserialize, Serialize};

/// One IDM policy.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IdmPolicy {
    /// Desired velocity v0, m/s.
    pub target_velocity: f64,
    /// Minimum gap s0, m.
    pub min_gap_to_lead_agent: f64,
    /// Time headway T, s.
    pub headway_time: f64,
    /// Maximum acceleration a, m/s².
    pub accel_max: f64,
    /// Comfortable deceleration b, m/s² (also the deceleration clip).
    pub decel_max: f64,
}

impl IdmPolicy {
    /// PDM-Closed's policy in NAVSIM's metric caching, for a target velocity.
    pub fn pdm_closed(target_velocity: f64) -> Self {
        Self { target_velocity, min_gap_to_lead_agent: 1.0, headway_time: 1.5, accel_max: 1.5, decel_max: 3.0 }
    }
}

/// The leading object as the IDM sees it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Leader {
    /// Progress of the leader along the path, m.
    pub progress: f64,
    pub velocity: f64,
    /// Rear length subtracted from the gap, m.
    pub length_rear: f64,
}

/// The exponent of the free-road term.
pub const ACCELERATION_EXPONENT: f64 = 10.0;

/// One Euler step of `dt` seconds from (progress, velocity).
#[inline]
pub fn step(policy: &IdmPolicy, progress: f64, velocity: f64, leader: &Leader, dt: f64) -> (f64, f64) {
    let s_star = policy.min_gap_to_lead_agent
        + velocity * policy.headway_time
        + (velocity * (velocity - leader.velocity)) / (2.0 * (policy.accel_max * policy.decel_max).sqrt());
    let s_alpha = (leader.progress - progress - leader.length_rear).max(policy.min_gap_to_lead_agent);
    let ratio = s_star / s_alpha;
    let acceleration =
        policy.accel_max * (1.0 - trig::pow(velocity / policy.target_velocity, ACCELERATION_EXPONENT) - ratio * ratio);
    let acceleration = acceleration.clamp(-policy.decel_max, policy.accel_max);
    (progress + dt * velocity, velocity + dt * acceleration)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_road_approaches_the_target_and_a_close_leader_brakes() {
        let policy = IdmPolicy::pdm_closed(10.0);
        let far = Leader { progress: 1e6, velocity: 0.0, length_rear: 0.0 };
        let (mut s, mut v) = (0.0, 0.0);
        for _ in 0..400 {
            (s, v) = step(&policy, s, v, &far, 0.1);
        }
        assert!((v - 10.0).abs() < 0.5, "{v}");
        assert!(s > 0.0);
        let close = Leader { progress: 5.0, velocity: 0.0, length_rear: 0.0 };
        let (_, v2) = step(&policy, 0.0, 10.0, &close, 0.1);
        assert!((v2 - (10.0 - 0.3)).abs() < 1e-12, "clipped at −b: {v2}");
    }
}
