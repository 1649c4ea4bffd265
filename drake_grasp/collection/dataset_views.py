"""A stored dataset for people and for other tools: one trial on one sheet (`dataset show`), and
every trial as PNG images or NumPy archives with a CSV of the numbers (`dataset export`).

Both read through drake_grasp.dataset one trial at a time, so a dataset of any size streams, and
both show only what the dataset records: a dataset imported from the paper's real grasps has no
depth, pressure maps, gripper pose or grasp parameters, and its sheet and CSV say "not recorded"
where a simulated trial has numbers.
"""

import csv
import json
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from drake_grasp import modalities
from drake_grasp.collection.figures import tile, to_bgr
from drake_grasp.dataset import Dataset
from drake_grasp.locking import output_lock

# The per-trial numbers a dataset may hold (drake_grasp/dataset/schema.py), in reading order.
SCALAR_FIELDS = ("trial_index", "trial_seed", "object_id", "valid", "invalid_reason", "label", "gripper_width_tb",
                 "gripper_force_tb", "outcome/lift_height_m", "outcome/slip_m", "outcome/rotation_rad")
# Vector fields and the names of their components (CSV columns are FIELD_COMPONENT).
VECTOR_FIELDS = {
    "theta": ("x_m", "y_m", "z_m", "phi_rad", "force_n"),
    "gripper_pose_tb": ("x_m", "y_m", "z_m", "qw", "qx", "qy", "qz"),
    "cylinder_fit": ("x_m", "y_m", "radius_m", "top_z_m"),
    "object_xy_true": ("x_m", "y_m"),
    "gel_generation": ("left", "right"),
}
LABELS = {1: "success", 0: "failure", -1: "invalid"}
FORMATS = ("png", "npz")
TEXT_LINE_PX = 16


def image_keys(store: Dataset) -> list:
    """Every stored image key of the dataset ("rgb/ta", ..., "pressure_left/tb"), registry order."""
    return [key for name in store.modalities() if modalities.get(name).is_image for key in modalities.get(name).keys()]


