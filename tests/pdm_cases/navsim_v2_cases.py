#!/usr/bin/env python3
"""Score case documents with navsim v2's own code: NAVSIM v2 (EPDMS) reference cases.

Our harness for issue "EPDMS exact": it feeds a scene in the v2 case layout (README.md in this
folder) to navsim's `PDMSimulator`, `PDMScorer` (v2's metrics: TLC, LK, HC and DDC/TTC as v2
computes them), `ego_is_two_frame_extended_comfort` (the scene aggregator's EC) and the final
score formula of `run_pdm_score.compute_final_scores`, and writes what they output in the same
layout, so that `collisiongen pdm check CASE.json` compares ours with navsim's:

    collisiongen pdm bench --real-only --from-run out/demo-run --k 64 --export-v2 /tmp/v2scenes
    python3 tests/pdm_cases/navsim_v2_cases.py --navsim ~/src/navsim --nuplan ~/src/nuplan-devkit \\
        --k 32 --out tests/pdm_cases/v2/real /tmp/v2scenes/*.v2.inputs.json

The batch is `[PDM-Closed row of the document] + proposals`: the document's own proposals when it
has them, else the first --k entries of --vocab. PDM-Closed is not run here: its row is the
document's `pdm_closed.interpolated_states_41` (or `intermediate.interpolated_states[0]`), so
navsim scores exactly the batch ours does. The observation is navsim's metric-cache one: 2 Hz
tracks interpolated to 10 Hz for steps 0 … 40, with the red lights of `traffic_lights_10hz` on
`route_lane_connectors` (`update_detections_tracks(..., compute_traffic_light_data=True)`). The
ego past is an `InterpolatedTrajectory` of the document's `ego_past_2hz` (navsim's
`past_human_trajectory`); the previous frame plans the same proposals from `previous_frame_ego`.

--check compares the outputs with those a document already holds (e.g. the five shared cases
under v2/), to show this harness reproduces how they were made.

Needs a checkout of autonomousvision/navsim (tag v2.2; v2.1.2 gives the same numbers here) and
of motional/nuplan-devkit, with numpy, scipy, shapely and pandas; torch is not needed (the one
module that imports it is only a type hint of `navsim.evaluate.pdm_score`, stubbed below).
"""

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import argparse
import json
import sys
import types
import warnings

# navsim's observation expects the 5 s of metric caching; v2's scoring uses the 4 s horizon.
warnings.filterwarnings("ignore", message="Expected length of detections_tracks")


def parse_arguments():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("documents", nargs="+", help="case documents in the v2 layout")
    parser.add_argument("--navsim", required=True, help="a checkout of autonomousvision/navsim (tag v2.2)")
    parser.add_argument("--nuplan", help="a checkout of motional/nuplan-devkit, when it is not installed")
    parser.add_argument("--vocab", default="data/vocab/hydra_8192.npy", help="proposals when a document has none")
    parser.add_argument("--k", type=int, default=32, help="how many vocabulary entries to score")
    parser.add_argument("--out", help="write each scored case here as <name>.v2.json")
    parser.add_argument("--check", action="store_true", help="compare with the outputs a document holds")
    return parser.parse_args()


def import_navsim(arguments):
    for checkout in (arguments.nuplan, arguments.navsim):
        if checkout:
            if not os.path.isdir(checkout):
                sys.exit(f"navsim_v2_cases: {checkout} is not a folder")
            sys.path.insert(0, os.path.abspath(checkout))
    policy = types.ModuleType("navsim.traffic_agents_policies.abstract_traffic_agents_policy")
    policy.AbstractTrafficAgentsPolicy = type("AbstractTrafficAgentsPolicy", (), {})
    sys.modules.setdefault(policy.__name__, policy)
    try:
        from navsim.planning.simulation.planner.pdm_planner.scoring.pdm_scorer import PDMScorerConfig

        if not hasattr(PDMScorerConfig, "lane_keeping_weight"):
            sys.exit("navsim_v2_cases: this navsim checkout is v1 (no lane keeping); check out tag v2.2")
    except ImportError as error:
        sys.exit(f"navsim_v2_cases: cannot import navsim or nuplan-devkit ({error}); pass --navsim and --nuplan")


