"""Training the heads of frozen ImageNet trunks (model.freeze_trunk; issue 28).

The trunks' outputs come from the trunk cache (training/trunk_cache.py), computed once per trial
and view; what trains is the rest of the network (models.py: the map readers, the pose network,
the fusion head), for exactly train.steps optimiser steps of batch_size trials, Adam at train.lr
decayed by lr_decay_factor at lr_decay_at of the steps, as the paper's schedule. Batches are
drawn without replacement within each pass over the fit trials (a permutation per pass), each
item's view at random when the cache holds more than the centre one; every draw comes from a
generator seeded by the run's seed, so one seed gives one run whatever else runs.

Every train.select_every steps the held-out loss and accuracy are measured on the trials of the
training objects held out for the temperature (train.py calibration_split) and recorded with the
training loss since the last record (metrics.json "history", TensorBoard); the weights with the
lowest held-out loss are kept (model selection). Then, as train.py: the temperature is fitted on
the same held-out trials, the test trials are predicted, and the checkpoint holds the whole
network (trunks included), so Table 2 and `drake-grasp evaluate` load it as any other. The heads
train in one process: under torchrun, rank 0 trains them alone (train.py).
"""

import copy
import time

import numpy as np
import torch
from torch import nn

from drake_grasp import modalities, storage
from drake_grasp.dataset import Dataset
from training.calibration import calibration_record
from training.epochs import lr_at
from training.evaluate import summarise
from training.models import VARIANTS, GraspNet
from training.tensorboard_log import RunLog
from training.trunk_cache import build_trunk_cache, image_modalities

DRAW_SEED = 0x48656164  # "Head": the batches' and views' stream, apart from the model's initialisation


class CachedInputs:
    """A variant's inputs of some trials, from the trunk cache: maps (float16, in memory), its vector
    inputs (the pose), labels."""

    def __init__(self, trunk_cache, store: Dataset, trials, variant: str):
        rows = trunk_cache.rows(trials)
        self.trials = np.asarray(trials, np.int64)
        self.maps = {m: torch.from_numpy(np.ascontiguousarray(trunk_cache.array(m)[rows]))
                     for m in image_modalities([VARIANTS[variant]])}
        self.vectors = {m: torch.from_numpy(store.column(modalities.POSE_KEY)[self.trials].astype(np.float32))
                        for m in VARIANTS[variant] if modalities.get(m).kind == "pose"}
        self.labels = torch.from_numpy((store.column("label")[self.trials] >= 0.5).astype(np.float32))
        self.views = trunk_cache.views

    def __len__(self):
        return len(self.trials)

    def batch(self, items, views=None) -> tuple:
        """(maps {modality: (B, frames, D, h, w) float32}, the rest of the batch {pose..., label})."""
        items = torch.as_tensor(items)
        views = torch.zeros(len(items), dtype=torch.long) if views is None else torch.as_tensor(views)
        maps = {m: array[items, views].float() for m, array in self.maps.items()}
        return maps, {**{m: v[items] for m, v in self.vectors.items()}, "label": self.labels[items]}


@torch.no_grad()
def logits_of(model, inputs: CachedInputs, batch_size: int = 256) -> np.ndarray:
    """(N,) logits of every trial of `inputs` at its centre view, in evaluation mode."""
    model.eval()
    out = [model.from_maps(*inputs.batch(range(k, min(k + batch_size, len(inputs))))).float()
           for k in range(0, len(inputs), batch_size)]
    model.train()
    return torch.cat(out).numpy() if out else np.zeros(0)


def held_out_record(model, inputs: CachedInputs) -> dict:
    """Loss and accuracy of `model` on `inputs` (the held-out objects), at the centre view."""
    logits, labels = logits_of(model, inputs), inputs.labels.numpy()
    loss = nn.functional.binary_cross_entropy_with_logits(torch.from_numpy(logits), torch.from_numpy(labels))
    return {"heldout_loss": float(loss), "heldout_accuracy": float(np.mean((logits >= 0) == (labels >= 0.5)))}


def batches(length: int, batch_size: int, rng: np.random.Generator):
    """Endless batches of positions: each pass over the `length` items a fresh permutation, the
    last short batch of a pass dropped when there are more items than one batch (as train.py)."""
    while True:
        order = rng.permutation(length)
        stop = len(order) - len(order) % batch_size if length > batch_size else len(order)
        for start in range(0, stop, batch_size):
            yield order[start:start + batch_size]


def total_steps(train_config, trials: int) -> int:
    """train.steps; 0: train.epochs passes of `trials` in batches of batch_size (the short one dropped)."""
    if train_config.steps:
        return train_config.steps
    per_pass = trials // train_config.batch_size if trials > train_config.batch_size else 1
    return train_config.epochs * per_pass


