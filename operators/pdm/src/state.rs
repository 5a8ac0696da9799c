//! The ego state layout, the nuPlan Pacifica vehicle and its box (`docs/spec/pdm.md` §1).

use crate::trig;

/// Indices into an 11-float state (`StateIndex` in NAVSIM). x, y, heading are the rear-axle
/// pose in the global frame; velocities and accelerations are rear-axle values in the body frame.
pub mod idx {
    pub const X: usize = 0;
    pub const Y: usize = 1;
    pub const HEADING: usize = 2;
    pub const VX: usize = 3;
    pub const VY: usize = 4;
    pub const AX: usize = 5;
    pub const AY: usize = 6;
    pub const STEERING_ANGLE: usize = 7;
    pub const STEERING_RATE: usize = 8;
    pub const ANGULAR_VELOCITY: usize = 9;
    pub const ANGULAR_ACCELERATION: usize = 10;
}

/// Floats per state.
pub const STATE_SIZE: usize = 11;
pub type State = [f64; STATE_SIZE];

/// Proposal poses after the initial state (4 s at 10 Hz).
pub const NUM_POSES: usize = 40;
/// States per simulated proposal, t = 0.0 … 4.0 s.
pub const NUM_STATES: usize = NUM_POSES + 1;
/// Proposal interval, seconds.
pub const DT: f64 = 0.1;

/// Vehicle parameters (nuPlan's `get_pacifica_parameters`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vehicle {
    pub width: f64,
    pub front_length: f64,
    pub rear_length: f64,
    pub length: f64,
    pub wheel_base: f64,
}

impl Vehicle {
    pub const PACIFICA: Vehicle = Vehicle {
        width: 1.1485 * 2.0,
        front_length: 4.049,
        rear_length: 1.127,
        length: 4.049 + 1.127,
        wheel_base: 3.089,
    };

    pub fn half_length(&self) -> f64 {
        self.length / 2.0
    }
    pub fn half_width(&self) -> f64 {
        self.width / 2.0
    }
    /// Distance from the rear axle forward to the box centre.
    pub fn rear_axle_to_center(&self) -> f64 {
        self.half_length() - self.rear_length
    }
}

impl Default for Vehicle {
    fn default() -> Self {
        Self::PACIFICA
    }
}

/// Box points of the ego in `BBCoordsIndex` order: front-left, rear-left, rear-right,
/// front-right, centre.
pub type EgoCoords = [[f64; 2]; 5];
pub const FRONT_LEFT: usize = 0;
pub const REAR_LEFT: usize = 1;
pub const REAR_RIGHT: usize = 2;
pub const FRONT_RIGHT: usize = 3;
pub const CENTER: usize = 4;

/// Translates `center` by `lon` along `heading` and `lat` to its left, as NAVSIM's
/// `translate_lon_and_lat` does (same operation order, so the same floats).
#[inline]
pub fn translate_lon_lat(
    center: [f64; 2],
    cos: f64,
    sin: f64,
    cos_left: f64,
    sin_left: f64,
    lon: f64,
    lat: f64,
) -> [f64; 2] {
    [center[0] + (lat * cos_left + lon * cos), center[1] + (lat * sin_left + lon * sin)]
}

/// The ego's box points for a rear-axle pose.
#[inline]
pub fn ego_coords(x: f64, y: f64, heading: f64, vehicle: &Vehicle) -> EgoCoords {
    ego_coords_with(x, y, heading, trig::sin_cos(heading), vehicle)
}

/// [`ego_coords`] given `trig::sin_cos(heading)` already (the scorer needs it again for TTC).
#[inline]
pub fn ego_coords_with(x: f64, y: f64, heading: f64, sin_cos: (f64, f64), vehicle: &Vehicle) -> EgoCoords {
    ego_coords_with_left(x, y, sin_cos, left_sin_cos(heading), vehicle)
}

/// The sin and cos of the heading's left normal, `heading + π/2` (NAVSIM's lateral direction).
#[inline]
pub fn left_sin_cos(heading: f64) -> (f64, f64) {
    trig::sin_cos(heading + std::f64::consts::FRAC_PI_2)
}

/// [`left_sin_cos`] of every state's heading, four at a time ([`trig::lanes`]), the same bits.
pub fn left_sin_cos_of_states(states: &[State; NUM_STATES]) -> [(f64, f64); NUM_STATES] {
    let mut out = [(0.0, 0.0); NUM_STATES];
    for (chunk, slots) in out.chunks_mut(4).enumerate() {
        let normals: [f64; 4] = std::array::from_fn(|l| {
            states.get(chunk * 4 + l).map_or(0.0, |s| s[idx::HEADING] + std::f64::consts::FRAC_PI_2)
        });
        let (sin, cos) = trig::lanes::sin_cos(&normals);
        for (l, slot) in slots.iter_mut().enumerate() {
            *slot = (sin[l], cos[l]);
        }
    }
    out
}