def ego_state(pose, time_us):
    from nuplan.common.actor_state.ego_state import EgoState
    from nuplan.common.actor_state.state_representation import StateSE2, StateVector2D, TimePoint
    from nuplan.common.actor_state.vehicle_parameters import get_pacifica_parameters

    return EgoState.build_from_rear_axle(
        rear_axle_pose=StateSE2(pose["x"], pose["y"], pose["heading"]),
        rear_axle_velocity_2d=StateVector2D(pose.get("vx", 0.0), pose.get("vy", 0.0)),
        rear_axle_acceleration_2d=StateVector2D(pose.get("ax", 0.0), pose.get("ay", 0.0)),
        tire_steering_angle=pose.get("steering_angle", 0.0),
        time_point=TimePoint(int(time_us)),
        vehicle_parameters=get_pacifica_parameters(),
        is_in_auto_mode=True,
        angular_vel=pose.get("angular_velocity", 0.0),
        angular_accel=pose.get("angular_acceleration", 0.0),
        tire_steering_rate=pose.get("steering_rate", 0.0),
    )


class RouteConnector:
    """What the observation reads of an on-route lane connector: its polygon."""

    def __init__(self, ring):
        from shapely.geometry import Polygon

        self.polygon = Polygon(ring)


def observation_of(inputs, time_us):
    """navsim's scoring observation: steps 0 … 40 of the 2 Hz tracks, with the red lights."""
    import numpy as np
    from nuplan.common.actor_state.agent import Agent
    from nuplan.common.actor_state.oriented_box import OrientedBox
    from nuplan.common.actor_state.scene_object import SceneObjectMetadata
    from nuplan.common.actor_state.state_representation import StateSE2, StateVector2D
    from nuplan.common.actor_state.static_object import StaticObject
    from nuplan.common.actor_state.tracked_objects import TrackedObjects
    from nuplan.common.actor_state.tracked_objects_types import AGENT_TYPES, TrackedObjectType
    from nuplan.common.maps.maps_datatypes import TrafficLightStatusData, TrafficLightStatusType
    from nuplan.planning.simulation.observation.observation_type import DetectionsTracks
    from nuplan.planning.simulation.trajectory.trajectory_sampling import TrajectorySampling

    from navsim.planning.metric_caching.metric_caching_utils import StateInterpolator
    from navsim.planning.simulation.planner.pdm_planner.observation.pdm_observation import PDMObservation

    interpolators, first_seen = {}, {}
    for index, agent in enumerate(inputs.get("agents_2hz", [])):
        object_type = TrackedObjectType[agent["type"]]
        _, x, y, heading, vx, vy = agent["states"][0]
        metadata = SceneObjectMetadata(int(time_us), agent["token"], index, agent["token"])
        box = OrientedBox(StateSE2(x, y, heading), agent["length"], agent["width"], agent.get("height", 1.5))
        if object_type in AGENT_TYPES:
            first_seen[agent["token"]] = Agent(object_type, box, StateVector2D(vx, vy), metadata)
        else:
            first_seen[agent["token"]] = StaticObject(object_type, box, metadata)
        interpolators[agent["token"]] = StateInterpolator(np.array(agent["states"], dtype=np.float64))
    connectors = {c["id"]: RouteConnector(c["polygon"]) for c in inputs.get("route_lane_connectors", [])}
    red_per_step = inputs.get("traffic_lights_10hz", [])
    tracks, lights = [], []
    for step, time_s in enumerate(np.arange(0, 41, 1, dtype=float) * 0.1):
        objects = []
        for token, interpolator in interpolators.items():
            initial = first_seen[token]
            state = interpolator.interpolate(time_s)
            if interpolator.start_time == interpolator.end_time:
                objects.append(initial)
            elif state is not None:
                box = OrientedBox(StateSE2(*state[:3]), initial.box.length, initial.box.width, initial.box.height)
                if initial.tracked_object_type in AGENT_TYPES:
                    objects.append(Agent(initial.tracked_object_type, box, StateVector2D(*state[3:]), initial.metadata))
                else:
                    objects.append(StaticObject(initial.tracked_object_type, box, initial.metadata))
        tracks.append(DetectionsTracks(TrackedObjects(objects)))
        red = set(red_per_step[step]) if step < len(red_per_step) else set()
        lights.append(
            [
                TrafficLightStatusData(
                    TrafficLightStatusType.RED if connector in red else TrafficLightStatusType.GREEN,
                    connector,
                    int(time_us + step * 100_000),
                )
                for connector in connectors
            ]
        )
    observation = PDMObservation(
        TrajectorySampling(num_poses=40, interval_length=0.1),
        TrajectorySampling(num_poses=40, interval_length=0.1),
        50,
        observation_sample_res=1,
    )
    observation.update_detections_tracks(
        tracks, traffic_light_data=lights, route_lane_dict=connectors, compute_traffic_light_data=True
    )
    return observation


