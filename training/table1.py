"""The paper's Table 1: every network, the indentation SVM and chance, over object-wise splits.

Writes into the output folder:
    split-K/<variant>/{checkpoint.safetensors, metrics.json}   one training run per network and split
    indentation_features.json                         the SVM's two features per valid trial
    table1.json    per row: accuracy per split, mean, standard error; per network row its
                   calibration (temperature per split, the expected calibration error before
                   and after it, how often p >= evaluate.lift_threshold on the test objects and
                   how often those grasps succeeded, the reliability bins); the splits' objects;
                   the config; timings; and apart from the rows, "reference_rows": vision's
                   ceiling (training/ceiling.py, simulator truth, not a sensor; each flagged
                   reference: true), absent where the dataset lacks that truth
    table1.md      the table as in the paper (mean +- standard error, %), and the calibration
    table1.png     a bar plot with standard-error bars
    reliability.png  each network's reliability diagram over its splits' test predictions,
                   before and after the temperature (training/calibration.py)
A finished run (its metrics.json has a test accuracy for the same config) is not trained again,
so an interrupted table resumes where it stopped. The folder is locked while the table runs
(drake_grasp/locking.py) and every file is written whole or not at all (storage.py).
"""

import json
import time
from pathlib import Path

import numpy as np

from drake_grasp import storage
from drake_grasp.dataset import Dataset
from drake_grasp.locking import output_lock
from drake_grasp.pool import LOCAL, Backend
from training import ceiling, svm
from training.cache import build_cache
from training.calibration import ECE_BINS, calibration_error, pooled_confident, probabilities, reliability
from training.dataset import valid_trials
from training.evaluate import chance_accuracy, mean_and_stderr
from training.launch import IN_PROCESS, TrainLauncher, run_jobs
from training.remote import train_on_ray
from training.splits import object_splits
from training.train import METRICS, missing_inputs

ROWS = (  # (label in the paper, key)
    ("Tactile + vision", "tactile_vision"),
    ("Vision only", "vision"),
    ("Vision + gripper pose", "vision_pose"),
    ("Depth", "depth"),
    ("Tactile (both)", "tactile"),
    ("Tactile (GelSight L)", "tactile_left"),
    ("Tactile (GelSight R)", "tactile_right"),
    ("Indentation features", "indentation_svm"),
    ("Chance", "chance"),
)
NETWORKS = tuple(key for _, key in ROWS[:7])


def _finished(path: Path, config, split) -> dict | None:
    """The metrics of a finished run with the same config and split, else None."""
    try:
        metrics = json.loads(path.read_text())
    except (OSError, ValueError):
        return None  # none yet, or unreadable: trained again
    if ("test_accuracy" in metrics and metrics.get("config_dict") == config.to_dict()
            and metrics.get("split") == split.summary()):
        return metrics
    return None


def cached_indentation(data_dir, trials, out_dir: Path, num_workers: int) -> np.ndarray:
    """The SVM's features of `trials`, from out_dir/indentation_features.json when it holds those trials."""
    path = out_dir / "indentation_features.json"
    try:
        cached = json.loads(path.read_text())
        if cached["trials"] == trials.tolist():
            return np.array(cached["features"], np.float32)
    except (OSError, ValueError, KeyError, TypeError):
        pass  # none yet, or unreadable: computed again
    features = svm.indentation_features(data_dir, trials, num_workers=num_workers)
    storage.write_json(path, {"trials": trials.tolist(), "features": features.tolist()})
    return features


def run_table1(*, data_dir, out_dir, config, networks=NETWORKS, progress: bool = True,
               allow_mixed_sensors: bool = False, launcher: TrainLauncher = IN_PROCESS,
               backend: Backend = LOCAL) -> dict:
    """Trains and tests every row over config.evaluate.splits object-wise splits; returns table1.json.
    A dataset whose shards come from different sensor models is refused unless allow_mixed_sensors.
    `launcher`: how each network is trained (training/launch.py; torchrun: in N processes each).
    `backend`: where the runs go; on Ray, each run is a task that may go to another node
    (training/remote.py)."""
    with output_lock(out_dir, "table1"):
        return _run_table1(data_dir=data_dir, out_dir=Path(out_dir), config=config, networks=networks,
                           progress=progress, allow_mixed_sensors=allow_mixed_sensors, launcher=launcher,
                           backend=backend)


