"""Replaying a stored trial: the collection's own trial, simulated again from what its dataset records.

A collected trial is a function of the scenario, this software, the dataset seed, the trial index
and its object alone: `TrialSpec` derives the object's placement, the grasp draw, the gels in use
(collection/wear.py) and the GelSight noise streams (snapshots 3i, 3i+1, 3i+2) from them, and
`CollectionWorld` starts every trial from the diagram's default context, so the trial's position
in its shard (what ran before it in the same station) does not enter. Replaying rebuilds exactly
that, from the dataset: the manifest's plan (object list, seed, shard size) and scenario, the
trial's spec, a new `CollectionWorld` for its object; then it compares what the trial records now
with what the dataset stored.

What cannot be reproduced is refused before anything is simulated (`ReplayRefused`, naming both
sides): another scenario (its hash differs from the dataset's), another drake_grasp version, a
scenario whose unset fields this drake_grasp fills differently (a default changed since), a
dataset that was not simulated (the paper's real grasps), a trial whose stored seed, object or
gels do not follow from the plan. Whatever else changed in the code (physics, sensors) shows as a
difference in the comparison, which is the guarantee itself: validity, label and grasp
parameters must agree (docs/decisions.md, "Replaying a trial (issue 18)").
"""

import dataclasses as dc
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from drake_grasp.collection.runner import CollectionPlan, scenario_for
from drake_grasp.collection.trial import CollectionWorld, TrialSpec, object_description
from drake_grasp.collection.wear import gel_generations
from drake_grasp.dataset import Dataset
from drake_grasp.scenario import Scenario, load_scenario, resolved_scenario_hash

# A difference in these fails the replay; the others are reported.
CHECKED = ("valid", "label", "theta")
REPORTED = ("invalid_reason", "cylinder_fit", "object_xy_true", "gripper_width_tb", "gripper_force_tb",
            "outcome/lift_height_m", "outcome/slip_m", "outcome/rotation_rad", "object_json")
# Two numbers agree within this (m, rad, N): the same software on another CPU or renderer may move
# the last bits of a depth image and so of the cylinder fit; the printout says whether they are
# bit for bit the same.
TOLERANCE = 1e-6
RECORDING_FPS = 32.0  # frames a second of the HTML animation: smooth enough, half the default's size


class ReplayRefused(ValueError):
    """The trial cannot be reproduced by this drake_grasp as it is configured (the message says why)."""


@dc.dataclass(frozen=True)
class Comparison:
    """One stored field next to the replayed one."""

    field: str
    stored: object
    replayed: object
    checked: bool  # part of the verdict (CHECKED), or only reported

    @property
    def identical(self) -> bool:
        return _same(self.stored, self.replayed, 0.0)

    @property
    def equal(self) -> bool:
        return _same(self.stored, self.replayed, TOLERANCE)


@dc.dataclass(frozen=True)
class ReplayResult:
    trial_index: int
    object_id: str
    trial_seed: int
    gel_generation: tuple
    scenario_hash: str
    comparisons: list
    images_identical: int  # stored images the replay rendered bit for bit the same
    images_compared: int
    images_max_difference: float  # largest absolute difference of any pixel (DN, m or Pa)

    @property
    def reproduced(self) -> bool:
        return all(c.equal for c in self.comparisons if c.checked)

    def mismatches(self) -> list:
        return [c.field for c in self.comparisons if c.checked and not c.equal]


def _same(a, b, tolerance: float) -> bool:
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=0.0, atol=tolerance, equal_nan=True))


def _yaml_hash(scenario_yaml: str) -> str:
    """The scenario hash `collect` records (CollectionPlan.identity), for any YAML text."""
    return CollectionPlan(object_ids=("-",), trials=1, scenario_yaml=scenario_yaml).identity()["scenario_hash"]


def collection_plan(directory, manifest: dict, scenario_file=None) -> CollectionPlan:
    """The plan that collected `directory`, with its scenario: the manifest's, or `scenario_file`
    (needed for datasets collected before manifests held the scenario) when its hash is the
    dataset's. Refuses what this drake_grasp cannot reproduce."""
    if not all(key in manifest for key in ("seed", "object_ids", "shard_size", "scenario_hash")):
        raise ReplayRefused(f"{directory} was not collected by simulation (its manifest has no seed, object list "
                            f"or scenario hash; e.g. the paper's real grasps): there is nothing to re-simulate")
    recorded = manifest["scenario_hash"]
    if scenario_file is not None:
        given = yaml_dump_typed(load_scenario(scenario_file), schema=Scenario)  # what `collect --scenario` records
        candidates = [text for text in (given, Path(scenario_file).read_text()) if _yaml_hash(text) == recorded]
        if not candidates:
            raise ReplayRefused(f"{scenario_file} is not the scenario {directory} was collected with: it hashes "
                                f"{_yaml_hash(given)}, the dataset's scenario_hash is {recorded}")
        scenario_yaml = candidates[0]
    elif "scenario_yaml" in manifest:
        scenario_yaml = manifest["scenario_yaml"]
        if _yaml_hash(scenario_yaml) != recorded:
            raise ReplayRefused(f"{directory}/manifest.json: its scenario hashes {_yaml_hash(scenario_yaml)}, "
                                f"its scenario_hash says {recorded} (edited by hand?)")
    else:
        scenario_yaml = ""  # the defaults, as `collect` without --scenario
        if _yaml_hash("") != recorded:
            raise ReplayRefused(f"{directory} was collected with a scenario file (scenario_hash {recorded}, the "
                                f"defaults hash {_yaml_hash('')}) that its manifest does not hold: pass it with "
                                f"--scenario FILE")
    resolved = manifest.get("scenario_resolved_hash")
    here = resolved_scenario_hash(scenario_yaml)
    if resolved is not None and here != resolved:
        raise ReplayRefused(f"this drake_grasp fills in {directory}'s scenario differently from the one that "
                            f"collected it (a default changed): resolved scenario {here} here, {resolved} in the "
                            f"dataset")
    plan = CollectionPlan(object_ids=tuple(manifest["object_ids"]), trials=max(1, manifest.get("trials", 1)),
                          seed=manifest["seed"], shard_size=manifest["shard_size"], scenario_yaml=scenario_yaml)
    different = {key: (manifest.get(key), now) for key, now in plan.identity().items() if manifest.get(key) != now}
    if different:  # only software_version can differ here: the rest was read from the manifest
        raise ReplayRefused(f"{directory} cannot be reproduced by this drake_grasp: " + ", ".join(
            f"{key} {then} in the dataset, {now} here" for key, (then, now) in different.items()))
    return plan


