"""What the real presses say before any fit: whether the ball can have made them, where each press
starts (centre, depth), each frame's own offset, and the LEDs' order around the face.

Also the presses averaged over blocks of pixels, which the fit runs on (calibration.py).
"""

import cv2
import numpy as np

from drake_grasp.gelsight.calibration_model import BallPressModel
from drake_grasp.gelsight.presses import (
    Presses,
    half_maximum_radius_mm,
    imprint_centre_px,
    magnitude,
    radial_profile,
)

FAR_FROM_BALLS = 3.0  # beyond 3 ball radii a press shows no imprint (the measured signal ends at 2)
# A ball of radius R touches at most a disc of radius R; the visible imprint is wider by the
# gel's spreading (real 4 mm ball: half maximum at 1.3 R) and the annotation's ~5% scale doubt.
MAX_ANNOTATED_RADIUS_BALLS = 1.25
MAX_HALF_MAXIMUM_RADIUS_BALLS = 1.6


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
