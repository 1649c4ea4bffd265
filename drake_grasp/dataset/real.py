"""The paper's real grasps (Calandra et al. 2017) imported as a dataset of this project.

The authors released 9,269 grasps as files `calandra_corl2017_NNN.h5` in deepdish's HDF5 layout
(deepdish_layout.py), each a list of trials with these fields:

    object_name                          str        the object grasped
    is_gripping                          bool       the outcome: lifted and held
    kinectA_rgb_{before,during,after}    (H, W, 3)  uint8, the front Kinect's colour image
    gelsightA_{before,during,after}      (960, 1280, 3) uint8, one GelSight sensor
    gelsightB_{before,during,after}      (960, 1280, 3) uint8, the other

How they map onto this project's modalities (drake_grasp/modalities.py) and format (schema.py):
before / during / after -> Ta / Tb / Tc; is_gripping -> label (1 success, 0 failure);
kinectA_rgb -> "rgb"; gelsightA -> "gelsight_left", gelsightB -> "gelsight_right" (the files
name the sensors A and B, the paper's Table 1 L and R; A as left is this importer's convention);
object_name -> object_id, so object-wise splits group trials by object as the paper's did.

What the real data does not have, and so an imported dataset does not either: depth images,
GelSight pressure maps, the gripper pose, width and force, the grasp parameters theta and the
outcome measurements (lift, slip, rotation). Numbers are stored as NaN; the depth, pressure and
pose modalities are not stored at all, so `Dataset.modalities()` does not list them and the
networks that read them (depth, vision + gripper pose) refuse to train, saying why.

`import_real` streams: it opens one file at a time and holds one shard of trials in memory (16
at full resolution is about 0.6 GB; `max_width` shrinks images as they are read). A trial that
lacks a field is kept as an invalid trial whose reason names the field and the file.
"""

import json
from pathlib import Path

import cv2
import h5py
import numpy as np

from drake_grasp import __version__
from drake_grasp.dataset import deepdish_layout
from drake_grasp.dataset.schema import (
    MANIFEST,
    SCHEMA_VERSION,
    DatasetError,
    TrialRecord,
    write_manifest,
    write_shard,
)
from drake_grasp.locking import output_lock
from drake_grasp.modalities import SNAPSHOTS

SOURCE = "calandra_corl2017"
MOMENTS = {"ta": "before", "tb": "during", "tc": "after"}
SENSORS = {"rgb": "kinectA_rgb", "gelsight_left": "gelsightA", "gelsight_right": "gelsightB"}
LABEL_FIELD, OBJECT_FIELD = "is_gripping", "object_name"
ABSENT_MODALITIES = ("depth", "pressure_left", "pressure_right", "pose")
LACKS = ("the real dataset (Calandra et al. 2017) records colour and GelSight images and the label only: no depth "
         "images, no GelSight pressure maps, no gripper pose, width or force, no grasp parameters theta and no "
         "lift, slip or rotation")
DEFAULT_SHARD_SIZE = 16


def source_field(modality: str, moment: str) -> str:
    """The real dataset's field of a modality at a moment: ("rgb", "tb") -> "kinectA_rgb_during"."""
    return f"{SENSORS[modality]}_{MOMENTS[moment]}"


IMAGE_FIELDS = {f"{modality}/{moment}": source_field(modality, moment) for modality in SENSORS for moment in SNAPSHOTS}


def count_trials(path) -> int:
    with h5py.File(path, "r") as f:
        return len(deepdish_layout.list_items(f))


def _shrunk(image: np.ndarray, max_width: int | None) -> np.ndarray:
    if max_width is None or image.shape[1] <= max_width:
        return image
    height = int(round(image.shape[0] * max_width / image.shape[1]))
    return cv2.resize(image, (max_width, height), interpolation=cv2.INTER_AREA)


def read_trial(item, *, max_width: int | None = None) -> tuple:
    """(object name, label or None, {dataset key: image}, problem or "") of one real trial."""
    problems = []
    try:
        object_name = str(deepdish_layout.read_value(item, OBJECT_FIELD)).strip()
    except KeyError:
        object_name, problems = "unknown", [OBJECT_FIELD]
    try:
        # A bool attribute, or a one-element array (the recorder's own files stored [is_gripping]).
        label = int(bool(np.asarray(deepdish_layout.read_value(item, LABEL_FIELD)).reshape(-1)[0]))
    except KeyError:
        label, problems = None, problems + [LABEL_FIELD]
    images = {}
    for key, name in IMAGE_FIELDS.items():
        try:
            image = np.asarray(deepdish_layout.read_value(item, name))
        except KeyError:
            problems.append(name)
            continue
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            problems.append(f"{name} is {image.dtype} {image.shape}, not (H, W, 3) uint8")
            continue
        images[key] = _shrunk(image, max_width)
    return object_name, label, images, ("missing or unusable: " + ", ".join(problems)) if problems else ""


