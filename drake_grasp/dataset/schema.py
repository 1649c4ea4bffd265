"""The dataset format on disk: HDF5 shards of trials and a manifest; writing and verifying them.

reader.py reads a dataset back (`Dataset`); info.py summarises one.

Layout of a dataset directory:

    manifest.json          dataset seed, trial count, shard size, scenario hash, software
                           version, the scenario YAML and the hash of its resolved form (for
                           `drake-grasp replay`), and for every finished shard its file name,
                           trial range and SHA-256 (written atomically after each shard)
    shard-000000.h5        trials [0, S), then [S, 2S), ... (S = trials per shard)

Each shard holds its trials stacked along the first axis of every dataset (n = trials in it):

    trial_index            (n,) int64      global trial number i
    trial_seed             (n,) uint64     the seed trial i's randomness came from: (dataset seed, i)
    object_id              (n,) str        which object; object_json (n,) str its properties,
                                           for analysis only, never a model input
    valid                  (n,) bool       false: the trial failed (IK, simulation); see invalid_reason
    invalid_reason         (n,) str
    label                  (n,) int8       1 success, 0 failure, -1 invalid
    theta                  (n, 5) float64  grasp parameters [x m, y m, z m, phi rad, F N]
    gripper_pose_tb        (n, 7) float64  grasp-centre pose at Tb: x, y, z (m), quaternion w, x, y, z
                                           (absent where the source has none: the pose modality)
    gripper_width_tb       (n,) float64    measured gap between the gels at Tb, m
    gripper_force_tb       (n,) float64    grip force applied at Tb, N
    cylinder_fit           (n, 4) float64  the depth-image cylinder [x, y, radius, top z] (m)
    object_xy_true         (n, 2) float64  the object's true position at Ta (for the fit's error)
    outcome/lift_height_m  (n,) float64    object rise between Tb and Tc
    outcome/slip_m         (n,) float64    object motion relative to the gripper, Tb -> Tc
    outcome/rotation_rad   (n,) float64    object rotation relative to the gripper, Tb -> Tc
    outcome/slip_onset_s   (n,) float64    from the lift's start to sustained slip (drake_grasp/slip.py);
                                           NaN: none, or not recorded (a dataset older than it)
    outcome/fall_s         (n,) float64    from the lift's start to the object lagging the gripper past
                                           the success rule's margin; NaN: never
    lift/slip_speed        (n, 300) float32  larger pad's slip speed, m/s, every 10 ms from the lift's
                                           start (NaN after Tc); absent where not recorded
    lift/object_lag        (n, 300) float32  the object's lag behind the gripper's rise since then, m
    gel_generation         (n, 2) int32    left, right gel instance in use (sensor wear)
    regrasp_adjustment     (n, 5) float64  a regrasp trial's adjustment of its first grasp, in that
                                           grasp's gripper frame (drake_grasp/adjustments.py); absent
                                           from datasets of single grasps
    rgb/{ta,tb,tc}         (n, H, W, 3) uint8    front colour camera
    depth/{ta,tb,tc}       (n, h, w) float32     front depth, m (0: out of range)
    gelsight_left/{ta,tb,tc}, gelsight_right/{ta,tb,tc}   (n, Hg, Wg, 3) uint8
    pressure_left/tb, pressure_right/tb                   (n, Hg, Wg) float32, Pa
    (these images are the default rig's: a shard holds one group per modality the rig records,
    drake_grasp/modalities.py, e.g. wrist_rgb/{ta,tb,tc} for a wrist camera)
    timings/{sim_s,wall_s,render_s}                        (n,) float64

Shard attributes: schema_version, software_version, scenario_hash, dataset_seed, first_trial,
and (schema_version 2 on) sensor_models: the JSON of drake_grasp/sensor_models.py's record of the
models that made the shard's signals (the manifest holds the same record). Schema versions:
1, the first; 2, shards and manifest record their sensor models (version 1 datasets are still
read: their record is None, "unrecorded").
Images are chunked one trial per chunk and LZF-compressed (fast, lossless).
"""

import dataclasses as dc
import hashlib
import json
from pathlib import Path

import h5py
import numpy as np

from drake_grasp import modalities, storage

