"""Real presses of a ball on a GelSight, as a user gives them, and the measures taken on them.

A press file is either
  - an `.npz` of plain arrays (numpy refuses object arrays: nothing is unpickled) laid out as
    ObjectFolder's `calibs/dataPack.npz` (Taxim's ball presses): `imgs` (N, H, W, 3) uint8, the
    no-contact frame `f0` (H, W, 3) uint8, optionally `touch_center` (N, 2) pixels (x, y) and
    `touch_radius` (N,) pixels (hand annotations), `names` (N,); or
  - a folder of images (PNG/JPEG, one press each, sorted by name) with the no-contact frame given
    apart (`--background`, an image or an `.npy` array).
Colour channels are stored B, G, R (OpenCV's order, as Taxim's data are) and returned R, G, B, the
renderer's order.

The measures (studies/edge_rise.py, the calibration's report): the difference image's magnitude
(sum over channels of |frame - no-contact|, DN) averaged over rings of one pixel about the
imprint's centre, and the 10-90% rise of that profile's outer edge.
"""

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")


@dataclass
class Presses:
    images: np.ndarray  # (N, H, W, 3) uint8 RGB
    background: np.ndarray  # (H, W, 3) uint8 RGB, the no-contact frame
    names: list
    centres_px: np.ndarray | None = None  # (N, 2) (x, y) pixels, annotated; None: not given
    radii_px: np.ndarray | None = None  # (N,) annotated contact radii, pixels; None: not given

    def subset(self, indices) -> "Presses":
        indices = list(indices)

        def pick(array):
            return None if array is None else np.asarray(array)[indices]

        return Presses(self.images[indices], self.background, [self.names[i] for i in indices],
                       pick(self.centres_px), pick(self.radii_px))

    def differences(self) -> np.ndarray:
        """(N, H, W, 3) float32 frame - no-contact frame, DN."""
        return self.images.astype(np.float32) - self.background.astype(np.float32)


def _as_rgb_u8(array: np.ndarray, what: str) -> np.ndarray:
    array = np.asarray(array)
    if array.ndim != 3 or array.shape[2] != 3:
        raise ValueError(f"{what} must be a colour image (H, W, 3), got shape {array.shape}")
    if array.dtype != np.uint8:
        if not np.issubdtype(array.dtype, np.number) or array.min() < 0 or array.max() > 255:
            raise ValueError(f"{what} must hold 8-bit values 0-255")
        array = np.rint(array).astype(np.uint8)
    return cv2.cvtColor(array, cv2.COLOR_BGR2RGB)


def _read_image(path: Path) -> np.ndarray:
    if path.suffix.lower() == ".npy":
        return np.load(path, allow_pickle=False)
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ValueError(f"{path}: not an image OpenCV can read")
    return image