def _record(index: int, origin: dict, object_name: str, label, images: dict, problem: str, shapes: dict):
    for key, image in images.items():  # every trial of a shard has the first trial's image sizes
        (height, width, _), _ = shapes[key]
        if image.shape[:2] != (height, width):
            images[key] = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
    valid = not problem
    unknown = float("nan")
    return TrialRecord(
        trial_index=index, trial_seed=0, object_id=object_name, object_json=json.dumps({"source": SOURCE, **origin}),
        valid=valid, invalid_reason=problem, label=label if valid else -1, theta=np.full(5, unknown),
        gripper_pose_tb=None, gripper_width_tb=unknown, gripper_force_tb=unknown, cylinder_fit=np.full(4, unknown),
        object_xy_true=np.full(2, unknown), lift_height_m=unknown, slip_m=unknown, rotation_rad=unknown,
        gel_generation=(0, 0), images=images if valid else {}, timings={})


def import_real(paths, out, *, shard_size: int = DEFAULT_SHARD_SIZE, max_width: int | None = None,
                progress=None) -> dict:
    """Imports the real trials of `paths` (in the order given, each file's in its order) into a
    new dataset folder `out` (holding its lock, drake_grasp/locking.py, as collect does); returns
    its manifest. `progress(done, total)` is called per trial."""
    paths = [Path(p) for p in paths]
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"no such file: {', '.join(missing)}")
    with output_lock(out, "dataset import-real"):
        return _import(paths, Path(out), shard_size, max_width, progress)


def _import(paths: list, out: Path, shard_size: int, max_width: int | None, progress) -> dict:
    if (out / MANIFEST).is_file():
        raise DatasetError(f"{out} already holds a dataset; import into a new folder")
    total = sum(count_trials(p) for p in paths)  # opens each file's list only: cheap
    manifest = {"source": SOURCE, "source_files": [p.name for p in paths], "lacks": LACKS,
                "absent_modalities": list(ABSENT_MODALITIES), "trials": total, "shard_size": shard_size,
                "schema_version": SCHEMA_VERSION, "software_version": __version__, "shards": {}}
    shapes, pending, done = None, [], 0

    def flush():
        nonlocal pending
        shard = len(manifest["shards"])
        name, first = f"shard-{shard:06d}.h5", pending[0].trial_index
        digest = write_shard(out / name, pending, image_shapes=shapes,
                             attrs={"software_version": __version__, "first_trial": first, "source": SOURCE})
        manifest["shards"][str(shard)] = {
            "file": name, "first": first, "count": len(pending), "sha256": digest,
            "valid": sum(r.valid for r in pending), "successes": sum(r.label == 1 for r in pending)}
        write_manifest(out, manifest)
        pending = []

    for path in paths:
        with h5py.File(path, "r") as f:
            for entry, item in enumerate(deepdish_layout.list_items(f)):
                object_name, label, images, problem = read_trial(item, max_width=max_width)
                if shapes is None and not problem:
                    shapes = {key: (image.shape, np.uint8) for key, image in images.items()}
                    # The real Kinect is not the rig's camera: where the table lies in its frame is
                    # unknown here, so training sees the whole frame unless data.rgb_crop_box says.
                    height, width = images["rgb/ta"].shape[:2]
                    manifest["crop_boxes"] = {"rgb": [0, 0, height, width]}
                pending.append(_record(done, {"file": path.name, "entry": entry}, object_name, label, images,
                                       problem, shapes or {}))
                done += 1
                if progress:
                    progress(done, total)
                if len(pending) >= shard_size and shapes is not None:
                    flush()
    if shapes is None:
        raise DatasetError(f"none of the {total} trials in {', '.join(manifest['source_files'])} has every field "
                           f"({OBJECT_FIELD}, {LABEL_FIELD}, {', '.join(IMAGE_FIELDS.values())})")
    if pending:
        flush()
    return manifest
