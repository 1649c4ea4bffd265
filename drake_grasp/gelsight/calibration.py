"""Fit the GelSight renderer's optics to real presses of a ball of known radius.

The forward model is the project's own: a ball of radius R pressed delta deep at (x, y) makes
the spherical-cap indentation d; the bonded elastic layer (layer.py, the pad's thickness,
modulus and Poisson ratio) spreads it; the renderer (renderer.py, its calibrated whole-frame
path: an extra Gaussian spreading `surface_blur_m`, per-LED shadows, per-LED elevations, the
camera response) turns that surface into an image, on the real no-contact frame taken back
through the response to linear light. The images are on the real sensor's pixel grid
(mm_per_px), the face the size of the image.

What is fitted (scipy.optimize.least_squares, trust-region reflective, soft-L1 loss, finite
differences with the Jacobian's sparsity: each press's own geometry touches only its pixels):
  global: each LED's azimuth and elevation (degrees), its colour row (the DN it puts into R, G,
    B per unit of the flat-skin level), the vignetting, the response's exponent and white level,
    the extra spreading, the shadow strength and softness;
  per press: the centre (pixels) and the depth (metres).
The LEDs' handedness (which colour sits counter-clockwise of which) is discrete, so it is not
left to the local fit: it and rough azimuths are measured first (channel_azimuths_deg: each
channel's change around the imprints points at the LED that lights it). Then the background
field (ambient light per channel, the LED hot spots) is fitted to the no-contact frame, and the
noise model is measured on the fitted presses away from the
contact: the frame offsets (std of the per-press median change far from the ball), the smooth
field (std and correlation length of the far change blurred over 2 px) and the read noise (std
of what that blur leaves). Residuals are the camera's DN inside FIT_RADIUS_BALLS ball radii of
each press, every FIT_STRIDE_PX-th pixel, on the presses averaged over 2 x 2 pixels (calibrate's
fit_downsample); the background, the noise and the reported residuals are at full resolution.

This module is the recipe (calibrate) and its result; the steps live by what they do in
calibration_model.py (the forward model), calibration_measure.py (what the real presses say
before any fit: the ball check, the starting centres and depth, the frame offsets, the LEDs'
order), calibration_fit.py (the parameter vector and the least-squares fits) and
calibration_metrics.py (each press's RMSE and the noise model).
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from drake_grasp.gelsight.calibration_fit import (
    PressSet,
    calibration_start,
    fit_background,
    fit_geometry,
    fit_jointly,
)
from drake_grasp.gelsight.calibration_measure import (
    FAR_FROM_BALLS,
    channel_azimuths_deg,
    check_ball_fits,
    colour_order,
    downsample,
    frame_offsets,
    start_centres,
    start_depth_m,
)
from drake_grasp.gelsight.calibration_metrics import press_noise, rmse_dn
from drake_grasp.gelsight.calibration_model import FIT_RADIUS_BALLS, BallPressModel
from drake_grasp.gelsight.optics import OpticsConfig
from drake_grasp.gelsight.presses import Presses

# The calibration's public names, from the modules that define them (the study
# studies/gelsight_calibration.py reaches them all through this module).
__all__ = [
    "FAR_FROM_BALLS", "FIT_RADIUS_BALLS", "BallPressModel", "Calibration", "PressSet", "calibrate",
    "channel_azimuths_deg", "colour_order", "downsample", "fit_geometry", "frame_offsets", "split_presses",
    "start_centres", "start_depth_m",
]


@dataclass
class Calibration:
    optics: OpticsConfig  # at the base optics' resolution, ready for the scenario
    arrangement: str  # which LED layout the fit started from (handedness)
    geometry: np.ndarray  # (N, 3) centre x, y (pixels), depth (metres) of every press
    rmse_dn: np.ndarray  # (N,) model - real DN on the compared pixels
    fit_indices: list
    test_indices: list
    background_rmse_dn: float
    noise: dict
    offsets_dn: np.ndarray  # (N, 3)

    def table_lines(self, names) -> list:
        lines = ["| press | name | role | centre x, y px | depth mm | RMSE DN |", "|---|---|---|---|---|---|"]
        for i in sorted(self.fit_indices + self.test_indices):
            role = "fit" if i in self.fit_indices else "held out"
            cx, cy, depth = self.geometry[i]
            lines.append(f"| {i} | {names[i]} | {role} | {cx:.1f}, {cy:.1f} | {depth * 1e3:.3f} "
                         f"| {self.rmse_dn[i]:.2f} |")
        return lines


def split_presses(count: int, hold_out_every: int):
    """(fit, held out) indices: every hold_out_every-th press (indices k - 1, 2k - 1, ...) is held out."""
    if hold_out_every < 2:
        return list(range(count)), []
    test = [i for i in range(count) if i % hold_out_every == hold_out_every - 1]
    return [i for i in range(count) if i not in test], test


def calibrate(presses: Presses, *, ball_radius_m: float, mm_per_px: float, hold_out_every: int = 5,
              base: OpticsConfig | None = None, max_nfev: int = 40, fit_downsample: int = 2,
              progress=print) -> Calibration:
    """Fit the optics (module docstring). The optics and every press's geometry are fitted on the
    presses averaged over fit_downsample x fit_downsample pixels (the fitted quantities are in
    metres and degrees, free of the pixel size; a 4 mm ball's imprint still spans 17 px at 2);
    the background, the noise and the residuals are measured at full resolution."""
    base = base if base is not None else OpticsConfig()
    check_ball_fits(presses, ball_radius_m, mm_per_px)
    fit, test = split_presses(len(presses.images), hold_out_every)
    coarse = _coarse_start(presses, fit_downsample, ball_radius_m, mm_per_px)
    offsets = frame_offsets(presses, start_centres(presses), FAR_FROM_BALLS * ball_radius_m / (mm_per_px * 1e-3))
    arrangement, optics = _measured_led_start(presses, fit, base, ball_radius_m, mm_per_px)
    progress(f"fitting {len(fit)} presses at {coarse.mm_per_px:.4g} mm/px; LED start: {arrangement}")
    optics, geometry = _fit_presses(coarse, offsets, optics, fit, test, max_nfev, progress)

    optics, background_rmse = fit_background(coarse.model, optics, coarse.presses.background)
    model = BallPressModel(presses.background.shape[:2], mm_per_px, ball_radius_m)
    progress(f"background fitted: RMSE {background_rmse:.2f} DN")
    everything = PressSet.build(model, presses, range(len(presses.images)), start_centres(presses), offsets)
    rmse = rmse_dn(everything, optics, geometry)
    noise = press_noise(model, presses, optics, geometry, offsets, fit)
    optics = _with_noise(optics, noise, base)
    return Calibration(optics, arrangement, geometry, rmse, fit, test, background_rmse, noise, offsets)


@dataclass
class _CoarseStart:
    """The presses averaged for the fit (calibrate's fit_downsample), and where their geometry starts."""

    presses: Presses
    factor: int  # pixels averaged each way
    mm_per_px: float
    model: BallPressModel
    centres: np.ndarray  # (N, 2) pixels of the averaged presses
    depth_m: float


def _coarse_start(presses: Presses, factor: int, ball_radius_m: float, mm_per_px: float) -> _CoarseStart:
    coarse, coarse_mm = downsample(presses, factor), mm_per_px * factor
    model = BallPressModel(coarse.background.shape[:2], coarse_mm, ball_radius_m)
    return _CoarseStart(coarse, factor, coarse_mm, model, start_centres(coarse),
                        start_depth_m(coarse, ball_radius_m, coarse_mm, model))


def _measured_led_start(presses: Presses, fit, base: OpticsConfig, ball_radius_m: float, mm_per_px: float):
    """(arrangement, starting optics): the LEDs' handedness and rough directions, measured on the
    fitted presses (LED k lights channel k most)."""
    azimuths = channel_azimuths_deg(presses.subset(fit), start_centres(presses)[fit], ball_radius_m, mm_per_px)
    arrangement = f"azimuths of R, G, B measured on the fitted presses {np.round(azimuths).tolist()} deg " \
                  f"({colour_order(azimuths)})"
    return arrangement, dataclasses.replace(calibration_start(base), led_azimuths_deg=[float(a) for a in azimuths])


def _fit_presses(coarse: _CoarseStart, offsets, optics: OpticsConfig, fit, test, max_nfev: int, progress):
    """(optics, geometry (N, 3) in full-resolution pixels and metres): the optics and the fitted
    presses' geometry together, then each held-out press's geometry alone under those optics."""
    geometry = np.zeros((len(coarse.presses.images), 3))
    geometry[fit] = np.array([[*coarse.centres[i], coarse.depth_m] for i in fit])
    data = PressSet.build(coarse.model, coarse.presses, fit, coarse.centres, offsets)
    optics, geometry[fit], cost = fit_jointly(data, optics, geometry[fit], max_nfev=max_nfev, progress=progress)
    progress(f"joint fit: cost {cost:.4g}")
    if test:
        held = PressSet.build(coarse.model, coarse.presses, test, coarse.centres, offsets)
        geometry[test] = fit_geometry(held, optics, coarse.centres[test], [coarse.depth_m] * len(test))
    geometry[:, :2] *= coarse.factor  # centres are measured from the image's corner: they scale with the pixel
    return optics, geometry


def _with_noise(optics: OpticsConfig, noise: dict, base: OpticsConfig) -> OpticsConfig:
    """The fitted optics with the measured noise model, at the base optics' resolution."""
    return dataclasses.replace(optics, noise_sigma_dn=noise["read_sigma_dn"],
                               frame_offset_sigma_dn=noise["offset_sigma_dn"],
                               structured_noise_sigma_dn=noise["field_sigma_dn"],
                               structured_noise_length_m=noise["field_length_m"],
                               height_px=base.height_px, width_px=base.width_px)
