//! The PDM simulator (`docs/spec/pdm.md` §3): nuPlan's batched LQR tracker with its regularised
//! reference fit, and the kinematic bicycle model with its actuator lags and limits. Each
//! proposal of 41 poses becomes 41 simulated states.
//!
//! * [`fit`]: the reference velocity and curvature profiles fitted to a proposal's poses;
//! * [`lanes`]: the tracker and the bicycle model, several proposals stepped in lockstep.

mod fit;
mod lanes;

pub use fit::{NEAR_STANDSTILL_SPEED_SUM, reference_profiles};

use crate::scene::Proposal;
use crate::state::{NUM_POSES, NUM_STATES, State, Vehicle, idx};
use crate::trajectory::{Pose, SamplingPlan, relative_tracker_poses};
use crate::trig;

/// The tracker's discretisation time, s (`discretization_time`).
pub const TRACKER_DT: f64 = 0.1;
/// The bicycle model's step: nuPlan takes it from two `TimePoint`s 100 000 µs apart, and
/// `time_s` is `time_us * 1e-6`, i.e. 0.09999999999999999.
pub const SIM_DT: f64 = 100_000.0 * 1e-6;

/// LQR and bicycle parameters (NAVSIM `batch_lqr.py` and `batch_kinematic_bicycle.py` defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimulatorConfig {
    pub q_longitudinal: f64,
    pub r_longitudinal: f64,
    pub q_lateral: [f64; 3],
    pub r_lateral: f64,
    pub tracking_horizon: usize,
    pub jerk_penalty: f64,
    pub curvature_rate_penalty: f64,
    pub initial_curvature_penalty: f64,
    pub stopping_proportional_gain: f64,
    pub stopping_velocity: f64,
    pub max_steering_angle: f64,
    pub accel_time_constant: f64,
    pub steering_angle_time_constant: f64,
    /// Solve the curvature fit in O(M) where the speeds determine it well (see
    /// [`NEAR_STANDSTILL_SPEED_SUM`]); `false` always uses Cholesky on the normal matrix.
    pub fast_curvature_fit: bool,
}

impl Default for SimulatorConfig {
    fn default() -> Self {
        Self {
            q_longitudinal: 10.0,
            r_longitudinal: 1.0,
            q_lateral: [1.0, 10.0, 0.0],
            r_lateral: 1.0,
            tracking_horizon: 10,
            jerk_penalty: 1e-4,
            curvature_rate_penalty: 1e-2,
            initial_curvature_penalty: 1e-10,
            stopping_proportional_gain: 0.5,
            stopping_velocity: 0.2,
            max_steering_angle: std::f64::consts::PI / 3.0,
            accel_time_constant: 0.2,
            steering_angle_time_constant: 0.05,
            fast_curvature_fit: true,
        }
    }
}

const M: usize = NUM_POSES;

/// Proposals [`simulate_lanes`] steps together: four doubles fill one AVX register.
pub const LANES: usize = 4;

/// One simulated proposal: its 41 states and the sin and cos of each state's heading
/// (`f64::sin_cos`, which the bicycle model computes anyway and the scorer's ego boxes need).
pub type Simulated = ([State; NUM_STATES], [(f64, f64); NUM_STATES]);

/// Simulates one proposal (41 tracker-input states) from the real initial ego state.
pub fn simulate(
    initial: &State,
    proposal: &[State; NUM_STATES],
    vehicle: &Vehicle,
    config: &SimulatorConfig,
) -> [State; NUM_STATES] {
    simulate_with_headings(initial, proposal, vehicle, config).0
}

/// [`simulate`], with the sin and cos of every simulated state's heading.
pub fn simulate_with_headings(
    initial: &State,
    proposal: &[State; NUM_STATES],
    vehicle: &Vehicle,
    config: &SimulatorConfig,
) -> Simulated {
    let poses = std::array::from_fn(|k| [proposal[k][idx::X], proposal[k][idx::Y], proposal[k][idx::HEADING]]);
    simulate_poses_with_headings(initial, &poses, vehicle, config)
}

/// [`simulate_with_headings`] given only the tracker input's poses (x, y, heading): the rest
/// of its states plays no part ([`crate::trajectory::proposal_poses`] makes them).
pub fn simulate_poses_with_headings(
    initial: &State,
    poses: &[Pose; NUM_STATES],
    vehicle: &Vehicle,
    config: &SimulatorConfig,
) -> Simulated {
    simulate_fitted(initial, poses, None, vehicle, config)
}

/// The velocity and curvature profiles the tracker follows (40 values each), fitted to a
/// proposal's poses by [`reference_profiles`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceFit {
    pub velocity: [f64; M],
    pub curvature: [f64; M],
}

