"""What the fitted model leaves on the real presses: each press's RMSE, and the noise model measured
far from the ball (read noise, frame offsets, a smooth field of some std and correlation length).
"""

import cv2
import numpy as np

from drake_grasp.gelsight.calibration_fit import PressSet
from drake_grasp.gelsight.calibration_measure import FAR_FROM_BALLS
from drake_grasp.gelsight.calibration_model import BallPressModel
from drake_grasp.gelsight.optics import OpticsConfig
from drake_grasp.gelsight.presses import Presses


def rmse_dn(data: PressSet, optics: OpticsConfig, geometry) -> np.ndarray:
    """(N,) per-press RMSE of model - real DN on the compared pixels."""
    renderer = data.model.renderer(optics)
    out = []
    for i in range(len(data.images)):
        single = data.subset(i, i + 1)
        out.append(float(np.sqrt(np.mean(single.residuals(renderer, [geometry[i]]) ** 2))))
    return np.asarray(out)


def _masked_blur(values, mask, sigma_px):
    weight = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), sigma_px)
    blurred = cv2.GaussianBlur((values * mask).astype(np.float32), (0, 0), sigma_px)
    return blurred / np.maximum(weight, 1e-6)


def measure_noise(model: BallPressModel, residual_images, centres, pixel_m: float) -> dict:
    """The noise model from model - real far from each ball (offsets already removed):
    the read noise and a smooth field of std s and correlation length l (metres). A field of
    white noise under a Gaussian of std l, blurred again by b, has a variance proportional to
    1 / (l^2 + b^2): the ratio of the variances at b = 2 and 4 px gives l."""
    h, w = model.shape
    y, x = np.mgrid[0:h, 0:w]
    far_px = FAR_FROM_BALLS * model.ball_radius_m / pixel_m
    var2, var4, fine = [], [], []
    for residual, (cx, cy) in zip(residual_images, centres):
        mask = (np.hypot(x + 0.5 - cx, y + 0.5 - cy) > far_px).astype(np.float32)
        inner = cv2.erode(mask, np.ones((9, 9), np.uint8)) > 0  # away from the mask's edge
        if not inner.any():
            continue
        for c in range(3):
            e = residual[..., c]
            b2, b4 = _masked_blur(e, mask, 2.0), _masked_blur(e, mask, 4.0)
            var2.append(np.var(b2[inner]))
            var4.append(np.var(b4[inner]))
            fine.append(np.var((e - b2)[inner]))
    var2, var4, fine = float(np.mean(var2)), float(np.mean(var4)), float(np.mean(fine))
    ratio = var2 / max(var4, 1e-9)
    length2 = (16.0 - 4.0 * ratio) / (ratio - 1.0) if ratio > 1.0 + 1e-6 else 0.0
    length2 = float(np.clip(length2, 1.0, 400.0))
    return {"read_sigma_dn": float(np.sqrt(fine / 0.94)),  # (1 - G_2px) keeps 0.94 of white noise's variance
            "field_sigma_dn": float(np.sqrt(var2 * (length2 + 4.0) / length2)),
            "field_length_m": float(np.sqrt(length2) * pixel_m)}


def press_noise(model: BallPressModel, presses: Presses, optics: OpticsConfig, geometry, offsets, indices) -> dict:
    """measure_noise on model - real of presses `indices` (at their fitted geometry, offsets
    removed), with the frame offsets' std ('offset_sigma_dn') added."""
    renderer = model.renderer(optics)
    residual_images = [presses.images[i].astype(np.float32) - offsets[i]
                       - model.render(renderer, geometry[i, :2], geometry[i, 2], presses.background) for i in indices]
    noise = measure_noise(model, residual_images, geometry[indices, :2], model.pixel_m)
    noise["offset_sigma_dn"] = float(np.sqrt(np.mean(np.var(offsets[indices], axis=0))))
    return noise
