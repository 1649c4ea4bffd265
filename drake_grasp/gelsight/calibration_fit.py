"""The calibration's fit (scipy.optimize.least_squares): the optics' parameter vector, the residuals
on the presses' pixels, and the fits of the presses' geometry, of everything together, and of the
background field (calibration.py's docstring says what is fitted and how).
"""

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy import optimize, sparse

from drake_grasp.gelsight.calibration_model import CENTRE_FREEDOM_PX, FIT_RADIUS_BALLS, BallPressModel
from drake_grasp.gelsight.optics import OpticsConfig
from drake_grasp.gelsight.presses import Presses

FIT_STRIDE_PX = 2  # every second pixel each way: a quarter of the residuals, the same optimum within noise

# Fitted OpticsConfig fields: (name, index or None, lower bound, upper bound, scale of the
# parameter vector: the vector holds value / scale so every entry is of order one).
_GLOBALS = (
    *[("led_azimuths_deg", k, -np.inf, np.inf, 100.0) for k in range(3)],
    *[("led_elevations_deg", k, 3.0, 60.0, 10.0) for k in range(3)],
    *[("led_colours", (k, c), -0.5, 3.0, 1.0) for k in range(3) for c in range(3)],
    ("vignetting", None, 0.0, 0.9, 1.0),
    ("response_exponent", None, 0.2, 2.5, 1.0),
    ("response_white_dn", None, 150.0, 2000.0, 100.0),
    ("surface_blur_m", None, 0.0, 3e-3, 1e-3),
    ("shadow_strength", None, 0.0, 1.0, 1.0),
    ("shadow_softness_m", None, 1e-5, 3e-3, 1e-3),
)
N_GLOBAL = len(_GLOBALS)
_PRESS_SCALE = np.array([10.0, 10.0, 1e-3])  # centre x, y (pixels), depth (metres)


# ---- the parameter vector ----

def _with_led_lists(optics: OpticsConfig) -> OpticsConfig:
    return dataclasses.replace(optics, led_elevations_deg=optics.elevations_deg(),
                               led_azimuths_deg=list(optics.led_azimuths_deg),
                               led_colours=[list(row) for row in optics.led_colours])


def optics_to_vector(optics: OpticsConfig) -> np.ndarray:
    optics = _with_led_lists(optics)
    values = []
    for name, index, _, _, scale in _GLOBALS:
        value = getattr(optics, name)
        if isinstance(index, tuple):
            value = value[index[0]][index[1]]
        elif index is not None:
            value = value[index]
        values.append(value / scale)
    return np.array(values, float)


def vector_to_optics(vector, base: OpticsConfig) -> OpticsConfig:
    optics = _with_led_lists(base)
    fields = {"led_azimuths_deg": list(optics.led_azimuths_deg), "led_elevations_deg": list(optics.led_elevations_deg),
              "led_colours": [list(r) for r in optics.led_colours]}
    scalars = {}
    for value, (name, index, _, _, scale) in zip(vector, _GLOBALS):
        value = float(value * scale)
        if isinstance(index, tuple):
            fields[name][index[0]][index[1]] = value
        elif index is not None:
            fields[name][index] = value
        else:
            scalars[name] = value
    return dataclasses.replace(optics, **fields, **scalars)


def _global_bounds():
    return (np.array([lo / s for _, _, lo, _, s in _GLOBALS]), np.array([hi / s for _, _, _, hi, s in _GLOBALS]))


def calibration_start(base: OpticsConfig) -> OpticsConfig:
    """Where the fit starts: the hand-set optics with a little of each calibrated effect switched on."""
    return dataclasses.replace(_with_led_lists(base), surface_blur_m=2.5e-4, shadow_strength=0.2,
                               shadow_softness_m=2e-4)


# ---- the fits ----

@dataclass
class PressSet:
    """What the residuals compare: real presses (frame offsets removed) on the fit's pixels."""

    model: BallPressModel
    images: np.ndarray  # (N, H, W, 3) float32 DN, each press less its frame offset
    background: np.ndarray  # (H, W, 3) uint8 RGB
    boxes: list  # per press, the window rendered (row0, row1, col0, col1)
    masks: list  # per press, (rows, cols) of the pixels compared, in its window

    @classmethod
    def build(cls, model: BallPressModel, presses: Presses, indices, centres, offsets):
        ball_px = model.ball_radius_m / model.pixel_m
        boxes, masks = [], []
        for i in indices:
            r0, r1, c0, c1 = box = model.window(centres[i])
            y, x = np.mgrid[r0:r1:FIT_STRIDE_PX, c0:c1:FIT_STRIDE_PX]
            near = np.hypot(x + 0.5 - centres[i][0], y + 0.5 - centres[i][1]) < FIT_RADIUS_BALLS * ball_px
            boxes.append(box)
            masks.append((y[near] - r0, x[near] - c0))
        images = np.stack([presses.images[i].astype(np.float32) - offsets[i].astype(np.float32) for i in indices])
        return cls(model, images, presses.background, boxes, masks)

    def subset(self, i0: int, i1: int) -> "PressSet":
        return PressSet(self.model, self.images[i0:i1], self.background, self.boxes[i0:i1], self.masks[i0:i1])

    def residuals(self, renderer, geometry) -> np.ndarray:
        """Model - real DN on every press's pixels, one press after another; geometry (N, 3)."""
        out = []
        for image, box, (rows, cols), (cx, cy, depth) in zip(self.images, self.boxes, self.masks, geometry):
            dn = self.model.render(renderer, (cx, cy), depth, self.background, box)
            out.append((dn[rows, cols] - image[box[0] : box[1], box[2] : box[3]][rows, cols]).ravel())
        return np.concatenate(out)


