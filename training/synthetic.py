"""Synthetic datasets in the collection format (drake_grasp/dataset/schema.py), for tests and
benchmarks until the simulated study's data exists.

Every modality carries a cue to the label, so each Table 1 network can learn it:
- GelSight: Tb adds a bright contact blob to Ta; strong on both sensors for successes, weak for
  failures.
- RGB / depth: Tb adds the gripper (a dark bar, a nearer region) centred on the object for
  successes and beside it for failures; the object is drawn where the camera sees it. With
  front_cue="centring" no gripper is drawn (the camera sees only the object, as at Ta) and a
  failure's grasp point is 3-5 cm beside the object: the one cue is where the object sits in the
  window cropped about the grasp, which a shifted crop moves (issue 28).
- gripper pose: the grasp centre sits on the object for successes and beside it for failures.
Objects differ in colour and size; a few trials are invalid (label -1) to check they are skipped.
All randomness comes from generators seeded with (seed, trial).
"""

import json
from pathlib import Path

import numpy as np

from drake_grasp import modalities, rig, sensor_models
from drake_grasp.dataset import schema
from training.config import CameraGeometry
from training.transforms import project

RGB_CAMERA = CameraGeometry()
SIMULATOR_SENSORS = sensor_models.current()  # what synthetic data stands in for: this simulator's
DEPTH_CAMERA = CameraGeometry(position_m=list(rig.KINECT_DEPTH_POSITION_M), fov_deg=list(rig.KINECT_DEPTH_FOV_DEG))


def _box(image, centre_uv, half_uv, value):
    h, w = image.shape[:2]
    u0, v0 = int(centre_uv[0] - half_uv[0]), int(centre_uv[1] - half_uv[1])
    u1, v1 = int(centre_uv[0] + half_uv[0]) + 1, int(centre_uv[1] + half_uv[1]) + 1
    image[max(0, v0):max(0, min(h, v1)), max(0, u0):max(0, min(w, u1))] = value