impl ReferenceFit {
    /// The fit to `poses`.
    pub fn of(poses: &[Pose; NUM_STATES], config: &SimulatorConfig) -> Self {
        let (velocity, curvature) = reference_profiles(poses, config);
        Self { velocity, curvature }
    }

    /// The fit of a 40-pose ego-frame proposal, made in the proposal's own frame
    /// ([`relative_tracker_poses`]), or `None` where the frame decides it.
    ///
    /// The profiles are speeds along the path and curvatures: moving the poses into a scene's
    /// frame changes them by rounding only, so every scene whose start time has `plan` can
    /// share them (a [`crate::vocab::Vocabulary`] keeps them). Where the proposal (nearly)
    /// stands still, Σ v² below [`FRAME_SENSITIVE_SPEED_SUM`], the data no longer determine
    /// the curvature and NAVSIM's fit follows the rounding of the global coordinates: there
    /// the proposal must be fitted in the scene's frame, as NAVSIM fits it (`None`). Both
    /// scoring paths take every proposal's fit from here, so they agree bit for bit; a
    /// trajectory given as global states (PDM-Closed's) is fitted in the global frame.
    pub fn of_proposal(plan: &SamplingPlan, proposal: &Proposal, config: &SimulatorConfig) -> Option<Self> {
        let fit = Self::of(&relative_tracker_poses(plan, proposal), config);
        let speed_sum: f64 = fit.velocity.iter().map(|v| v * v).sum();
        (speed_sum >= FRAME_SENSITIVE_SPEED_SUM).then_some(fit)
    }
}

/// Below this Σ v_i² (m²/s² over the 40 reference velocities, a mean speed under 0.16 m/s) a
/// proposal's fit is made in the scene's frame ([`ReferenceFit::of_proposal`]). Measured over
/// the Hydra vocabulary from an ego 4.8 km from the map origin, at five speeds: fitted in its
/// own frame instead, a proposal's simulated states move by up to 4.6e-6 at Σ v² ~ 1e-8,
/// 3.1e-10 at ~1e-3, 3.4e-11 at ~0.1, and at most 1.0e-11 from 1 on (2.3e-12 at Σ v² ≥ 10),
/// against the reference cases' 1e-9. 14 % of the vocabulary's proposals lie below.
pub const FRAME_SENSITIVE_SPEED_SUM: f64 = 1.0;

/// What a proposal brings to the tracker ready-made: its fit made in its own frame
/// ([`ReferenceFit::of_proposal`]) and, where the transform to the scene gave them, the sin
/// and cos of its first 40 poses' headings ([`crate::trajectory::knot_headings_sin_cos`]).
/// A proposal without one is fitted to its poses in the scene's frame, with libm's sin and
/// cos of each heading, as NAVSIM fits it.
#[derive(Debug, Clone, Copy)]
pub struct GivenReference<'a> {
    pub fit: &'a ReferenceFit,
    pub heading_sin_cos: Option<&'a [(f64, f64); M]>,
}

/// Simulates `L` proposals at once from their tracker-input poses and what each brings
/// ready-made (`None`: fitted here), stepped in lockstep ([`lanes`]), into `out` (one slot per
/// proposal; what it held is overwritten): each proposal's states are the same bits as when
/// it is simulated alone ([`simulate_fitted`]).
pub fn simulate_lanes<const L: usize>(
    initial: &State,
    poses: [&[Pose; NUM_STATES]; L],
    given: [Option<GivenReference>; L],
    vehicle: &Vehicle,
    config: &SimulatorConfig,
    out: &mut [Simulated; L],
) {
    // libm's sin and cos of the headings, for the lanes that bring none (made only for them:
    // zeroing 2.5 KB for every group of lanes was a per cent of the streamed path's instructions).
    let computed_sin_cos: [Option<[(f64, f64); M]>; L] = std::array::from_fn(|lane| {
        given[lane]
            .and_then(|g| g.heading_sin_cos)
            .is_none()
            .then(|| std::array::from_fn(|k| trig::sin_cos(poses[lane][k][2])))
    });
    let sin_cos: [&[(f64, f64); M]; L] =
        std::array::from_fn(|lane| match given[lane].and_then(|g| g.heading_sin_cos) {
            Some(given) => given,
            None => computed_sin_cos[lane].as_ref().expect("computed where none is given"),
        });
    let fitted: [Option<ReferenceFit>; L] = std::array::from_fn(|lane| match given[lane] {
        Some(_) => None,
        None => {
            let (velocity, curvature) = fit::reference_profiles_with(poses[lane], sin_cos[lane], config);
            Some(ReferenceFit { velocity, curvature })
        }
    });
    let references: [lanes::Reference; L] = std::array::from_fn(|lane| lanes::Reference {
        poses: poses[lane],
        sin_cos: sin_cos[lane],
        fit: given[lane].map(|g| g.fit).or(fitted[lane].as_ref()).expect("a fit given or fitted"),
    });
    lanes::simulate(initial, &references, config, vehicle.wheel_base, out);
}