def stored_trial(dataset: Dataset, index: int) -> dict:
    """The numbers the dataset stores for its `index`-th trial (images: `stored_images`)."""
    if not 0 <= index < len(dataset):
        raise ValueError(f"{dataset.directory} has no trial {index} (it holds trials 0 to {len(dataset) - 1})")
    f, row = dataset.locate(index)
    keys = ["trial_index", "trial_seed", "object_id", "gel_generation", *CHECKED, *REPORTED]
    stored = {key: f[key][row] for key in keys if key in f}
    return {key: value.decode() if isinstance(value, bytes) else value for key, value in stored.items()}


def stored_images(dataset: Dataset, index: int, keys) -> dict:
    f, row = dataset.locate(index)
    return {key: f[key][row] for key in keys if key in f}


def trial_spec(plan: CollectionPlan, stored: dict) -> TrialSpec:
    """The spec the collection ran the stored trial with; refuses a trial that does not follow from the plan."""
    i = int(stored["trial_index"])
    spec = TrialSpec(index=i, dataset_seed=plan.seed, object_id=plan.object_for_trial(i),
                     gel_generation=gel_generations(plan.seed, i))
    expected = {"object_id": (spec.object_id, stored["object_id"]),
                "trial_seed": (spec.seed, int(stored["trial_seed"])),
                "gel_generation": (tuple(spec.gel_generation), tuple(int(g) for g in stored["gel_generation"]))}
    wrong = [f"{key} {then} stored, {now} from the plan" for key, (now, then) in expected.items() if now != then]
    if wrong:
        raise ReplayRefused(f"trial {i} does not follow from its dataset's plan: {'; '.join(wrong)}")
    return spec


def replay_trial(directory, index: int, *, scenario_file=None, meshcat=None, realtime: bool = False) -> ReplayResult:
    """Simulates the dataset's `index`-th stored trial again and compares it with what is stored.
    With `meshcat` the trial is drawn there and recorded as an animation (published at the end;
    `meshcat.StaticHtml()` is then a self-contained page); `realtime` paces it for watching live."""
    dataset = Dataset(directory)
    plan = collection_plan(directory, dataset.manifest, scenario_file)
    stored = stored_trial(dataset, index)
    spec = trial_spec(plan, stored)
    scenario = scenario_for(plan, spec.object_id)
    world = CollectionWorld(scenario, object_description(scenario), meshcat=meshcat)
    if meshcat is not None:
        world.world.simulator.set_target_realtime_rate(1.0 if realtime else 0.0)
        meshcat.StartRecording(frames_per_second=RECORDING_FPS, set_visualizations_while_recording=realtime)
    record = world.run(spec)
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
    return ReplayResult(trial_index=spec.index, object_id=spec.object_id, trial_seed=spec.seed,
                        gel_generation=tuple(spec.gel_generation), scenario_hash=plan.identity()["scenario_hash"],
                        comparisons=_compare(stored, record),
                        **_compare_images(stored_images(dataset, index, world.image_shapes()), record.images))


def _replayed_value(record, field: str):
    if field.startswith("outcome/"):
        return getattr(record, field.split("/", 1)[1])
    return getattr(record, field)


def _compare(stored: dict, record) -> list:
    comparisons = []
    for field in (*CHECKED, *REPORTED):
        if field in stored:
            value = stored[field]
            value = value.item() if isinstance(value, np.generic) else value
            comparisons.append(Comparison(field, value, _replayed_value(record, field), field in CHECKED))
    return comparisons


def _compare_images(stored: dict, replayed: dict) -> dict:
    """How many of the stored images the replay rendered identically (an invalid trial has none)."""
    keys = [key for key in stored if key in replayed]
    differences = [_largest_difference(np.asarray(stored[key], float), np.asarray(replayed[key], float))
                   for key in keys]
    return {"images_identical": sum(d == 0.0 for d in differences), "images_compared": len(keys),
            "images_max_difference": max(differences, default=0.0)}


def _largest_difference(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a - b| over the pixels; depth has no-return pixels (inf, NaN) that must match
    as they are (any other difference there is infinite)."""
    if a.shape != b.shape:
        return float("inf")
    finite = np.isfinite(a) & np.isfinite(b)
    if not np.array_equal(a[~finite], b[~finite], equal_nan=True):
        return float("inf")
    return float(np.max(np.abs(a[finite] - b[finite]), initial=0.0))