def _run_table1(*, data_dir, out_dir: Path, config, networks, progress, allow_mixed_sensors, launcher,
                backend) -> dict:
    start = time.perf_counter()
    store = Dataset(data_dir)
    store.check_sensor_models(allow_mixed=allow_mixed_sensors)
    trials = valid_trials(store)
    if len(trials) == 0:
        raise ValueError(f"{data_dir}: no valid trials")
    not_run = untrainable(store, networks)
    if not_run and progress:
        print(f"table1: not running {', '.join(not_run)}: the dataset does not record what they read "
              f"({store.manifest.get('lacks', 'see drake-grasp dataset info')})", flush=True)
    networks = tuple(variant for variant in networks if variant not in not_run)
    labels_all = store.column("label")
    splits = object_splits(trials, store.column("object_id"), splits=config.evaluate.splits,
                           test_fraction=config.evaluate.test_fraction, seed=config.evaluate.seed)
    features = cached_indentation(data_dir, trials, out_dir, config.data.num_workers)
    cache = None
    if config.data.resize_cache:  # one cache of every valid trial, shared by all the runs
        cache = build_cache(data_dir, trials, config.data, out_dir / "resize_cache",
                            num_workers=config.data.num_workers, progress=progress)
    feature_of = dict(zip(trials.tolist(), features))
    accuracies = {key: [] for _, key in ROWS if key in networks or key in ("indentation_svm", "chance")}
    seconds = {key: 0.0 for key in accuracies}
    truth = ceiling.visible_truth(store, trials)
    reference = {key: [] for _, key, _ in ceiling.ROWS} if truth is not None else {}
    position = {t: k for k, t in enumerate(trials.tolist())}
    jobs = []
    for split in splits:
        y_train, y_test = labels_all[split.train_trials], labels_all[split.test_trials]
        accuracies["chance"].append(chance_accuracy(y_test))
        svm_start = time.perf_counter()
        model = svm.fit_svm(np.array([feature_of[t] for t in split.train_trials]), y_train,
                            c=config.evaluate.svm_c, seed=config.evaluate.seed)
        accuracies["indentation_svm"].append(
            svm.svm_accuracy(model, np.array([feature_of[t] for t in split.test_trials]), y_test))
        seconds["indentation_svm"] += time.perf_counter() - svm_start
        if truth is not None:
            ceiling_start = time.perf_counter()
            rows = ceiling.split_accuracies(truth[0], labels_all[trials],
                                            np.array([position[t] for t in split.train_trials], np.int64),
                                            np.array([position[t] for t in split.test_trials], np.int64),
                                            seed=config.evaluate.seed)
            for key, accuracy in rows.items():
                reference[key].append(accuracy)
            seconds["reference"] = seconds.get("reference", 0.0) + time.perf_counter() - ceiling_start
        for variant in networks:
            run_dir = out_dir / f"split-{split.index}" / variant
            if _finished(run_dir / METRICS, config, split) is None:
                jobs.append(dict(data_dir=str(data_dir), variant=variant, out_dir=str(run_dir), config=config,
                                 train_trials=split.train_trials, test_trials=split.test_trials,
                                 seed=config.train.seed + split.index, allow_mixed_sensors=allow_mixed_sensors,
                                 extra={"split": split.summary(), "config_dict": config.to_dict()}))
    if backend.name == "ray":
        train_on_ray(jobs, launcher, backend, workers=max(1, config.evaluate.jobs), progress=progress)
    else:
        run_jobs(jobs, config, cache_dir=out_dir / "resize_cache" if cache is not None else None,
                 progress=progress, launcher=launcher)
    runs = {variant: [] for variant in networks}
    for split in splits:
        for variant in networks:
            metrics = _finished(out_dir / f"split-{split.index}" / variant / METRICS, config, split)
            accuracies[variant].append(metrics["test_accuracy"])
            seconds[variant] += metrics["train_seconds"] + metrics.get("test_seconds", 0.0)
            runs[variant].append(metrics)
    result = {"config": config.to_dict(), "data": str(data_dir), "valid_trials": len(trials),
              "splits": [split.summary() for split in splits], "rows": [], "seconds": time.perf_counter() - start}
    if not_run:
        result["not_run"] = not_run
    for label, key in ROWS:
        if key not in accuracies:
            continue
        mean, stderr = mean_and_stderr(accuracies[key])
        result["rows"].append({"method": label, "key": key, "accuracy_per_split": accuracies[key],
                               "mean": mean, "stderr": stderr, "seconds": seconds[key]})
        if key in runs:
            result["rows"][-1]["calibration"] = calibration_summary(runs[key])
    if reference:
        result["reference_note"] = ceiling.NOTE
        result["reference_rows"] = []
        for label, key, with_force in ceiling.ROWS:
            mean, stderr = mean_and_stderr(reference[key])
            result["reference_rows"].append({"method": label, "key": key, "reference": True,
                                             "features": truth[1] if with_force else truth[1][:-1],
                                             "accuracy_per_split": reference[key], "mean": mean, "stderr": stderr,
                                             "seconds": seconds["reference"] / len(ceiling.ROWS)})
    plot(result, out_dir / "table1.png")
    reliability_plot(result, out_dir / "reliability.png")
    storage.write_text(out_dir / "table1.md", markdown(result))
    storage.write_json(out_dir / "table1.json", result, indent=1)  # last: the table is finished
    return result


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