def fit_head(model, fit: CachedInputs, held_out: CachedInputs | None, train_config, *, seed: int, board=None,
             progress: bool = False) -> tuple:
    """Trains the trainable parameters of `model` for train_config.steps steps; returns (history,
    the step whose weights were kept). With held_out trials and select_every > 0 the kept weights
    are those of the lowest held-out loss among the records; otherwise the last."""
    rng = np.random.default_rng([seed, DRAW_SEED])
    parameters = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(parameters, lr=train_config.lr)
    loss_fn, steps, every = nn.BCEWithLogitsLoss(), total_steps(train_config, len(fit)), train_config.select_every
    history, best, kept_step, loss_sum, correct, seen = [], None, steps, 0.0, 0, 0
    model.train()
    draws = batches(len(fit), train_config.batch_size, rng)
    for step in range(steps):
        items = next(draws)
        views = rng.integers(0, fit.views, size=len(items)) if fit.views > 1 else None
        maps, rest = fit.batch(items, views)
        for group in optimizer.param_groups:
            group["lr"] = lr_at(step, steps, lr=train_config.lr, decay_at=train_config.lr_decay_at,
                                factor=train_config.lr_decay_factor)
        logits = model.from_maps(maps, rest)
        loss = loss_fn(logits, rest["label"])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        loss_sum += float(loss.detach()) * len(items)
        correct += int(((logits.detach() >= 0) == (rest["label"] >= 0.5)).sum())
        seen += len(items)
        if every and held_out is not None and len(held_out) and ((step + 1) % every == 0 or step + 1 == steps):
            record = {"step": step + 1, "loss": loss_sum / seen, "train_accuracy_running": correct / seen,
                      "lr": optimizer.param_groups[0]["lr"], **held_out_record(model, held_out)}
            history.append(record)
            if board is not None:
                board.step(record)
            if best is None or record["heldout_loss"] < best[0]:
                best, kept_step = (record["heldout_loss"], copy.deepcopy(model.state_dict())), step + 1
            if progress:
                print(f"  step {step + 1}/{steps}: loss {record['loss']:.3f}, held-out loss "
                      f"{record['heldout_loss']:.3f}, accuracy {record['heldout_accuracy']:.3f}", flush=True)
            loss_sum, correct, seen = 0.0, 0, 0
    if best is not None:
        model.load_state_dict(best[1])
    return history, kept_step


def train_frozen(*, data_dir, variant, out_dir, config, train_trials, test_trials, seed, progress, extra,
                 test_data_dir, trunk_cache=None) -> dict:
    """train.py's train() for model.freeze_trunk: writes and returns metrics.json's record."""
    from training.train import CHECKPOINT, METRICS, calibration_split, record_test, save_checkpoint

    start = time.perf_counter()
    store = Dataset(data_dir)
    fit_trials, calibration = calibration_split(store, np.asarray(train_trials, np.int64), config.train, seed)
    separate_test = test_data_dir is not None
    own_test = [] if test_trials is None or separate_test else list(test_trials)
    if trunk_cache is None or not set(np.concatenate([train_trials, own_test]).tolist()) <= set(trunk_cache.row_of):
        every = np.concatenate([np.asarray(train_trials, np.int64), np.asarray(own_test, np.int64)])
        trunk_cache = build_trunk_cache(data_dir, every, config, out_dir / "trunk_cache", variants=[VARIANTS[variant]],
                                        views=config.train.views, progress=progress)
    with torch.random.fork_rng(devices=[]):  # the initial weights from the seed; the global generator untouched
        torch.manual_seed(seed)
        model = GraspNet(variant, config.model)
    fit = CachedInputs(trunk_cache, store, fit_trials, variant)
    held_out = (CachedInputs(trunk_cache, store, calibration["trial_indices"], variant) if calibration["trials"]
                else None)
    out_dir.mkdir(parents=True, exist_ok=True)
    # The checkpoint must fit when training ends: say so now, not after the training.
    storage.require_space(out_dir / CHECKPOINT, sum(t.numel() * t.element_size() for t in model.state_dict().values()),
                          "the trained weights")
    board = RunLog(out_dir)
    history, kept_step = fit_head(model, fit, held_out, config.train, seed=seed, board=board, progress=False)
    metrics = {"variant": variant, "seed": seed, "config": config.name, "device": "cpu", "world_size": 1,
               "train_trials": len(fit_trials), "test_trials": None if test_trials is None else len(test_trials),
               "parameters": sum(p.numel() for p in model.parameters()),
               "trained_parameters": sum(p.numel() for p in model.parameters() if p.requires_grad),
               "steps": total_steps(config.train, len(fit_trials)), "kept_step": kept_step, "history": history,
               "epochs": [],
               **(extra or {})}
    metrics["train_seconds"] = time.perf_counter() - start
    metrics["train_accuracy"] = float(np.mean((logits_of(model, fit) >= 0) == (fit.labels.numpy() >= 0.5)))
    if held_out is not None:
        calibration.update(calibration_record(logits_of(model, held_out), held_out.labels.numpy()))
    metrics["calibration"] = {key: value for key, value in calibration.items() if key != "trial_indices"}
    metrics["temperature"] = temperature = calibration["temperature"]
    if test_trials is not None and len(test_trials):
        test_start = time.perf_counter()
        test = _test_inputs(trunk_cache, store, test_trials, variant, config, test_data_dir, out_dir, progress)
        result = summarise(logits_of(model, test), test.labels.numpy(), test.trials, config.evaluate.lift_threshold,
                           temperature=temperature)
        record_test(metrics, result, time.perf_counter() - test_start)
    save_checkpoint(out_dir / CHECKPOINT, model, variant=variant, config=config, seed=seed, train_trials=fit_trials,
                    temperature=temperature,
                    extra={"steps_done": metrics["steps"], "kept_step": kept_step,
                           "calibration_trials": calibration["trial_indices"], "calibration": metrics["calibration"],
                           **(extra or {})})
    storage.write_json(out_dir / METRICS, metrics, indent=1)
    board.final(metrics, metrics["steps"])
    board.close()
    return metrics


def _test_inputs(trunk_cache, store, test_trials, variant, config, test_data_dir, out_dir, progress):
    """The test trials' inputs: from the run's cache, or from one of the other dataset's."""
    if test_data_dir is None:
        return CachedInputs(trunk_cache, store, test_trials, variant)
    other = build_trunk_cache(test_data_dir, np.asarray(test_trials, np.int64), config, out_dir / "trunk_cache_test",
                              variants=[VARIANTS[variant]], views=1, progress=progress)
    return CachedInputs(other, Dataset(test_data_dir), test_trials, variant)
