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
# The clipped share the joint fit matches (PressSet.with_clipping): a contact pixel counts fully
# when a channel is at 255 and partly down to 253, so the share moves smoothly with the optics
# (finite differences see it); the real presses are measured the same way.
SATURATION_RAMP_DN = (253.0, 255.0)
# One point of clipped share missed weighs as a 1 DN residual in one channel of every compared
# pixel of the press: the share is a measured quantity, as loud in the cost as a bias of 1 DN.
CLIP_WEIGHT_DN_PER_POINT = 1.0
# The joint fit stops when an iteration lowers the cost by less than this share of it and moves
# the parameters by less than this share of their size (scipy's ftol and xtol): a tenth of a per
# mille of the cost is far below what separates the presses' residuals (studies/gelsight_calibration.py).
FIT_TOLERANCE = 1e-6

# Fitted OpticsConfig fields: (name, index or None, lower bound, upper bound, scale of the
# parameter vector: the vector holds value / scale so every entry is of order one).
_GLOBALS = (
    *[("led_azimuths_deg", k, -np.inf, np.inf, 100.0) for k in range(3)],
    *[("led_elevations_deg", k, 3.0, 60.0, 10.0) for k in range(3)],
    *[("led_colours", (k, c), -0.5, 3.0, 1.0) for k in range(3) for c in range(3)],
    ("vignetting", None, 0.0, 0.9, 1.0),
    ("response_exponent", None, 0.2, 2.5, 1.0),
    ("response_white_dn", None, 50.0, 2000.0, 100.0),
    ("response_shoulder", None, 2e-3, 0.5, 0.1),
    ("surface_blur_m", None, 0.0, 3e-3, 1e-3),
    ("surface_tail_share", None, 0.0, 0.9, 0.1),
    ("surface_tail_m", None, 5e-4, 6e-3, 1e-3),
    ("image_blur_m", None, 0.0, 3e-3, 1e-3),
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
                               shadow_softness_m=2e-4, response_shoulder=0.05, surface_tail_share=0.1,
                               surface_tail_m=2e-3, image_blur_m=1e-4)


# ---- the fits ----

@dataclass
class PressSet:
    """What the residuals compare: real presses (frame offsets removed) on the fit's pixels."""

    model: BallPressModel
    images: np.ndarray  # (N, H, W, 3) float32 DN, each press less its frame offset
    background: np.ndarray  # (H, W, 3) uint8 RGB
    boxes: list  # per press, the window rendered (row0, row1, col0, col1)
    masks: list  # per press, (rows, cols) of the pixels compared, in its window
    discs: list | None = None  # per press, (rows, cols) of its contact disc in its window (with_clipping)
    clipped_shares: np.ndarray | None = None  # (N,) the real presses' near_saturation share on their discs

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

    def with_clipping(self, raw_images, centres, radii_px) -> "PressSet":
        """This set with the clipped-share terms: each press's contact disc (radius radii_px about
        centres, pixels) and the share of it near saturation in raw_images (N, H, W, 3), the real
        presses before their frame offsets are removed (saturation is the camera's raw output)."""
        discs, shares = [], []
        for raw, box, (cx, cy), radius in zip(raw_images, self.boxes, centres, radii_px):
            r0, r1, c0, c1 = box
            y, x = np.mgrid[r0:r1, c0:c1]
            inside = np.hypot(x + 0.5 - cx, y + 0.5 - cy) < radius
            discs.append((y[inside] - r0, x[inside] - c0))
            shares.append(near_saturation(np.asarray(raw, np.float32)[r0:r1, c0:c1][inside]).mean())
        return dataclasses.replace(self, discs=discs, clipped_shares=np.asarray(shares))

    def residuals(self, renderer, geometry) -> np.ndarray:
        """Model - real DN on every press's pixels, one press after another; geometry (N, 3).
        With clipping (with_clipping), each press's pixels are followed by its clipped-share miss
        (CLIP_WEIGHT_DN_PER_POINT per point) once per compared pixel."""
        out = []
        for k, (image, box, (rows, cols), (cx, cy, depth)) in enumerate(
                zip(self.images, self.boxes, self.masks, geometry)):
            dn = self.model.render(renderer, (cx, cy), depth, self.background, box)
            out.append((dn[rows, cols] - image[box[0] : box[1], box[2] : box[3]][rows, cols]).ravel())
            if self.discs is not None:
                miss = near_saturation(dn[self.discs[k]]).mean() - self.clipped_shares[k]
                out.append(np.full(len(rows), 100.0 * CLIP_WEIGHT_DN_PER_POINT * miss, np.float32))
        return np.concatenate(out)

    def residual_sizes(self) -> list:
        """Per press, how many residuals it contributes."""
        per_pixel = 4 if self.discs is not None else 3
        return [len(rows) * per_pixel for rows, _ in self.masks]


def near_saturation(dn) -> np.ndarray:
    """(...) of (..., 3) DN: 1 where a channel is at 255, falling linearly to 0 at SATURATION_RAMP_DN[0]."""
    lo, hi = SATURATION_RAMP_DN
    return np.clip((np.asarray(dn).max(axis=-1) - lo) / (hi - lo), 0.0, 1.0)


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


@dataclass
class JointFit:
    """One joint fit from one start: where it ended, why, and how it got there."""

    start: str  # the start's name (restart_starts)
    optics: OpticsConfig
    geometry: np.ndarray  # (N, 3) centre x, y (pixels), depth (metres) of the fitted presses
    cost: float  # scipy's cost at the end: half the sum of the soft-L1 loss of the residuals
    converged: bool  # stopped on FIT_TOLERANCE, not on the evaluation cap
    message: str  # scipy's reason for stopping
    evaluations: int  # cost evaluations (each Jacobian costs about N_GLOBAL + 3 more)
    trace: list  # (iteration, cost) after each iteration
    standard_errors: dict  # fitted field (name or name[index]) -> standard error from the Jacobian


