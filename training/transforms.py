"""Image transforms of the paper (section 3, 'Training the network'), on numpy arrays.

Front RGB (and depth) images are cropped to the bounding box of the workspace, where objects and
the gripper can be at Ta and Tb (drake_grasp/camera_view.py), resized to `resize` x `resize` (the
paper: 256), and cut to `crop` x `crop` (224): a random window and a random horizontal flip in
training, the centre window and no flip in evaluation. GelSight images get the same resize / crop /
flip, uncropped beforehand.

Both frames of one modality in one trial (RGB at Ta and Tb; a sensor's Ta and Tb) share one
crop window and flip, so their difference and their correspondence survive augmentation (the
paper does not say; this is the natural reading). Randomness comes only from the
`numpy.random.Generator` passed in.
"""

import dataclasses as dc

import cv2
import numpy as np

from drake_grasp import camera_view


@dc.dataclass(frozen=True)
class Window:
    """Where the crop x crop window sits in the resized image, and whether it is mirrored."""

    top: int
    left: int
    flip: bool


def plan_window(resize: int, crop: int, rng=None, *, max_shift: int = -1, flip: bool = True) -> Window:
    """Random window and flip when `rng` is given (training); the centre, unflipped, when None.
    The random window stays within max_shift pixels of the centre each way (-1: anywhere in the
    resize - crop margin, the paper's random crop), uniformly; `flip` False never mirrors. The
    generator makes the same three draws whatever the bounds."""
    offset = (resize - crop) // 2
    if rng is None:
        return Window(offset, offset, False)
    low, high = (0, resize - crop) if max_shift < 0 else (max(0, offset - max_shift),
                                                          min(resize - crop, offset + max_shift))
    top, left = rng.integers(low, high + 1, size=2)
    mirrored = bool(rng.random() < 0.5)
    return Window(int(top), int(left), mirrored and flip)


def resize_image(image: np.ndarray, *, box, size: int) -> np.ndarray:
    """(H, W[, C]) -> (size, size[, C]) in the input's dtype: crop to `box`, then resize."""
    if box is not None:
        top, left, bottom, right = box
        image = image[top:bottom, left:right]
    if image.dtype.kind == "f":
        # Depth: Drake's renderer reports +inf where a ray meets nothing within range, which the
        # average below would spread into inf and NaN (the network's input, then its logits). A
        # Kinect reports such a pixel as 0, no return, and so does every depth fed to a network.
        image = np.where(np.isfinite(image), image, 0.0).astype(image.dtype, copy=False)
    # INTER_AREA averages when shrinking (no aliasing), like an antialiased resize.
    return cv2.resize(np.ascontiguousarray(image), (size, size), interpolation=cv2.INTER_AREA)


def take_window(resized: np.ndarray, *, crop: int, window: Window) -> np.ndarray:
    """(S, S[, C]) -> (crop, crop[, C]): the window, mirrored left-right if it says so."""
    out = resized[window.top:window.top + crop, window.left:window.left + crop]
    if window.flip:
        out = out[:, ::-1]
    return np.ascontiguousarray(out)


def resize_crop(image: np.ndarray, *, box, resize: int, crop: int, window: Window) -> np.ndarray:
    """(H, W[, C]) -> (crop, crop[, C]): box crop, resize, window, flip."""
    return take_window(resize_image(image, box=box, size=resize), crop=crop, window=window)


def to_chw(image: np.ndarray) -> np.ndarray:
    """(H, W, C) -> (C, H, W); (H, W) -> (1, H, W)."""
    if image.ndim == 2:
        return image[None]
    return np.ascontiguousarray(image.transpose(2, 0, 1))


# --- the crop box from the camera geometry (drake_grasp/camera_view.py) --------------------------

def project(points_W: np.ndarray, camera, width: int, height: int) -> np.ndarray:
    """(N, 3) world points -> (N, 2) pixel (u, v) of the pinhole `camera` (a CameraGeometry)."""
    return camera_view.project(points_W, camera, width, height)


def crop_box(data_config, modality: str, shape, grasp_pose=None) -> list:
    """The crop box for the 'rgb' or 'depth' images of `shape` (H, W[, C]): the configured one;
    else, with crop_about "grasp", the bounding box of the grasp window (a cube of
    grasp_window_m centred on the grasp frame's position, grasp_pose[:3] in metres, the pose
    modality's first three entries); else the workspace box (camera_view.crop_box)."""
    configured = getattr(data_config, f"{modality}_crop_box")
    if configured is not None:
        return list(configured)
    camera = getattr(data_config, f"{modality}_camera")
    if data_config.crop_about == "grasp":
        if grasp_pose is None or not np.all(np.isfinite(np.asarray(grasp_pose, float)[:3])):
            raise ValueError("the front images are cropped about the grasp (config data.crop_about), "
                             "but this trial has no finite grasp pose")
        half = 0.5 * data_config.grasp_window_m
        box_m = tuple((float(c) - half, float(c) + half) for c in np.asarray(grasp_pose, float)[:3])
    else:
        box_m = (data_config.crop_x_m, data_config.crop_y_m, data_config.crop_z_m)
    return camera_view.crop_box(camera, width=shape[1], height=shape[0], box_m=box_m)


def crop_per_trial(data_config, modality: str) -> bool:
    """Whether the modality's crop box changes from trial to trial (it follows the grasp)."""
    return getattr(data_config, f"{modality}_crop_box") is None and data_config.crop_about == "grasp"


def as_model_input(kind: str, ta: np.ndarray, tb: np.ndarray) -> np.ndarray:
    """Windowed Ta and Tb frames of a modality of this kind as a network reads them: a GelSight
    pad as Tb - Ta, (3, S, S) int16; a camera as the pair [Ta, Tb], (2, C, S, S)."""
    if kind == "tactile":
        return to_chw(tb.astype(np.int16) - ta.astype(np.int16))
    return np.stack([to_chw(ta), to_chw(tb)])