def human_past(inputs, time_us):
    from nuplan.planning.simulation.trajectory.interpolated_trajectory import InterpolatedTrajectory

    past = inputs.get("ego_past_2hz", [])
    if len(past) < 2:
        return None
    return InterpolatedTrajectory([ego_state(p, time_us + round(p["t"] * 1e6)) for p in past])


def simulate(ego, reference, proposals):
    """Tracker inputs and simulated states of [reference] + proposals, planned from `ego`."""
    import numpy as np
    from nuplan.planning.simulation.trajectory.trajectory_sampling import TrajectorySampling

    from navsim.common.dataclasses import Trajectory
    from navsim.evaluate.pdm_score import get_trajectory_as_array, transform_trajectory
    from navsim.planning.simulation.planner.pdm_planner.simulation.pdm_simulator import PDMSimulator

    sampling = TrajectorySampling(num_poses=40, interval_length=0.1)
    states = [] if reference is None else [np.asarray(reference, dtype=np.float64)]
    for poses in proposals:
        trajectory = transform_trajectory(Trajectory(np.asarray(poses, dtype=np.float64), sampling), ego)
        states.append(get_trajectory_as_array(trajectory, sampling, ego.time_point))
    states = np.stack(states)
    return states, PDMSimulator(sampling).simulate_proposals(states, ego)


def nullable(values):
    import numpy as np

    return [None if not np.isfinite(v) else int(v) for v in values]


def score(document, arguments):
    """navsim v2's outputs for a document, in the v2 case layout."""
    import numpy as np
    import pandas as pd
    from nuplan.common.actor_state.state_representation import StateSE2
    from nuplan.common.maps.maps_datatypes import SemanticMapLayer
    from nuplan.planning.simulation.trajectory.trajectory_sampling import TrajectorySampling
    from shapely.geometry import Polygon

    from navsim.planning.simulation.planner.pdm_planner.observation.pdm_occupancy_map import PDMDrivableMap
    from navsim.planning.simulation.planner.pdm_planner.scoring.pdm_comfort_metrics import (
        ego_is_two_frame_extended_comfort,
    )
    from navsim.planning.simulation.planner.pdm_planner.scoring.pdm_scorer import PDMScorer, PDMScorerConfig
    from navsim.planning.simulation.planner.pdm_planner.utils.pdm_enums import (
        MultiMetricIndex,
        WeightedMetricIndex,
    )
    from navsim.planning.simulation.planner.pdm_planner.utils.pdm_path import PDMPath

    inputs = document["inputs"]
    initial = inputs["ego_initial_state"]
    time_us = int(initial.get("time_us", 0))
    ego = ego_state(initial, time_us)
    proposals = inputs.get("proposals_local_xyh")
    if not proposals:
        proposals = np.load(arguments.vocab)[: arguments.k].tolist()
        inputs["proposals_local_xyh"] = proposals
        inputs["proposal_names"] = [f"vocabulary_{i}" for i in range(len(proposals))]
    reference = document.get("pdm_closed", {}).get("interpolated_states_41")
    if reference is None:
        reference = document["intermediate"]["interpolated_states"][0]
    polygons = inputs["map_polygons"]
    drivable_map = PDMDrivableMap(
        [p["token"] for p in polygons],
        [SemanticMapLayer[p["type"]] for p in polygons],
        np.array([Polygon(p["polygon"]) for p in polygons], dtype=np.object_),
    )
    centerline = PDMPath([StateSE2(*pose) for pose in inputs["centerline_xyh"]])
    observation = observation_of(inputs, time_us)
    interpolated, simulated = simulate(ego, reference, proposals)
    sampling = TrajectorySampling(num_poses=40, interval_length=0.1)
    config = PDMScorerConfig(human_penalty_filter=None)
    scorer = PDMScorer(sampling, config)
    results = pd.concat(
        scorer.score_proposals(
            simulated,
            observation,
            centerline,
            list(inputs["route_lane_ids"]),
            drivable_map,
            human_past_trajectory=human_past(inputs, time_us),
        ),
        ignore_index=True,
    )
    multi, weighted = scorer._multi_metrics, scorer._weighted_metrics
    metrics = {
        "no_at_fault_collisions": multi[MultiMetricIndex.NO_COLLISION].tolist(),
        "drivable_area_compliance": multi[MultiMetricIndex.DRIVABLE_AREA].tolist(),
        "driving_direction_compliance": multi[MultiMetricIndex.DRIVING_DIRECTION].tolist(),
        "traffic_light_compliance": multi[MultiMetricIndex.TRAFFIC_LIGHT_COMPLIANCE].tolist(),
        "ego_progress": weighted[WeightedMetricIndex.PROGRESS].tolist(),
        "time_to_collision_within_bound": weighted[WeightedMetricIndex.TTC].tolist(),
        "lane_keeping": weighted[WeightedMetricIndex.LANE_KEEPING].tolist(),
        "history_comfort": weighted[WeightedMetricIndex.HISTORY_COMFORT].tolist(),
        "progress_raw_m": scorer._progress_raw.tolist(),
        "multiplicative_product": multi.prod(axis=0).tolist(),
        "collision_time_idx": nullable(scorer._collision_time_idcs),
        "ttc_time_idx": nullable(scorer._ttc_time_idcs),
        "epdms_without_ec": results["pdm_score"].tolist(),
    }
    intermediate = {"interpolated_states": interpolated.tolist(), "simulated_states": simulated.tolist()}
    proposals_only = {}
    previous = inputs.get("previous_frame_ego")
    if previous is not None:
        previous_ego = ego_state(previous, time_us + round(previous["t"] * 1e6))
        _, before = simulate(previous_ego, None, proposals)
        intermediate["previous_frame_simulated_states"] = before.tolist()
        shift = 5  # 0.5 s between the frames at 0.1 s (SceneAggregator: round(interval / 0.1))
        overlap = simulated.shape[1] - shift
        time_point_s = np.arange(overlap) * sampling.interval_length
        ec = np.array(
            [
                ego_is_two_frame_extended_comfort(now[None, :-shift], then[None, shift:], time_point_s)[0]
                for now, then in zip(simulated[1:], before)
            ],
            dtype=np.float64,
        )
        # run_pdm_score.compute_final_scores: EC into the weighted metrics, then the total.
        weighted_rows = np.stack(results["weighted_metrics"].to_numpy())[1:].copy()
        weighted_rows[:, WeightedMetricIndex.TWO_FRAME_EXTENDED_COMFORT] = ec
        weights = np.stack(results["weighted_metrics_array"].to_numpy())[1:]
        epdms = results["multiplicative_metrics_prod"].to_numpy()[1:] * (
            (weighted_rows * weights).sum(axis=1) / weights.sum(axis=1)
        )
        proposals_only = {"two_frame_extended_comfort": ec.tolist(), "epdms": epdms.tolist()}
    scorer_config = {key: value for key, value in vars(config).items()}
    return {
        "navsim_version": "v2.2",
        "scorer_config": scorer_config,
        "intermediate": intermediate,
        "outputs": {"batch": {"metrics": metrics, "proposals_only": proposals_only}},
    }