def restart_starts(optics: OpticsConfig) -> list:
    """[(name, optics)]: where the joint fit starts. `measured` is `optics` itself (the LEDs'
    measured directions, calibration_start's effects); the others keep those azimuths (the
    handedness is discrete and measured, not searched) and move the parameters the fit trades
    against each other most (the LEDs' elevation against the response's exponent and the extra
    spreading) to either side of the measured start, inside their bounds."""
    n = len(optics.led_azimuths_deg)
    low = dataclasses.replace(optics, led_elevations_deg=[10.0] * n, response_exponent=0.7, surface_blur_m=6e-4,
                              response_shoulder=0.15, shadow_strength=0.5)
    high = dataclasses.replace(optics, led_elevations_deg=[40.0] * n, response_exponent=1.2, surface_blur_m=1e-4,
                               response_shoulder=0.02, shadow_strength=0.05)
    return [("measured", optics), ("low LEDs, compressive camera", low), ("high LEDs, linear camera", high)]


def fit_jointly(data: PressSet, optics: OpticsConfig, geometry, max_nfev: int, progress=None,
                start: str = "measured", tolerance: float = FIT_TOLERANCE) -> JointFit:
    """The global optics and every press's geometry fitted together, until the cost and the
    parameters change by less than `tolerance` (relative) in an iteration, or max_nfev evaluations."""
    n = len(data.images)
    g_lo, g_hi = _global_bounds()
    p_lo, p_hi = _geometry_bounds(data.model, geometry[:, :2])
    lo, hi = np.concatenate([g_lo, p_lo.ravel()]), np.concatenate([g_hi, p_hi.ravel()])
    x0 = np.clip(np.concatenate([optics_to_vector(optics), (np.asarray(geometry) / _PRESS_SCALE).ravel()]),
                 lo + 1e-9, hi - 1e-9)
    trace = []

    def residuals(vector):
        renderer = data.model.renderer(vector_to_optics(vector[:N_GLOBAL], optics))
        return data.residuals(renderer, vector[N_GLOBAL:].reshape(n, 3) * _PRESS_SCALE)

    def record(intermediate_result):
        trace.append((len(trace) + 1, float(intermediate_result.cost)))
        if progress is not None and len(trace) % 5 == 0:
            progress(f"  fit from {start}: iteration {len(trace)}, cost {trace[-1][1]:.6g}")

    result = optimize.least_squares(residuals, x0, bounds=(lo, hi), jac_sparsity=_jacobian_sparsity(data),
                                    loss="soft_l1", f_scale=5.0, max_nfev=max_nfev, diff_step=1e-3, tr_solver="lsmr",
                                    x_scale="jac", ftol=tolerance, xtol=tolerance, gtol=tolerance, callback=record)
    return JointFit(start, vector_to_optics(result.x[:N_GLOBAL], optics),
                    result.x[N_GLOBAL:].reshape(n, 3) * _PRESS_SCALE, float(result.cost), bool(result.status > 0),
                    str(result.message), int(result.nfev), trace, _standard_errors(result))


def _field_names() -> list:
    return [name if index is None else f"{name}[{index[0]}][{index[1]}]" if isinstance(index, tuple)
            else f"{name}[{index}]" for name, index, *_ in _GLOBALS]


def field_values(optics: OpticsConfig) -> dict:
    """{fitted field (name or name[index]): value} of optics, in the fit's order."""
    scales = np.array([scale for *_, scale in _GLOBALS])
    return dict(zip(_field_names(), (optics_to_vector(optics) * scales).tolist()))


def _standard_errors(result) -> dict:
    """{field: standard error} of the fitted optics from the Jacobian at the optimum,
    s^2 (J^T J)^-1 with s^2 the residuals' mean square (per degree of freedom); inf for a field
    the residuals do not determine (a direction J^T J cannot tell from zero) and nan for one
    that ended on a bound (its error is not a symmetric interval). The residuals of neighbouring
    pixels are correlated (model error, not independent noise), so these are lower bounds; the
    leave-presses-out refits (studies/gelsight_calibration.py) give the spread that the presses
    themselves allow."""
    jac = result.jac.toarray() if sparse.issparse(result.jac) else np.asarray(result.jac, float)
    m, k = jac.shape
    s2 = float(np.sum(result.fun.astype(np.float64) ** 2)) / max(m - k, 1)
    norms = np.linalg.norm(jac, axis=0)
    norms[norms == 0] = 1.0
    values, vectors = np.linalg.eigh((jac / norms).T @ (jac / norms))  # columns scaled to unit length
    determined = values > 1e-10 * values.max()
    variance = (vectors[:, determined] ** 2 / values[determined]).sum(axis=1) * s2 / norms**2
    undetermined = (np.abs(vectors[:, ~determined]) > 1e-3).any(axis=1)
    scales = np.array([scale for *_, scale in _GLOBALS])
    out = {}
    for j, name in enumerate(_field_names()):
        if result.active_mask[j] != 0:
            out[name] = float("nan")
        else:
            out[name] = float("inf") if undetermined[j] else float(np.sqrt(variance[j]) * scales[j])
    return out


def _jacobian_sparsity(data: PressSet):
    """(residuals, N_GLOBAL + 3 N) 0/1: every residual depends on the optics, and on its own press's geometry."""
    n = len(data.images)
    sizes = data.residual_sizes()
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
