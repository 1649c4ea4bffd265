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
    FIT_TOLERANCE,
    PressSet,
    calibration_start,
    field_values,
    fit_background,
    fit_geometry,
    fit_jointly,
    restart_starts,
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
    "channel_azimuths_deg", "colour_order", "downsample", "field_values", "fit_geometry", "frame_offsets",
    "split_presses",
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
    fits: list = dataclasses.field(default_factory=list)  # calibration_fit.JointFit per start, the chosen first

    @property
    def chosen(self):
        """The joint fit whose optics these are (the lowest cost of the starts)."""
        return self.fits[0]

    def file_header(self, fitted_by: str, presses_name: str, ball_radius_m: float, mm_per_px: float) -> list:
        """The sensor file's header: what fitted it, on what and when, and summary_lines."""
        import time

        return [f"GelSight sensor fitted by {fitted_by} (drake_grasp/gelsight/calibration.py)",
                f"on {time.strftime('%Y-%m-%d')}: {len(self.rmse_dn)} presses in {presses_name}, ball radius "
                f"{ball_radius_m} m, {mm_per_px} mm/px,",
                f"fitted on {len(self.fit_indices)}, held out {self.test_indices}; LED start: {self.arrangement}.",
                *self.summary_lines()]

    def summary_lines(self) -> list:
        """What a fitted sensor's file header and the command say of the fit: residuals, noise, convergence."""
        fit = self.rmse_dn[self.fit_indices]
        held = self.rmse_dn[self.test_indices] if self.test_indices else np.array([np.nan])
        return [f"RMSE of the fit: {np.mean(fit):.2f} DN on the fitted presses, {np.mean(held):.2f} DN held out; "
                f"background {self.background_rmse_dn:.2f} DN;",
                f"noise: read {self.noise['read_sigma_dn']:.2f} DN, frame offsets {self.noise['offset_sigma_dn']:.2f} "
                f"DN, field {self.noise['field_sigma_dn']:.2f} DN over {self.noise['field_length_m'] * 1e3:.2f} mm;",
                f"joint fit from {len(self.fits)} starts, kept '{self.chosen.start}' (cost {self.chosen.cost:.6g}, "
                f"{self.chosen.evaluations} evaluations, "
                f"{'stopped on its tolerance' if self.chosen.converged else 'stopped at the evaluation cap'})."]

    def convergence_lines(self) -> list:
        """What each start's fit ended on, the chosen first, and its trace."""
        lines = ["| start | cost | evaluations | iterations | stopped on |", "|---|---|---|---|---|"]
        for fit in self.fits:
            lines.append(f"| {fit.start} | {fit.cost:.6g} | {fit.evaluations} | {len(fit.trace)} "
                         f"| {'tolerance' if fit.converged else 'the evaluation cap'}: {fit.message} |")
        lines.append("")
        lines.append(f"Trace of the chosen fit ({self.chosen.start}), cost after each iteration: "
                     + ", ".join(f"{cost:.6g}" for _, cost in self.chosen.trace))
        return lines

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
              held_out=None, base: OpticsConfig | None = None, max_nfev: int = 400, restarts: int = 3,
              tolerance: float = FIT_TOLERANCE, fit_downsample: int = 2, progress=print) -> Calibration:
    """Fit the optics (module docstring). The optics and every press's geometry are fitted on the
    presses averaged over fit_downsample x fit_downsample pixels (the fitted quantities are in
    metres and degrees, free of the pixel size; a 4 mm ball's imprint still spans 17 px at 2);
    the background, the noise and the residuals are measured at full resolution. The joint fit
    runs from the first `restarts` of calibration_fit.restart_starts and keeps the lowest cost;
    each stops on `tolerance` or, failing that, at max_nfev evaluations (Calibration.fits says
    which). held_out: the presses to hold out (indices), instead of every hold_out_every-th."""
    base = base if base is not None else OpticsConfig()
    check_ball_fits(presses, ball_radius_m, mm_per_px)
    fit, test = split_presses(len(presses.images), hold_out_every) if held_out is None \
        else _explicit_split(len(presses.images), held_out)
    coarse = _coarse_start(presses, fit_downsample, ball_radius_m, mm_per_px)
    offsets = frame_offsets(presses, start_centres(presses), FAR_FROM_BALLS * ball_radius_m / (mm_per_px * 1e-3))
    arrangement, optics = _measured_led_start(presses, fit, base, ball_radius_m, mm_per_px)
    progress(f"fitting {len(fit)} presses at {coarse.mm_per_px:.4g} mm/px; LED start: {arrangement}")
    fits, geometry = _fit_presses(coarse, offsets, optics, fit, test, max_nfev, restarts, tolerance, progress)
    optics = fits[0].optics

    optics, background_rmse = fit_background(coarse.model, optics, coarse.presses.background)
    model = BallPressModel(presses.background.shape[:2], mm_per_px, ball_radius_m)
    progress(f"background fitted: RMSE {background_rmse:.2f} DN")
    everything = PressSet.build(model, presses, range(len(presses.images)), start_centres(presses), offsets)
    rmse = rmse_dn(everything, optics, geometry)
    noise = press_noise(model, presses, optics, geometry, offsets, fit)
    optics = _with_noise(optics, noise, base)
    return Calibration(optics, arrangement, geometry, rmse, fit, test, background_rmse, noise, offsets, fits)


