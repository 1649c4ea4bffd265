"""The paper's Table 1: every network, the indentation SVM, a scripted depth-geometry row and
chance, over object-wise k-fold cross-validation (or the paper's random splits; training/splits.py).

Writes into the output folder:
    split-K/<variant>/{checkpoint.safetensors, metrics.json}   one training run per network and split
    indentation_features.json                         the SVM's two features per valid trial
    table1.json    per row: accuracy per split with mean and standard error (the paper's form),
                   accuracy over the pooled test trials with its 95% interval from a bootstrap
                   over the test objects, training accuracy per split; per network row its
                   calibration (temperature per split, the expected calibration error before
                   and after it, how often p >= evaluate.lift_threshold on the test objects and
                   how often those grasps succeeded, the reliability bins); the splits' objects;
                   the config; timings; apart from the rows, "reference_rows": vision's
                   ceiling (training/ceiling.py, simulator truth, not a sensor; each flagged
                   reference: true), absent where the dataset lacks that truth; "predictions":
                   every row's 0/1 prediction of every pooled test trial; "comparisons": the
                   paired tests of comparison_pairs (drake_grasp/stats.py paired_comparison);
                   "power": the grasps the ceiling's margin over chance needs (issue 28)
    table1.md      the table, the paired comparisons and the calibration
    table1.png     a bar plot with the 95% intervals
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
from drake_grasp.stats import ABOVE, PAIRED_RULE, POWER, UNDECIDED, bootstrap_accuracy, paired_comparison, trials_needed
from training import ceiling, depth_geometry, svm
from training.cache import build_cache
from training.calibration import ECE_BINS, calibration_error, pooled_confident, probabilities, reliability
from training.dataset import valid_trials
from training.evaluate import mean_and_stderr
from training.launch import IN_PROCESS, TrainLauncher, run_jobs
from training.remote import train_on_ray
from training.splits import evaluation_splits
from training.train import METRICS, missing_inputs
from training.trunk_cache import build_trunk_cache
from training.variants import VARIANTS

ROWS = (  # (label in the paper, key)
    ("Tactile + vision", "tactile_vision"),
    ("Vision only", "vision"),
    ("Vision + gripper pose", "vision_pose"),
    ("Depth", "depth"),
    ("Tactile (both)", "tactile"),
    ("Tactile (GelSight L)", "tactile_left"),
    ("Tactile (GelSight R)", "tactile_right"),
    ("Indentation features", "indentation_svm"),
    (depth_geometry.LABEL, depth_geometry.KEY),  # not in the paper: a scripted depth pipeline (issue 28)
    ("Chance", "chance"),
)
NETWORKS = tuple(key for _, key in ROWS[:7])
CAMERA_KEYS = ("vision", "vision_pose", "depth", depth_geometry.KEY)  # rows that read a front camera only
# Rows that read a GelSight (touch + vision among them: the paper's question is what touch adds).
TOUCH_KEYS = ("tactile_vision", "tactile", "tactile_left", "tactile_right", "indentation_svm")
SENSOR_KEYS = TOUCH_KEYS + CAMERA_KEYS
CEILING = ceiling.ROWS[0][1]  # the camera-visible ground truth, which camera rows are read against
REFERENCE_KEYS = tuple(key for _, key, _ in ceiling.ROWS)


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
    networks, not_run = _trainable(store, networks, progress)
    splits = evaluation_splits(trials, store.column("object_id"), config.evaluate)
    resized = None
    if config.data.resize_cache:  # one cache of every valid trial, shared by all the runs
        resized = build_cache(data_dir, trials, config.data, out_dir / "resize_cache",
                              num_workers=config.data.num_workers, progress=progress)
    scripted = scripted_predictions(store, data_dir, trials, splits, config, out_dir)
    jobs = pending_jobs(data_dir, out_dir, networks, splits, config, allow_mixed_sensors)
    if jobs and config.model.freeze_trunk and backend.name != "ray":  # (a Ray node builds its own: no shared disk)
        folder = out_dir / "trunk_cache"  # one pass of the frozen trunks over every valid trial, for every run
        build_trunk_cache(data_dir, trials, config, folder, variants=[VARIANTS[n] for n in networks],
                          views=config.train.views, resize_cache=resized, progress=progress)
        for job in jobs:
            job["trunk_cache"] = str(folder)
    if backend.name == "ray":
        train_on_ray(jobs, launcher, backend, workers=max(1, config.evaluate.jobs), progress=progress)
    else:
        run_jobs(jobs, config, cache_dir=out_dir / "resize_cache" if config.data.resize_cache else None,
                 progress=progress, launcher=launcher)
    runs = {variant: [_finished(out_dir / f"split-{split.index}" / variant / METRICS, config, split)
                      for split in splits] for variant in networks}
    result = assemble(store, trials, splits, config, runs, scripted, data_dir=data_dir)
    result["seconds"] = time.perf_counter() - start
    if not_run:
        result["not_run"] = not_run
    plot(result, out_dir / "table1.png")
    reliability_plot(result, out_dir / "reliability.png")
    storage.write_text(out_dir / "table1.md", markdown(result))
    storage.write_json(out_dir / "table1.json", result, indent=1)  # last: the table is finished
    return result


def _trainable(store: Dataset, networks, progress: bool) -> tuple:
    """(the networks the dataset can train, {network: the inputs it lacks} for the others)."""
    not_run = untrainable(store, networks)
    if not_run and progress:
        print(f"table1: not running {', '.join(not_run)}: the dataset does not record what they read "
              f"({store.manifest.get('lacks', 'see drake-grasp dataset info')})", flush=True)
    return tuple(variant for variant in networks if variant not in not_run), not_run


def pending_jobs(data_dir, out_dir: Path, networks, splits, config, allow_mixed_sensors: bool) -> list:
    """One training job per network and split whose run is not finished with this config."""
    jobs = []
    for split in splits:
        for variant in networks:
            run_dir = out_dir / f"split-{split.index}" / variant
            if _finished(run_dir / METRICS, config, split) is None:
                jobs.append(dict(data_dir=str(data_dir), variant=variant, out_dir=str(run_dir), config=config,
                                 train_trials=split.train_trials, test_trials=split.test_trials,
                                 seed=config.train.seed + split.index, allow_mixed_sensors=allow_mixed_sensors,
                                 extra={"split": split.summary(), "config_dict": config.to_dict()}))
    return jobs


def scripted_predictions(store: Dataset, data_dir, trials, splits, config, out_dir: Path) -> dict:
    """{row key: {"predicted": [per split (test trials,) 0/1], "train_accuracy": [per split],
    "seconds": s}} of the rows that are not networks: chance (the test objects' majority class),
    the indentation SVM, the depth-geometry forest and the reference rows (when the dataset
    records what they read)."""
    labels = store.column("label")
    position = {t: k for k, t in enumerate(trials.tolist())}
    columns = {"indentation_svm": cached_indentation(data_dir, trials, out_dir, config.data.num_workers)}
    depth = depth_geometry.fit_features(store, trials)
    if depth is not None:
        columns[depth_geometry.KEY] = depth
    truth = ceiling.visible_truth(store, trials)
    if truth is not None:
        for _, key, with_force in ceiling.ROWS:
            columns[key] = truth[0] if with_force else truth[0][:, :-1]  # force_n is the last column
    rows = {key: {"predicted": [], "train_accuracy": [], "seconds": 0.0} for key in ("chance", *columns)}
    for split in splits:
        y_train, y_test = labels[split.train_trials].astype(int), labels[split.test_trials].astype(int)
        majority = int(np.mean(y_test) >= 0.5)  # ties to success, as chance_accuracy's max
        rows["chance"]["predicted"].append(np.full(len(y_test), majority))
        rows["chance"]["train_accuracy"].append(float(np.mean(y_train == majority)))
        train = np.array([position[t] for t in split.train_trials], np.int64)
        test = np.array([position[t] for t in split.test_trials], np.int64)
        for key, x in columns.items():
            fit_start = time.perf_counter()
            model = (svm.fit_svm(x[train], y_train, c=config.evaluate.svm_c, seed=config.evaluate.seed)
                     if key == "indentation_svm" else ceiling.fit(x[train], y_train, seed=config.evaluate.seed))
            rows[key]["predicted"].append(model.predict(x[test]).astype(int))
            rows[key]["train_accuracy"].append(float(np.mean(model.predict(x[train]) == y_train)))
            rows[key]["seconds"] += time.perf_counter() - fit_start
    if truth is not None:
        for _, key, with_force in ceiling.ROWS:
            rows[key]["features"] = truth[1] if with_force else truth[1][:-1]
    return rows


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
    for label, key in ROWS:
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
    pairs = [(key, "chance") for key in (*SENSOR_KEYS, *REFERENCE_KEYS) if key in keys]
    pairs += [(key, CEILING) for key in CAMERA_KEYS if key in keys]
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
    pair = next((c for c in comparisons if (c["a"], c["b"]) == (CEILING, "chance")), None)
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


def untrainable(store: Dataset, networks) -> dict:
    """{network: the inputs it reads that the dataset does not record} for those it cannot train
    (the real dataset has no depth and no gripper pose)."""
    missing = {variant: missing_inputs(store, variant) for variant in networks}
    return {variant: names for variant, names in missing.items() if names}


def accuracy_text(row: dict) -> str:
    """'71.2 [64.0, 78.1]': the pooled accuracy with its 95% interval; 'mean +- se' over the splits
    for a table written before issue 28, which has no interval."""
    if "interval_95" not in row:
        return f"{100 * row['mean']:.1f} +- {100 * row['stderr']:.1f}"
    low, high = row["interval_95"]
    return f"{100 * row['accuracy']:.1f} [{100 * low:.1f}, {100 * high:.1f}]"


def train_accuracy_text(row: dict) -> str:
    values = [v for v in row.get("train_accuracy_per_split", []) if v is not None]
    return f"{100 * np.mean(values):.1f}" if values else "-"


def split_description(result: dict) -> str:
    """'5-fold object-wise cross-validation (every object tested once)' or '3 random object-wise splits'."""
    n = len(result["splits"])
    if result.get("cross_validation", "random") == "kfold":
        return f"{n}-fold object-wise cross-validation (every training object tested once)"
    return f"{n} random object-wise split{'s' if n > 1 else ''}"


def markdown(result: dict) -> str:
    lines = [f"Test accuracy over {split_description(result)}, {result['valid_trials']} valid trials, config "
             f"`{result['config']['name']}`: over the pooled test trials with its 95% interval from a bootstrap "
             f"over the test objects, and per split as mean +- standard error (the paper's form); training "
             f"accuracy (mean over the splits, in evaluation mode on the trials each was fitted on) beside it.", "",
             "| Method | Test acc. (%) [95% interval] | per split (%) | Train acc. (%) |", "|---|---|---|---|"]
    rows = result["rows"] + result.get("reference_rows", [])
    for row in rows:
        name = f"*Reference:* {row['method']}" if row.get("reference") else row["method"]
        lines.append(f"| {name} | {accuracy_text(row)} | {100 * row['mean']:.1f} +- {100 * row['stderr']:.1f} | "
                     f"{train_accuracy_text(row)} |")
    if result.get("reference_rows"):
        lines += ["", result["reference_note"]]
    lines += comparisons_markdown(result)
    lines += calibration_markdown(result)
    for variant, names in result.get("not_run", {}).items():
        lines.append(f"\nNot run: {variant} (reads {', '.join(names)}, which this dataset does not record).")
    return "\n".join(lines) + "\n"


def method_names(result: dict) -> dict:
    return {row["key"]: row["method"] for row in result["rows"] + result.get("reference_rows", [])}


def comparisons_markdown(result: dict) -> list:
    """The paired comparisons and the ceiling's power, as table1.md and the report give them."""
    if not result.get("comparisons"):
        return []
    names = method_names(result)
    lines = ["", f"Paired comparisons on the same test trials (`drake_grasp/stats.py`): {PAIRED_RULE}. McNemar's "
             f"exact p treats the trials as independent and is given for reference only.", "",
             "| A | B | A - B (points) [95% interval] | bootstrap p | A only / B only right | McNemar p | verdict |",
             "|---|---|---|---|---|---|---|"]
    for c in result["comparisons"]:
        low, high = c["interval"]
        verdict = "cannot tell" if c["verdict"] == UNDECIDED else f"A {c['verdict']} B"
        lines.append(f"| {names[c['a']]} | {names[c['b']]} | {100 * c['difference']:+.1f} [{100 * low:+.1f}, "
                     f"{100 * high:+.1f}] | {c['p']:.3f} | {c['only_a']} / {c['only_b']} | {c['mcnemar_p']:.3f} | "
                     f"{verdict} |")
    sentence = power_sentence(result)
    return lines + (["", sentence] if sentence else [])


def power_sentence(result: dict) -> str:
    """What the ceiling's margin over chance needs to be detected, from this run's numbers."""
    power = result.get("power")
    if not power:
        return ""
    margin = 100 * power["margin"]
    if power["trials_needed"] is None:
        return (f"The ceiling is {margin:+.1f} points from chance here: no number of grasps detects a margin that "
                f"this run does not show.")
    return (f"The ceiling's margin over chance, {margin:+.1f} points with a bootstrap standard error of "
            f"{100 * power['se']:.1f} over {power['trials']} test trials, needs about {power['trials_needed']:,} "
            f"test trials (valid grasps) to be detected by the paired rule with {100 * power['power']:.0f}% power "
            f"(stats.trials_needed: the standard error falling as one over the root of the trials); this run "
            f"{'detects it' if power['verdict'] == ABOVE else 'does not detect it'}.")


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

    rows = result["rows"] + result.get("reference_rows", [])
    fig, ax = plt.subplots(figsize=(9, 4))
    accuracy = np.array([100 * r["accuracy"] for r in rows])
    intervals = np.array([[100 * v for v in r["interval_95"]] for r in rows])
    ax.bar(range(len(rows)), accuracy, yerr=[accuracy - intervals[:, 0], intervals[:, 1] - accuracy], capsize=4,
           color=["0.6" if r.get("reference") else "tab:blue" for r in rows])
    ax.set_xticks(range(len(rows)), [r["method"] for r in rows], rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("test accuracy (%)")
    ax.set_ylim(0, 100)
    ax.set_title(f"Table 1 ({split_description(result)}; 95% intervals over objects)", fontsize=9)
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
