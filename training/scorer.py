"""A trained grasp-outcome network as the grasp selector's rejection mechanism.

`ModelScorer` is a drake_grasp.selection.scorer.GraspScorer and `CHECKPOINTS` the ScorerLoader
that evaluation schemes are given (the selection package never imports training).

`ModelScorer.from_run(RUN)` loads RUN/checkpoint.safetensors (what `drake-grasp train --out RUN`
writes; checkpoint.py: data only, loading it runs nothing from the file)
and `score(ta, tb, pose)` returns the predicted success probability, sigmoid(logit / T) with the
checkpoint's calibration temperature T (training/calibration.py; 1 for a checkpoint older than
calibration), from the raw images the
station renders at Ta and Tb, prepared exactly as training prepared its evaluation inputs
(training/dataset.py, `train=False`): front images cropped about the grasp at Tb (the config's
data.crop_about, default a grasp_window_m cube centred on `pose`; or the fixed workspace box),
resized, centre window, no flip; GelSight as the Tb - Ta difference. `model_inputs` is that
preparation on its own, tested against GraspDataset item by item.

Import this module (it imports torch and torchvision) before the first camera render in a
process: importing torchvision after the renderer has run crashed the process here (triton's LLVM
against the renderer's; drake 1.51.1, torch 2.14.1). The evaluation runner's workers import it
when they receive their first task (unpickling the scheme's loader), before they build a station.

Images are keyed by modality: "rgb" (H, W, 3) uint8, "depth" (H, W) float32 m, "gelsight_left" /
"gelsight_right" (H, W, 3) uint8; `pose` is the grasp frame at Tb, [x, y, z, qw, qx, qy, qz].
"""

import time
from pathlib import Path

import numpy as np
import torch

from drake_grasp import modalities as registry
from drake_grasp import sensor_models
from drake_grasp.variants import inputs_of
from training import checkpoint as checkpoint_file
from training import transforms
from training.calibration import probabilities
from training.dataset import image_size
from training.evaluate import autocast
from training.machine import select_device
from training.train import CHECKPOINT, load_checkpoint


def model_inputs(modalities, data_config, ta: dict, tb: dict, pose=None, boxes: dict | None = None) -> dict:
    """One item as GraspDataset(train=False) makes it (no batch axis, numpy). `pose` is the grasp
    frame at Tb ([x, y, z, qw, qx, qy, qz]): the pose modality's input, and the centre of the
    front images' grasp window. `boxes` caches fixed crop boxes by modality (they depend only on
    the image shape)."""
    boxes = {} if boxes is None else boxes
    out = {}
    for name in modalities:
        modality = registry.get(name)
        if modality.kind == "adjustment":  # the current grasp unchanged (rate_adjustments: others)
            out[name] = np.zeros(registry.VECTOR_WIDTHS["adjustment"], np.float32)
            continue
        if modality.kind == "pose":
            if pose is None:
                raise ValueError("this model reads the gripper pose, but none was given")
            out[name] = np.asarray(pose, np.float32)
            continue
        size = image_size(data_config, name)
        box = None
        if modality.table_crop and transforms.crop_per_trial(data_config, name):
            box = transforms.crop_box(data_config, name, ta[name].shape, pose)  # the grasp window
        elif modality.table_crop:
            if name not in boxes:
                boxes[name] = transforms.crop_box(data_config, name, ta[name].shape)
            box = boxes[name]
        window = transforms.plan_window(size.resize, size.crop, None)  # centre, unflipped
        a, b = (transforms.take_window(transforms.resize_image(frame, box=box, size=size.resize),
                                       crop=size.crop, window=window) for frame in (ta[name], tb[name]))
        out[name] = transforms.as_model_input(modality.kind, a, b)
    return out