SCHEMA_VERSION = 2
SENSOR_MODELS_ATTR = "sensor_models"
MANIFEST = "manifest.json"
_STRINGS = h5py.string_dtype()


class DatasetError(RuntimeError):
    """A dataset or shard is missing, truncated, corrupted or inconsistent (named in the message)."""


@dc.dataclass
class TrialRecord:
    """Everything one trial stores (see the module docstring for units)."""

    trial_index: int
    trial_seed: int
    object_id: str
    object_json: str
    valid: bool
    invalid_reason: str
    label: int
    theta: np.ndarray
    gripper_pose_tb: np.ndarray | None  # None for every record of a source without it (real.py)
    gripper_width_tb: float
    gripper_force_tb: float
    cylinder_fit: np.ndarray
    object_xy_true: np.ndarray
    lift_height_m: float
    slip_m: float
    rotation_rad: float
    gel_generation: tuple
    images: dict  # "rgb/ta" -> array, ... (missing for an invalid trial: zeros are written)
    timings: dict  # sim_s, wall_s, render_s
    regrasp_adjustment: np.ndarray | None = None  # a regrasp trial's (collection/regrasp.py); else None
    slip_onset_s: float = float("nan")  # drake_grasp/slip.py
    fall_s: float = float("nan")
    lift_series: dict | None = None  # {"slip_speed": (300,), "object_lag": (300,)} float32, or None


SCALARS = {
    "trial_index": np.int64, "trial_seed": np.uint64, "label": np.int8, "valid": np.bool_,
    "gripper_width_tb": np.float64, "gripper_force_tb": np.float64,
}
VECTORS = {"theta": 5, "gripper_pose_tb": 7, "cylinder_fit": 4, "object_xy_true": 2, "regrasp_adjustment": 5}
# Vectors a source may not have: a shard whose records all lack one stores no column for it.
OPTIONAL_VECTORS = (modalities.POSE_KEY, "regrasp_adjustment")
OUTCOMES = ("lift_height_m", "slip_m", "rotation_rad", "slip_onset_s", "fall_s")
LIFT_SERIES = ("slip_speed", "object_lag")  # under lift/, (n, slip.SERIES_SAMPLES) float32
TIMINGS = ("sim_s", "wall_s", "render_s")


def image_keys(names=None) -> list:
    """The dataset keys of image modalities: those named, or every one in the registry (what the
    default rig records)."""
    chosen = [modalities.get(name) for name in names] if names is not None else \
        [m for m in modalities.MODALITIES.values() if m.is_image]
    return [key for modality in chosen for key in modality.keys()]


def shard_bytes(records: list, *, image_shapes: dict, attrs: dict) -> bytes:
    """The HDF5 file of `records`, built in memory (HDF5's core driver). `image_shapes` maps
    every image key to (shape, dtype) so invalid trials can be filled with zeros; its keys are
    what the shard stores (the rig's recorded modalities, in the registry's order). The bytes are
    those HDF5 would write to a file: only the writing itself moves out of HDF5 (write_shard)."""
    n = len(records)
    f = h5py.File(f"shard-in-memory-{id(records)}", "w", driver="core", backing_store=False)
    try:
        for key, value in attrs.items():
            f.attrs[key] = json.dumps(value, sort_keys=True) if key == SENSOR_MODELS_ATTR else value
        f.attrs["schema_version"] = SCHEMA_VERSION
        for name, dtype in SCALARS.items():
            f.create_dataset(name, data=np.array([getattr(r, name) for r in records], dtype=dtype))
        for name, width in VECTORS.items():
            if name in OPTIONAL_VECTORS and all(getattr(r, name) is None for r in records):
                continue  # not recorded: absent from the shard, as a camera the rig lacks
            f.create_dataset(name, data=np.array([np.asarray(getattr(r, name), float).reshape(width)
                                                  for r in records]).reshape(n, width))
        for name in ("object_id", "object_json", "invalid_reason"):
            f.create_dataset(name, data=[getattr(r, name) for r in records], dtype=_STRINGS)
        f.create_dataset("gel_generation", data=np.array([r.gel_generation for r in records], np.int32))
        for name in OUTCOMES:
            f.create_dataset(f"outcome/{name}", data=np.array([getattr(r, name) for r in records], float))
        _write_lift_series(f, records)
        for name in TIMINGS:
            f.create_dataset(f"timings/{name}", data=np.array([r.timings.get(name, 0.0) for r in records], float))
        for key, (shape, dtype) in image_shapes.items():
            data = f.create_dataset(key, shape=(n, *shape), dtype=dtype, chunks=(1, *shape), compression="lzf")
            for i, record in enumerate(records):
                if key in record.images:
                    data[i] = np.asarray(record.images[key], dtype=dtype).reshape(shape)
        f.flush()
        return f.id.get_file_image()
    finally:
        f.close()


