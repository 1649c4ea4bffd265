"""Images of one stored trial: every snapshot as a PNG, and the Ta / Tb / Tc chronology sheet
(the paper's Figure 4: the front camera and both GelSight sensors before, during and after)."""

from pathlib import Path

import cv2
import numpy as np

from drake_grasp import modalities
from drake_grasp.dataset import Dataset
from drake_grasp.locking import output_lock
from drake_grasp.modalities import SNAPSHOTS
from drake_grasp.storage import write_png

ROWS = ("rgb", "gelsight_left", "gelsight_right")
TILE_HEIGHT_PX = 180


def parse_trial_argument(text: str):
    """"DIR:INDEX" -> (Path, int), with errors that say what is wrong."""
    directory, _, index = text.rpartition(":")
    if not directory or not index.lstrip("-").isdigit():
        raise ValueError(f"--trial must be DIR:INDEX (e.g. data/train:12), got {text!r}")
    return Path(directory), int(index)


def depth_to_bgr(depth: np.ndarray) -> np.ndarray:
    valid = np.isfinite(depth) & (depth > 0)
    scaled = np.zeros(depth.shape, np.uint8)
    if valid.any():
        low, high = np.percentile(depth[valid], [1, 99])
        scaled[valid] = np.clip(255 * (high - depth[valid]) / max(high - low, 1e-6), 0, 255).astype(np.uint8)
    return cv2.applyColorMap(scaled, cv2.COLORMAP_VIRIDIS)


def pressure_to_bgr(pressure: np.ndarray) -> np.ndarray:
    pressure = np.nan_to_num(pressure, nan=0.0, posinf=0.0)
    peak = float(np.max(pressure)) if np.max(pressure) > 0 else 1.0
    return cv2.applyColorMap((255 * np.clip(pressure / peak, 0, 1)).astype(np.uint8), cv2.COLORMAP_INFERNO)


def tile(image_bgr: np.ndarray) -> np.ndarray:
    h, w = image_bgr.shape[:2]
    return cv2.resize(image_bgr, (int(round(w * TILE_HEIGHT_PX / h)), TILE_HEIGHT_PX), interpolation=cv2.INTER_AREA)


def to_bgr(key: str, image: np.ndarray) -> np.ndarray:
    """A stored image (dataset key "rgb/ta", "depth/tb", ...) as an 8-bit BGR picture for a PNG:
    colour as it is, depth and pressure through a colour map."""
    kind = modalities.get(key.split("/")[0]).kind
    if kind == "depth":
        return depth_to_bgr(image)
    if kind == "pressure":
        return pressure_to_bgr(image.astype(float))
    return np.ascontiguousarray(image[..., ::-1])


def grasp_summary(theta) -> str:
    """"F=20.0 N  z=35 mm  phi=1.20", or what a source without grasp parameters (the real
    dataset) lacks."""
    if not np.all(np.isfinite(theta)):
        return "grasp parameters not recorded"
    z, phi, force = theta[2:]
    return f"F={force:.1f} N  z={z * 1000:.0f} mm  phi={phi:.2f}"


def render_trial(directory, index: int, out) -> list:
    """Writes the trial's images under `out` (holding its lock, drake_grasp/locking.py, as every
    writer of an output folder does); returns the paths written."""
    dataset = Dataset(directory)
    if not 0 <= index < len(dataset):
        raise ValueError(f"{directory} has trials 0..{len(dataset) - 1}; there is no trial {index}")
    with output_lock(out, "render"):
        return _render_trial(dataset, index, Path(out))


def _render_trial(dataset: Dataset, index: int, out: Path) -> list:
    keys = [key for name in dataset.modalities() if modalities.get(name).is_image
            for key in modalities.get(name).keys()]
    keys += ["label", "object_id", "theta"]
    data = dataset.read(index, keys)
    files = []
    for key in keys[:-3]:
        path = out / f"trial{index}_{key.replace('/', '_')}.png"
        write_png(path, to_bgr(key, data[key]))
        files.append(path)
    rows = []
    for group in ROWS:
        tiles = [tile(data[f"{group}/{s}"][..., ::-1].copy()) for s in SNAPSHOTS]
        for picture, moment in zip(tiles, ("Ta", "Tb", "Tc")):
            cv2.putText(picture, f"{group} {moment}", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1)
        rows.append(np.hstack(tiles))
    width = max(r.shape[1] for r in rows)
    sheet = np.vstack([np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0))) for r in rows])
    label = {1: "success", 0: "failure", -1: "invalid"}[int(data["label"])]
    object_id = data["object_id"].decode() if isinstance(data["object_id"], bytes) else data["object_id"]
    banner = np.zeros((22, width, 3), np.uint8)
    cv2.putText(banner, f"trial {index}  {object_id}  {grasp_summary(data['theta'])}  -> {label}",
                (4, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1)
    path = out / f"trial{index}_chronology.png"
    write_png(path, np.vstack([banner, sheet]))
    files.append(path)
    return [str(f) for f in files]