class ModelScorer:
    """Success probability of a grasp at Tb from a trained Table 1 network."""

    def __init__(self, model, config, *, variant: str, device, source: str = "", temperature: float = 1.0):
        """`temperature`: the network's calibration, its logits are divided by it (1: the plain sigmoid)."""
        self.model, self.config, self.variant = model, config, variant
        self.temperature = float(temperature)
        self.device = torch.device(device)
        self.modalities = inputs_of(variant)
        # An action-conditioned model (a regrasp model, issue 32) rates adjustments of the grasp.
        self.adjustment = next((m for m in self.modalities if registry.get(m).kind == "adjustment"), None)
        self.source = source
        self.seconds = 0.0  # time spent preparing inputs and running the network
        self.calls = 0
        self._boxes = {}

    @classmethod
    def from_run(cls, run_dir, device: str = "auto", threads: int | None = 1, *,
                 allow_mixed_sensors: bool = False, simulator_sensors: dict | None = None,
                 calibrated: bool = True) -> "ModelScorer":
        """The network of a training run folder (or a checkpoint file). `threads`: torch's
        intra-op threads, set for the whole process (None: leave them). One by default: the model
        shares its process with the simulation, and torch's worker threads spinning beside Drake
        made a 3-closure trial take twice as long on 2 cores (25 s against 12.5 s; a call 0.25-2.4 s
        against 35-85 ms). A network trained on data of other sensor models than the simulator's
        that will feed it (`simulator_sensors`, sensor_models.current of its scenario; None: the
        default scenario's) is refused (SensorModelMismatch) unless `allow_mixed_sensors`.
        `calibrated` False: the plain sigmoid of the logit (temperature 1), the paper's rule."""
        path = CHECKPOINTS.checkpoint(run_dir)
        require_simulator_sensors(checkpoint_file.read_meta(path), path, allow_mixed=allow_mixed_sensors,
                                  simulator_sensors=simulator_sensors)
        if threads:
            torch.set_num_threads(threads)
        device = select_device(device)
        model, config, checkpoint = load_checkpoint(path, device)
        return cls(model, config, variant=checkpoint["variant"], device=device, source=str(path),
                   temperature=checkpoint["temperature"] if calibrated else 1.0)

    def inputs(self, ta: dict, tb: dict, pose=None) -> dict:
        """The batch of one the model reads: torch tensors on the model's device."""
        item = model_inputs(self.modalities, self.config.data, ta, tb, pose, self._boxes)
        return {key: torch.from_numpy(np.ascontiguousarray(value))[None].to(self.device) for key, value in item.items()}

    def score(self, ta: dict, tb: dict, pose=None) -> float:
        start = time.perf_counter()
        with torch.no_grad(), autocast(self.device, self.config.train.amp):
            logit = self.model(self.inputs(ta, tb, pose))  # (1,)
        probability = float(probabilities(logit.float().cpu().numpy(), self.temperature)[0])
        self.seconds += time.perf_counter() - start
        self.calls += 1
        return probability

    @property
    def rates_adjustments(self) -> bool:
        return self.adjustment is not None

    def rate_adjustments(self, ta: dict, tb: dict, pose, adjustments) -> np.ndarray:
        """(n,) success probabilities of the grasp closed at Tb changed by each of `adjustments`
        (n, 5) in its gripper frame (drake_grasp/adjustments.py)."""
        return self.adjustment_rater(ta, tb, pose)(adjustments)

    def adjustment_rater(self, ta: dict, tb: dict, pose):
        """rate(adjustments (n, 5)) -> (n,) probabilities, as rate_adjustments, with the trunks and
        readers run on the images once here: a search that rates several batches at one Tb
        (the classifier's advice) runs only the head for each."""
        if not self.rates_adjustments:
            raise ValueError(f"{self.variant} does not read an adjustment: it cannot rate regrasps")
        start = time.perf_counter()
        with torch.no_grad(), autocast(self.device, self.config.train.amp):
            batch = self.inputs(ta, tb, pose)
            features = self.model.image_features(self.model.trunk_maps(batch))  # they do not depend on it
        self.seconds += time.perf_counter() - start

        def rate(adjustments) -> np.ndarray:
            start = time.perf_counter()
            adjustments = torch.as_tensor(np.asarray(adjustments, np.float32), device=self.device)
            n = len(adjustments)
            with torch.no_grad(), autocast(self.device, self.config.train.amp):
                rest = {key: value.expand(n, *value.shape[1:]) for key, value in batch.items()}
                rest[self.adjustment] = adjustments
                logits = self.model.fuse([value.expand(n, *value.shape[1:]) for value in features], rest)  # (n,)
            rated = probabilities(logits.float().cpu().numpy(), self.temperature)
            self.seconds += time.perf_counter() - start
            self.calls += 1
            return np.asarray(rated, float)

        return rate


def require_simulator_sensors(meta: dict, path, *, allow_mixed: bool = False,
                              simulator_sensors: dict | None = None) -> list:
    """A checkpoint's training data came from the simulator's sensor models (`simulator_sensors`;
    None: the default scenario's); a checkpoint older than the record, or trained on version 1
    data, counts as unrecorded."""
    here = sensor_models.current() if simulator_sensors is None else simulator_sensors
    return sensor_models.require_same(meta.get("sensor_models"), here,
                                      first_name=f"{path} (its training data)", second_name="this simulator",
                                      allow_mixed=allow_mixed)


class CheckpointLoader:
    """Training run folders (`drake-grasp train --out RUN`) and checkpoint files as scorers: the
    drake_grasp.selection.scorer.ScorerLoader of evaluation schemes. `allow_mixed_sensors`:
    evaluate networks trained on data of other sensor models all the same."""

    def __init__(self, *, allow_mixed_sensors: bool = False):
        self.allow_mixed_sensors = allow_mixed_sensors

    def checkpoint(self, model: str) -> Path:
        """A run folder's checkpoint, or the file itself (its contents are checked when read:
        a damaged, foreign or pickled file is a CheckpointError naming it)."""
        path = Path(model)
        for name in (CHECKPOINT, checkpoint_file.LEGACY_FILE):  # the legacy one, to say why it is refused
            if (path / name).is_file():
                return path / name
        if path.is_file():
            return path
        raise FileNotFoundError(f"--model {model}: neither 'baseline' nor a training run folder holding {CHECKPOINT} "
                                f"(train one with drake-grasp train --out {model})")

    def variant(self, checkpoint: Path) -> str:
        return checkpoint_file.read_meta(checkpoint)["variant"]

    def load(self, checkpoint: Path, device: str, threads: int | None, sensors: dict | None = None, *,
             calibrated: bool = True) -> ModelScorer:
        return ModelScorer.from_run(checkpoint, device, threads=threads, allow_mixed_sensors=self.allow_mixed_sensors,
                                    simulator_sensors=sensors, calibrated=calibrated)


# Module-level, so a scheme holding it pickles by reference into spawned workers.
CHECKPOINTS = CheckpointLoader()
