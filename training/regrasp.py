"""Training an action-conditioned outcome model for regrasping (issue 32; Calandra et al., "More Than
a Feeling", RA-L 2018).

A regrasp model (drake_grasp/variants.py REGRASP_NETWORKS) reads the Tb observation of a grasp
and a candidate adjustment of it (drake_grasp/adjustments.py) and predicts whether the adjusted
grasp succeeds. Its examples come in pairs from two datasets collected with the same seed,
objects and shard size: regrasp trial i (`drake-grasp collect --regrasp`) closes on plain
collection trial i's grasp first, so its Ta and Tb images are that trial's (the first closure is
the same simulation), then it applies a drawn adjustment and lifts. Each trial valid in both gives

- (observation i, its adjustment) -> the regrasp trial's label, and
- (observation i, no change) -> the plain trial's label,

so the model sees the current grasp and an adjusted one from the same observation, which is
what a regrasp policy compares. The recipe is Table 1's frozen-trunk one (training/frozen.py:
the same trunks, step budget, batch, schedule, model selection and temperature on held-out
training objects): only the examples differ. The held-out objects' record adds how often the
model orders the two grasps of a trial rightly where their outcomes differ (`ranking`), the
figure a policy needs (chance: 50%).
"""

import dataclasses as dc
import time
from pathlib import Path

import numpy as np
import torch

from drake_grasp import modalities, storage
from drake_grasp.dataset import Dataset
from drake_grasp.locking import output_lock
from drake_grasp.variants import REGRASP_NETWORKS, inputs_of
from training.calibration import calibration_record
from training.frozen import CachedInputs, fit_head, logits_of, total_steps
from training.models import GraspNet
from training.tensorboard_log import RunLog
from training.trunk_cache import build_trunk_cache, image_modalities

PAIRED_FIELDS = ("seed", "shard_size", "object_ids")  # what two datasets must share to pair trial by trial


def paired_trials(plain: Dataset, regrasp: Dataset) -> np.ndarray:
    """Indices i valid in both datasets whose first grasps agree (module docstring); ValueError
    naming the difference when the datasets were not collected to pair."""
    if not regrasp.has(modalities.ADJUSTMENT_KEY):
        raise ValueError(f"{regrasp.directory}: not a regrasp dataset (drake-grasp collect --regrasp)")
    for field in PAIRED_FIELDS:
        if plain.manifest.get(field) != regrasp.manifest.get(field):
            raise ValueError(f"the datasets do not pair trial by trial: their {field} differ "
                             f"({plain.directory}: {plain.manifest.get(field)!r}, "
                             f"{regrasp.directory}: {regrasp.manifest.get(field)!r})")
    if plain.sensor_models() != regrasp.sensor_models():
        raise ValueError(f"the datasets were made with other sensor models: {plain.sensor_models()} "
                         f"against {regrasp.sensor_models()}")
    n = min(len(plain), len(regrasp))
    valid = np.ones(n, bool)
    for store in (plain, regrasp):
        valid &= store.column("valid")[:n].astype(bool) & (store.column("label")[:n] >= 0)
    same_grasp = np.all(np.isclose(plain.column("theta")[:n], regrasp.column("theta")[:n]), axis=1)
    if not same_grasp[valid].all():
        bad = np.flatnonzero(valid & ~same_grasp)[:5].tolist()
        raise ValueError(f"trials {bad}: the regrasp trial's first grasp is not the plain trial's "
                         f"(another seed or collection code)")
    return np.flatnonzero(valid)


class RegraspExamples(CachedInputs):
    """Two examples per trial (module docstring), from the regrasp dataset's trunk cache: a
    training/frozen.py CachedInputs, so fit_head trains on it unchanged."""

    def __init__(self, trunk_cache, plain: Dataset, regrasp: Dataset, trials, variant: str):
        # Its own fields, as CachedInputs names them (its batch and length read them): two rows a trial.
        self.trials = np.repeat(np.asarray(trials, np.int64), 2)  # [i, i, j, j, ...]
        rows = np.repeat(trunk_cache.rows(trials), 2)
        self.maps = {m: torch.from_numpy(np.ascontiguousarray(trunk_cache.array(m)[rows]))
                     for m in image_modalities([inputs_of(variant)])}
        adjusted = regrasp.column(modalities.ADJUSTMENT_KEY)[trials].astype(np.float32)
        adjustment = np.zeros((len(self.trials), adjusted.shape[1]), np.float32)
        adjustment[0::2] = adjusted  # even: the adjusted grasp; odd: the grasp unchanged
        labels = np.empty(len(self.trials), np.float32)
        labels[0::2] = regrasp.column("label")[trials] >= 0.5
        labels[1::2] = plain.column("label")[trials] >= 0.5
        self.vectors = {"adjustment": torch.from_numpy(adjustment)}
        if "pose" in inputs_of(variant):
            self.vectors["pose"] = torch.from_numpy(np.repeat(regrasp.column(modalities.POSE_KEY)[trials], 2, axis=0)
                                                    .astype(np.float32))
        self.labels = torch.from_numpy(labels)
        self.views = trunk_cache.views