def untrainable(store: Dataset, networks) -> dict:
    """{network: the inputs it reads that the dataset does not record} for those it cannot train
    (the real dataset has no depth and no gripper pose)."""
    missing = {variant: missing_inputs(store, variant) for variant in networks}
    return {variant: names for variant, names in missing.items() if names}


def markdown(result: dict) -> str:
    n = len(result["splits"])
    lines = [f"Test accuracy over {n} object-wise split{'s' if n > 1 else ''} (mean +- standard error), "
             f"{result['valid_trials']} valid trials, config `{result['config']['name']}`.", "",
             "| Method | Test acc. (%) |", "|---|---|"]
    for row in result["rows"]:
        lines.append(f"| {row['method']} | {100 * row['mean']:.1f} +- {100 * row['stderr']:.1f} |")
    if result.get("reference_rows"):
        lines += ["", result["reference_note"], "", "| Reference (simulator truth) | Test acc. (%) |", "|---|---|"]
        lines += [f"| {row['method']} | {100 * row['mean']:.1f} +- {100 * row['stderr']:.1f} |"
                  for row in result["reference_rows"]]
    lines += calibration_markdown(result)
    for variant, names in result.get("not_run", {}).items():
        lines.append(f"\nNot run: {variant} (reads {', '.join(names)}, which this dataset does not record).")
    return "\n".join(lines) + "\n"


def _share(record: dict) -> str:
    """'12.0% (9/75), 88.9% succeed' for a pooled `confident` record."""
    if not record["trials"]:
        return "-"
    text = f"{100 * record['share']:.1f}% ({record['count']}/{record['trials']})"
    return text + (f", {100 * record['precision']:.0f}% succeed" if record["precision"] is not None else "")