def _front_images(rng, shape, camera, p_object, p_gripper, size_m, colour, depth: bool, gripper: bool = True):
    h, w = shape
    uv_object, uv_gripper, uv_edge = project(
        np.array([p_object, p_gripper, p_object + [0, size_m, size_m]]), camera, w, h)
    half = np.maximum(np.abs(uv_edge - uv_object), 1)
    if depth:
        ta = np.full((h, w), 1.0, np.float32) + np.linspace(-0.3, 0.3, h, dtype=np.float32)[::-1, None]
        ta += rng.normal(0, 0.003, (h, w)).astype(np.float32)
        _box(ta, uv_object, half, 0.7)
        tb = ta.copy()
        if gripper:
            _box(tb, uv_gripper, [0.6 * half[0], 1.5 * half[1]], 0.6)
    else:
        ta = np.empty((h, w, 3), np.uint8)
        ta[: h // 4], ta[h // 4:] = (115, 115, 122), (150, 120, 90)  # wall, table
        ta = np.clip(ta.astype(np.int16) + rng.integers(-3, 4, (h, w, 3)), 0, 255).astype(np.uint8)
        _box(ta, uv_object, half, colour)
        tb = ta.copy()
        if gripper:
            _box(tb, uv_gripper, [0.6 * half[0], 1.5 * half[1]], (30, 30, 30))
    return ta, tb


def _gelsight_images(rng, shape, tint, amplitude):
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    base = np.stack([90 + 40 * xx / w, 100 + 30 * yy / h, 120 - 20 * xx / w], axis=-1) + tint
    ta = base + rng.normal(0, 2, base.shape)
    cu, cv, r = rng.uniform(0.3, 0.7) * w, rng.uniform(0.3, 0.7) * h, rng.uniform(0.1, 0.2) * min(h, w)
    blob = amplitude * np.exp(-((xx - cu) ** 2 + (yy - cv) ** 2) / (2 * r * r))
    tb = base + blob[..., None] * np.array([1.0, 0.8, 0.6]) + rng.normal(0, 2, base.shape)
    return tuple(np.clip(image, 0, 255).astype(np.uint8) for image in (ta, tb))


FRONT_CUES = ("gripper", "centring")


def _trial(i, seed, n_objects, shapes, invalid_fraction, front_cue="gripper", window_jitter_m=0.0):
    rng = np.random.default_rng([seed, i])
    k = i % n_objects
    object_rng = np.random.default_rng([seed, 1_000_000 + k])
    colour = object_rng.integers(40, 255, 3)
    size_m = object_rng.uniform(0.03, 0.06)
    valid = rng.random() >= invalid_fraction
    success = bool(rng.random() < 0.6)
    p_object = np.array([rng.uniform(0.55, 0.75), rng.uniform(-0.15, 0.15), size_m])
    failure_offset_m = (0.05, 0.08) if front_cue == "gripper" else (0.03, 0.05)
    offset_m = rng.uniform(0.0, 0.01) if success else rng.uniform(*failure_offset_m)
    direction = rng.choice([-1.0, 1.0])
    p_gripper = p_object + [0.0, direction * offset_m, 0.0]
    phi = rng.uniform(0, np.pi)
    force = rng.uniform(5, 80)
    images = {}
    if valid:
        for group, camera, is_depth in (("rgb", RGB_CAMERA, False), ("depth", DEPTH_CAMERA, True)):
            ta, tb = _front_images(rng, shapes[f"{group}/ta"][0][:2], camera, p_object, p_gripper, size_m,
                                   colour, is_depth, gripper=front_cue == "gripper")
            images[f"{group}/ta"], images[f"{group}/tb"] = ta, tb
        for side, tint in (("left", 0.0), ("right", 12.0)):
            amplitude = rng.uniform(60, 110) if success else rng.uniform(0, 25)
            ta, tb = _gelsight_images(rng, shapes[f"gelsight_{side}/ta"][0][:2], tint, amplitude)
            images[f"gelsight_{side}/ta"], images[f"gelsight_{side}/tb"] = ta, tb
    # The pose the crop is centred on, moved across the jaw by up to window_jitter_m: the window
    # no longer says where the grasp is (drawn last, so other trials' streams do not change).
    p_window = p_gripper + [0.0, rng.uniform(-window_jitter_m, window_jitter_m), 0.0] if window_jitter_m else p_gripper
    return schema.TrialRecord(
        trial_index=i, trial_seed=int(np.random.SeedSequence([seed, i]).generate_state(1, np.uint64)[0]),
        object_id=f"synthetic_{k:03d}", object_json=json.dumps({"size_m": size_m, "colour": colour.tolist()}),
        valid=valid, invalid_reason="" if valid else "synthetic invalid trial",
        label=(1 if success else 0) if valid else -1,
        theta=np.array([*p_gripper, phi, force]),
        gripper_pose_tb=np.array([*p_window, np.cos(phi / 2), 0.0, 0.0, np.sin(phi / 2)]),
        gripper_width_tb=2 * size_m, gripper_force_tb=force, cylinder_fit=np.array([*p_object[:2], size_m, 2 * size_m]),
        object_xy_true=p_object[:2], lift_height_m=0.1 if success else 0.0, slip_m=0.0, rotation_rad=0.0,
        gel_generation=(0, 0), images=images, timings={})


def write_synthetic_dataset(directory, *, trials: int = 64, objects: int = 8, seed: int = 0,
                            rgb_shape=(180, 320), depth_shape=(106, 128), gelsight_shape=(240, 320),
                            trials_per_shard: int = 32, invalid_fraction: float = 0.05,
                            sensors: dict | None = SIMULATOR_SENSORS, front_cue: str = "gripper",
                            window_jitter_m: float = 0.0) -> Path:
    """Writes `trials` synthetic trials of `objects` objects as shards + manifest; returns the folder.
    `sensors`: the sensor-model record it claims (default this simulator's; None: a schema 1
    dataset, made before the record existed). `front_cue`: one of FRONT_CUES (module docstring).
    `window_jitter_m`: the recorded grasp pose (which the front crops are centred on) moved across
    the jaw by a uniform amount up to this, in every trial, training and test alike: a shift of
    the window that the network cannot undo, unlike a training-only augmentation."""
    if front_cue not in FRONT_CUES:
        raise ValueError(f"front_cue: one of {FRONT_CUES}, got {front_cue!r}")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    shapes = {}
    for snapshot in modalities.SNAPSHOTS:
        shapes[f"rgb/{snapshot}"] = ((*rgb_shape, 3), np.uint8)
        shapes[f"depth/{snapshot}"] = (tuple(depth_shape), np.float32)
        for side in ("left", "right"):
            shapes[f"gelsight_{side}/{snapshot}"] = ((*gelsight_shape, 3), np.uint8)
    for modality in modalities.of_kind("pressure"):
        for key in modality.keys():
            shapes[key] = (tuple(gelsight_shape), np.float16)
    recorded = {} if sensors is None else {schema.SENSOR_MODELS_ATTR: sensors}
    manifest = {"dataset_seed": seed, "trials": trials, "shard_size": trials_per_shard,
                "scenario_hash": "synthetic", "software_version": "synthetic", "shards": {},
                "schema_version": 1 if sensors is None else schema.SCHEMA_VERSION, **recorded}
    for first in range(0, trials, trials_per_shard):
        records = [_trial(i, seed, objects, shapes, invalid_fraction, front_cue, window_jitter_m)
                   for i in range(first, min(trials, first + trials_per_shard))]
        name = f"shard-{first // trials_per_shard:06d}.h5"
        digest = schema.write_shard(directory / name, records, image_shapes=shapes,
                                    attrs={"dataset_seed": seed, "first_trial": first,
                                           "scenario_hash": "synthetic", "software_version": "synthetic",
                                           **recorded})
        manifest["shards"][name] = {"file": name, "first": first, "count": len(records), "sha256": digest}
    schema.write_manifest(directory, manifest)
    return directory
