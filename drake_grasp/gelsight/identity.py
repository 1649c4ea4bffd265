"""Which physical gel a sensor image comes from: one instance per (seed, side, generation).

No two GelSight gels look alike: the skin's paint differs in tint, the LEDs in brightness and
exact placement, dust and bubbles leave blemishes, and the camera's noise level varies. The
paper's left and right sensors predicted grasp outcomes differently partly because one gel was
replaced more often, so a replacement must be a new instance: `generation` counts replacements.

Everything is drawn from `numpy.random.SeedSequence([seed, side, generation])`, never a global
generator, so the same triple always gives the same gel and changing any part gives another.
"""

from dataclasses import dataclass

import numpy as np

from drake_grasp.gelsight.optics import OpticsConfig
from drake_grasp.gelsight.pad import FACE_LENGTH_M, FACE_WIDTH_M

SIDES = ("left", "right")


@dataclass(frozen=True)
class Blemish:
    x_m: float  # centre on the face, x_S (metres)
    y_m: float  # centre on the face, y_S (metres)
    radius_m: float  # metres
    strength: float  # fractional change of brightness: negative darkens (dust), positive brightens (bubble)


@dataclass(frozen=True)
class GelIdentity:
    seed: int
    side: str
    generation: int
    led_gains: tuple  # per LED, multiplies OpticsConfig.led_level_dn (dimensionless)
    led_azimuths_deg: tuple  # actual LED azimuths (degrees)
    tint: tuple  # skin albedo per (R, G, B) channel (dimensionless, about 1)
    blemishes: tuple  # of Blemish
    noise_sigma_dn: float  # this gel's read noise (DN)
    noise_seed: int  # root of this gel's per-snapshot noise streams


def _side_code(side: str) -> int:
    if side not in SIDES:
        raise ValueError(f"gel side must be one of {SIDES}, got {side!r}")
    return SIDES.index(side)


def make_gel_identity(seed: int, side: str, generation: int = 0, optics: OpticsConfig | None = None) -> GelIdentity:
    """The gel instance of `side` after `generation` replacements, for sensor seed `seed`."""
    optics = optics or OpticsConfig()
    if seed < 0 or generation < 0:
        raise ValueError(f"seed and generation must be non-negative, got {seed}, {generation}")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), _side_code(side), int(generation)]))
    n_leds = len(optics.led_azimuths_deg)
    gains = np.clip(1.0 + optics.led_gain_jitter * rng.standard_normal(n_leds), 0.5, 1.5)
    azimuths = np.asarray(optics.led_azimuths_deg) + optics.led_azimuth_jitter_deg * rng.standard_normal(n_leds)
    tint = np.clip(1.0 + optics.tint_jitter * rng.standard_normal(3), 0.7, 1.3)
    blemishes = []
    r_min, r_max = optics.blemish_radius_range_m
    for _ in range(rng.poisson(optics.blemish_count_mean)):
        blemishes.append(
            Blemish(
                x_m=float(rng.uniform(-0.5, 0.5) * FACE_LENGTH_M),
                y_m=float(rng.uniform(-0.5, 0.5) * FACE_WIDTH_M),
                # Log-uniform: many small specks, few large ones.
                radius_m=float(np.exp(rng.uniform(np.log(r_min), np.log(r_max)))),
                # Dust darkens more often than bubbles brighten.
                strength=float(rng.uniform(-1.0, 0.4) * optics.blemish_strength_max),
            )
        )
    noise_sigma = optics.noise_sigma_dn * max(0.0, 1.0 + optics.noise_sigma_jitter * rng.standard_normal())
    return GelIdentity(
        seed=int(seed),
        side=side,
        generation=int(generation),
        led_gains=tuple(float(g) for g in gains),
        led_azimuths_deg=tuple(float(a) for a in azimuths),
        tint=tuple(float(t) for t in tint),
        blemishes=tuple(blemishes),
        noise_sigma_dn=float(noise_sigma),
        noise_seed=int(rng.integers(0, 2**63 - 1)),
    )