def _geometry_bounds(model: BallPressModel, centres):
    lo, hi = [], []
    for cx, cy in centres:
        lo.append([cx - CENTRE_FREEDOM_PX, cy - CENTRE_FREEDOM_PX, 2e-5])
        hi.append([cx + CENTRE_FREEDOM_PX, cy + CENTRE_FREEDOM_PX, model.max_depth_m])
    return np.asarray(lo) / _PRESS_SCALE, np.asarray(hi) / _PRESS_SCALE


def fit_geometry(data: PressSet, optics: OpticsConfig, centres, depths, max_nfev: int = 30) -> np.ndarray:
    """(N, 3) each press's centre (pixels) and depth (metres) under fixed optics, one press at a time."""
    renderer = data.model.renderer(optics)
    out = []
    lo, hi = _geometry_bounds(data.model, centres)
    for i in range(len(data.images)):
        single = data.subset(i, i + 1)
        start = np.clip(np.array([*centres[i], depths[i]]) / _PRESS_SCALE, lo[i] + 1e-9, hi[i] - 1e-9)
        result = optimize.least_squares(
            lambda v, single=single: single.residuals(renderer, [v * _PRESS_SCALE]), start, bounds=(lo[i], hi[i]),
            loss="soft_l1", f_scale=5.0, max_nfev=max_nfev, diff_step=1e-3)
        out.append(result.x * _PRESS_SCALE)
    return np.asarray(out)


def fit_jointly(data: PressSet, optics: OpticsConfig, geometry, max_nfev: int, progress=None):
    """(optics, geometry (N, 3), cost) after fitting the global optics and every press together."""
    n = len(data.images)
    g_lo, g_hi = _global_bounds()
    p_lo, p_hi = _geometry_bounds(data.model, geometry[:, :2])
    lo, hi = np.concatenate([g_lo, p_lo.ravel()]), np.concatenate([g_hi, p_hi.ravel()])
    start = np.clip(np.concatenate([optics_to_vector(optics), (np.asarray(geometry) / _PRESS_SCALE).ravel()]),
                    lo + 1e-9, hi - 1e-9)
    calls = [0]

    def residuals(vector):
        calls[0] += 1
        if progress is not None and calls[0] % 50 == 0:
            progress(f"  fit: {calls[0]} evaluations")
        renderer = data.model.renderer(vector_to_optics(vector[:N_GLOBAL], optics))
        return data.residuals(renderer, vector[N_GLOBAL:].reshape(n, 3) * _PRESS_SCALE)

    result = optimize.least_squares(residuals, start, bounds=(lo, hi), jac_sparsity=_jacobian_sparsity(data),
                                    loss="soft_l1", f_scale=5.0, max_nfev=max_nfev, diff_step=1e-3, tr_solver="lsmr",
                                    x_scale="jac")
    return (vector_to_optics(result.x[:N_GLOBAL], optics), result.x[N_GLOBAL:].reshape(n, 3) * _PRESS_SCALE,
            float(result.cost))


def _jacobian_sparsity(data: PressSet):
    """(residuals, N_GLOBAL + 3 N) 0/1: every residual depends on the optics, and on its own press's geometry."""
    n = len(data.images)
    sizes = [len(rows) * 3 for rows, _ in data.masks]
    sparsity = sparse.lil_matrix((sum(sizes), N_GLOBAL + 3 * n), dtype=np.int8)
    sparsity[:, :N_GLOBAL] = 1
    row = 0
    for i, size in enumerate(sizes):
        sparsity[row : row + size, N_GLOBAL + 3 * i : N_GLOBAL + 3 * i + 3] = 1
        row += size
    return sparsity


def fit_background(model: BallPressModel, optics: OpticsConfig, background_rgb: np.ndarray):
    """(optics with ambient_dn, hotspot_dn, hotspot_sigma_m fitted to the no-contact frame, RMSE DN
    on every second pixel each way)."""
    target = background_rgb[::2, ::2].astype(np.float32)

    def with_values(v):
        return dataclasses.replace(optics, ambient_dn=[float(a) for a in v[:3]], hotspot_dn=float(v[3]),
                                   hotspot_sigma_m=float(v[4]) * 1e-3)

    def residuals(v):
        renderer = model.renderer(with_values(v))
        return (renderer.camera_dn(np.zeros(model.shape, np.float32))[::2, ::2] - target).ravel()

    start = np.array([*optics.ambient_dn, optics.hotspot_dn, optics.hotspot_sigma_m * 1e3], float)
    lo, hi = np.array([0, 0, 0, 0, 0.5]), np.array([2000, 2000, 2000, 2000, 20.0])
    result = optimize.least_squares(residuals, np.clip(start, lo + 1e-6, hi - 1e-6), bounds=(lo, hi), max_nfev=30)
    return with_values(result.x), float(np.sqrt(np.mean(result.fun**2)))