/// One proposal simulated from its tracker-input poses and what it brings ready-made
/// (`None`: fitted here).
pub fn simulate_fitted(
    initial: &State,
    poses: &[Pose; NUM_STATES],
    given: Option<GivenReference>,
    vehicle: &Vehicle,
    config: &SimulatorConfig,
) -> Simulated {
    let mut out = [NO_SIMULATION];
    simulate_lanes(initial, [poses], [given], vehicle, config, &mut out);
    let [simulated] = out;
    simulated
}

/// An empty slot for [`simulate_lanes`]' output.
pub const NO_SIMULATION: Simulated = ([[0.0; crate::state::STATE_SIZE]; NUM_STATES], [(0.0, 0.0); NUM_STATES]);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::proposal_states;

    /// The O(M) curvature solve and Cholesky on the normal matrix agree wherever the fast path
    /// is taken: over the whole Hydra vocabulary, from several ego speeds.
    #[test]
    fn fast_and_exact_curvature_fits_agree() {
        let vocab = crate::vocab::hydra_8192();
        let fast = SimulatorConfig::default();
        let exact = SimulatorConfig { fast_curvature_fit: false, ..fast };
        let mut worst: f64 = 0.0;
        for v0 in [0.0, 1.0, 3.0, 8.0, 15.0] {
            let mut ego = [0.0; crate::state::STATE_SIZE];
            ego[idx::VX] = v0;
            for p in vocab.iter().step_by(7) {
                let states = proposal_states(&ego, 0, p);
                let a = simulate(&ego, &states, &Vehicle::PACIFICA, &fast);
                let b = simulate(&ego, &states, &Vehicle::PACIFICA, &exact);
                for (x, y) in a.iter().flatten().zip(b.iter().flatten()) {
                    worst = worst.max((x - y).abs());
                }
            }
        }
        assert!(worst < 1e-10, "the two solves differ by {worst}");
    }

    /// A proposal stepped in lockstep with others gets the states and headings it gets alone,
    /// bit for bit: over the vocabulary, from a standstill (lanes that brake to a stop beside
    /// lanes that drive) and from speed, with a steering initial state, lanes with a fit made
    /// in the proposal's frame beside lanes fitted to their poses.
    #[test]
    fn lanes_are_proposals_simulated_alone() {
        let vocab = crate::vocab::hydra_8192();
        let config = SimulatorConfig::default();
        let vehicle = Vehicle::PACIFICA;
        for (v0, steering) in [(0.0, 0.0), (0.1, 0.02), (6.0, -0.1), (14.0, 0.0)] {
            let mut ego = [0.0; crate::state::STATE_SIZE];
            (ego[idx::X], ego[idx::Y], ego[idx::HEADING]) = (51.3, -7.25, 2.9);
            (ego[idx::VX], ego[idx::AX], ego[idx::STEERING_ANGLE]) = (v0, 0.4, steering);
            let poses: Vec<[Pose; NUM_STATES]> =
                vocab.iter().step_by(13).map(|p| crate::trajectory::proposal_poses(&ego, 1_000_000, p)).collect();
            let fits: Vec<Option<ReferenceFit>> = vocab
                .iter()
                .step_by(13)
                .map(|p| ReferenceFit::of_proposal(&crate::trajectory::SamplingPlan::at(1_000_000), p, &config))
                .collect();
            assert!(fits.iter().any(Option::is_none) && fits.iter().any(Option::is_some));
            for (group, fits) in poses.chunks_exact(LANES).zip(fits.chunks_exact(LANES)) {
                let mut lanes = [NO_SIMULATION; LANES];
                let given: [Option<GivenReference>; LANES] =
                    std::array::from_fn(|l| fits[l].as_ref().map(|fit| GivenReference { fit, heading_sin_cos: None }));
                simulate_lanes(&ego, std::array::from_fn(|l| &group[l]), given, &vehicle, &config, &mut lanes);
                for ((poses, given), (states, headings)) in group.iter().zip(given).zip(&lanes) {
                    let (alone_states, alone_headings) = simulate_fitted(&ego, poses, given, &vehicle, &config);
                    let bits = |s: &[State; NUM_STATES]| s.map(|state| state.map(f64::to_bits));
                    assert_eq!(bits(states), bits(&alone_states), "v0 {v0}");
                    let bits = |h: &[(f64, f64); NUM_STATES]| h.map(|(s, c)| (s.to_bits(), c.to_bits()));
                    assert_eq!(bits(headings), bits(&alone_headings), "v0 {v0}");
                }
            }
        }
    }
}
