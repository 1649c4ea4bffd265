"""Scripted grasps over catalog objects, drawn as the paper's data collection drew them.

Calandra et al. (2017), section 5: the grasp position is the centre of the object's fitted
cylinder plus a small random perturbation, the height a random height between the table and the
top of the object, the gripper yaw random, and the grip force random in 5-35 N. Each trial's
draws come from its own seed, so a report is reproducible and trials can run in parallel.
"""

from collections import defaultdict

import numpy as np

from drake_grasp.grasp import MIN_GRASP_HEIGHT_M, GraspTarget, run_scripted_grasp
from drake_grasp.objects.library import find_object
from drake_grasp.pool import run_tasks
from drake_grasp.scenario import ObjectConfig, Scenario

PAPER_FORCE_RANGE_N = (5.0, 35.0)  # docs/hardware.md: the paper drew the grip force uniformly here
POSITION_JITTER_M = 0.01  # the "small random perturbation" of the grasp centre (radius)
OBJECT_XY = (0.55, 0.0)  # the middle of the paper's workspace (x 0.45-0.65, y -0.25..0.25)


def draw_target(info, rng):
    r = POSITION_JITTER_M * np.sqrt(rng.uniform())
    a = rng.uniform(0, 2 * np.pi)
    top = max(MIN_GRASP_HEIGHT_M, info.size_m[2])
    return GraspTarget(x=OBJECT_XY[0] + r * np.cos(a), y=OBJECT_XY[1] + r * np.sin(a),
                       z=float(rng.uniform(MIN_GRASP_HEIGHT_M, top)), yaw=float(rng.uniform(0, np.pi)),
                       force_n=float(rng.uniform(*PAPER_FORCE_RANGE_N)))


def run_trial(args) -> dict:
    """One grasp: (object id, trial index, seed) -> a result row."""
    object_id, trial, seed = args
    info = find_object(object_id)
    rng = np.random.default_rng([seed, info.seed, trial])
    target = draw_target(info, rng)
    scenario = Scenario(object=ObjectConfig(catalog_id=object_id, x=OBJECT_XY[0], y=OBJECT_XY[1]))
    row = {"object_id": object_id, "family": info.family, "material": info.material,
           "mass_kg": info.mass_kg, "trial": trial, "x": target.x, "y": target.y, "z": target.z,
           "yaw": target.yaw, "force_n": target.force_n}
    try:
        result = run_scripted_grasp(target, scenario)
    except (RuntimeError, ValueError) as error:  # e.g. no IK solution: recorded, not fatal
        return {**row, "lifted": None, "error": str(error)}
    return {**row, "lifted": bool(result.lifted), "both_pads_in_contact": result.both_pads_in_contact,
            "lift_height_m": result.lift_height_m, "wall_s": result.wall_seconds, "error": ""}


def run_trials(object_ids, trials_per_object: int, seed: int = 0, jobs: int = 1, progress=None) -> list:
    """Result rows in (object, trial) order, whatever the number of jobs (the project's worker
    pool runs them); `progress(row)` as each finishes."""
    tasks = [(object_id, t, seed) for object_id in object_ids for t in range(trials_per_object)]
    rows = []
    for row in run_tasks(run_trial, tasks, workers=max(1, jobs)):
        rows.append(row)
        if progress:
            progress(row)
    order = {(object_id, t): i for i, (object_id, t, _) in enumerate(tasks)}
    return sorted(rows, key=lambda row: order[(row["object_id"], row["trial"])])


def success_table(rows, key: str) -> list:
    """[(group, successes, attempts, rate)] over rows whose grasp ran."""
    counts = defaultdict(lambda: [0, 0])
    for row in rows:
        if row["lifted"] is None:
            continue
        counts[row[key]][0] += int(row["lifted"])
        counts[row[key]][1] += 1
    return [(group, s, n, s / n) for group, (s, n) in sorted(counts.items())]
