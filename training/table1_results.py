"""table1.json's content from the finished runs: each row's accuracy per split and pooled with its
object-bootstrap interval, the networks' calibration, the paired comparisons between rows and
the test trials the ceiling's margin over chance needs (training/table1.py runs what they read).
"""

import numpy as np

from drake_grasp.dataset import Dataset
from drake_grasp.stats import POWER, bootstrap_accuracy, paired_comparison, trials_needed
from training import ceiling
from training.calibration import ECE_BINS, calibration_error, pooled_confident, probabilities, reliability
from training.evaluate import mean_and_stderr
from training.table1_rows import CEILING, CHANCE, REFERENCE_KEYS, camera_keys, rows, sensor_keys


def network_predictions(runs: list, splits) -> list:
    """[per split (test trials,) 0/1]: a network's test predictions (logit >= 0, the side of 0.5
    that no temperature changes) in the order of the split's test trials."""
    predicted = []
    for metrics, split in zip(runs, splits):
        record = metrics["test_predictions"]
        by_trial = dict(zip(record["trial_indices"], record["logits"]))
        predicted.append(np.array([int(by_trial[t] >= 0) for t in split.test_trials.tolist()]))
    return predicted


def assemble(store: Dataset, trials, splits, config, runs: dict, scripted: dict, *, data_dir) -> dict:
    """table1.json's content from the finished network runs and the scripted rows' predictions."""
    labels, objects = store.column("label"), store.column("object_id")
    predicted = {key: row["predicted"] for key, row in scripted.items()}
    predicted |= {variant: network_predictions(variant_runs, splits) for variant, variant_runs in runs.items()}
    pooled = pooled_predictions(splits, labels, objects, predicted)
    seed = config.evaluate.seed
    result = {"config": config.to_dict(), "data": str(data_dir), "valid_trials": len(trials),
              "cross_validation": config.evaluate.cross_validation,
              "splits": [split.summary() for split in splits], "rows": [], "predictions": pooled}
    for label, key in rows():
        if key not in predicted:
            continue
        row = _row_record(label, key, splits, labels, predicted[key], pooled, seed)
        if key in runs:
            row["seconds"] = sum(m["train_seconds"] + m.get("test_seconds", 0.0) for m in runs[key])
            row["train_accuracy_per_split"] = [m.get("train_accuracy") for m in runs[key]]
            row["calibration"] = calibration_summary(runs[key])
        else:
            row["seconds"] = scripted[key]["seconds"]
            row["train_accuracy_per_split"] = scripted[key]["train_accuracy"]
        result["rows"].append(row)
    if any(key in predicted for _, key, _ in ceiling.ROWS):
        result["reference_note"] = ceiling.NOTE
        result["reference_rows"] = [
            {**_row_record(label, key, splits, labels, predicted[key], pooled, seed), "reference": True,
             "features": scripted[key]["features"], "seconds": scripted[key]["seconds"],
             "train_accuracy_per_split": scripted[key]["train_accuracy"]}
            for label, key, _ in ceiling.ROWS]
    result["comparisons"] = paired_comparisons(pooled, seed)
    result["power"] = ceiling_power(result["comparisons"], len(pooled["trials"]))
    return result


def pooled_predictions(splits, labels, objects, predicted: dict) -> dict:
    """Every split's test trials one after another, with their object, label, split and each
    row's 0/1 prediction: under k-fold cross-validation every valid trial exactly once."""
    order = np.concatenate([split.test_trials for split in splits])
    return {"trials": order.tolist(), "objects": objects[order].tolist(),
            "labels": labels[order].astype(int).tolist(),
            "split": [split.index for split in splits for _ in split.test_trials],
            "predicted": {key: np.concatenate(per_split).astype(int).tolist() for key, per_split in predicted.items()}}


def _correct(pooled: dict, key: str) -> np.ndarray:
    return (np.asarray(pooled["predicted"][key]) == np.asarray(pooled["labels"])).astype(int)


