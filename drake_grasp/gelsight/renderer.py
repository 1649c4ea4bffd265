"""GelSight image from an indentation map; knows no physics engine (numpy and OpenCV only).

Pipeline (Taxim / gelsight_simulation style, with near-field LEDs):
  the gel's surface d(x, y) on the 24 x 18 mm face (metres, positive into the gel; the adapter
     has already spread the imprint as the elastomer does, gelsight/layer.py)
  -> surface normals n = (-d_x, -d_y, 1) / |.| of the skin seen from the camera
  -> Lambertian shading under each LED k with its own per-pixel direction L_k(x, y) and
     near-field fall-off F_k(x, y) (the LEDs sit a couple of centimetres from the skin)
  -> each LED's light mixed into (R, G, B) by its colour, on top of the sensor's own background
     (gel border, vignetting, LED hot spots, blemishes, skin tint)
  -> per-pixel Gaussian read noise, then 8-bit quantisation.
A calibrated sensor (gelsight/calibration.py) adds, on the whole frame: an extra Gaussian
spreading of the surface, per-LED elevations, LED shadows, the camera's response curve with its
saturation, and frame offsets with a smooth noise field (photometry.py); the hand-set optics
switch them all off and take the fast path below.

Coordinates: image column j is x_S = -L/2 + (j + 1/2) L / W, row i is y_S = -Wd/2 + (i + 1/2) Wd / H,
i.e. the camera sits behind the gel looking along +z_S with image right = +x_S, image down = +y_S.
The camera-side "up" axis used for lighting is -z_S (indentation moves the skin towards it).

Speed: everything that does not depend on contact (LED maps, background, noise bank) is built
once per gel instance in __init__; a frame only shades the bounding box of the contact plus the
gradient stencil's margin, then copies the background and adds a shifted window of the noise bank.
"""

import cv2
import numpy as np

from drake_grasp.gelsight import photometry
from drake_grasp.gelsight.identity import GelIdentity
from drake_grasp.gelsight.optics import OpticsConfig
from drake_grasp.gelsight.pad import FACE_LENGTH_M, FACE_WIDTH_M


