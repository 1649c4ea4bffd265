"""What a calibrated GelSight adds to the hand-set image formation (renderer.py): the camera's
response curve, the shadows a raised skin casts, the extra spreading and the structured noise.

Each is switched off by OpticsConfig's defaults, so the hand-set optics never reach this module.
numpy and OpenCV only (the renderer knows no physics engine).
"""

import cv2
import numpy as np

# Shadows are traced in at most this many steps towards each LED (of a pixel, or longer for a
# deep imprint under low LEDs): the spread surface is smooth over a few pixels.
MAX_SHADOW_STEPS = 16
SATURATED_DN = 254.5  # an output at or above this rounds to 255: the camera's saturated value


def camera_response(linear_dn: np.ndarray, exponent: float, white_dn: float, shoulder: float = 0.0) -> np.ndarray:
    """Camera output (DN, 0-255) of linear light (DN). With y = (linear / white) ** exponent:
    255 min(y, 1) (a hard clip) at shoulder 0, else 255 y / (1 + y ** (1 / shoulder)) ** shoulder,
    a saturation that the output approaches smoothly (a camera's tone curve rolls off before its
    full well; the larger the shoulder, the earlier the roll-off)."""
    if shoulder <= 0:
        ratio = np.clip(linear_dn / np.float32(white_dn), 0.0, 1.0)
        return (255.0 * ratio ** np.float32(exponent)).astype(np.float32)
    ratio = np.maximum(np.asarray(linear_dn, np.float32) / np.float32(white_dn), 0.0)
    # y / (1 + y^(1/s))^s = exp(-s softplus(-ln(y) / s)): no overflow for large y or small s.
    with np.errstate(divide="ignore"):
        z = -np.float32(exponent) * np.log(ratio) / np.float32(shoulder)
    return (255.0 * np.exp(-np.float32(shoulder) * np.logaddexp(np.float32(0.0), z))).astype(np.float32)


def inverse_response(output_dn: np.ndarray, exponent: float, white_dn: float, shoulder: float = 0.0) -> np.ndarray:
    """The linear light (DN) that camera_response maps to output_dn (a saturated output, 255 at
    shoulder 0 or at least 254.5 with a shoulder, maps to the least light that gives it)."""
    if shoulder <= 0:
        ratio = np.clip(np.asarray(output_dn, np.float32) / 255.0, 0.0, 1.0)
        return (np.float32(white_dn) * ratio ** np.float32(1.0 / exponent)).astype(np.float32)
    f = np.clip(np.asarray(output_dn, np.float32) / 255.0, 0.0, np.float32(SATURATED_DN / 255.0))
    y = f / (1.0 - f ** np.float32(1.0 / shoulder)) ** np.float32(shoulder)
    return (np.float32(white_dn) * y ** np.float32(1.0 / exponent)).astype(np.float32)


def blur_surface(surface_m: np.ndarray, sigma_m: float, pixel_m, tail_share: float = 0.0,
                 tail_sigma_m: float = 0.0) -> np.ndarray:
    """The surface convolved with a Gaussian of std sigma_m, or with the mixture
    (1 - tail_share) G(sigma_m) + tail_share G(tail_sigma_m) (pixel_m: size along x, y)."""
    surface_m = np.asarray(surface_m, np.float32)
    near = _gaussian(surface_m, sigma_m, pixel_m)
    if tail_share <= 0:
        return near
    return (np.float32(1.0 - tail_share) * near
            + np.float32(tail_share) * _gaussian(surface_m, tail_sigma_m, pixel_m)).astype(np.float32)


def blur_image(change_dn: np.ndarray, sigma_m: float, pixel_m) -> np.ndarray:
    """The (h, w, 3) change of the image convolved with a Gaussian of std sigma_m (on the gel)."""
    return _gaussian(change_dn, sigma_m, pixel_m)


def _gaussian(surface_m: np.ndarray, sigma_m: float, pixel_m) -> np.ndarray:
    if sigma_m <= 0:
        return surface_m
    return cv2.GaussianBlur(surface_m, (0, 0), sigmaX=sigma_m / pixel_m[0], sigmaY=sigma_m / pixel_m[1],
                            borderType=cv2.BORDER_REPLICATE)


def shadow_factors(surface_m: np.ndarray, azimuths_deg, elevations_deg, pixel_m, strength: float,
                   softness_m: float) -> np.ndarray:
    """(K, H, W) share of each LED's light that reaches each pixel (1: unshadowed).

    A pixel p is shadowed from LED k by the skin between it and the LED: the largest height of
    the surface above the ray that leaves p at the LED's elevation, over points p + t (cos a_k,
    sin a_k) (a_k the LED's azimuth seen from the face centre), blocks `strength` of the light
    once it reaches softness_m, linearly before (a soft edge: the LEDs are diffusers, not points).
    surface_m is the skin's height towards the camera and LEDs (metres).
    """
    h, w = surface_m.shape
    out = np.ones((len(azimuths_deg), h, w), np.float32)
    peak = float(surface_m.max()) - float(surface_m.min())
    if strength <= 0 or peak <= 0:
        return out
    for k, (azimuth, elevation) in enumerate(zip(azimuths_deg, elevations_deg)):
        c, s = np.cos(np.deg2rad(azimuth)), np.sin(np.deg2rad(azimuth))
        slope = np.tan(np.deg2rad(elevation))
        # Steps of a pixel, or longer so that at most MAX_SHADOW_STEPS cover the shadow's reach.
        step_m = max(min(pixel_m), peak / slope / MAX_SHADOW_STEPS)
        steps = int(np.ceil(peak / (slope * step_m)))
        blocked = np.zeros((h, w), np.float32)
        for j in range(1, steps + 1):
            # along(p) = surface(p + j step (c, s)): warpAffine's inverse map is that shift.
            shift = np.float32([[1, 0, j * step_m * c / pixel_m[0]], [0, 1, j * step_m * s / pixel_m[1]]])
            along = cv2.warpAffine(surface_m, shift, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                   borderMode=cv2.BORDER_REPLICATE)
            np.maximum(blocked, along - surface_m - np.float32(j * step_m * slope), out=blocked)
        out[k] = 1.0 - strength * np.clip(blocked / np.float32(softness_m), 0.0, 1.0)
    return out


def structured_noise(rng: np.random.Generator, shape, read_sigma_dn: float, offset_sigma_dn: float,
                     field_sigma_dn: float, field_length_px: float) -> np.ndarray:
    """(H, W, 3) noise of one frame: i.i.d. read noise, a uniform shift per channel, and a smooth
    field (white noise under a Gaussian of std field_length_px, scaled to field_sigma_dn)."""
    noise = read_sigma_dn * rng.standard_normal(shape, dtype=np.float32)
    noise += (offset_sigma_dn * rng.standard_normal(3)).astype(np.float32)
    if field_sigma_dn > 0:
        field = cv2.GaussianBlur(rng.standard_normal(shape, dtype=np.float32), (0, 0), sigmaX=field_length_px,
                                 borderType=cv2.BORDER_REFLECT)
        # White noise of unit variance under a normalised 2-D Gaussian of std s keeps a variance
        # of 1 / (4 pi s^2).
        noise += field * np.float32(field_sigma_dn * 2.0 * np.sqrt(np.pi) * field_length_px)
    return noise
