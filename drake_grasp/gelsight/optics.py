"""Optics of the simulated GelSight fingertip: the camera, the LEDs and the sensor's own look.

Every field carries its unit. Lengths on the sensing face are in the face frame S of `pad.py`
(x_S along the 24 mm side = image columns, y_S along the 18 mm side = image rows); the LEDs sit
behind the gel skin, on the camera's side. Intensities are 8-bit digital numbers (DN, 0-255).

The defaults follow the GelSight fingertip of Dong, Yuan and Adelson (2017) as far as published
(three coloured LEDs 120 degrees apart at about 14 degrees elevation, 1280 x 960 camera over
24 x 18 mm) and are otherwise chosen so the image looks like published GelSight frames: a
greyish background that shades red / green / blue towards each LED, darker corners, and
imprints whose slopes light up in the colour of the LED they face.
"""

from dataclasses import dataclass, field, replace


@dataclass
class OpticsConfig:
    """Loadable from a scenario's YAML (Scenario.gelsights.<name>.optics): lists, not tuples.
    Treat an instance as read-only once a sensor uses it; change a copy (`dataclasses.replace`)."""

    # --- camera ---
    height_px: int = 240  # image rows (pixels), along y_S; the real sensor has 960
    width_px: int = 320  # image columns (pixels), along x_S; the real sensor has 1280

    # --- LEDs (photometric model) ---
    # LED directions seen from the face centre (degrees, from +x_S towards +y_S).
    led_azimuths_deg: list[float] = field(default_factory=lambda: [90.0, 210.0, 330.0])
    led_elevation_deg: float = 14.0  # LED elevation above the skin plane, seen from the face centre (degrees)
    led_distance_m: float = 0.03  # horizontal distance of each LED from the face centre (metres)
    led_diffuser_radius_m: float = 0.025  # softens the 1/r^2 near-field fall-off: 1/(r^2 + r0^2) (metres)
    # Colour each LED puts into the camera's (R, G, B) channels (dimensionless, rows = LEDs):
    # mostly its own colour, with the crosstalk of real LED spectra and Bayer filters.
    led_colours: list[list[float]] = field(default_factory=lambda: [[1.0, 0.12, 0.05], [0.08, 1.0, 0.12],
                                                                    [0.05, 0.15, 1.0]])
    # DN that one LED adds to its own channel on the flat skin at the face centre (DN); the
    # slopes of an imprint then brighten or darken that by the change in n . L.
    led_level_dn: float = 80.0
    # Light scattered inside the sensor, per channel (DN).
    ambient_dn: list[float] = field(default_factory=lambda: [55.0, 58.0, 62.0])

    # --- the sensor's own background ---
    vignetting: float = 0.28  # fractional darkening at the image corners (dimensionless, radial r^2 law)
    border_width_m: float = 6e-4  # width of the darker band where the gel meets its frame (metres)
    border_darkening: float = 0.45  # fractional darkening at the very edge of that band (dimensionless)
    hotspot_dn: float = 40.0  # extra brightness of each LED's hot spot at the image border (DN)
    hotspot_sigma_m: float = 2.5e-3  # Gaussian std of a hot spot (metres)

    # --- sensor-to-sensor variation (what a gel instance draws from its seed) ---
    led_gain_jitter: float = 0.12  # std of each LED's gain about 1 (dimensionless)
    led_azimuth_jitter_deg: float = 4.0  # std of each LED's azimuth about its nominal (degrees)
    tint_jitter: float = 0.05  # std of the skin's per-channel albedo about 1 (dimensionless)
    blemish_count_mean: float = 6.0  # mean number of dust specks / bubbles / paint scratches per gel (count)
    # Radii of blemishes (metres, min and max).
    blemish_radius_range_m: list[float] = field(default_factory=lambda: [5e-5, 4e-4])
    blemish_strength_max: float = 0.35  # largest fractional darkening (or brightening) of a blemish (dimensionless)

    # --- noise ---
    noise_sigma_dn: float = 2.0  # mean per-pixel Gaussian read noise (DN); each gel draws its own about this
    noise_sigma_jitter: float = 0.25  # relative std of a gel's noise level about noise_sigma_dn (dimensionless)

    # --- what a calibration to real presses adds (gelsight/calibration.py); the defaults switch
    # each off, so the hand-set optics above render exactly as they always have ---
    # Per-LED elevations (degrees, one per LED), overriding led_elevation_deg; empty: all share it.
    led_elevations_deg: list[float] = field(default_factory=list)
    # Camera response: out = 255 (linear / response_white_dn) ** response_exponent, clipped at 255
    # (or rolled off below it: response_shoulder; photometry.camera_response).
    response_exponent: float = 1.0  # below 1 the camera compresses brightening, stretches darkening (dimensionless)
    response_white_dn: float = 255.0  # linear level that saturates the camera (DN)
    response_shoulder: float = 0.0  # softness of the saturation (dimensionless; 0: a hard clip at 255)
    # Gaussian std of the spreading the fit adds to the bonded layer's (metres; 0: the layer's alone).
    surface_blur_m: float = 0.0
    # A second, wider spreading that takes this share of the surface (dimensionless, 0-1; 0: none):
    # the real imprint's faint skirt reaches twice the ball's radius (docs/contact-model.md).
    surface_tail_share: float = 0.0
    surface_tail_m: float = 2e-3  # Gaussian std of that wider spreading (metres)
    # Gaussian std of the blur the optics add to the image itself (metres on the gel; 0: none): the
    # light the skin sends back scatters in the elastomer and the camera is focused through it.
    image_blur_m: float = 0.0
    shadow_strength: float = 0.0  # share of an LED's light a raised skin blocks behind it (dimensionless, 0-1)
    shadow_softness_m: float = 1e-4  # height over the light ray at which a shadow is full (metres)
    frame_offset_sigma_dn: float = 0.0  # std of one frame's uniform shift per channel (DN)
    structured_noise_sigma_dn: float = 0.0  # std of a smooth random field added to each frame (DN)
    structured_noise_length_m: float = 1e-3  # Gaussian correlation length of that field (metres)

    def __post_init__(self):
        if self.height_px < 8 or self.width_px < 8:
            raise ValueError(f"image must be at least 8 x 8 pixels, got {self.height_px} x {self.width_px}")
        if len(self.led_azimuths_deg) != len(self.led_colours):
            raise ValueError("need one colour per LED")
        if self.led_elevations_deg and len(self.led_elevations_deg) != len(self.led_azimuths_deg):
            raise ValueError("led_elevations_deg needs one elevation per LED (or none)")
        if not (self.response_exponent > 0 and self.response_white_dn > 0):
            raise ValueError("response_exponent and response_white_dn must be positive")
        if not 0 <= self.surface_tail_share <= 1:
            raise ValueError(f"surface_tail_share must be in [0, 1], got {self.surface_tail_share}")
        if not 0 <= self.response_shoulder <= 1:
            raise ValueError(f"response_shoulder must be in [0, 1], got {self.response_shoulder}")

    @property
    def hand_set_pipeline(self) -> bool:
        """True when none of the calibration's additions is switched on (renderer.py's fast path)."""
        return (self.response_exponent == 1.0 and self.response_white_dn == 255.0 and self.response_shoulder == 0
                and self.surface_blur_m == 0 and self.surface_tail_share == 0 and self.image_blur_m == 0
                and self.shadow_strength == 0 and self.frame_offset_sigma_dn == 0
                and self.structured_noise_sigma_dn == 0)

    def elevations_deg(self) -> list:
        """Each LED's elevation (degrees)."""
        return list(self.led_elevations_deg) or [self.led_elevation_deg] * len(self.led_azimuths_deg)

    def with_resolution(self, height_px: int, width_px: int) -> "OpticsConfig":
        """The same optics imaged at another resolution."""

        return replace(self, height_px=int(height_px), width_px=int(width_px))
