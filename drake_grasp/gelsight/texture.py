"""Surface micro-texture below a contact mesh's resolution, sampled in the object's own frame.

A texture is a height field h(p_O) in metres (positive: the surface stands proud of the mesh)
evaluated at points p_O expressed in the object's body frame O, so it moves with the object.
The GelSight adapter adds h to the indentation where the gel is in contact: touch can feel
ridges and grain that the hydroelastic mesh is too coarse to show.
"""

from dataclasses import dataclass

import numpy as np

TEXTURE_KINDS = ("none", "ridges", "bumps", "grain")
_GRAIN_WAVES = 12  # cosine waves summed for grain; enough to look random, cheap to evaluate


@dataclass(frozen=True)
class SurfaceTexture:
    """A periodic or random height field.

    kind: "none", "ridges" (parallel ridges along a direction), "bumps" (a lattice of dimples in
    all three axes, so any face shows it), "grain" (band-limited random relief).
    period_m: spatial period (ridges, bumps) or mean wavelength (grain), metres.
    amplitude_m: peak-to-peak height, metres.
    seed: picks the ridge direction and the grain's waves; the same seed, the same texture.
    direction: ridge direction in the object frame (3-vector); None draws it from the seed.
    """

    kind: str = "none"
    period_m: float = 1e-3
    amplitude_m: float = 0.0
    seed: int = 0
    direction: tuple | None = None

    def __post_init__(self):
        if self.kind not in TEXTURE_KINDS:
            raise ValueError(f"unknown texture kind {self.kind!r}; expected one of {TEXTURE_KINDS}")
        if not self.period_m > 0:
            raise ValueError(f"texture period must be positive, got {self.period_m} m")
        if self.amplitude_m < 0:
            raise ValueError(f"texture amplitude must be non-negative, got {self.amplitude_m} m")

    def height_at(self, p_O: np.ndarray) -> np.ndarray:
        """Heights (N,) in metres at points p_O (N, 3) in the object frame."""
        p_O = np.asarray(p_O, dtype=float).reshape(-1, 3)
        if self.kind == "none" or self.amplitude_m == 0.0:
            return np.zeros(len(p_O))
        k = 2.0 * np.pi / self.period_m
        if self.kind == "ridges":
            phase = k * (p_O @ self._ridge_direction())
            return 0.5 * self.amplitude_m * (1.0 + np.cos(phase))
        if self.kind == "bumps":
            c = np.cos(k * p_O)
            return 0.5 * self.amplitude_m * (1.0 + c[:, 0] * c[:, 1] * c[:, 2])
        directions, wavenumbers, phases = self._grain_waves()
        waves = np.cos((p_O @ directions.T) * wavenumbers + phases)  # (N, waves)
        relief = waves.sum(axis=1) / np.sqrt(_GRAIN_WAVES)  # unit variance, roughly +-2
        return self.amplitude_m * np.clip(0.5 + relief / 4.0, 0.0, 1.0)

    def _ridge_direction(self) -> np.ndarray:
        if self.direction is not None:
            direction = np.asarray(self.direction, dtype=float)
        else:
            direction = np.random.default_rng(self.seed).normal(size=3)
        return direction / np.linalg.norm(direction)

    def _grain_waves(self):
        rng = np.random.default_rng(self.seed)
        directions = rng.normal(size=(_GRAIN_WAVES, 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        wavenumbers = 2.0 * np.pi / (self.period_m * rng.uniform(0.6, 1.6, size=_GRAIN_WAVES))
        phases = rng.uniform(0.0, 2.0 * np.pi, size=_GRAIN_WAVES)
        return directions, wavenumbers, phases