def ranking(logits: np.ndarray, labels: np.ndarray) -> dict:
    """Over trials whose adjusted and unchanged grasps ended differently, how often the model rated
    the one that held higher (logits and labels interleaved as RegraspExamples)."""
    adjusted, unchanged = logits[0::2], logits[1::2]
    held_adjusted, held_unchanged = labels[0::2] >= 0.5, labels[1::2] >= 0.5
    differ = held_adjusted != held_unchanged
    right = (adjusted > unchanged) == held_adjusted
    pairs = int(differ.sum())
    return {"pairs_that_differ": pairs, "ordered_rightly": int((right & differ).sum()),
            "ranking_accuracy": float(right[differ].mean()) if pairs else None,
            "adjusted_success": float(held_adjusted.mean()) if len(held_adjusted) else None,
            "unchanged_success": float(held_unchanged.mean()) if len(held_unchanged) else None}


def held_out_summary(model, examples: RegraspExamples, temperature: float) -> dict:
    logits = logits_of(model, examples)
    labels = examples.labels.numpy()
    return {"accuracy": float(np.mean((logits >= 0) == (labels >= 0.5))),
            "accuracy_adjusted": float(np.mean((logits[0::2] >= 0) == (labels[0::2] >= 0.5))),
            "accuracy_unchanged": float(np.mean((logits[1::2] >= 0) == (labels[1::2] >= 0.5))),
            "temperature": temperature, **ranking(logits, labels)}


def frozen_trunk_config(config):
    """`config` with its trunks frozen: a regrasp model trains its heads on the trunk cache (the
    paired examples share one observation, which frozen.py's cached maps serve twice). The cpu
    preset freezes them already; under a preset that fine-tunes them (gpu, at the paper scale)
    the regrasp models alone keep ImageNet's trunks, a difference of recipe from Table 2's
    fine-tuned networks that the study's report must be read with (docs/decisions.md)."""
    if config.model.freeze_trunk:
        return config
    return dc.replace(config, model=dc.replace(config.model, freeze_trunk=True))


def train_regrasp(*, plain_dir, regrasp_dir, variant: str, out_dir, config, seed: int = 0,
                  progress: bool = False, trunk_cache_dir=None) -> dict:
    """Trains regrasp model `variant` on every paired trial (the held-out objects for selection
    and temperature among them, as Table 2's retraining) and writes checkpoint.safetensors and
    metrics.json to out_dir, which `drake-grasp evaluate --policy regrasp` loads.
    `trunk_cache_dir`: where the trunks' outputs are kept (default out_dir/trunk_cache); the
    cache holds every regrasp model's images, so the three models of a study share one."""
    if variant not in REGRASP_NETWORKS:
        raise ValueError(f"--model must be a regrasp model ({', '.join(REGRASP_NETWORKS)}), got {variant!r}")
    config = frozen_trunk_config(config)
    with output_lock(out_dir, "train"):
        cache = Path(trunk_cache_dir) if trunk_cache_dir is not None else Path(out_dir) / "trunk_cache"
        return _train_regrasp(Path(plain_dir), Path(regrasp_dir), variant, Path(out_dir), config, seed, progress,
                              cache)


def _train_regrasp(plain_dir, regrasp_dir, variant, out_dir, config, seed, progress, cache_dir) -> dict:
    from training.train import CHECKPOINT, METRICS, calibration_split, save_checkpoint

    start = time.perf_counter()
    plain, regrasp = Dataset(plain_dir), Dataset(regrasp_dir)
    trials = paired_trials(plain, regrasp)
    fit_trials, calibration = calibration_split(regrasp, trials, config.train, seed)
    trunk_cache = build_trunk_cache(regrasp_dir, trials, config, cache_dir,
                                    variants=[inputs_of(key) for key in REGRASP_NETWORKS], views=config.train.views,
                                    progress=progress)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model = GraspNet(variant, config.model)
    fit = RegraspExamples(trunk_cache, plain, regrasp, fit_trials, variant)
    held_trials = np.asarray(calibration["trial_indices"], np.int64)
    held_out = RegraspExamples(trunk_cache, plain, regrasp, held_trials, variant) if len(held_trials) else None
    board = RunLog(out_dir)
    history, kept_step = fit_head(model, fit, held_out, config.train, seed=seed, board=board)
    if held_out is not None:
        calibration.update(calibration_record(logits_of(model, held_out), held_out.labels.numpy()))
    temperature = calibration["temperature"]
    record = {key: value for key, value in calibration.items() if key != "trial_indices"}
    metrics = {"variant": variant, "seed": seed, "config": config.name, "plain_data": str(plain_dir),
               "regrasp_data": str(regrasp_dir), "paired_trials": len(trials), "fit_trials": len(fit_trials),
               "examples": len(fit), "steps": total_steps(config.train, len(fit)), "kept_step": kept_step,
               "history": history, "calibration": record, "temperature": temperature,
               "train_accuracy": float(np.mean((logits_of(model, fit) >= 0) == (fit.labels.numpy() >= 0.5))),
               "held_out": held_out_summary(model, held_out, temperature) if held_out is not None else None}
    save_checkpoint(out_dir / CHECKPOINT, model, variant=variant, config=config, seed=seed, train_trials=fit_trials,
                    temperature=temperature,
                    extra={"sensor_models": regrasp.sensor_models(), "kept_step": kept_step,
                           "calibration_trials": calibration["trial_indices"], "calibration": record})
    metrics["train_seconds"] = time.perf_counter() - start
    storage.write_json(out_dir / METRICS, metrics, indent=1)
    board.final(metrics, metrics["steps"])
    board.close()
    return metrics