def load_presses(path, background=None) -> Presses:
    """The presses at `path` (an .npz or a folder of images); background: the no-contact frame's
    file, required for a folder and overriding an .npz's `f0`."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{path}: no such file or folder of presses")
    centres = radii = None
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise ValueError(f"{path}: no press images ({', '.join(IMAGE_SUFFIXES)}) in this folder")
        raw = [_read_image(p) for p in files]
        shapes = {im.shape for im in raw}
        if len(shapes) != 1:
            raise ValueError(f"{path}: the press images differ in shape ({sorted(shapes)}); all must match")
        images_bgr, names, f0 = np.stack(raw), [p.name for p in files], None
    else:
        with np.load(path, allow_pickle=False) as data:
            if "imgs" not in data:
                raise ValueError(f"{path}: no 'imgs' array (N, H, W, 3) of presses in this file")
            images_bgr = data["imgs"]
            f0 = data["f0"] if "f0" in data else None
            names = ([str(n) for n in data["names"]] if "names" in data
                     else [f"press_{i}" for i in range(len(images_bgr))])
            centres = np.asarray(data["touch_center"], float) if "touch_center" in data else None
            radii = np.asarray(data["touch_radius"], float) if "touch_radius" in data else None
    if background is not None:
        background_path = Path(background)
        if not background_path.is_file():
            raise ValueError(f"{background_path}: no such background (no-contact frame) file")
        f0 = _read_image(background_path)
    if f0 is None:
        raise ValueError(f"{path}: no background (no-contact frame): pass --background FILE"
                         + ("" if path.is_dir() else " or store it as 'f0' in the file"))
    if images_bgr.ndim != 4 or images_bgr.shape[3] != 3:
        raise ValueError(f"{path}: presses must be colour images (N, H, W, 3), got shape {images_bgr.shape}")
    background_rgb = _as_rgb_u8(f0, "the background")
    if images_bgr.shape[1:3] != background_rgb.shape[:2]:
        raise ValueError(f"{path}: presses are {images_bgr.shape[1]} x {images_bgr.shape[2]} px but the "
                         f"background is {background_rgb.shape[0]} x {background_rgb.shape[1]} px; they must match")
    images = np.stack([_as_rgb_u8(im, f"press {i}") for i, im in enumerate(images_bgr)])
    for what, array in (("touch_center", centres), ("touch_radius", radii)):
        if array is not None and len(array) != len(images):
            raise ValueError(f"{path}: {len(array)} '{what}' entries for {len(images)} presses")
    return Presses(images, background_rgb, names, centres, radii)


def magnitude(frame, reference) -> np.ndarray:
    """(H, W) sum over channels of |frame - reference|, DN."""
    return np.abs(frame.astype(float) - reference.astype(float)).sum(axis=2)


def radial_profile(diff: np.ndarray, centre_xy, mm_per_px: float):
    """(r_mm, mean of diff in rings of one pixel) about centre_xy = (x, y) in pixels."""
    h, w = diff.shape
    y, x = np.mgrid[0:h, 0:w]
    r_px = np.hypot(x + 0.5 - centre_xy[0], y + 0.5 - centre_xy[1])
    ring = r_px.astype(int)
    sums = np.bincount(ring.ravel(), weights=diff.ravel())
    counts = np.bincount(ring.ravel())
    keep = counts > 0
    return (np.flatnonzero(keep) + 0.5) * mm_per_px, sums[keep] / counts[keep]


def edge_rise_mm(r_mm: np.ndarray, profile: np.ndarray, far_from_mm: float, interpolate: bool = False) -> float:
    """10-90% fall of the profile's outer edge, taking the outermost crossings, after the far
    field (the median beyond far_from_mm) is subtracted (mm); nan without a signal. The
    crossings are the outermost rings at or above each level, or with `interpolate` the radius
    where the profile falls through the level between that ring and the next (a finer measure
    than the ring width, 0.1245 mm on the real presses: 5% of their edge rise)."""
    far = r_mm >= far_from_mm
    profile = profile - (np.median(profile[far]) if far.any() else 0.0)
    peak = float(profile[~far].max()) if (~far).any() else 0.0
    if not peak > 0:
        return float("nan")
    inside = ~far

    def outermost(level):
        above = np.flatnonzero(inside & (profile >= level * peak))
        if not len(above):
            return float("nan")
        k = above[-1]
        if not interpolate or k + 1 >= len(r_mm) or not inside[k + 1]:
            return float(r_mm[k])
        drop = profile[k] - profile[k + 1]  # > 0: ring k + 1 is inside and below the level
        return float(r_mm[k] + (profile[k] - level * peak) / drop * (r_mm[k + 1] - r_mm[k]))

    return outermost(0.1) - outermost(0.9)


def imprint_centre_px(diff_magnitude: np.ndarray, share: float = 0.3):
    """(x, y) pixels: the centroid of the pixels whose magnitude passes `share` of its peak."""
    weights = np.where(diff_magnitude >= share * diff_magnitude.max(), diff_magnitude, 0.0)
    if not weights.sum() > 0:
        raise ValueError("a press shows no change from the background: is it a press of this sensor?")
    y, x = np.mgrid[0 : diff_magnitude.shape[0], 0 : diff_magnitude.shape[1]]
    return float(((x + 0.5) * weights).sum() / weights.sum()), float(((y + 0.5) * weights).sum() / weights.sum())


def half_maximum_radius_mm(r_mm: np.ndarray, profile: np.ndarray, far_from_mm: float) -> float:
    """The outermost radius at which the profile (far field subtracted) passes half its peak, mm."""
    far = r_mm >= far_from_mm
    profile = profile - (np.median(profile[far]) if far.any() else 0.0)
    above = np.flatnonzero(~far & (profile >= 0.5 * profile[~far].max()))
    return float(r_mm[above[-1]]) if len(above) else float("nan")