def _explicit_split(count: int, held_out):
    test = sorted({int(i) for i in held_out})
    if any(not 0 <= i < count for i in test) or len(test) >= count:
        raise ValueError(f"held-out presses {test} must be distinct indices of the {count} presses, "
                         f"leaving some to fit")
    return [i for i in range(count) if i not in test], test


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


def _fit_presses(coarse: _CoarseStart, offsets, optics: OpticsConfig, fit, test, max_nfev: int, restarts: int,
                 tolerance: float, progress):
    """(joint fits, lowest cost first; geometry (N, 3) in full-resolution pixels and metres): the
    optics and the fitted presses' geometry together from each start, then each held-out press's
    geometry alone under the chosen optics."""
    if restarts < 1:
        raise ValueError(f"restarts must be at least 1, got {restarts}")
    geometry = np.zeros((len(coarse.presses.images), 3))
    start_geometry = np.array([[*coarse.centres[i], coarse.depth_m] for i in fit])
    data = PressSet.build(coarse.model, coarse.presses, fit, coarse.centres, offsets)
    data = data.with_clipping(coarse.presses.images[fit], coarse.centres[fit], _contact_radii_px(coarse)[fit])
    fits = []
    for name, start in restart_starts(optics)[:restarts]:
        fits.append(fit_jointly(data, start, start_geometry, max_nfev=max_nfev, progress=progress, start=name,
                                tolerance=tolerance))
        progress(f"joint fit from {name}: cost {fits[-1].cost:.6g} after {fits[-1].evaluations} evaluations, "
                 f"{'converged' if fits[-1].converged else 'stopped at the evaluation cap'}")
    fits.sort(key=lambda f: f.cost)
    geometry[fit] = fits[0].geometry
    if test:
        held = PressSet.build(coarse.model, coarse.presses, test, coarse.centres, offsets)
        geometry[test] = fit_geometry(held, fits[0].optics, coarse.centres[test], [coarse.depth_m] * len(test))
    geometry[:, :2] *= coarse.factor  # centres are measured from the image's corner: they scale with the pixel
    return fits, geometry


def _contact_radii_px(coarse: _CoarseStart) -> np.ndarray:
    """(N,) each averaged press's contact radius, pixels: the annotated one, or that of the start depth."""
    if coarse.presses.radii_px is not None:
        return np.asarray(coarse.presses.radii_px, float)
    radius = coarse.model.ball_radius_m
    a = np.sqrt(max(2 * radius * coarse.depth_m - coarse.depth_m**2, 0.0)) / (coarse.mm_per_px * 1e-3)
    return np.full(len(coarse.presses.images), a)


def _with_noise(optics: OpticsConfig, noise: dict, base: OpticsConfig) -> OpticsConfig:
    """The fitted optics with the measured noise model, at the base optics' resolution."""
    return dataclasses.replace(optics, noise_sigma_dn=noise["read_sigma_dn"],
                               frame_offset_sigma_dn=noise["offset_sigma_dn"],
                               structured_noise_sigma_dn=noise["field_sigma_dn"],
                               structured_noise_length_m=noise["field_length_m"],
                               height_px=base.height_px, width_px=base.width_px)
