"""Markers on the gel: a grid of dark dots that the gel's tangential (shear) deformation displaces.

Optional, and off on the default sensor and every named one. Knows no physics engine (numpy
only): the probe path (drake_grasp/commands/render.py) hands it the
pad's pressure map and Drake's sliding friction. docs/gelsight_markers.md has the model, every
number's source, the validation and the limits.

The chain, all in the face frame S of `pad.py` (x_S along the columns, y_S along the rows):
  traction tau(x, y) (Pa, the object's tangential pull on the gel surface; `drag_traction`: the
     partial slip of an object dragged over the gel, bounded by Drake's sliding friction)
  -> the gel surface's tangential displacement u(x, y) (metres, `TangentialLayer`): the gel is
     the elastic layer of layer.py (thickness t, E, nu, bonded to a rigid base) loaded by a
     tangential surface traction. In the Fourier domain (k the wavenumber, s = k t,
     kappa = 3 - 4 nu, mu = E / (2 (1 + nu))) the response along k (longitudinal, plane strain)
     and across it (anti-plane shear) are
        C_L(k) = (1 - nu) / (mu k) * [kappa sinh(2 s) / 2 + s] / [kappa sinh(s)^2 + s^2 + 4 (1 - nu)^2]
        C_T(k) = tanh(s) / (mu k)
     (C_L by the same plane-strain derivation as layer.py's normal compliance, with the surface
     loaded by sigma_xz instead of sigma_zz). Both tend to t / mu as k -> 0: a bonded thin layer
     under uniform shear traction tau shears by u = tau t / mu. So the field's integral is
     exactly (t / mu) times the total tangential force, whatever the traction's shape: the
     check that ties the markers to Drake's force (`implied_tangential_force`).
  -> markers at their rest grid positions plus u there (`marker_displacements`)
  -> dark dots drawn into the GelSight image (`draw_markers`).
"""

from dataclasses import dataclass

import numpy as np

# The published pattern, measured on real GelSight frames with markers: FOTS's marker
# calibration frames (github.com/Rancho-zhao/FOTS, marker_calib/data/0-3.png, 320 x 240 at
# 19.58 px/mm, the scale in its params.py). Nearest-neighbour spacing 27.0 px = 1.38 mm (its
# params.py grid, 29 x 26 px, is 1.48 x 1.33 mm); dots of area-equivalent diameter 11.2 px at
# half darkness = 0.57 mm; the dot's core passes 0.26 / 0.24 / 0.33 of the background (R, G, B).
PUBLISHED_SPACING_M = 1.4e-3
PUBLISHED_DOT_RADIUS_M = 2.9e-4
PUBLISHED_DARKNESS = 0.72  # share of the light a dot's core removes: 1 - 0.28, the channels' mean
# Zero padding around the face, in gel thicknesses. The layer's response to a point load decays
# about as exp(-r / t) along the load (measured: a factor 0.37 from 9 to 12 mm), so a load at
# one edge meets its periodic image's response 2 x 3 t away beyond the other, down to 0.3%.
PADDING_THICKNESSES = 3.0
# The partial-slip solve (drag_traction) stops when the stuck pixels' displacement is within this
# share of the drag (the 5 mm ball takes 10-30 iterations, under a second at 240 x 320).
DRAG_TOLERANCE = 0.01
DRAG_MAX_ITERATIONS = 300
# Past s = k t = 30 the brackets are 1 to double precision (as in layer.py).
_S_MAX = 30.0