def _write_lift_series(f, records: list) -> None:
    """lift/<series> for shards whose trials recorded them (NaN rows for the invalid ones)."""
    width = next((len(r.lift_series[name]) for r in records if r.lift_series for name in LIFT_SERIES), None)
    if width is None:
        return  # none recorded: absent from the shard
    for name in LIFT_SERIES:
        rows = [np.asarray(r.lift_series[name], np.float32) if r.lift_series else np.full(width, np.nan, np.float32)
                for r in records]
        f.create_dataset(f"lift/{name}", data=np.stack(rows))


def write_shard(path: Path, records: list, *, image_shapes: dict, attrs: dict) -> str:
    """Writes the records to `path` atomically (drake_grasp/storage.py: a partial name, fsync,
    rename); returns the file's SHA-256. HDF5 never writes to the disk itself: on a full disk
    it crashed the process (a segmentation fault in H5Dclose, h5py 3.16, errno 28), where a
    plain write is a StorageError naming the path and the space needed. The free space is
    checked first, so a shard that cannot fit costs no partial file."""
    return write_shard_bytes(path, shard_bytes(records, image_shapes=image_shapes, attrs=attrs), len(records))


def write_shard_bytes(path: Path, data: bytes, trials: int) -> str:
    """Writes a shard's file image (shard_bytes) to `path` as write_shard does; returns its SHA-256.
    The collector writes the shards its workers returned this way (collection/runner.py)."""
    path = Path(path)
    storage.require_space(path, len(data), f"its {trials} trials")
    storage.write_bytes(path, data)
    return hashlib.sha256(data).hexdigest()


def file_sha256(path: Path) -> str:
    sha = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            sha.update(block)
    return sha.hexdigest()


def read_manifest(directory: Path) -> dict:
    path = Path(directory) / MANIFEST
    if not path.is_file():
        raise DatasetError(f"{directory}: no {MANIFEST}; is this a drake-grasp dataset directory?")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise DatasetError(f"{path}: corrupted manifest ({error})") from None


def write_manifest(directory: Path, manifest: dict) -> None:
    """Atomically (storage.py): the manifest lists a shard only once the shard is in place."""
    storage.write_json(Path(directory) / MANIFEST, manifest, indent=1, sort_keys=True)


def shard_sensor_models(f: h5py.File):
    """An open shard's sensor-model record ({name: version}), or None for a version 1 shard."""
    text = f.attrs.get(SENSOR_MODELS_ATTR)
    if text is None:
        return None
    return json.loads(text.decode() if isinstance(text, bytes) else text)


def verify_shard(path: Path, expected_sha256: str | None = None, expected_trials: range | None = None) -> None:
    """Raises DatasetError naming the shard if it is missing, truncated, corrupted or wrong."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path.name}: shard missing")
    if expected_sha256 is not None and file_sha256(path) != expected_sha256:
        raise DatasetError(f"{path.name}: shard corrupted or truncated (checksum mismatch)")
    try:
        with h5py.File(path, "r") as f:
            indices = f["trial_index"][:]
            datasets = []
            f.visititems(lambda name, item: datasets.append((name, item.shape))
                         if isinstance(item, h5py.Dataset) else None)
            for key, shape in datasets:
                if shape[0] != len(indices):
                    raise DatasetError(f"{path.name}: {key} has {shape[0]} trials, expected {len(indices)}")
    except (OSError, KeyError) as error:
        raise DatasetError(f"{path.name}: shard unreadable ({error})") from None
    if expected_trials is not None and list(indices) != list(expected_trials):
        raise DatasetError(f"{path.name}: holds trials {indices[0]}..{indices[-1]}, expected "
                           f"{expected_trials.start}..{expected_trials.stop - 1}")