def _plain(value):
    """A stored value as JSON: bytes decoded, numpy scalars unwrapped, NaN (not recorded) as None."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def stored_numbers(store: Dataset, index: int) -> dict:
    """The trial's numbers (everything but images) that the dataset records, as stored (strings
    decoded; NaN where a source did not record a value)."""
    keys = [key for key in (*SCALAR_FIELDS, *VECTOR_FIELDS) if store.has(key)]
    stored = store.read(index, keys)
    return {key: value.decode() if isinstance(value, bytes) else value for key, value in stored.items()}


def trial_numbers(store: Dataset, index: int) -> dict:
    """stored_numbers as JSON values (None: not recorded)."""
    return {key: _plain(value) for key, value in stored_numbers(store, index).items()}


def csv_row(numbers: dict) -> dict:
    """trial_numbers flattened to CSV columns (vectors one column per component)."""
    row = {}
    for key, value in numbers.items():
        if key in VECTOR_FIELDS:
            row.update({f"{key}_{name}": v for name, v in zip(VECTOR_FIELDS[key], value)})
        else:
            row[key.replace("outcome/", "")] = value
    return row


def _text_lines(numbers: dict) -> list:
    def show(value, scale=1.0, unit=""):
        return "not recorded" if value is None else f"{value * scale:.1f}{unit}"

    label = LABELS.get(numbers.get("label"), str(numbers.get("label")))
    lines = [f"trial {numbers.get('trial_index')}   object {numbers.get('object_id')}   -> {label}"
             + ("" if numbers.get("valid", True) else f" ({numbers.get('invalid_reason')})")]
    theta = numbers.get("theta")
    if theta is not None:
        x, y, z, phi, force = theta
        lines.append("theta: " + ("not recorded" if None in theta else
                                  f"x {x * 1000:.1f} mm  y {y * 1000:.1f} mm  z {z * 1000:.1f} mm  "
                                  f"phi {phi:.2f} rad  F {force:.1f} N"))
    lines.append(f"at Tb: gripper width {show(numbers.get('gripper_width_tb'), 1000, ' mm')}, "
                 f"force {show(numbers.get('gripper_force_tb'), 1, ' N')}")
    lines.append(f"outcome: lift {show(numbers.get('outcome/lift_height_m'), 1000, ' mm')}, "
                 f"slip {show(numbers.get('outcome/slip_m'), 1000, ' mm')}, "
                 f"rotation {show(numbers.get('outcome/rotation_rad'), 1, ' rad')}")
    if "gel_generation" in numbers:
        lines.append(f"gels in use: left {numbers['gel_generation'][0]}, right {numbers['gel_generation'][1]}"
                     f"   trial seed {numbers.get('trial_seed')}")
    return lines


def trial_sheet(directory, index: int) -> tuple:
    """(BGR sheet, numbers): a row of tiles per image modality (its Ta / Tb / Tc), then the numbers."""
    store = Dataset(directory)
    if not 0 <= index < len(store):
        raise ValueError(f"{directory} has trials 0..{len(store) - 1}; there is no trial {index}")
    numbers = trial_numbers(store, index)
    images = store.read(index, image_keys(store))
    rows = []
    for name in dict.fromkeys(key.split("/")[0] for key in images):
        tiles = []
        for key in (k for k in images if k.split("/")[0] == name):
            picture = tile(to_bgr(key, images[key]))
            moment = key.split("/")[1].capitalize()
            cv2.putText(picture, f"{name} {moment}", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1)
            tiles.append(picture)
        rows.append(np.hstack(tiles))
    lines = _text_lines(numbers)
    width = max([r.shape[1] for r in rows] + [640])
    text = np.zeros((TEXT_LINE_PX * len(lines) + 6, width, 3), np.uint8)
    for k, line in enumerate(lines):
        cv2.putText(text, line, (4, TEXT_LINE_PX * (k + 1)), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1)
    sheet = np.vstack([text] + [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0))) for r in rows])
    return sheet, numbers


def parse_selection(text: str | None, count: int) -> list:
    """None -> every trial; "A:B" -> A..B-1; "3,7,9" -> those (each checked against `count`)."""
    if text is None:
        return list(range(count))
    if ":" in text:
        start, _, stop = text.partition(":")
        chosen = list(range(int(start or 0), int(stop) if stop else count))
    else:
        chosen = [int(part) for part in text.split(",") if part.strip()]
    outside = [i for i in chosen if not 0 <= i < count]
    if outside:
        raise ValueError(f"--trials: the dataset has trials 0..{count - 1}, not {outside[:5]}")
    return chosen


def _write_png(folder: Path, key: str, image: np.ndarray) -> None:
    path = folder / f"{key.replace('/', '_')}.png"
    if modalities.get(key.split("/")[0]).kind == "depth":
        # Depth as 16-bit millimetres, the usual lossless depth PNG (0: no reading).
        millimetres = np.nan_to_num(np.asarray(image, float) * 1000.0, nan=0.0, posinf=0.0)
        cv2.imwrite(str(path), np.clip(np.round(millimetres), 0, 65535).astype(np.uint16))
    else:
        cv2.imwrite(str(path), to_bgr(key, image))


def export_dataset(directory, out, *, fmt: str, trials=None, progress: bool = False) -> dict:
    """Writes `trials` (default all) under `out`: per trial a folder of PNGs (colour and tactile
    as they are, depth as 16-bit mm, pressure colour-mapped) or one .npz of every stored array at
    its stored dtype (keys as in the dataset, "rgb/ta"); and trials.csv (the numbers, one row per
    trial) and export.json (what was written, the source's manifest notes). Returns export.json.
    Holds `out`'s lock (drake_grasp/locking.py), as collect does: a second writer is refused."""
    if fmt not in FORMATS:
        raise ValueError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    store = Dataset(directory)
    trials = list(range(len(store))) if trials is None else list(trials)
    with output_lock(out, "dataset export"):
        return _export(directory, store, Path(out), fmt, trials, progress)


def _export(directory, store: Dataset, out: Path, fmt: str, trials: list, progress: bool) -> dict:
    keys = image_keys(store)
    rows = []
    for index in tqdm(trials, desc=f"export {fmt}", disable=not progress, unit="trial"):
        stored = stored_numbers(store, index)
        images = store.read(index, keys)
        name = f"trial-{index:06d}"
        if fmt == "png":
            folder = out / name
            folder.mkdir(exist_ok=True)
            for key, image in images.items():
                _write_png(folder, key, image)
        else:
            np.savez_compressed(out / f"{name}.npz", **{key: np.asarray(v) for key, v in stored.items()}, **images)
        rows.append({"file": name if fmt == "png" else f"{name}.npz",
                     **csv_row({key: _plain(value) for key, value in stored.items()})})
    columns = list(dict.fromkeys(column for row in rows for column in row))
    with open(out / "trials.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, restval="")
        writer.writeheader()
        writer.writerows({k: ("" if v is None else v) for k, v in row.items()} for row in rows)
    summary = {"dataset": str(directory), "format": fmt, "trials": len(rows), "images": keys,
               "units": "metres, radians, newtons; depth PNGs in millimetres (uint16, 0: no reading)",
               **{k: store.manifest[k] for k in ("source", "lacks") if k in store.manifest}}
    (out / "export.json").write_text(json.dumps(summary, indent=1))
    return summary