def _row_record(label: str, key: str, splits, labels, predicted: list, pooled: dict, seed: int) -> dict:
    """A row's accuracy per split (mean and standard error over the splits, the paper's form) and
    over the pooled test trials with its 95% interval from the object bootstrap."""
    per_split = [float(np.mean(p == labels[split.test_trials].astype(int))) for p, split in zip(predicted, splits)]
    mean, stderr = mean_and_stderr(per_split)
    pooled_accuracy = bootstrap_accuracy(_correct(pooled, key), pooled["objects"], seed=seed)
    return {"method": label, "key": key, "accuracy_per_split": per_split, "mean": mean, "stderr": stderr,
            "accuracy": pooled_accuracy["accuracy"], "interval_95": list(pooled_accuracy["interval"])}


def comparison_pairs(keys) -> list:
    """(a, b) pairs Table 1 tests, of the rows in `keys`: every sensor row and the reference rows
    against chance, every camera row against the ceiling, and touch + vision against vision."""
    pairs = [(key, CHANCE) for key in (*sensor_keys(), *REFERENCE_KEYS) if key in keys]
    pairs += [(key, CEILING) for key in camera_keys() if key in keys]
    pairs += [("tactile_vision", "vision"), ("tactile", "vision")]
    return [(a, b) for a, b in pairs if a in keys and b in keys]


def paired_comparisons(pooled: dict, seed: int) -> list:
    """Each of comparison_pairs as stats.paired_comparison on the pooled test trials."""
    return [{"a": a, "b": b, **paired_comparison(_correct(pooled, a), _correct(pooled, b), pooled["objects"],
                                                 seed=seed)}
            for a, b in comparison_pairs(tuple(pooled["predicted"]))]


def ceiling_power(comparisons: list, trials: int) -> dict | None:
    """How many test trials the ceiling's measured margin over chance needs to be detected by the
    paired rule with 80% power (stats.trials_needed, from this run's bootstrap standard error)."""
    pair = next((c for c in comparisons if (c["a"], c["b"]) == (CEILING, CHANCE)), None)
    if pair is None:
        return None
    return {"margin": pair["difference"], "se": pair["se"], "trials": trials, "power": POWER,
            "trials_needed": trials_needed(pair["difference"], pair["se"], trials), "verdict": pair["verdict"]}


def calibration_summary(runs: list) -> dict:
    """One network's calibration over its splits' runs (their metrics.json): the temperature per
    split; the expected calibration error (ECE_BINS bins) of the test predictions before (plain
    sigmoid) and after (sigmoid(logit / T)) per split, with mean and standard error; how often p
    reached the lift threshold and the success rate there, pooled over the splits' test trials;
    and the reliability bins of the pooled test predictions, before and after."""
    before, after, labels = [], [], []
    for metrics in runs:
        predictions = metrics["test_predictions"]
        before.append(probabilities(predictions["logits"]))
        after.append(probabilities(predictions["logits"], metrics["temperature"]))
        labels.append(np.asarray(predictions["labels"]))
    ece_before = [calibration_error(p, y) for p, y in zip(before, labels)]
    ece_after = [calibration_error(p, y) for p, y in zip(after, labels)]
    summary = {"bins": ECE_BINS, "method": runs[0]["calibration"]["method"],
               "temperature_per_split": [metrics["temperature"] for metrics in runs],
               "notes": [metrics["calibration"].get("note") for metrics in runs],
               "ece_before_per_split": ece_before, "ece_after_per_split": ece_after}
    for name, values in (("ece_before", ece_before), ("ece_after", ece_after)):
        summary[name], summary[f"{name}_stderr"] = mean_and_stderr(values)
    summary["confident_before"] = pooled_confident(metrics["test_confident_uncalibrated"] for metrics in runs)
    summary["confident_after"] = pooled_confident(metrics["test_confident"] for metrics in runs)
    every_label = np.concatenate(labels)
    summary["reliability_before"] = reliability(np.concatenate(before), every_label)
    summary["reliability_after"] = reliability(np.concatenate(after), every_label)
    return summary
