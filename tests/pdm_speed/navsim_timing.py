#!/usr/bin/env python3
"""Time NAVSIM's own PDM simulator and scorer on the scenes `collisiongen pdm bench` times.

Run it on the machine you run `collisiongen pdm bench` on, so that both numbers come from one
machine (see README.md in this folder):

    collisiongen pdm bench --real-only --from-run out/demo-run --k 1024 --export /tmp/bench-scenes
    python3 tests/pdm_speed/navsim_timing.py --navsim ~/src/navsim --nuplan ~/src/nuplan-devkit \\
        --scenes tests/pdm_speed --extra /tmp/bench-scenes --k 64,1024

Inputs are case documents (`../pdm_cases/README.md`): the three synthetic bench scenes here and
whatever `pdm bench --export` wrote (the logged Argoverse 2 scene and a run's candidates). The
batch is `[PDM-Closed row of the document] + the first k entries of --vocab`, as `pdm bench`
scores it. The observation is built from `agents_2hz` as NAVSIM's metric caching builds it
(2 Hz tracks interpolated to 10 Hz, `MetricCacheProcessor._interpolate_gt_observation`); the map
is a `PDMDrivableMap` of the document's polygons (no nuPlan map API is involved). Each stage is
timed on the calling thread (set OMP_NUM_THREADS=1 and friends for one core, as the script does
before importing numpy), and the median of --repeat runs is reported per proposal.

Needs a checkout of autonomousvision/navsim (tag v1.1) and of motional/nuplan-devkit, with numpy,
scipy and shapely installed; nothing is installed by this script.
"""

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import argparse
import glob
import json
import statistics
import sys
import time


def parse_arguments():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--navsim", required=True, help="a checkout of autonomousvision/navsim (tag v1.1)")
    parser.add_argument("--nuplan", help="a checkout of motional/nuplan-devkit, when it is not installed")
    parser.add_argument("--scenes", default="tests/pdm_speed", help="folder with bench_a*.inputs.json")
    parser.add_argument("--extra", action="append", default=[], help="more folders of *.inputs.json (pdm bench --export)")
    parser.add_argument("--vocab", default="data/vocab/hydra_8192.npy", help="the planning vocabulary, .npy [n, 40, 3]")
    parser.add_argument("--k", default="64,1024", help="batch sizes (comma-separated)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per measurement (the median is reported)")
    parser.add_argument(
        "--check",
        action="store_true",
        help="first score each bench scene's own 1024 proposals and compare with its reference_outputs_k1024",
    )
    parser.add_argument(
        "--write-cases",
        metavar="DIR",
        help="write each scene with NAVSIM's metrics for its smallest batch as a reference case "
        "(`collisiongen pdm check DIR/*.json` compares ours with them)",
    )
    parser.add_argument("--out", help="write every run's seconds and a metrics fingerprint here, as JSON")
    return parser.parse_args()


def import_navsim(arguments):
    for checkout in (arguments.nuplan, arguments.navsim):
        if checkout:
            if not os.path.isdir(checkout):
                sys.exit(f"navsim_timing: {checkout} is not a folder")
            sys.path.insert(0, os.path.abspath(checkout))
    try:
        import navsim  # noqa: F401
        import nuplan  # noqa: F401
    except ImportError as error:
        sys.exit(f"navsim_timing: cannot import NAVSIM or nuplan-devkit ({error}); pass --navsim and --nuplan checkouts")