def largest_difference(expected, actual):
    if expected is None or actual is None:
        return 0.0 if expected is actual else float("inf")
    if isinstance(expected, list):
        if not isinstance(actual, list) or len(expected) != len(actual):
            return float("inf")
        return max([largest_difference(e, a) for e, a in zip(expected, actual)], default=0.0)
    return abs(float(expected) - float(actual))


def compare(document, produced):
    """The largest difference per key between a document's stored outputs and ours."""
    rows = []
    for block in ("metrics", "proposals_only"):
        stored = document.get("outputs", {}).get("batch", {}).get(block, {})
        for key, values in stored.items():
            rows.append((f"outputs.batch.{block}.{key}", largest_difference(values, produced["outputs"]["batch"][block].get(key))))
    for key in ("simulated_states", "previous_frame_simulated_states"):
        if key in document.get("intermediate", {}):
            rows.append((f"intermediate.{key}", largest_difference(document["intermediate"][key], produced["intermediate"].get(key))))
    return rows


def main():
    arguments = parse_arguments()
    import_navsim(arguments)
    failed = False
    for path in arguments.documents:
        with open(path) as file:
            document = json.load(file)
        produced = score(document, arguments)
        name = document.get("name") or os.path.basename(path).split(".")[0]
        if arguments.check:
            rows = compare(document, produced)
            worst = max((d for _, d in rows), default=0.0)
            failed |= not rows or worst > 1e-9
            print(f"{path}: {len(rows)} keys, largest difference {worst:.3g}")
            for key, difference in rows:
                if difference > 1e-9:
                    print(f"  {key}: {difference:.3g}")
        if arguments.out:
            os.makedirs(arguments.out, exist_ok=True)
            case = {key: value for key, value in document.items() if key not in ("outputs", "intermediate")}
            case.update(produced)
            case["name"] = name
            stem = os.path.basename(path).split(".")[0]
            target = os.path.join(arguments.out, f"{stem}.v2.json")
            with open(target, "w") as file:
                json.dump(case, file, separators=(",", ":"))
            print(f"wrote {target}")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