def calibration_markdown(result: dict) -> list:
    """The networks' calibration: ECE before and after the temperature, and how the lift
    threshold fares on the test objects before and after."""
    rows = [row for row in result["rows"] if "calibration" in row]
    if not rows:
        return []
    first = rows[0]["calibration"]
    threshold = first["confident_after"]["threshold"]
    fitted = ("T fitted per split on training objects held out of the fit" if first["method"] == "temperature"
              else "here T = 1: train.calibration is none, so before and after are the same")
    lines = ["", f"Calibration on the test objects: expected calibration error ({first['bins']} equal-width bins "
             f"of p, %, mean +- standard error over the splits) of the plain sigmoid and of sigmoid(logit / T), "
             f"{fitted}; and how many test grasps reach p >= {threshold} (the loop's lift) and how many of "
             f"those succeed, pooled over the splits.", "",
             f"| Method | T per split | ECE before | ECE after | p >= {threshold} before | p >= {threshold} after |",
             "|---|---|---|---|---|---|"]
    for row in rows:
        c = row["calibration"]
        temperatures = ", ".join(f"{t:.2f}" for t in c["temperature_per_split"])
        lines.append(f"| {row['method']} | {temperatures} | {100 * c['ece_before']:.1f} +- "
                     f"{100 * c['ece_before_stderr']:.1f} | {100 * c['ece_after']:.1f} +- "
                     f"{100 * c['ece_after_stderr']:.1f} | {_share(c['confident_before'])} | "
                     f"{_share(c['confident_after'])} |")
    return lines


def plot(result: dict, path: Path) -> None:
    # matplotlib, and its Agg backend for the whole process, only when a plot is drawn.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result["rows"]
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.bar(range(len(rows)), [100 * r["mean"] for r in rows], yerr=[100 * r["stderr"] for r in rows],
           capsize=4, color="tab:blue")
    ax.set_xticks(range(len(rows)), [r["method"] for r in rows], rotation=30, ha="right")
    ax.set_ylabel("test accuracy (%)")
    ax.set_ylim(0, 100)
    ax.set_title(f"Table 1 ({len(result['splits'])} object-wise splits, mean +- s.e.)")
    fig.tight_layout()
    with storage.replacing(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)


def reliability_plot(result: dict, path: Path) -> None:
    """One panel per network row: success rate against mean predicted probability per bin of its
    pooled test predictions, before and after the temperature, the diagonal a calibrated model's;
    each point's area grows with its bin's share of the trials. Nothing is drawn without network rows."""
    rows = [row for row in result["rows"] if "calibration" in row]
    if not rows:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = min(4, len(rows))
    lines = -(-len(rows) // columns)
    fig, axes = plt.subplots(lines, columns, figsize=(3.0 * columns, 3.0 * lines), squeeze=False)
    for ax, row in zip(axes.flat, rows):
        c = row["calibration"]
        ax.plot([0, 1], [0, 1], color="0.6", lw=0.8)
        for name, colour, label in (("before", "tab:red", "sigmoid"), ("after", "tab:blue", "sigmoid(z/T)")):
            bins = c[f"reliability_{name}"]
            kept = [k for k, n in enumerate(bins["counts"]) if n]
            total = sum(bins["counts"])
            ax.scatter([bins["mean_probability"][k] for k in kept], [bins["success_rate"][k] for k in kept],
                       s=[10 + 300 * bins["counts"][k] / total for k in kept], color=colour, alpha=0.6,
                       label=f"{label}: ECE {100 * c[f'ece_{name}']:.1f}%")
        ax.axvline(c["confident_after"]["threshold"], color="0.8", ls="--", lw=0.8)
        ax.set_xlim(0, 1)
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(row["method"], fontsize=9)
        ax.set_xlabel("predicted p (bin mean)", fontsize=8)
        ax.set_ylabel("success rate", fontsize=8)
        for handle in ax.legend(fontsize=6, loc="upper left").legend_handles:
            handle.set_sizes([20])  # the legend's markers at one size, not the first bin's
    for ax in list(axes.flat)[len(rows):]:
        ax.axis("off")
    fig.suptitle(f"Reliability on the test objects ({len(result['splits'])} splits pooled, "
                 f"{rows[0]['calibration']['bins']} bins)", fontsize=10)
    fig.tight_layout()
    with storage.replacing(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