def build_scene(document):
    """NAVSIM's inputs for one case document: ego state, observation, centerline, route, map."""
    import numpy as np
    from nuplan.common.actor_state.agent import Agent
    from nuplan.common.actor_state.ego_state import EgoState
    from nuplan.common.actor_state.oriented_box import OrientedBox
    from nuplan.common.actor_state.scene_object import SceneObjectMetadata
    from nuplan.common.actor_state.state_representation import StateSE2, StateVector2D, TimePoint
    from nuplan.common.actor_state.static_object import StaticObject
    from nuplan.common.actor_state.tracked_objects import TrackedObjects
    from nuplan.common.actor_state.tracked_objects_types import AGENT_TYPES, TrackedObjectType
    from nuplan.common.actor_state.vehicle_parameters import get_pacifica_parameters
    from nuplan.common.maps.maps_datatypes import SemanticMapLayer
    from nuplan.planning.simulation.observation.observation_type import DetectionsTracks
    from nuplan.planning.simulation.trajectory.trajectory_sampling import TrajectorySampling
    from shapely.geometry import Polygon

    from navsim.planning.metric_caching.metric_caching_utils import StateInterpolator
    from navsim.planning.simulation.planner.pdm_planner.observation.pdm_observation import PDMObservation
    from navsim.planning.simulation.planner.pdm_planner.observation.pdm_occupancy_map import PDMDrivableMap
    from navsim.planning.simulation.planner.pdm_planner.utils.pdm_path import PDMPath

    inputs = document["inputs"]
    e = inputs["ego_initial_state"]
    ego = EgoState.build_from_rear_axle(
        rear_axle_pose=StateSE2(e["x"], e["y"], e["heading"]),
        rear_axle_velocity_2d=StateVector2D(e.get("vx", 0.0), e.get("vy", 0.0)),
        rear_axle_acceleration_2d=StateVector2D(e.get("ax", 0.0), e.get("ay", 0.0)),
        tire_steering_angle=e.get("steering_angle", 0.0),
        time_point=TimePoint(int(e.get("time_us", 0))),
        vehicle_parameters=get_pacifica_parameters(),
        is_in_auto_mode=True,
        angular_vel=e.get("angular_velocity", 0.0),
        angular_accel=e.get("angular_acceleration", 0.0),
        tire_steering_rate=e.get("steering_rate", 0.0),
    )
    polygons = inputs["map_polygons"]
    drivable_map = PDMDrivableMap(
        [p["token"] for p in polygons],
        [SemanticMapLayer[p["type"]] for p in polygons],
        np.array([Polygon(p["polygon"]) for p in polygons], dtype=np.object_),
    )
    centerline = PDMPath([StateSE2(*pose) for pose in inputs["centerline_xyh"]])

    started = time.perf_counter()
    interpolators, first_seen = {}, {}
    for index, agent in enumerate(inputs.get("agents_2hz", [])):
        object_type = TrackedObjectType[agent["type"]]
        t0, x, y, heading, vx, vy = agent["states"][0]
        metadata = SceneObjectMetadata(int(e.get("time_us", 0)), agent["token"], index, agent["token"])
        box = OrientedBox(StateSE2(x, y, heading), agent["length"], agent["width"], agent.get("height", 1.5))
        if object_type in AGENT_TYPES:
            first_seen[agent["token"]] = Agent(object_type, box, StateVector2D(vx, vy), metadata)
        else:
            first_seen[agent["token"]] = StaticObject(object_type, box, metadata)
        interpolators[agent["token"]] = StateInterpolator(np.array(agent["states"], dtype=np.float64))
    tracks = []
    for time_s in np.arange(0, 51, 1, dtype=float) * 0.1:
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
    observation = PDMObservation(
        TrajectorySampling(num_poses=50, interval_length=0.1),
        TrajectorySampling(num_poses=40, interval_length=0.1),
        50,
        observation_sample_res=1,
    )
    observation.update_detections_tracks(tracks)
    observation_seconds = time.perf_counter() - started
    reference = np.array(document["pdm_closed"]["interpolated_states_41"], dtype=np.float64)
    return ego, observation, centerline, list(inputs["route_lane_ids"]), drivable_map, reference, observation_seconds