@dataclass(frozen=True)
class MarkerPattern:
    """A square grid of dark dots centred on the sensing face.

    spacing_m: centre-to-centre distance of neighbouring dots (metres).
    dot_radius_m: dot radius at half darkness (metres).
    darkness: share of the light a dot's core removes (0: invisible, 1: black).
    """

    spacing_m: float = PUBLISHED_SPACING_M
    dot_radius_m: float = PUBLISHED_DOT_RADIUS_M
    darkness: float = PUBLISHED_DARKNESS

    def __post_init__(self):
        if not (np.isfinite(self.dot_radius_m) and self.dot_radius_m > 0):
            raise ValueError(f"marker dot_radius_m must be positive, got {self.dot_radius_m}")
        if not (np.isfinite(self.spacing_m) and self.spacing_m > 2 * self.dot_radius_m):
            raise ValueError(f"marker spacing_m must exceed the dot diameter, got {self.spacing_m}")
        if not 0 < self.darkness <= 1:
            raise ValueError(f"marker darkness must be in (0, 1], got {self.darkness}")

    @classmethod
    def from_sensor_parameters(cls, optics) -> "MarkerPattern | None":
        """The sensor's pattern, or None for a sensor without markers (the default one).

        Reads `marker_spacing_m`, `marker_dot_radius_m` and optionally `marker_darkness` from the
        sensor's optics; OpticsConfig does not carry them yet, so every sensor reads as
        marker-free until it does (docs/gelsight_markers.md, "Sensor parameters")."""
        spacing = float(getattr(optics, "marker_spacing_m", 0.0) or 0.0)
        if spacing <= 0:
            return None
        radius = float(getattr(optics, "marker_dot_radius_m", PUBLISHED_DOT_RADIUS_M))
        return cls(spacing, radius, float(getattr(optics, "marker_darkness", PUBLISHED_DARKNESS)))

    def rest_positions_m(self, face_size_m) -> np.ndarray:
        """(N, 2) dot centres (x_S, y_S) in metres: as many columns and rows as whole cells fit
        on the face, centred on it, row by row (x fastest)."""
        length, width = face_size_m
        nx, ny = int(length // self.spacing_m), int(width // self.spacing_m)
        x = (np.arange(nx) - 0.5 * (nx - 1)) * self.spacing_m
        y = (np.arange(ny) - 0.5 * (ny - 1)) * self.spacing_m
        gx, gy = np.meshgrid(x, y)
        return np.stack([gx.ravel(), gy.ravel()], axis=1)


def shear_compliance(k, thickness_m: float, youngs_modulus_pa: float, poisson_ratio: float):
    """(C_L, C_T): metres of tangential surface displacement per pascal of tangential traction at
    wavenumber k (rad/m), along k and across it."""
    nu = poisson_ratio
    mu = youngs_modulus_pa / (2.0 * (1.0 + nu))
    kappa = 3.0 - 4.0 * nu
    k = np.asarray(k, dtype=float)
    s = np.minimum(k * thickness_m, _S_MAX)
    thin = thickness_m / mu  # the k -> 0 limit of both: uniform shear of the layer
    with np.errstate(divide="ignore", invalid="ignore"):
        bracket = (0.5 * kappa * np.sinh(2 * s) + s) / (kappa * np.sinh(s) ** 2 + s**2 + 4 * (1 - nu) ** 2)
        longitudinal = np.where(k > 0, (1.0 - nu) / (mu * k) * bracket, thin)
        transverse = np.where(k > 0, np.tanh(s) / (mu * k), thin)
    return longitudinal, transverse


class TangentialLayer:
    """The gel surface's tangential displacement under a tangential traction on the pad's pixel grid.

    shape (H, W) and pixel_m (along x_S, along y_S) are the GelSight image's. displacement(traction)
    maps (H, W, 2) Pa to (H, W, 2) metres by FFT on the grid padded by PADDING_THICKNESSES t.
    """

    def __init__(self, shape, pixel_m, thickness_m: float, youngs_modulus_pa: float, poisson_ratio: float):
        self.shape = tuple(shape)
        self.pixel_m = tuple(pixel_m)
        self.shear_modulus_pa = youngs_modulus_pa / (2.0 * (1.0 + poisson_ratio))
        self.thickness_m = thickness_m
        pad_rows, pad_cols = (int(np.ceil(PADDING_THICKNESSES * thickness_m / p)) for p in self.pixel_m[::-1])
        self._fft_shape = (self.shape[0] + 2 * pad_rows, self.shape[1] + 2 * pad_cols)
        ky = 2 * np.pi * np.fft.fftfreq(self._fft_shape[0], d=self.pixel_m[1])[:, None]
        kx = 2 * np.pi * np.fft.rfftfreq(self._fft_shape[1], d=self.pixel_m[0])[None, :]
        k2 = kx**2 + ky**2
        longitudinal, transverse = shear_compliance(np.sqrt(k2), thickness_m, youngs_modulus_pa, poisson_ratio)
        with np.errstate(divide="ignore", invalid="ignore"):
            cos2, sin2, cross = (np.where(k2 > 0, a / k2, 0.0) for a in (kx**2, ky**2, kx * ky))
        # u~ = [C_L k^ k^T + C_T (I - k^ k^T)] tau~; at k = 0 both are t / mu and the cross term vanishes.
        self._xx = longitudinal * cos2 + transverse * sin2
        self._yy = longitudinal * sin2 + transverse * cos2
        self._xy = (longitudinal - transverse) * cross
        self._xx[0, 0] = self._yy[0, 0] = thickness_m / self.shear_modulus_pa

    @classmethod
    def for_pad(cls, pad_spec, shape, pixel_m) -> "TangentialLayer":
        """The layer of a pad (pad.PadSpec: its thickness, Young's modulus and Poisson ratio)."""
        return cls(shape, pixel_m, pad_spec.thickness_m, pad_spec.youngs_modulus_pa, pad_spec.poisson_ratio)

    @property
    def stiffness_pa_per_m(self) -> float:
        """mu / t: traction per metre of displacement of a uniformly sheared layer (the k -> 0 limit)."""
        return self.shear_modulus_pa / self.thickness_m

    def displacement_along(self, traction_pa: np.ndarray, direction) -> np.ndarray:
        """(H, W) metres: the displacement component along the unit vector `direction` (x_S, y_S)
        under a traction (H, W) Pa along it (one transform instead of two per component)."""
        dx, dy = direction
        transfer = self._xx * dx * dx + 2.0 * self._xy * dx * dy + self._yy * dy * dy
        along = np.fft.irfft2(transfer * np.fft.rfft2(traction_pa, s=self._fft_shape), s=self._fft_shape)
        return along[: self.shape[0], : self.shape[1]]

    def displacement(self, traction_pa: np.ndarray) -> np.ndarray:
        """(H, W, 2) metres of surface displacement under the traction (H, W, 2) Pa."""
        traction_pa = np.asarray(traction_pa, dtype=float)
        if traction_pa.shape != self.shape + (2,):
            raise ValueError(f"traction is {traction_pa.shape}, the layer expects {self.shape + (2,)}")
        if not traction_pa.any():
            return np.zeros(self.shape + (2,))
        tx, ty = (np.fft.rfft2(traction_pa[..., i], s=self._fft_shape) for i in (0, 1))
        ux = np.fft.irfft2(self._xx * tx + self._xy * ty, s=self._fft_shape)
        uy = np.fft.irfft2(self._xy * tx + self._yy * ty, s=self._fft_shape)
        h, w = self.shape
        return np.stack([ux[:h, :w], uy[:h, :w]], axis=-1)


def drag_traction(pressure_pa, drag_m, sliding_traction_per_pa, layer: TangentialLayer) -> np.ndarray:
    """(H, W, 2) Pa: the tangential traction on the gel when the object, pressed with pressure_pa
    (H, W), has been dragged by drag_m (x_S, y_S metres) relative to the gel's bonded base.

    Partial slip (Cattaneo and Mindlin's problem, on the layer): where the contact sticks, the
    gel surface has followed the object, u = drag; where it slips, the traction is the sliding
    friction, the pressure times |sliding_traction_per_pa| (Drake's friction force over its
    normal force with the object sliding along the drag: Drake's Coulomb law distributed by
    pressure), and |u| < |drag|. Traction along the drag everywhere (Mindlin's approximation).
    Small drags stick almost everywhere; past the drag at which the whole contact slips the
    traction is the sliding friction. Zero drag or no pressure: zero traction.

    Why Drake's resultant distributed by pressure, not its per-face tractions: pydrake 1.51's
    HydroelasticContactInfo no longer binds the quadrature-point data, and for a rigid object
    translating over the pad every face slips at the same velocity (up to the face's tilt), so
    Drake's friction on each face is the same multiple of its pressure.
    """
    pressure_pa = np.asarray(pressure_pa, dtype=float)
    drag = np.asarray(drag_m, dtype=float)
    length = float(np.hypot(*drag))
    loaded = pressure_pa > 0
    if length == 0.0 or not loaded.any():
        return np.zeros(pressure_pa.shape + (2,))
    bound = float(np.hypot(*np.asarray(sliding_traction_per_pa, dtype=float))) * np.where(loaded, pressure_pa, 0.0)
    magnitude = _stick_slip(bound, loaded, length, drag / length, layer)
    return magnitude[..., None] * (drag / length)


def _stick_slip(bound, loaded, drag_m: float, direction, layer: TangentialLayer) -> np.ndarray:
    """The traction magnitude (H, W) along `direction` that minimises the layer's elastic energy
    less the drag's work, 1/2 <tau, C tau> - drag <tau, 1>, with 0 <= tau <= bound on the loaded
    pixels: its optimality conditions are u = drag where 0 < tau < bound (stick) and tau = bound
    where u < drag (slip). Solved by accelerated projected gradient (FISTA) with step t / mu,
    the inverse of the layer's largest compliance (at k = 0), stopping when the stuck pixels'
    displacement is within DRAG_TOLERANCE of the drag. Its first step is the local law
    min(mu / t drag, bound)."""
    step = layer.stiffness_pa_per_m
    previous = np.minimum(step * drag_m * loaded, bound)
    lookahead, momentum = previous, 1.0
    for iteration in range(DRAG_MAX_ITERATIONS):
        u = layer.displacement_along(lookahead, direction)
        current = np.clip(lookahead + step * (drag_m - u) * loaded, 0.0, bound)
        following = 0.5 * (1.0 + np.sqrt(1.0 + 4.0 * momentum**2))
        lookahead = current + (momentum - 1.0) / following * (current - previous)
        previous, momentum = current, following
        if iteration % 5 == 4 and _stick_error(current, bound, loaded, drag_m, direction, layer) < DRAG_TOLERANCE:
            break
    return previous


def _stick_error(tau, bound, loaded, drag_m: float, direction, layer: TangentialLayer) -> float:
    """The stuck pixels' largest |u - drag| / drag (0 when nothing sticks)."""
    stuck = loaded & (tau < bound * (1.0 - 1e-9))
    if not stuck.any():
        return 0.0
    return float(np.abs(layer.displacement_along(tau, direction)[stuck] - drag_m).max() / drag_m)


def stick_fraction(traction_pa, pressure_pa, sliding_traction_per_pa) -> float:
    """Share of the loaded pixels where the contact sticks: no traction, or less than the sliding
    friction (1 at zero drag, 0 in full slip; 0 without load)."""
    pressure_pa = np.asarray(pressure_pa, dtype=float)
    loaded = pressure_pa > 0
    if not loaded.any():
        return 0.0
    bound = float(np.hypot(*np.asarray(sliding_traction_per_pa, dtype=float))) * pressure_pa[loaded]
    magnitude = np.hypot(traction_pa[..., 0], traction_pa[..., 1])[loaded]
    slipping = (magnitude > 0) & (magnitude >= bound * (1.0 - 1e-6))
    return float(1.0 - np.mean(slipping))


def sample_field(field: np.ndarray, points_m: np.ndarray, pixel_m, face_size_m) -> np.ndarray:
    """(N, C) values of the (H, W, C) pixel-grid field at points (N, 2) in metres, bilinear,
    pixel centres at x_S = -L/2 + (j + 1/2) px (the renderer's convention), edges clamped."""
    h, w = field.shape[:2]
    col = np.clip((points_m[:, 0] + 0.5 * face_size_m[0]) / pixel_m[0] - 0.5, 0, w - 1)
    row = np.clip((points_m[:, 1] + 0.5 * face_size_m[1]) / pixel_m[1] - 0.5, 0, h - 1)
    c0, r0 = np.minimum(col.astype(int), w - 2), np.minimum(row.astype(int), h - 2)
    fc, fr = (col - c0)[:, None], (row - r0)[:, None]
    top = field[r0, c0] * (1 - fc) + field[r0, c0 + 1] * fc
    bottom = field[r0 + 1, c0] * (1 - fc) + field[r0 + 1, c0 + 1] * fc
    return top * (1 - fr) + bottom * fr


def marker_displacements(pattern: MarkerPattern, traction_pa: np.ndarray, layer: TangentialLayer,
                         face_size_m) -> np.ndarray:
    """(N, 2) metres: each marker's displacement (x_S, y_S) under the traction (H, W, 2) Pa, in
    the order of pattern.rest_positions_m(face_size_m)."""
    field = layer.displacement(traction_pa)
    return sample_field(field, pattern.rest_positions_m(face_size_m), layer.pixel_m, face_size_m)


def implied_tangential_force(displacements_m: np.ndarray, cell_area_m2: float, layer: TangentialLayer) -> np.ndarray:
    """(2,) newtons: the traction the displacements imply, (mu / t) u per cell, summed. On the
    markers' grid cell_area_m2 is spacing^2; on the pixel grid (H, W, 2) it is a pixel's area."""
    u = np.asarray(displacements_m, dtype=float).reshape(-1, 2)
    return layer.stiffness_pa_per_m * cell_area_m2 * u.sum(axis=0)


def draw_markers(image: np.ndarray, positions_m: np.ndarray, pattern: MarkerPattern, face_size_m) -> np.ndarray:
    """A copy of the (H, W, 3) uint8 image with a dark dot at each position (N, 2) metres.

    Each dot multiplies the light by 1 - darkness * coverage, coverage the share of the pixel the
    disc covers (its edge softened over one pixel: the real dots' edges are about 1.5 px wide at
    0.05 mm/px, a pixel at the default 0.075 mm/px); pixels farther than one pixel beyond every
    dot's edge keep their bytes.
    """
    out = np.array(image, dtype=np.uint8, copy=True)
    h, w = out.shape[:2]
    pixel = (face_size_m[0] / w, face_size_m[1] / h)
    edge_px = pattern.dot_radius_m / min(pixel) + 1.0
    for x_m, y_m in np.asarray(positions_m, dtype=float):
        col, row = (x_m + 0.5 * face_size_m[0]) / pixel[0] - 0.5, (y_m + 0.5 * face_size_m[1]) / pixel[1] - 0.5
        c0, c1 = max(0, int(np.floor(col - edge_px))), min(w, int(np.ceil(col + edge_px)) + 1)
        r0, r1 = max(0, int(np.floor(row - edge_px))), min(h, int(np.ceil(row + edge_px)) + 1)
        if c0 >= c1 or r0 >= r1:
            continue  # pushed off the face
        dx = (np.arange(c0, c1) - col) * pixel[0]
        dy = (np.arange(r0, r1) - row) * pixel[1]
        distance_px = np.hypot(dx[None, :], dy[:, None]) / min(pixel)
        coverage = np.clip(pattern.dot_radius_m / min(pixel) - distance_px + 0.5, 0.0, 1.0)
        covered = coverage > 0
        window = out[r0:r1, c0:c1]
        shaded = window.astype(float) * (1.0 - pattern.darkness * coverage)[..., None]
        window[covered] = np.clip(np.rint(shaded[covered]), 0, 255).astype(np.uint8)
    return out


def drag_markers(scene, frame, no_contact, drag_m: float, pattern: MarkerPattern):
    """(frame with markers, no-contact image with markers at rest, figures): the pressed probe
    dragged by drag_m along x_S (scene: a probe.ProbeScene pressed to `frame`; no_contact: its
    no-contact image). Drake gives the sliding friction (the probe sliding along the drag at
    probe.DRAG_SPEED_M_PER_S), the gel's layer the partial slip and the markers' shift (what
    `drake-grasp render --drag-m` draws)."""
    from dataclasses import replace

    from drake_grasp.gelsight import pad

    pad_spec = pad.PadSpec()
    face = (pad_spec.face_length_m, pad_spec.face_width_m)
    h, w = frame.pressure_pa.shape
    layer = TangentialLayer.for_pad(pad_spec, (h, w), (face[0] / w, face[1] / h))
    drag = np.array([drag_m, 0.0])
    force_S = scene.sliding_force_S(drag) if drag_m else np.zeros(3)
    ratio = force_S[:2] / -force_S[2] if force_S[2] < 0 else np.zeros(2)  # friction per unit pressure
    traction = drag_traction(frame.pressure_pa, drag, ratio, layer)
    rest = pattern.rest_positions_m(face)
    shift = marker_displacements(pattern, traction, layer, face)
    figures = {
        "drag_m": float(drag_m),
        "markers": {"spacing_m": pattern.spacing_m, "dot_radius_m": pattern.dot_radius_m, "count": len(rest)},
        "drake_sliding_force_n": [float(v) for v in force_S[:2]],
        "tangential_force_n": [float(v) for v in traction.sum(axis=(0, 1)) * (face[0] / w) * (face[1] / h)],
        "marker_implied_force_n": [float(v) for v in implied_tangential_force(shift, pattern.spacing_m**2, layer)],
        "stick_fraction": stick_fraction(traction, frame.pressure_pa, ratio),
        "max_marker_displacement_m": float(np.hypot(shift[:, 0], shift[:, 1]).max()),
    }
    marked = replace(frame, rgb=draw_markers(frame.rgb, rest + shift, pattern, face))
    return marked, draw_markers(no_contact, rest, pattern, face), figures
