"""The paper's Table 1: every network, the indentation SVM, a scripted depth-geometry row and
chance, over object-wise k-fold cross-validation (or the paper's random splits; training/splits.py).
This module runs it: it trains the networks and fits the scripted rows. The rows and their order
are training/table1_rows.py's (every network of the registry, drake_grasp/variants.py, then the
rows that are not networks); table1_results.py assembles table1.json, table1_markdown.py writes
table1.md, table1_plots.py the plots.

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
                   paired tests of table1_results.comparison_pairs (stats.paired_comparison);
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
from training import ceiling, depth_geometry, svm, table1_rows
from training.cache import build_cache
from training.dataset import valid_trials
from training.launch import IN_PROCESS, TrainLauncher, run_jobs
from training.remote import train_on_ray
from training.splits import evaluation_splits
from training.table1_markdown import markdown
from training.table1_plots import plot, reliability_plot
from training.table1_results import assemble
from training.table1_rows import CHANCE, SVM
from training.train import METRICS, missing_inputs
from training.trunk_cache import build_trunk_cache
from training.variants import VARIANTS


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


def run_table1(*, data_dir, out_dir, config, networks=None, progress: bool = True,
               allow_mixed_sensors: bool = False, launcher: TrainLauncher = IN_PROCESS,
               backend: Backend = LOCAL) -> dict:
    """Trains and tests every row over config.evaluate.splits object-wise splits; returns table1.json.
    `networks`: the network rows to train (None: every network of the registry, training/table1_rows.py).
    A dataset whose shards come from different sensor models is refused unless allow_mixed_sensors.
    `launcher`: how each network is trained (training/launch.py; torchrun: in N processes each).
    `backend`: where the runs go; on Ray, each run is a task that may go to another node
    (training/remote.py)."""
    networks = table1_rows.networks() if networks is None else tuple(networks)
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
    columns = {SVM: cached_indentation(data_dir, trials, out_dir, config.data.num_workers)}
    depth = depth_geometry.fit_features(store, trials)
    if depth is not None:
        columns[depth_geometry.KEY] = depth
    truth = ceiling.visible_truth(store, trials)
    if truth is not None:
        for _, key, with_force in ceiling.ROWS:
            columns[key] = truth[0] if with_force else truth[0][:, :-1]  # force_n is the last column
    rows = {key: {"predicted": [], "train_accuracy": [], "seconds": 0.0} for key in (CHANCE, *columns)}
    for split in splits:
        y_train, y_test = labels[split.train_trials].astype(int), labels[split.test_trials].astype(int)
        majority = int(np.mean(y_test) >= 0.5)  # ties to success, as chance_accuracy's max
        rows[CHANCE]["predicted"].append(np.full(len(y_test), majority))
        rows[CHANCE]["train_accuracy"].append(float(np.mean(y_train == majority)))
        train = np.array([position[t] for t in split.train_trials], np.int64)
        test = np.array([position[t] for t in split.test_trials], np.int64)
        for key, x in columns.items():
            fit_start = time.perf_counter()
            model = (svm.fit_svm(x[train], y_train, c=config.evaluate.svm_c, seed=config.evaluate.seed)
                     if key == SVM else ceiling.fit(x[train], y_train, seed=config.evaluate.seed))
            rows[key]["predicted"].append(model.predict(x[test]).astype(int))
            rows[key]["train_accuracy"].append(float(np.mean(model.predict(x[train]) == y_train)))
            rows[key]["seconds"] += time.perf_counter() - fit_start
    if truth is not None:
        for _, key, with_force in ceiling.ROWS:
            rows[key]["features"] = truth[1] if with_force else truth[1][:-1]
    return rows


def untrainable(store: Dataset, networks) -> dict:
    """{network: the inputs it reads that the dataset does not record} for those it cannot train
    (the real dataset has no depth and no gripper pose)."""
    missing = {variant: missing_inputs(store, variant) for variant in networks}
    return {variant: names for variant, names in missing.items() if names}
