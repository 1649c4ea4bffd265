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
"""

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import optimize, sparse

from drake_grasp.gelsight import pad, photometry
from drake_grasp.gelsight.identity import GelIdentity
from drake_grasp.gelsight.layer import LayerSpreading
from drake_grasp.gelsight.optics import OpticsConfig
from drake_grasp.gelsight.presses import (
    Presses,
    half_maximum_radius_mm,
    imprint_centre_px,
    magnitude,
    radial_profile,
)
from drake_grasp.gelsight.renderer import GelSightRenderer

FIT_RADIUS_BALLS = 2.5  # residuals within 2.5 ball radii: the real imprint's signal reaches about 2
FIT_STRIDE_PX = 2  # every second pixel each way: a quarter of the residuals, the same optimum within noise
FAR_FROM_BALLS = 3.0  # beyond 3 ball radii a press shows no imprint (the measured signal ends at 2)
# A ball of radius R touches at most a disc of radius R; the visible imprint is wider by the
# gel's spreading (real 4 mm ball: half maximum at 1.3 R) and the annotation's ~5% scale doubt.
MAX_ANNOTATED_RADIUS_BALLS = 1.25
MAX_HALF_MAXIMUM_RADIUS_BALLS = 1.6
CENTRE_FREEDOM_PX = 8.0  # a press centre may move this far from its annotated or measured start
SURFACE_CACHE_SIZE = 512  # pressed surfaces kept (each 75 kB at 120 x 160)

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


def nominal_identity(optics: OpticsConfig) -> GelIdentity:
    """The sensor exactly as its optics say: no gain, tint or azimuth jitter, no blemishes, no noise."""
    n = len(optics.led_azimuths_deg)
    return GelIdentity(seed=0, side="left", generation=0, led_gains=(1.0,) * n,
                       led_azimuths_deg=tuple(optics.led_azimuths_deg), tint=(1.0, 1.0, 1.0), blemishes=(),
                       noise_sigma_dn=0.0, noise_seed=0)


class BallPressModel:
    """Renders presses of a ball of radius R on a sensor whose pixels are mm_per_px wide."""

    def __init__(self, shape, mm_per_px: float, ball_radius_m: float, pad_spec=pad.PadSpec()):
        self.shape = tuple(shape)
        self.pixel_m = mm_per_px * 1e-3
        self.ball_radius_m = float(ball_radius_m)
        self.face_m = (self.shape[1] * self.pixel_m, self.shape[0] * self.pixel_m)
        self.max_depth_m = 0.9 * pad_spec.thickness_m
        self._layer = LayerSpreading(self.shape, (self.pixel_m, self.pixel_m), pad_spec.thickness_m,
                                     pad_spec.youngs_modulus_pa, pad_spec.poisson_ratio)
        y, x = np.mgrid[0 : self.shape[0], 0 : self.shape[1]]
        self._x, self._y = x + 0.5, y + 0.5  # pixel centres, pixels

    def surface(self, centre_px, depth_m: float) -> np.ndarray:
        """(H, W) the gel surface (metres towards the camera) under the ball (the last few kept:
        a fit's steps in the optics alone press the same balls again)."""
        key = (float(centre_px[0]), float(centre_px[1]), float(depth_m))
        cache = self.__dict__.setdefault("_surfaces", {})
        if key not in cache:
            if len(cache) >= SURFACE_CACHE_SIZE:
                cache.pop(next(iter(cache)))
            cache[key] = self._press(centre_px, depth_m)
        return cache[key]

    def _press(self, centre_px, depth_m: float) -> np.ndarray:
        r2 = ((self._x - centre_px[0]) ** 2 + (self._y - centre_px[1]) ** 2) * self.pixel_m**2
        radius = self.ball_radius_m
        cap = radius - np.sqrt(np.maximum(radius**2 - r2, 0.0))
        indentation = np.where(r2 < radius**2, np.maximum(depth_m - cap, 0.0), 0.0).astype(np.float32)
        # Drake's pressure is Winkler's, p = K d; the layer's response is scaled to the depth, so K cancels.
        return self._layer.surface(indentation, indentation * pad.BONDED_STIFFNESS_PA_PER_M)

    def renderer(self, optics: OpticsConfig) -> GelSightRenderer:
        optics = optics.with_resolution(*self.shape)
        return GelSightRenderer(optics, nominal_identity(optics), face_size_m=self.face_m)

    def render(self, renderer, centre_px, depth_m, background_rgb, box=None) -> np.ndarray:
        """(h, w, 3) float DN of one press on the real no-contact frame background_rgb (H, W, 3),
        inside box (row0, row1, col0, col1; default the whole frame)."""
        o = renderer.optics
        r0, r1, c0, c1 = (0, self.shape[0], 0, self.shape[1]) if box is None else box
        linear = photometry.inverse_response(background_rgb[r0:r1, c0:c1], o.response_exponent, o.response_white_dn)
        surface = self.surface(centre_px, depth_m)[r0:r1, c0:c1]
        return renderer.camera_dn(surface, linear, (r0, r1, c0, c1))

    def window(self, centre_px) -> tuple:
        """(row0, row1, col0, col1): the pixels a fit compares about a press centre, with room for
        the centre to move and the spreading to fade."""
        reach = int(np.ceil(FIT_RADIUS_BALLS * self.ball_radius_m / self.pixel_m + CENTRE_FREEDOM_PX + 3))
        cx, cy = int(round(centre_px[0])), int(round(centre_px[1]))
        h, w = self.shape
        return max(0, cy - reach), min(h, cy + reach), max(0, cx - reach), min(w, cx + reach)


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


# ---- starting points ----

def check_ball_fits(presses: Presses, ball_radius_m: float, mm_per_px: float) -> dict:
    """Raises ValueError when the ball cannot have made these imprints; returns the measured
    {'half_maximum_radius_mm', 'annotated_radius_mm'} (medians)."""
    if not ball_radius_m > 0 or not mm_per_px > 0:
        raise ValueError(f"--ball-radius and --mm-per-px must be positive, got {ball_radius_m} m, {mm_per_px} mm/px")
    ball_mm = ball_radius_m * 1e3
    h, w = presses.background.shape[:2]
    if 2 * ball_mm > min(h, w) * mm_per_px:
        raise ValueError(f"a ball of radius {ball_mm:.2f} mm is wider than the {w} x {h} px image at "
                         f"{mm_per_px} mm/px: check --ball-radius (metres) and --mm-per-px")
    radii = []
    for image, centre in zip(presses.images, start_centres(presses)):
        r, profile = radial_profile(magnitude(image, presses.background), centre, mm_per_px)
        radii.append(half_maximum_radius_mm(r, profile, FAR_FROM_BALLS * ball_mm))
    found = {"half_maximum_radius_mm": float(np.nanmedian(radii))}
    if found["half_maximum_radius_mm"] > MAX_HALF_MAXIMUM_RADIUS_BALLS * ball_mm:
        raise ValueError(
            f"the imprints reach half their peak {found['half_maximum_radius_mm']:.2f} mm from their centres "
            f"(median), more than {MAX_HALF_MAXIMUM_RADIUS_BALLS} x the ball radius {ball_mm:.2f} mm: a ball "
            f"that small cannot have made them (check --ball-radius, metres, and --mm-per-px)")
    if presses.radii_px is not None:
        found["annotated_radius_mm"] = float(np.median(presses.radii_px) * mm_per_px)
        if found["annotated_radius_mm"] > MAX_ANNOTATED_RADIUS_BALLS * ball_mm:
            raise ValueError(
                f"the annotated contact radius {found['annotated_radius_mm']:.2f} mm (median) exceeds the ball "
                f"radius {ball_mm:.2f} mm by more than {100 * (MAX_ANNOTATED_RADIUS_BALLS - 1):.0f}%: a ball "
                f"touches at most a disc of its own radius (check --ball-radius and --mm-per-px)")
    return found


def start_centres(presses: Presses) -> np.ndarray:
    if presses.centres_px is not None:
        return np.asarray(presses.centres_px, float)
    return np.array([imprint_centre_px(magnitude(im, presses.background)) for im in presses.images])


def start_depth_m(presses: Presses, ball_radius_m: float, mm_per_px: float, model: BallPressModel) -> float:
    """The depth whose contact radius is the annotated one (or 3/4 of the ball's without one)."""
    radius = ball_radius_m
    a = 0.75 * radius if presses.radii_px is None else float(np.median(presses.radii_px)) * mm_per_px * 1e-3
    a = min(a, 0.9 * radius)
    return float(min(radius - np.sqrt(radius**2 - a**2), model.max_depth_m))


def frame_offsets(presses: Presses, centres, far_px: float) -> np.ndarray:
    """(N, 3) each press's median change (DN) beyond far_px of its centre: the frame's own shift."""
    h, w = presses.background.shape[:2]
    y, x = np.mgrid[0:h, 0:w]
    out = []
    for diff, (cx, cy) in zip(presses.differences(), centres):
        far = np.hypot(x + 0.5 - cx, y + 0.5 - cy) > far_px
        out.append(np.median(diff[far], axis=0) if far.any() else np.zeros(3))
    return np.asarray(out, float)


def channel_azimuths_deg(presses: Presses, centres, ball_radius_m: float, mm_per_px: float) -> np.ndarray:
    """(3,) the direction (degrees, from +x towards +y, image right and down) in which each of R,
    G, B changes most around the imprints: the sum over presses of diff_c (cos t, sin t) on the
    ring 0.5-1.5 ball radii from the centre. A slope facing an LED brightens and one facing away
    darkens, so this points at the LED that lights channel c most: it gives the LEDs' order
    around the face (their handedness) and rough azimuths to start from."""
    h, w = presses.background.shape[:2]
    y, x = np.mgrid[0:h, 0:w]
    ball_px = ball_radius_m * 1e3 / mm_per_px
    total = np.zeros((3, 2))
    for diff, (cx, cy) in zip(presses.differences(), centres):
        dx, dy = x + 0.5 - cx, y + 0.5 - cy
        r = np.hypot(dx, dy)
        ring = (r > 0.5 * ball_px) & (r < 1.5 * ball_px)
        unit = np.stack([dx[ring], dy[ring]], axis=1) / r[ring][:, None]
        total += diff[ring].T @ unit
    return np.rad2deg(np.arctan2(total[:, 1], total[:, 0])) % 360


def colour_order(azimuths_deg) -> str:
    """'counter-clockwise' when R, G, B follow each other counter-clockwise as the image is seen
    (rows downwards: counter-clockwise on screen is decreasing azimuth), else 'clockwise'."""
    r, g, b = azimuths_deg
    return "clockwise" if (g - r) % 360 < (b - r) % 360 else "counter-clockwise"


# ---- the fit ----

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
    sizes = [len(rows) * 3 for rows, _ in data.masks]
    sparsity = sparse.lil_matrix((sum(sizes), N_GLOBAL + 3 * n), dtype=np.int8)
    sparsity[:, :N_GLOBAL] = 1
    row = 0
    for i, size in enumerate(sizes):
        sparsity[row : row + size, N_GLOBAL + 3 * i : N_GLOBAL + 3 * i + 3] = 1
        row += size
    calls = [0]

    def residuals(vector):
        calls[0] += 1
        if progress is not None and calls[0] % 50 == 0:
            progress(f"  fit: {calls[0]} evaluations")
        renderer = data.model.renderer(vector_to_optics(vector[:N_GLOBAL], optics))
        return data.residuals(renderer, vector[N_GLOBAL:].reshape(n, 3) * _PRESS_SCALE)

    result = optimize.least_squares(residuals, start, bounds=(lo, hi), jac_sparsity=sparsity, loss="soft_l1",
                                    f_scale=5.0, max_nfev=max_nfev, diff_step=1e-3, tr_solver="lsmr", x_scale="jac")
    return (vector_to_optics(result.x[:N_GLOBAL], optics), result.x[N_GLOBAL:].reshape(n, 3) * _PRESS_SCALE,
            float(result.cost))


def rmse_dn(data: PressSet, optics: OpticsConfig, geometry) -> np.ndarray:
    """(N,) per-press RMSE of model - real DN on the compared pixels."""
    renderer = data.model.renderer(optics)
    out = []
    for i in range(len(data.images)):
        single = data.subset(i, i + 1)
        out.append(float(np.sqrt(np.mean(single.residuals(renderer, [geometry[i]]) ** 2))))
    return np.asarray(out)


# ---- the background field and the noise model ----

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


# ---- the whole calibration ----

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


def calibration_start(base: OpticsConfig) -> OpticsConfig:
    """Where the fit starts: the hand-set optics with a little of each calibrated effect switched on."""
    return dataclasses.replace(_with_led_lists(base), surface_blur_m=2.5e-4, shadow_strength=0.2,
                               shadow_softness_m=2e-4)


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
    coarse, coarse_mm = downsample(presses, fit_downsample), mm_per_px * fit_downsample
    model_c = BallPressModel(coarse.background.shape[:2], coarse_mm, ball_radius_m)
    centres = start_centres(coarse)
    depth0 = start_depth_m(coarse, ball_radius_m, coarse_mm, model_c)
    offsets = frame_offsets(presses, start_centres(presses), FAR_FROM_BALLS * ball_radius_m / (mm_per_px * 1e-3))
    data = PressSet.build(model_c, coarse, fit, centres, offsets)

    # The LEDs' handedness and rough directions, measured: LED k lights channel k most.
    azimuths = channel_azimuths_deg(presses.subset(fit), start_centres(presses)[fit], ball_radius_m, mm_per_px)
    arrangement = f"azimuths of R, G, B measured on the fitted presses {np.round(azimuths).tolist()} deg " \
                  f"({colour_order(azimuths)})"
    optics = dataclasses.replace(calibration_start(base), led_azimuths_deg=[float(a) for a in azimuths])
    progress(f"fitting {len(fit)} presses at {coarse_mm:.4g} mm/px; LED start: {arrangement}")
    geometry = np.zeros((len(presses.images), 3))
    geometry[fit] = np.array([[*centres[i], depth0] for i in fit])
    optics, geometry[fit], cost = fit_jointly(data, optics, geometry[fit], max_nfev=max_nfev, progress=progress)
    progress(f"joint fit: cost {cost:.4g}")
    if test:
        held = PressSet.build(model_c, coarse, test, centres, offsets)
        geometry[test] = fit_geometry(held, optics, centres[test], [depth0] * len(test))
    geometry[:, :2] *= fit_downsample  # centres are measured from the image's corner: they scale with the pixel

    optics, background_rmse = fit_background(model_c, optics, coarse.background)
    model = BallPressModel(presses.background.shape[:2], mm_per_px, ball_radius_m)
    progress(f"background fitted: RMSE {background_rmse:.2f} DN")
    everything = PressSet.build(model, presses, range(len(presses.images)), start_centres(presses), offsets)
    rmse = rmse_dn(everything, optics, geometry)
    renderer = model.renderer(optics)
    residual_images = [presses.images[i].astype(np.float32) - offsets[i]
                       - model.render(renderer, geometry[i, :2], geometry[i, 2], presses.background) for i in fit]
    noise = measure_noise(model, residual_images, geometry[fit, :2], model.pixel_m)
    noise["offset_sigma_dn"] = float(np.sqrt(np.mean(np.var(offsets[fit], axis=0))))
    optics = dataclasses.replace(optics, noise_sigma_dn=noise["read_sigma_dn"],
                                 frame_offset_sigma_dn=noise["offset_sigma_dn"],
                                 structured_noise_sigma_dn=noise["field_sigma_dn"],
                                 structured_noise_length_m=noise["field_length_m"],
                                 height_px=base.height_px, width_px=base.width_px)
    return Calibration(optics, arrangement, geometry, rmse, fit, test, background_rmse, noise, offsets)


def downsample(presses: Presses, factor: int) -> Presses:
    """The presses averaged over factor x factor pixels (centres and radii in the new pixels)."""
    if factor == 1:
        return presses
    h, w = presses.background.shape[:2]
    if h % factor or w % factor:
        raise ValueError(f"the {w} x {h} px images do not divide into {factor} x {factor} blocks")

    def area(image):
        return cv2.resize(image, (w // factor, h // factor), interpolation=cv2.INTER_AREA)

    return Presses(np.stack([area(im) for im in presses.images]), area(presses.background), presses.names,
                   None if presses.centres_px is None else np.asarray(presses.centres_px) / factor,
                   None if presses.radii_px is None else np.asarray(presses.radii_px) / factor)