def time_batch(scene, proposals, scorer_config):
    """Seconds of to-states, simulation and scoring of [PDM-Closed] + proposals, and the scores."""
    import numpy as np
    from nuplan.planning.simulation.trajectory.trajectory_sampling import TrajectorySampling

    from navsim.common.dataclasses import Trajectory
    from navsim.evaluate.pdm_score import get_trajectory_as_array, transform_trajectory
    from navsim.planning.simulation.planner.pdm_planner.scoring.pdm_scorer import PDMScorer
    from navsim.planning.simulation.planner.pdm_planner.simulation.pdm_simulator import PDMSimulator

    ego, observation, centerline, route, drivable_map, reference, _ = scene
    sampling = TrajectorySampling(num_poses=40, interval_length=0.1)
    started = time.perf_counter()
    states = [reference]
    for poses in proposals:
        trajectory = transform_trajectory(Trajectory(np.asarray(poses, dtype=np.float64), sampling), ego)
        states.append(get_trajectory_as_array(trajectory, sampling, ego.time_point))
    states = np.stack(states)
    converted = time.perf_counter()
    simulated = PDMSimulator(sampling).simulate_proposals(states, ego)
    simulated_at = time.perf_counter()
    scorer = PDMScorer(sampling, scorer_config)
    scores = scorer.score_proposals(simulated, observation, centerline, route, drivable_map)
    scored = time.perf_counter()
    return [converted - started, simulated_at - converted, scored - simulated_at], scorer, scores


def check_reference(name, document, scene, scorer_config):
    """The harness's own NAVSIM scores of a bench scene's stored batch against the stored ones."""
    import numpy as np

    from navsim.planning.simulation.planner.pdm_planner.utils.pdm_enums import MultiMetricIndex, WeightedMetricIndex

    expected = document.get("reference_outputs_k1024", {}).get("metrics")
    proposals = document["inputs"].get("proposals_local_xyh")
    if not expected or not proposals:
        return True
    _, scorer, scores = time_batch(scene, proposals, scorer_config)
    actual = {
        "no_at_fault_collisions": scorer._multi_metrics[MultiMetricIndex.NO_COLLISION],
        "drivable_area_compliance": scorer._multi_metrics[MultiMetricIndex.DRIVABLE_AREA],
        "ego_progress": scorer._weighted_metrics[WeightedMetricIndex.PROGRESS],
        "time_to_collision_within_bound": scorer._weighted_metrics[WeightedMetricIndex.TTC],
        "comfort": scorer._weighted_metrics[WeightedMetricIndex.COMFORTABLE],
        "progress_raw_m": scorer._progress_raw,
        "score": scores,
    }
    worst = {key: float(np.max(np.abs(np.asarray(expected[key], dtype=np.float64) - value))) for key, value in actual.items()}
    ok = all(difference <= 1e-9 for difference in worst.values())
    print(f"check {name}: {'matches' if ok else 'DIFFERS from'} its reference_outputs_k1024 (max |Δ| {max(worst.values()):.1e})")
    if not ok:
        print("  " + ", ".join(f"{key} {value:.1e}" for key, value in worst.items()))
    return ok


def reference_case(document, proposals, scorer, scores):
    """The scene with its proposals and NAVSIM's batch metrics: a case document for `pdm check`."""
    import numpy as np

    from navsim.planning.simulation.planner.pdm_planner.utils.pdm_enums import MultiMetricIndex, WeightedMetricIndex

    def indices(values):
        return [None if not np.isfinite(v) else int(v) for v in values]

    multi, weighted = scorer._multi_metrics, scorer._weighted_metrics
    case = {key: value for key, value in document.items() if key != "reference_outputs_k1024"}
    case["description"] = (
        "Written by tests/pdm_speed/navsim_timing.py: NAVSIM v1.1's own PDMSimulator and PDMScorer on a scene "
        "exported by `collisiongen pdm bench --export`, batch [pdm_closed.interpolated_states_41] + proposals."
    )
    case["inputs"] = dict(document["inputs"], proposals_local_xyh=np.asarray(proposals, dtype=np.float64).tolist())
    case["outputs"] = {
        "batch": {
            "metrics": {
                "no_at_fault_collisions": multi[MultiMetricIndex.NO_COLLISION].tolist(),
                "drivable_area_compliance": multi[MultiMetricIndex.DRIVABLE_AREA].tolist(),
                "driving_direction_compliance": weighted[WeightedMetricIndex.DRIVING_DIRECTION].tolist(),
                "ego_progress": weighted[WeightedMetricIndex.PROGRESS].tolist(),
                "progress_raw_m": scorer._progress_raw.tolist(),
                "time_to_collision_within_bound": weighted[WeightedMetricIndex.TTC].tolist(),
                "comfort": weighted[WeightedMetricIndex.COMFORTABLE].tolist(),
                "multiplicative_product": np.prod(multi, axis=0).tolist(),
                "score": np.asarray(scores).tolist(),
                "collision_time_idx": indices(scorer._collision_time_idcs),
                "ttc_time_idx": indices(scorer._ttc_time_idcs),
            }
        }
    }
    return case


