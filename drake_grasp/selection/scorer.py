"""What the selector needs from a grasp-outcome model, and how a scheme gets one.

The selection package never imports a model library: a scorer is anything with the three
members of `GraspScorer`, and a scheme that names a trained model is given a `ScorerLoader`
that turns the name into one. The training package provides both (training/scorer.py:
`ModelScorer` and `CHECKPOINTS`); the commands and the studies pass its loader in. The loader
travels to spawned worker processes with the scheme (pickled by reference, so it must be a
module-level object of an importable module), and each worker loads its own scorer.

Images are keyed by modality: "rgb" (H, W, 3) uint8, "depth" (H, W) float32 m, "gelsight_left" /
"gelsight_right" (H, W, 3) uint8; `pose` is the grasp frame at Tb, [x, y, z, qw, qx, qy, qz].
"""

from pathlib import Path
from typing import Protocol


class GraspScorer(Protocol):
    """The predicted success of a closed grasp, from the Ta and Tb images (and the pose at Tb)."""

    variant: str  # the model's name in Table 1 (e.g. "tactile_vision"), for labels
    modalities: tuple  # which inputs `score` reads: image modalities, and "pose"

    def score(self, ta: dict, tb: dict, pose=None) -> float:
        """Success probability in [0, 1]."""


class ScorerLoader(Protocol):
    """Turns a scheme's `model` (a training run folder or a checkpoint file) into a scorer."""

    def checkpoint(self, model: str) -> Path:
        """The file holding the model; FileNotFoundError naming what is missing when there is none."""

    def variant(self, checkpoint: Path) -> str:
        """The model's Table 1 variant, read without building the network."""

    def load(self, checkpoint: Path, device: str, threads: int | None, sensors: dict | None = None, *,
             calibrated: bool = True) -> GraspScorer:
        """The scorer; `threads` is torch's thread count for the whole process (None: leave it);
        `calibrated`: the probability with the model's calibration (True) or its plain sigmoid;
        `sensors`: the sensor models of the scenario the scorer will be fed
        (drake_grasp/sensor_models.py `current`; None: the default scenario's), which a loader
        may check the model's training data against. Call it before the process's first camera
        render (training/scorer.py says why)."""
