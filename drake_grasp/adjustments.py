"""Regrasp adjustments (issue 32; Calandra et al., "More Than a Feeling", RA-L 2018): a small change
of a closed grasp, expressed in the gripper's frame, and the choice of the adjustment an
action-conditioned outcome model rates best.

A grasp is the paper's theta = [x, y, z, phi, F] (grasp centre in the world, yaw, force). The
gripper frame G is motion.top_down_rotation(phi)'s: x_G along the finger stroke (the jaws close
along it), y_G across the jaws, z_G pointing down. An adjustment [dx, dy, dz, dphi, dF] moves the
grasp centre by R_WG [dx, dy, dz] (so dz > 0 is deeper, towards the table), turns the gripper by
dphi about z_G (phi decreases by dphi: z_G is -z_W) and changes the force by dF. The gripper
is symmetric under a half turn, so phi is kept in [0, pi) as the proposers keep it.

Why the gripper frame: what touch reports is relative to the pads (the object sits off the pads'
centre along y_G, is tilted about x_G, needs more force), so an adjustment the model can learn
from the GelSight images is one in the pads' frame, not the world's.

The choice: `best_of(predict, candidates)` scores sampled candidates and keeps the highest;
`cross_entropy_search` refines a Gaussian over adjustments towards the highest-rated ones. Both
take `predict(adjustments (n, 5)) -> probabilities (n,)`, the outcome model already bound to the
observation at Tb, so they are tested with synthetic models (tests/test_regrasp.py).
"""

import dataclasses as dc

import numpy as np

ADJUSTMENT_FIELDS = ("dx_m", "dy_m", "dz_m", "dphi_rad", "dforce_n")


@dc.dataclass(frozen=True)
class AdjustmentRange:
    """Half-widths of the uniform draw of adjustments. 1 cm in x and y: the offset across the jaws
    that decides success is of that size (59% success within 1 cm of the object's centre, 35% at
    2-4 cm; docs/decisions.md, "Vision's ceiling (issue 15)"); 1 cm in
    depth; pi/8 of yaw (a quarter of the data-collection draw's half range); 10 N of force (a
    third of the collection's 5-35 N range)."""

    dx_m: float = 0.01
    dy_m: float = 0.01
    dz_m: float = 0.01
    dphi_rad: float = np.pi / 8
    dforce_n: float = 10.0

    def __post_init__(self):
        if any(not np.isfinite(v) or v < 0 for v in self.half_widths()):
            raise ValueError(f"adjustment half-widths must be finite and non-negative, got {self}")

    def half_widths(self) -> np.ndarray:
        return np.array([getattr(self, name) for name in ADJUSTMENT_FIELDS], float)


def gripper_rotation(phi: float) -> np.ndarray:
    """R_WG: the columns are x_G (finger stroke), y_G (across the jaws) and z_G (down) in the world,
    as motion.top_down_rotation(phi) (tests/test_regrasp.py compares them)."""
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


def apply_adjustment(theta, adjustment) -> np.ndarray:
    """theta [x, y, z, phi, F] changed by `adjustment` [dx, dy, dz, dphi, dF] in the gripper frame."""
    theta, adjustment = np.asarray(theta, float), np.asarray(adjustment, float)
    if theta.shape != (5,) or adjustment.shape != (5,):
        raise ValueError(f"theta and the adjustment have 5 entries each, got {theta.shape} and {adjustment.shape}")
    adjusted = theta.copy()
    adjusted[:3] += gripper_rotation(theta[3]) @ adjustment[:3]
    adjusted[3] = np.mod(theta[3] - adjustment[3], np.pi)  # about z_G = -z_W
    adjusted[4] += adjustment[4]
    return adjusted


def draw_adjustment(rng: np.random.Generator, span: AdjustmentRange = AdjustmentRange()) -> np.ndarray:
    """One adjustment drawn uniformly within the range's half-widths (a regrasp trial's)."""
    half = span.half_widths()
    return rng.uniform(-half, half)


def sample_adjustments(rng: np.random.Generator, count: int, span: AdjustmentRange = AdjustmentRange()) -> np.ndarray:
    """(count, 5) adjustments drawn uniformly within the range's half-widths; the first is no change,
    so the current grasp is always among the candidates."""
    if count < 1:
        raise ValueError(f"the number of candidate adjustments must be positive, got {count}")
    half = span.half_widths()
    drawn = rng.uniform(-half, half, size=(count, 5))
    drawn[0] = 0.0
    return drawn


def _rate(predict, candidates: np.ndarray) -> np.ndarray:
    probabilities = np.asarray(predict(candidates), float)
    if probabilities.shape != (len(candidates),):
        raise ValueError(f"the model gave {probabilities.shape} probabilities for {len(candidates)} candidates")
    return probabilities


def best_of(predict, candidates: np.ndarray) -> tuple:
    """(the candidate `predict` rates highest, its probability); ties go to the first."""
    candidates = np.atleast_2d(np.asarray(candidates, float))
    probabilities = _rate(predict, candidates)
    best = int(np.argmax(probabilities))
    return candidates[best], float(probabilities[best])


@dc.dataclass(frozen=True)
class SearchSettings:
    samples: int = 64  # adjustments rated per iteration
    elite: int = 8  # the best-rated ones that define the next Gaussian
    iterations: int = 3
    min_std_fraction: float = 0.05  # of the range: the Gaussian never shrinks to one point

    def __post_init__(self):
        if not 1 <= self.elite <= self.samples or self.iterations < 1:
            raise ValueError(f"cross-entropy search needs 1 <= elite <= samples and iterations >= 1, got {self}")


def cross_entropy_search(predict, rng: np.random.Generator, span: AdjustmentRange = AdjustmentRange(),
                         settings: SearchSettings = SearchSettings(), *, keep_current: bool = True) -> tuple:
    """(adjustment, probability): the best-rated adjustment of a cross-entropy search within the
    range, starting from the uniform draw (its first candidate: no change); every adjustment it
    rates stays inside the range, and it rates samples x iterations of them. `keep_current`
    False: no change is not a choice (a regrasp policy moves the grasp it has rejected)."""
    half = span.half_widths()
    candidates = sample_adjustments(rng, settings.samples, span)
    best, best_p = candidates[0], -np.inf
    for iteration in range(settings.iterations):
        probabilities = _rate(predict, candidates)
        if not keep_current:
            probabilities = np.where(np.all(candidates == 0.0, axis=1), -np.inf, probabilities)
        top = int(np.argmax(probabilities))
        if probabilities[top] > best_p:
            best, best_p = candidates[top], float(probabilities[top])
        if iteration == settings.iterations - 1:
            break
        elite = candidates[np.argsort(-probabilities, kind="stable")[:settings.elite]]
        std = np.maximum(elite.std(axis=0), settings.min_std_fraction * half)
        candidates = np.clip(elite.mean(axis=0) + std * rng.normal(size=(settings.samples, 5)), -half, half)
    return best, best_p