def main():
    arguments = parse_arguments()
    import_navsim(arguments)
    import numpy as np

    from navsim.planning.simulation.planner.pdm_planner.scoring.pdm_scorer import PDMScorerConfig

    files = sorted(glob.glob(os.path.join(arguments.scenes, "bench_a*.inputs.json")))
    for folder in arguments.extra:
        files += sorted(glob.glob(os.path.join(folder, "*.inputs.json")))
    if not files:
        sys.exit(f"navsim_timing: no *.inputs.json in {arguments.scenes} or {arguments.extra}")
    vocabulary = np.load(arguments.vocab)
    sizes = [int(k) for k in arguments.k.split(",") if k]
    print(f"NAVSIM {arguments.navsim}, one thread, per proposal (median of {arguments.repeat} runs):")
    print(f"{'scene':32} {'agents':>6} {'k':>6} {'to_states ms':>13} {'simulate ms':>12} {'score ms':>9} {'total ms':>9}")
    report = {"navsim": os.path.abspath(arguments.navsim), "scenes": {}}
    failed_checks = []
    for path in files:
        with open(path) as handle:
            document = json.load(handle)
        name = document.get("name") or os.path.basename(path)
        config = PDMScorerConfig()
        scene = build_scene(document)
        if arguments.check and not check_reference(name, document, scene, config):
            failed_checks.append(name)
        entry = report["scenes"].setdefault(name, {"observation_seconds": scene[-1], "batches": {}})
        for k in sizes:
            k = min(k, len(vocabulary))
            runs, scores = [], None
            for _ in range(max(arguments.repeat, 1)):
                seconds, scorer, scores = time_batch(scene, vocabulary[:k], config)
                runs.append(seconds)
            if arguments.write_cases and k == min(sizes):
                os.makedirs(arguments.write_cases, exist_ok=True)
                target = os.path.join(arguments.write_cases, os.path.basename(path).replace(".inputs.json", ".v1.1.json"))
                with open(target, "w") as handle:
                    json.dump(reference_case(document, vocabulary[:k], scorer, scores), handle)
            per_proposal = [statistics.median(run[i] for run in runs) / (1 + k) * 1e3 for i in range(3)]
            agents = len(document["inputs"].get("agents_2hz", []))
            print(
                f"{name[:32]:32} {agents:>6} {k:>6} {per_proposal[0]:>13.3f} {per_proposal[1]:>12.3f} "
                f"{per_proposal[2]:>9.3f} {sum(per_proposal):>9.3f}"
            )
            entry["batches"][str(k)] = {
                "runs_seconds": runs,
                "median_ms_per_proposal": dict(zip(["to_states", "simulate", "score"], per_proposal)),
                "score_sum": float(np.sum(scores)),
                "pdm_closed_score": float(scores[0]),
            }
    if arguments.out:
        with open(arguments.out, "w") as handle:
            json.dump(report, handle, indent=1)
        print(f"wrote {arguments.out}")
    if failed_checks:
        sys.exit(f"navsim_timing: {', '.join(failed_checks)} did not reproduce NAVSIM's stored outputs")


if __name__ == "__main__":
    main()
