"""Evaluation as in the paper (section 6.1): accuracy on held-out objects, mean and standard error
over splits. Evaluation inputs use the centre crop and no flip, so predictions are deterministic.
"""

import contextlib
import math

import numpy as np
import torch

from training.calibration import calibration_error, confident, probabilities
from training.dataset import GraspDataset, make_loader
from training.models import VARIANTS


def autocast(device: torch.device, enabled: bool):
    """bfloat16 autocast on CUDA when enabled; nothing on CPU (bf16 there is slower without AMX)."""
    if enabled and device.type == "cuda":
        return torch.autocast("cuda", dtype=torch.bfloat16)
    return contextlib.nullcontext()


def to_device(batch: dict, device: torch.device) -> dict:
    return {key: value.to(device, non_blocking=True) for key, value in batch.items()}


@torch.no_grad()
def predict(model, loader, device: torch.device, *, amp: bool = False):
    """(success logits (N,), labels (N,), trial indices (N,)) over the loader, in eval mode."""
    was_training = model.training
    model.eval()
    logits, labels, trials = [], [], []
    for batch in loader:
        batch = to_device(batch, device)
        with autocast(device, amp):
            logits.append(model(batch).float().cpu())  # (B,)
        labels.append(batch["label"].cpu())
        trials.append(batch["trial"].cpu())
    model.train(was_training)
    if not logits:
        return np.zeros(0), np.zeros(0), np.zeros(0, np.int64)
    return torch.cat(logits).numpy(), torch.cat(labels).numpy(), torch.cat(trials).numpy()


def accuracy(probs: np.ndarray, labels: np.ndarray, threshold: float = 0.5) -> float:
    return float(((probs >= threshold) == (labels >= 0.5)).mean()) if len(labels) else float("nan")


def chance_accuracy(labels: np.ndarray) -> float:
    """Accuracy of always predicting the test set's majority class (Table 1's 'Chance')."""
    rate = float(np.mean(labels >= 0.5))
    return max(rate, 1.0 - rate)


def mean_and_stderr(values) -> tuple:
    """Mean and standard error of the mean (sample standard deviation / sqrt(n))."""
    values = np.asarray(values, float)
    if len(values) < 2:
        return float(values.mean()), 0.0
    return float(values.mean()), float(values.std(ddof=1) / math.sqrt(len(values)))


def evaluate_trials(model, variant: str, data_dir, trials, config, device: torch.device, cache=None, *,
                    temperature: float = 1.0) -> dict:
    """Accuracy and calibration of `model` on `trials` with evaluation transforms, its
    probabilities sigmoid(logit / temperature) (training/calibration.py); the predictions
    included: "logits", "probabilities", "labels", "trial_indices". "calibration_error" is the
    ECE of these probabilities, "calibration_error_uncalibrated" that of the plain sigmoid, and
    "confident" / "confident_uncalibrated" how often each reaches config.evaluate.lift_threshold
    and the success rate there. A temperature changes no prediction's side of 0.5: the accuracy
    is the same with or without it."""
    dataset = GraspDataset(data_dir, trials, VARIANTS[variant], config.data, train=False, cache=cache)
    loader = make_loader(dataset, batch_size=max(64, config.train.batch_size), shuffle=False, seed=0,
                         num_workers=config.data.num_workers, pin_memory=device.type == "cuda")
    logits, labels, order = predict(model, loader, device, amp=config.train.amp)
    return summarise(logits, labels, order, config.evaluate.lift_threshold, temperature=temperature)


def summarise(logits, labels, trials, threshold: float, *, temperature: float = 1.0) -> dict:
    """evaluate_trials's record of predictions `logits` of `trials` with their `labels`."""
    logits, labels, order = np.asarray(logits, float), np.asarray(labels, float), np.asarray(trials, np.int64)
    probs, raw = probabilities(logits, temperature), probabilities(logits)
    return {"accuracy": accuracy(probs, labels), "calibration_error": calibration_error(probs, labels),
            "calibration_error_uncalibrated": calibration_error(raw, labels),
            "confident": confident(probs, labels, threshold),
            "confident_uncalibrated": confident(raw, labels, threshold),
            "temperature": temperature, "trials": len(labels), "logits": logits.tolist(),
            "probabilities": probs.tolist(), "labels": labels.tolist(), "trial_indices": order.tolist()}