class GelSightRenderer:
    """Renders one gel instance at one resolution.

    render(indentation_m (H, W) float, snapshot_index) -> uint8 (H, W, 3) RGB.
    background: the noise-free no-contact image, uint8 (H, W, 3).
    """

    def __init__(self, optics: OpticsConfig, identity: GelIdentity, face_size_m=(FACE_LENGTH_M, FACE_WIDTH_M)):
        self.optics = optics
        self.identity = identity
        self.shape = (optics.height_px, optics.width_px)
        length, width = face_size_m
        self.pixel_size_m = (length / optics.width_px, width / optics.height_px)  # (along x, along y)
        x = (np.arange(optics.width_px) + 0.5) * self.pixel_size_m[0] - length / 2  # (W,)
        y = (np.arange(optics.height_px) + 0.5) * self.pixel_size_m[1] - width / 2  # (H,)
        self._x, self._y = np.meshgrid(x, y)  # (H, W) each, metres
        self._face = (length, width)

        gain_map = self._background_gain()  # (H, W): vignetting x border x blemishes
        self._led_maps(gain_map)  # sets self._ax, _ay, _az (K, H, W) and self._mix (K, 3)
        ambient = np.asarray(optics.ambient_dn, dtype=np.float32) * np.asarray(identity.tint, dtype=np.float32)
        background = gain_map[..., None] * ambient + np.einsum("khw,kc->hwc", self._az, self._mix)
        background += self._hotspots()
        self._background_f = background.astype(np.float32)  # (H, W, 3) DN (linear light)
        self.background = _to_u8(self._background_f if optics.hand_set_pipeline
                                 else self._respond(self._background_f))  # (H, W, 3)

        self._margin = (2, 2)  # the gradient stencil reaches one pixel past the map's non-zero entries
        self._noise_bank()
        # Work arrays for _shade, sized for a crop of the whole frame (rows 0-5: one map each;
        # row 6: the (h, w, 3) per-LED changes, which is why every row holds 3 H W floats).
        self._work = np.empty((7, 3 * optics.height_px * optics.width_px), np.float32)

    # ---- precomputation (once per gel instance) ----

    def _background_gain(self) -> np.ndarray:
        o, x, y = self.optics, self._x, self._y
        length, width = self._face
        r2 = (x**2 + y**2) / ((length / 2) ** 2 + (width / 2) ** 2)  # 1 at the corners
        gain = 1.0 - o.vignetting * r2
        edge = np.minimum(np.minimum(x + length / 2, length / 2 - x), np.minimum(y + width / 2, width / 2 - y))
        if o.border_width_m > 0:
            gain *= 1.0 - o.border_darkening * np.clip(1.0 - edge / o.border_width_m, 0.0, 1.0) ** 2
        for blemish in self.identity.blemishes:
            # A soft disc: flat inside, falling off over about a tenth of its radius.
            dist2 = (x - blemish.x_m) ** 2 + (y - blemish.y_m) ** 2
            gain *= 1.0 + blemish.strength * np.exp(-((dist2 / blemish.radius_m**2) ** 2))
        return gain.astype(np.float32)

    def _led_positions(self) -> np.ndarray:
        o = self.optics
        azimuths = np.deg2rad(self.identity.led_azimuths_deg)
        height = o.led_distance_m * np.tan(np.deg2rad(o.elevations_deg()))
        return np.stack(
            [o.led_distance_m * np.cos(azimuths), o.led_distance_m * np.sin(azimuths), height],
            axis=1,
        )  # (K, 3) in (x_S, y_S, -z_S)

    def _led_maps(self, gain_map: np.ndarray) -> None:
        o = self.optics
        leds = self._led_positions()
        r0_2 = o.led_diffuser_radius_m**2
        sin_elevs = np.sin(np.deg2rad(o.elevations_deg()))
        ax, ay, az = [], [], []
        for k, (px, py, pz) in enumerate(leds):
            vx, vy = px - self._x, py - self._y  # skin point -> LED (metres)
            dist2 = vx**2 + vy**2 + pz**2
            dist = np.sqrt(dist2)
            # Near-field fall-off, normalised to 1 at the face centre, and divided by the flat
            # n . L there so that one LED adds exactly led_level_dn at the centre of flat skin.
            falloff = (px**2 + py**2 + pz**2 + r0_2) / (dist2 + r0_2)
            scale = o.led_level_dn * self.identity.led_gains[k] / sin_elevs[k] * falloff * gain_map / dist
            # n . L = (-d_x v_x - d_y v_y + v_z) / (|v| |(d_x, d_y, 1)|): keep the signs here.
            ax.append(-scale * vx)
            ay.append(-scale * vy)
            az.append(scale * pz)
        self._ax = np.asarray(ax, dtype=np.float32)  # (K, H, W) DN per unit slope
        self._ay = np.asarray(ay, dtype=np.float32)
        self._az = np.asarray(az, dtype=np.float32)  # (K, H, W) DN on flat skin
        self._mix = (np.asarray(o.led_colours) * np.asarray(self.identity.tint)).astype(np.float32)  # (K, 3)

    def _hotspots(self) -> np.ndarray:
        """Each LED's glare where its light enters the gel, at the image border it faces."""
        o = self.optics
        length, width = self._face
        spots = np.zeros(self.shape + (3,), dtype=np.float32)
        for k, azimuth in enumerate(np.deg2rad(self.identity.led_azimuths_deg)):
            c, s = np.cos(azimuth), np.sin(azimuth)
            # Ray from the centre towards the LED, stopped at the face rectangle.
            t = min(length / 2 / abs(c) if abs(c) > 1e-9 else np.inf, width / 2 / abs(s) if abs(s) > 1e-9 else np.inf)
            dist2 = (self._x - t * c) ** 2 + (self._y - t * s) ** 2
            spot = o.hotspot_dn * self.identity.led_gains[k] * np.exp(-dist2 / (2 * o.hotspot_sigma_m**2))
            spots += spot[..., None].astype(np.float32) * self._mix[k]
        return spots

    def _noise_bank(self) -> None:
        """A noise field 1.5 x the frame; each snapshot reads a window at a seeded offset.

        Drawing 3 H W normals per frame would cost more than the rest of the render; a window of
        i.i.d. noise at a fresh offset is still i.i.d. within the frame and uncorrelated with
        other snapshots' windows (pixel for pixel) unless two offsets coincide.
        Stored as two saturating uint8 parts so adding it is two OpenCV calls, exactly
        clip(image + noise, 0, 255).
        """
        h, w = self.shape
        self._noise_slack = (h // 2, w // 2)
        sigma = self.identity.noise_sigma_dn
        if sigma <= 0:
            self._noise_pos = self._noise_neg = None
            return
        rng = np.random.default_rng(np.random.SeedSequence([self.identity.noise_seed, 0]))
        noise = np.rint(sigma * rng.standard_normal((h + h // 2, w + w // 2, 3), dtype=np.float32))
        self._noise_pos = np.clip(noise, 0, 255).astype(np.uint8)
        self._noise_neg = np.clip(-noise, 0, 255).astype(np.uint8)

    # ---- per frame ----

    def render(self, indentation_m: np.ndarray, snapshot_index: int = 0, region=None, far=None) -> np.ndarray:
        """RGB uint8 (H, W, 3) for an indentation map (H, W) in metres.

        region: optional (row0, row1, col0, col1) known to contain every non-zero indentation
        (the adapter knows it from rasterising); found from the map when None.
        far: optional (surface on cells, factor f, (row0, row1, col0, col1) in cells): the gel's
        smooth surface around `region` on cells of f x f pixels (gelsight/layer.py), shaded at
        that resolution and interpolated; `region` is then shaded at full resolution over it.
        """
        if indentation_m.shape != self.shape:
            raise ValueError(f"indentation map is {indentation_m.shape}, renderer expects {self.shape}")
        if not self.optics.hand_set_pipeline:
            surface = self._full_surface(indentation_m, region, far)
            return _to_u8(self.camera_dn(surface) + self._calibrated_noise(snapshot_index))
        image = self.background.copy()
        if far is not None:
            self._paint_far(image, *far)
        box = _nonzero_box(indentation_m) if region is None else region
        if box is not None:
            r0, r1, c0, c1 = self._grow(box)
            shaded = self._shade(indentation_m[r0:r1, c0:c1].astype(np.float32, copy=False), (r0, r1, c0, c1))
            if far is not None:
                # The far field already painted the margin; the crop's own border pixels have
                # one-sided gradients, so only the region itself is written.
                inner = (slice(box[0] - r0, box[1] - r0), slice(box[2] - c0, box[3] - c0))
                shaded, (r0, r1, c0, c1) = shaded[inner], box
            np.add(shaded, self._background_f[r0:r1, c0:c1], out=shaded)
            # Exact: the DN are >= 0 (every LED term is clamped at 0 and ambient light is
            # positive), so OpenCV's saturating round of |x| is np.rint + clip, as for the
            # background, and untouched pixels keep the background's value bit for bit.
            image[r0:r1, c0:c1] = cv2.convertScaleAbs(shaded)
        return self._add_noise(image, snapshot_index)

    def no_contact_image(self, snapshot_index: int = 0) -> np.ndarray:
        """What render() returns when nothing touches the gel."""
        if not self.optics.hand_set_pipeline:
            return _to_u8(self._respond(self._background_f) + self._calibrated_noise(snapshot_index))
        return self._add_noise(self.background.copy(), snapshot_index)

    # ---- the calibrated sensor's whole-frame path (photometry.py) ----

    def camera_dn(self, surface_m: np.ndarray, background_linear_dn: np.ndarray | None = None,
                  box=None) -> np.ndarray:
        """Camera output (h, w, 3) float DN of the gel surface (h, w) in metres, before noise and
        quantisation, on this sensor's background or on background_linear_dn (linear light, DN:
        the calibration puts a real no-contact frame there). box: (row0, row1, col0, col1) of
        the frame that surface_m (and background_linear_dn) cover; default the whole frame."""
        o = self.optics
        box = (0, self.shape[0], 0, self.shape[1]) if box is None else box
        surface = photometry.blur_surface(np.asarray(surface_m, np.float32), o.surface_blur_m, self.pixel_size_m,
                                          o.surface_tail_share, o.surface_tail_m)
        shadows = photometry.shadow_factors(surface, self.identity.led_azimuths_deg, o.elevations_deg(),
                                            self.pixel_size_m, o.shadow_strength, o.shadow_softness_m)
        change = photometry.blur_image(self._shade(surface, box, shadows=shadows), o.image_blur_m, self.pixel_size_m)
        r0, r1, c0, c1 = box
        background = self._background_f[r0:r1, c0:c1] if background_linear_dn is None else background_linear_dn
        return self._respond(change + background)

    def _respond(self, linear_dn: np.ndarray) -> np.ndarray:
        o = self.optics
        return photometry.camera_response(linear_dn, o.response_exponent, o.response_white_dn, o.response_shoulder)

    def _full_surface(self, surface_m, region, far) -> np.ndarray:
        """The whole surface from the adapter's parts: the far field on cells, interpolated, under
        the full-resolution surface of `region` and the stencil margin around it."""
        if far is None:
            return surface_m
        u_cells, factor, (r0, r1, c0, c1) = far
        full = np.zeros(self.shape, np.float32)
        full[r0 * factor : r1 * factor, c0 * factor : c1 * factor] = cv2.resize(
            u_cells.astype(np.float32), ((c1 - c0) * factor, (r1 - r0) * factor), interpolation=cv2.INTER_LINEAR)
        if region is not None:
            g0, g1, h0, h1 = self._grow(region)
            full[g0:g1, h0:h1] = surface_m[g0:g1, h0:h1]
        return full

    def _calibrated_noise(self, snapshot_index: int) -> np.ndarray:
        o = self.optics
        rng = np.random.default_rng(np.random.SeedSequence([self.identity.noise_seed, 2, int(snapshot_index)]))
        return photometry.structured_noise(rng, self.shape + (3,), self.identity.noise_sigma_dn,
                                           o.frame_offset_sigma_dn, o.structured_noise_sigma_dn,
                                           o.structured_noise_length_m / min(self.pixel_size_m))

    def _paint_far(self, image, u_cells, factor: int, cell_box) -> None:
        """Shade the surface given on cells and interpolate it over their pixels."""
        maps = self._cell_maps(factor)
        r0, r1, c0, c1 = cell_box
        pixel = (self.pixel_size_m[0] * factor, self.pixel_size_m[1] * factor)
        delta = self._shade(u_cells.astype(np.float32, copy=False), cell_box, maps, pixel)
        size = ((c1 - c0) * factor, (r1 - r0) * factor)
        if factor > 1:
            delta = cv2.resize(delta, size, interpolation=cv2.INTER_LINEAR)
        window = (slice(r0 * factor, r1 * factor), slice(c0 * factor, c1 * factor))
        np.add(delta, self._background_f[window], out=delta)
        image[window] = cv2.convertScaleAbs(delta)

    def _cell_maps(self, factor: int):
        """The LED maps averaged over cells of factor x factor pixels (cached per factor)."""
        cache = self.__dict__.setdefault("_cell_map_cache", {})
        if factor not in cache:
            h, w = self.shape[0] // factor, self.shape[1] // factor
            cache[factor] = tuple(
                np.stack([cv2.resize(m, (w, h), interpolation=cv2.INTER_AREA) for m in maps])
                for maps in (self._ax, self._ay, self._az))
        return cache[factor]

    def _grow(self, box):
        r0, r1, c0, c1 = box
        mr, mc = self._margin
        h, w = self.shape
        return max(0, r0 - mr), min(h, r1 + mr), max(0, c0 - mc), min(w, c1 + mc)

    def _scratch(self, index: int, shape) -> np.ndarray:
        """A reused float32 work array of `shape` (fresh arrays of this size cost page faults)."""
        size = int(np.prod(shape))
        return self._work[index, :size].reshape(shape)

    def _shade(self, depth: np.ndarray, box, maps=None, pixel_m=None, shadows=None) -> np.ndarray:
        """Change of each pixel's DN (h, w, 3) relative to flat skin, inside box (of the grid the
        LED maps are given on: the pixels by default); shadows: optional (K, h, w) share of each
        LED's light that reaches the pixel."""
        r0, r1, c0, c1 = box
        shape = depth.shape
        ax_maps, ay_maps, az_maps = maps if maps is not None else (self._ax, self._ay, self._az)
        px, py = pixel_m if pixel_m is not None else self.pixel_size_m
        d_x = cv2.Sobel(
            depth, cv2.CV_32F, 1, 0, dst=self._scratch(1, shape), ksize=3, scale=1.0 / (8.0 * px),
            borderType=cv2.BORDER_REPLICATE,
        )
        d_y = cv2.Sobel(
            depth, cv2.CV_32F, 0, 1, dst=self._scratch(2, shape), ksize=3, scale=1.0 / (8.0 * py),
            borderType=cv2.BORDER_REPLICATE,
        )
        inv_norm, lit, term = self._scratch(3, shape), self._scratch(4, shape), self._scratch(5, shape)
        np.multiply(d_x, d_x, out=inv_norm)
        np.multiply(d_y, d_y, out=term)
        inv_norm += term
        inv_norm += 1.0
        np.sqrt(inv_norm, out=inv_norm)
        np.reciprocal(inv_norm, out=inv_norm)  # 1 / |(d_x, d_y, 1)|
        delta = self._work[6, : 3 * shape[0] * shape[1]].reshape(shape + (3,))  # (h, w, K)
        for k in range(len(self._mix)):
            az = az_maps[k, r0:r1, c0:c1]
            np.multiply(ax_maps[k, r0:r1, c0:c1], d_x, out=lit)
            np.multiply(ay_maps[k, r0:r1, c0:c1], d_y, out=term)
            lit += term
            lit += az
            np.maximum(lit, 0.0, out=lit)  # a slope facing away from the LED gets none of it
            lit *= inv_norm
            if shadows is not None:
                lit *= shadows[k]
            np.subtract(lit, az, out=delta[..., k])
        # Mix each LED into (R, G, B): dst_c = sum_k mix[k, c] delta_k, per pixel.
        return cv2.transform(delta, self._mix.T)  # (h, w, 3)

    def _add_noise(self, image: np.ndarray, snapshot_index: int) -> np.ndarray:
        if self._noise_pos is None:
            return image
        rng = np.random.default_rng(np.random.SeedSequence([self.identity.noise_seed, 1, int(snapshot_index)]))
        dr = int(rng.integers(0, self._noise_slack[0] + 1))
        dc = int(rng.integers(0, self._noise_slack[1] + 1))
        h, w = self.shape
        cv2.add(image, self._noise_pos[dr : dr + h, dc : dc + w], dst=image)
        cv2.subtract(image, self._noise_neg[dr : dr + h, dc : dc + w], dst=image)
        return image


def _nonzero_box(depth: np.ndarray):
    """(row0, row1, col0, col1) bounding the non-zero entries, or None."""
    rows = np.flatnonzero(depth.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(depth[rows[0] : rows[-1] + 1].any(axis=0))
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def _to_u8(values: np.ndarray) -> np.ndarray:
    """Round half to even and saturate, exactly as cv2.convertScaleAbs does for values >= 0."""
    return np.clip(np.rint(values), 0, 255).astype(np.uint8)
