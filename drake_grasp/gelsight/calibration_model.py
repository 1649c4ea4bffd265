"""The calibration's forward model: presses of a ball of radius R rendered on the real sensor's pixels.

A ball pressed delta deep at (x, y) makes the spherical-cap indentation d; the bonded elastic
layer (layer.py, the pad's thickness, modulus and Poisson ratio) spreads it; the renderer
(renderer.py, its calibrated whole-frame path) turns that surface into an image on the real
no-contact frame taken back through the response to linear light. The images are on the real
sensor's pixel grid (mm_per_px), the face the size of the image (calibration.py).
"""

import numpy as np

from drake_grasp.gelsight import pad, photometry
from drake_grasp.gelsight.identity import GelIdentity
from drake_grasp.gelsight.layer import LayerSpreading
from drake_grasp.gelsight.optics import OpticsConfig
from drake_grasp.gelsight.renderer import GelSightRenderer

FIT_RADIUS_BALLS = 2.5  # residuals within 2.5 ball radii: the real imprint's signal reaches about 2
CENTRE_FREEDOM_PX = 8.0  # a press centre may move this far from its annotated or measured start
SURFACE_CACHE_SIZE = 512  # pressed surfaces kept (each 75 kB at 120 x 160)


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
        linear = photometry.inverse_response(background_rgb[r0:r1, c0:c1], o.response_exponent, o.response_white_dn,
                                             o.response_shoulder)
        surface = self.surface(centre_px, depth_m)[r0:r1, c0:c1]
        return renderer.camera_dn(surface, linear, (r0, r1, c0, c1))

    def window(self, centre_px) -> tuple:
        """(row0, row1, col0, col1): the pixels a fit compares about a press centre, with room for
        the centre to move and the spreading to fade."""
        reach = int(np.ceil(FIT_RADIUS_BALLS * self.ball_radius_m / self.pixel_m + CENTRE_FREEDOM_PX + 3))
        cx, cy = int(round(centre_px[0])), int(round(centre_px[1]))
        h, w = self.shape
        return max(0, cy - reach), min(h, cy + reach), max(0, cx - reach), min(w, cx + reach)
