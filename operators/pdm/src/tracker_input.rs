//! A vocabulary proposal made ready for the tracker in one scene: its 41 poses in the scene's
//! frame and what it brings ready-made ([`GivenReference`]). Every path that simulates a
//! proposal (streamed scoring with or without a prepared vocabulary, [`crate::scene::evaluate`])
//! makes it here, so all of them give a proposal the same bits.

use crate::scene::{Proposal, Scene};
use crate::simulate::{GivenReference, ReferenceFit, SimulatorConfig};
use crate::state::{NUM_POSES, NUM_STATES};
use crate::trajectory::{Pose, RelativeCosSin, SamplingPlan, knot_headings_sin_cos, proposal_poses_into};

/// A proposal's fit: shared from a prepared vocabulary, made for this scene alone, or left
/// to the tracker (made in the scene's frame: the proposal nearly stands still).
// The own fit is held inline: a `TrackerInput` is reused in place per lane, so the variant is
// not moved per proposal, where a box would allocate per proposal.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy)]
pub enum Fit<'a> {
    Shared(&'a ReferenceFit),
    Own(ReferenceFit),
    InSceneFrame,
}

impl<'a> Fit<'a> {
    /// [`ReferenceFit::of_proposal`], made now.
    pub fn of_proposal(plan: &SamplingPlan, proposal: &Proposal, config: &SimulatorConfig) -> Self {
        ReferenceFit::of_proposal(plan, proposal, config).map_or(Fit::InSceneFrame, Fit::Own)
    }

    /// A prepared vocabulary's entry.
    pub fn shared(fit: Option<&'a ReferenceFit>) -> Self {
        fit.map_or(Fit::InSceneFrame, Fit::Shared)
    }
}

/// A proposal's poses in the scene's frame, its fit and, where the samples fall on the
/// knots and the fit was made in the proposal's frame, its headings' sin and cos from the
/// transform ([`knot_headings_sin_cos`]). Made in place ([`Self::make`]): a chunk of
/// streamed scoring reuses one per lane.
#[derive(Debug, Clone)]
pub struct TrackerInput<'a> {
    pub poses: [Pose; NUM_STATES],
    fit: Fit<'a>,
    heading_sin_cos: [(f64, f64); NUM_POSES],
    has_heading_sin_cos: bool,
}

impl Default for TrackerInput<'_> {
    fn default() -> Self {
        Self {
            poses: [[0.0; 3]; NUM_STATES],
            fit: Fit::InSceneFrame,
            heading_sin_cos: [(0.0, 0.0); NUM_POSES],
            has_heading_sin_cos: false,
        }
    }
}

impl<'a> TrackerInput<'a> {
    /// Makes the input of `proposal` (its relative headings' cos and sin given) in `scene`,
    /// whose start time has `plan`.
    pub fn make(
        &mut self,
        scene: &Scene,
        plan: &SamplingPlan,
        proposal: &Proposal,
        cos_sin: &RelativeCosSin,
        fit: Fit<'a>,
    ) {
        proposal_poses_into(&scene.ego, scene.ego_time_us, plan, proposal, cos_sin, &mut self.poses);
        self.set_reference(scene, plan, cos_sin, fit);
    }

    /// [`Self::make`] for poses already made (the same bits as [`proposal_poses_into`]'s).
    pub fn with_poses(
        scene: &Scene,
        plan: &SamplingPlan,
        poses: [Pose; NUM_STATES],
        cos_sin: &RelativeCosSin,
        fit: Fit<'a>,
    ) -> Self {
        let mut input = Self { poses, ..Self::default() };
        input.set_reference(scene, plan, cos_sin, fit);
        input
    }

    fn set_reference(&mut self, scene: &Scene, plan: &SamplingPlan, cos_sin: &RelativeCosSin, fit: Fit<'a>) {
        self.has_heading_sin_cos = !matches!(fit, Fit::InSceneFrame) && plan.samples_on_knots();
        if self.has_heading_sin_cos {
            knot_headings_sin_cos(&scene.ego, cos_sin, &mut self.heading_sin_cos);
        }
        self.fit = fit;
    }

    /// What the tracker takes ready-made (`None`: it fits the poses itself).
    pub fn given(&self) -> Option<GivenReference<'_>> {
        let fit = match &self.fit {
            Fit::Shared(fit) => *fit,
            Fit::Own(fit) => fit,
            Fit::InSceneFrame => return None,
        };
        Some(GivenReference { fit, heading_sin_cos: self.has_heading_sin_cos.then_some(&self.heading_sin_cos) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::simulate_fitted;
    use crate::state::{STATE_SIZE, Vehicle, idx};
    use crate::trajectory::relative_headings_cos_sin;
    use crate::trig;

    /// Where the samples fall on the knots, the headings' sin and cos from the transform move
    /// the simulated states by rounding only (against libm's of the same headings, with the
    /// same fit): over the vocabulary from an ego km from the origin, at four speeds.
    #[test]
    fn sin_cos_from_the_transform_move_states_by_rounding_only() {
        let vocab = crate::vocab::hydra_8192();
        let config = SimulatorConfig::default();
        let mut scene = Scene {
            ego: [0.0; STATE_SIZE],
            ego_time_us: 0,
            map_polygons: Vec::new(),
            route_lane_ids: Vec::new(),
            centerline_xyh: Vec::new(),
            speed_limit_mps: None,
            agents: Vec::new(),
            vehicle: Vehicle::PACIFICA,
            extended: Default::default(),
        };
        let plan = SamplingPlan::at(0);
        assert!(plan.samples_on_knots());
        let mut worst: f64 = 0.0;
        for (v0, heading) in [(0.3, 2.9), (4.0, -1.2), (9.0, 0.4), (15.0, -3.1)] {
            let mut ego = [0.0; STATE_SIZE];
            (ego[idx::X], ego[idx::Y], ego[idx::HEADING], ego[idx::VX]) = (4123.7, -2533.2, heading, v0);
            scene.ego = ego;
            for proposal in vocab.iter().step_by(3) {
                let cos_sin = relative_headings_cos_sin(proposal);
                let mut input = TrackerInput::default();
                input.make(&scene, &plan, proposal, &cos_sin, Fit::of_proposal(&plan, proposal, &config));
                let Some(given) = input.given() else { continue };
                let from_transform = given.heading_sin_cos.expect("on the knots, from the transform");
                for (k, (sin, cos)) in from_transform.iter().enumerate() {
                    let (libm_sin, libm_cos) = trig::sin_cos(input.poses[k][2]);
                    assert!((sin - libm_sin).abs() < 1e-15 && (cos - libm_cos).abs() < 1e-15);
                }
                let libm = GivenReference { heading_sin_cos: None, ..given };
                let a = simulate_fitted(&ego, &input.poses, Some(given), &Vehicle::PACIFICA, &config).0;
                let b = simulate_fitted(&ego, &input.poses, Some(libm), &Vehicle::PACIFICA, &config).0;
                for (x, y) in a.iter().flatten().zip(b.iter().flatten()) {
                    worst = worst.max((x - y).abs());
                }
            }
        }
        // 4.5e-13 when measured, an ulp of a coordinate 4 km from the origin.
        assert!(worst < 1e-11, "states move by {worst}");
    }
}