/// [`ego_coords_with`] given [`left_sin_cos`] too.
#[inline]
pub fn ego_coords_with_left(
    x: f64,
    y: f64,
    (sin, cos): (f64, f64),
    (sin_left, cos_left): (f64, f64),
    vehicle: &Vehicle,
) -> EgoCoords {
    let r = vehicle.rear_axle_to_center();
    let center = [x + r * cos, y + r * sin];
    let (hl, hw) = (vehicle.half_length(), vehicle.half_width());
    [
        translate_lon_lat(center, cos, sin, cos_left, sin_left, hl, hw),
        translate_lon_lat(center, cos, sin, cos_left, sin_left, -hl, hw),
        translate_lon_lat(center, cos, sin, cos_left, sin_left, -hl, -hw),
        translate_lon_lat(center, cos, sin, cos_left, sin_left, hl, -hw),
        center,
    ]
}

/// `trig::hypot(x, y)`, which C99 (Annex F) defines as `|x|` exactly when y is ±0: the simulator's
/// states always have vy = ay = 0, and libm's hypot costs as much as a sine.
#[inline]
pub fn planar_norm(x: f64, y: f64) -> f64 {
    if y == 0.0 { x.abs() } else { trig::hypot(x, y) }
}

/// `np.arctan2(np.sin(a), np.cos(a))`: NAVSIM's `normalize_angle`.
#[inline]
pub fn normalize_angle(a: f64) -> f64 {
    trig::atan2(trig::sin(a), trig::cos(a))
}

/// [`normalize_angle`] for the hot loops: angles already well inside (−π, π] are returned as
/// they are (the round trip through sin, cos and atan2 changes them by an ulp at most).
#[inline]
pub fn normalize_angle_fast(a: f64) -> f64 {
    if a.abs() <= 3.0 { a } else { normalize_angle(a) }
}

/// nuPlan's `principal_value`: `(a + π) mod 2π − π` with a floored modulo.
#[inline]
pub fn principal_value(a: f64) -> f64 {
    rem_two_pi(a + std::f64::consts::PI) - std::f64::consts::PI
}

/// `x.rem_euclid(2π)`, without the call to `fmod` where x is already in [0, 2π) (most angles
/// here): there the remainder is x itself, exactly, as `fmod` returns it.
#[inline]
fn rem_two_pi(x: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    if (0.0..two_pi).contains(&x) { x } else { x.rem_euclid(two_pi) }
}

/// `np.unwrap` on a sequence of angles (discontinuity π, period 2π).
pub fn unwrap(angles: &mut [f64]) {
    let pi = std::f64::consts::PI;
    let mut correction = 0.0;
    let mut previous = angles.first().copied().unwrap_or(0.0);
    for angle in angles.iter_mut().skip(1) {
        let original = *angle;
        let d = original - previous;
        previous = original;
        // numpy: ddmod = mod(d + π, 2π) − π, with −π turned into π where d > 0; no
        // correction where |d| < π.
        if d.abs() >= pi {
            let mut ddmod = rem_two_pi(d + pi) - pi;
            if ddmod == -pi && d > 0.0 {
                ddmod = pi;
            }
            correction += ddmod - d;
        }
        *angle = original + correction;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shortcut's remainder is `rem_euclid`'s, bit for bit, at the edges of [0, 2π) too.
    #[test]
    fn remainder_by_two_pi_is_rem_euclid() {
        let two_pi = 2.0 * std::f64::consts::PI;
        let edges = [0.0, -0.0, two_pi, -two_pi, two_pi.next_down(), two_pi.next_up(), 1e-300, -1e-300, 3.0, 7.0, -7.0];
        let special = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300];
        for x in edges.into_iter().chain(special).chain((0..5000).map(|i| i as f64 * 0.0123 - 30.0)) {
            assert_eq!(rem_two_pi(x).to_bits(), x.rem_euclid(two_pi).to_bits(), "{x}");
        }
    }

    #[test]
    fn pacifica_geometry() {
        let v = Vehicle::PACIFICA;
        assert!((v.rear_axle_to_center() - 1.461).abs() < 1e-12);
        let c = ego_coords(0.0, 0.0, 0.0, &v);
        assert!((c[CENTER][0] - 1.461).abs() < 1e-12);
        assert!((c[FRONT_LEFT][0] - 4.049).abs() < 1e-12 && (c[FRONT_LEFT][1] - 1.1485).abs() < 1e-12);
        assert!((c[REAR_RIGHT][0] + 1.127).abs() < 1e-12 && (c[REAR_RIGHT][1] + 1.1485).abs() < 1e-12);
    }

    #[test]
    fn planar_norm_is_hypot() {
        for x in [0.0, -0.0, 1e-300, -3.5, 7.25, f64::MAX, f64::INFINITY, f64::NAN] {
            for y in [0.0, -0.0, 2.0, -1e-10] {
                let (ours, libm) = (planar_norm(x, y), trig::hypot(x, y));
                assert!(ours.to_bits() == libm.to_bits() || (ours.is_nan() && libm.is_nan()), "{x} {y}");
            }
        }
    }

    #[test]
    fn unwrap_matches_numpy() {
        let mut a = [3.0, -3.0, 3.1, -3.1];
        unwrap(&mut a);
        let two_pi = 2.0 * std::f64::consts::PI;
        assert!((a[1] - (-3.0 + two_pi)).abs() < 1e-12);
        assert!((a[2] - 3.1).abs() < 1e-12);
        assert!((a[3] - (-3.1 + two_pi)).abs() < 1e-12);
        assert!((principal_value(3.5) - (3.5 - two_pi)).abs() < 1e-12);
    }
}
