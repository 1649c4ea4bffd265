"""Resumable training runs over object-wise splits, shared by studies/learning_curves.py and
studies/ablations.py (issue 15, items 4 and 6).

A run is a dict (`run_spec`): the dataset, the variant, the config, the training and test trials,
the seed, its folder and its resize cache. `run_all` trains every run whose folder has no
finished result.json for the same key (dataset, variant, config, trials, seed) and returns every
run's result in the order given, so an interrupted study resumes where it stopped and a changed
config or trial set is trained again. Runs go `config.evaluate.jobs` at a time through
drake_grasp/pool.py, as Table 1 runs them (training/table1.py: one-thread jobs, loading in the
training process when a resize cache feeds them).

The indentation SVM row (training/svm.py, Table 1's "Indentation features") is fitted in this
process from features computed once per dataset (`svm_accuracy_of`).
"""

import dataclasses as dc
import json
import os
import time
from pathlib import Path

import numpy as np

from drake_grasp import storage
from drake_grasp.dataset import Dataset
from drake_grasp.pool import run_tasks
from training import ceiling, depth_geometry, svm
from training.cache import ResizedCache, build_cache
from training.config import threads_per_job
from training.dataset import valid_trials
from training.evaluate import mean_and_stderr
from training.splits import evaluation_splits
from training.table1 import cached_indentation, untrainable
from training.train import train
from training.trunk_cache import build_trunk_cache
from training.variants import VARIANTS

RESULT = "result.json"
SVM = "indentation_svm"  # Table 1's key for the indentation-features row
SCRIPTED = (SVM, depth_geometry.KEY)  # rows fitted here in seconds, not trained networks


def preset_splits(store: Dataset, trials, config) -> list:
    """The config's object-wise splits of `trials`, exactly as Table 1 draws them."""
    return evaluation_splits(trials, store.column("object_id"), config.evaluate)


def job_config(config, cached: bool):
    """The config a run trains with when config.evaluate.jobs run at once (training/launch.py run_jobs):
    train.threads per job (the config's count, else cores / jobs), loading in-process from a cache."""
    jobs = max(1, config.evaluate.jobs)
    threads = threads_per_job(config.train, jobs, os.cpu_count() or 1)
    data = dc.replace(config.data, num_workers=0) if cached else config.data
    return dc.replace(config, train=dc.replace(config.train, threads=threads), data=data)


def cache_for(data, trials, config, folder: Path):
    """The resize cache of `trials` under `config` in `folder` (reused when its key matches), or
    None when the config does not ask for one."""
    if not config.data.resize_cache:
        return None
    build_cache(data, trials, config.data, folder, progress=False)
    return str(folder)


def trunk_cache_for(data, trials, config, variants, folder: Path, cache=None):
    """The trunk cache (training/trunk_cache.py) of `trials` for `variants` in `folder`, built once
    for every run of a study that keeps the trunks frozen (reused when its key matches); None for
    trained trunks. `cache`: the resize cache's folder."""
    if not config.model.freeze_trunk or not variants:
        return None
    build_trunk_cache(data, trials, config, folder, variants=[VARIANTS[v] for v in variants],
                      views=config.train.views, resize_cache=ResizedCache(cache) if cache else None, progress=False)
    return str(folder)


def run_spec(*, data, variant, config, train_trials, test_trials, seed, out_dir, cache, meta=None,
             trunk_cache=None) -> dict:
    return dict(data=str(data), variant=variant, config=config, train=np.asarray(train_trials).tolist(),
                test=np.asarray(test_trials).tolist(), seed=int(seed), out_dir=str(out_dir), cache=cache,
                trunk_cache=trunk_cache, meta=dict(meta or {}))


def _key(job: dict) -> dict:
    return {"data": job["data"], "variant": job["variant"], "config": job["config"].to_dict(),
            "train_trials": job["train"], "test_trials": job["test"], "seed": job["seed"]}


def finished(job: dict) -> dict | None:
    """The run's result when its folder holds one for the same key, else None."""
    try:
        result = json.loads((Path(job["out_dir"]) / RESULT).read_text())
    except (OSError, ValueError):
        return None  # none yet, or unreadable: trained again
    return result if isinstance(result, dict) and result.get("key") == _key(job) else None


def _run(job: dict) -> dict:
    """One training run: its test accuracy and the CPU seconds it took (process time)."""
    done = finished(job)
    if done is not None:
        return done
    cpu, wall = time.process_time(), time.perf_counter()
    metrics = train(data_dir=job["data"], variant=job["variant"], out_dir=job["out_dir"], config=job["config"],
                    train_trials=np.asarray(job["train"], np.int64), test_trials=np.asarray(job["test"], np.int64),
                    seed=job["seed"], progress=False,
                    cache=ResizedCache(job["cache"]) if job["cache"] else None, trunk_cache=job.get("trunk_cache"))
    result = {**job["meta"], "variant": job["variant"], "train_trials": len(job["train"]),
              "test_trials": len(job["test"]), "accuracy": metrics["test_accuracy"],
              "cpu_s": time.process_time() - cpu, "wall_s": time.perf_counter() - wall, "key": _key(job)}
    storage.write_json(Path(job["out_dir"]) / RESULT, result)  # last and whole: the run is finished
    return result


def run_all(jobs: list, workers: int) -> list:
    """Every run's result, in the order of `jobs`; only the unfinished ones are trained."""
    pending = [job for job in jobs if finished(job) is None]
    for _ in run_tasks(_run, pending, workers=max(1, workers)):
        pass
    results = [finished(job) for job in jobs]
    if any(result is None for result in results):
        raise RuntimeError("a training run finished without writing its result.json")
    return results


def svm_accuracy_of(data, trials, out_dir: Path, config):
    """A function (train trials, test trials) -> the indentation SVM's test accuracy, its features
    computed once for every valid trial of `data` (out_dir/indentation_features.json)."""
    features = cached_indentation(data, np.asarray(trials), out_dir, config.data.num_workers)
    feature_of = dict(zip(np.asarray(trials).tolist(), features))
    labels = Dataset(data).column("label")

    def accuracy(train_trials, test_trials) -> float:
        model = svm.fit_svm(np.array([feature_of[t] for t in train_trials]), labels[np.asarray(train_trials)],
                            c=config.evaluate.svm_c, seed=config.evaluate.seed)
        return svm.svm_accuracy(model, np.array([feature_of[t] for t in test_trials]), labels[np.asarray(test_trials)])

    return accuracy


def depth_geometry_accuracy_of(data, trials, config):
    """A function (train trials, test trials) -> the depth-geometry row's test accuracy (the
    cylinder fit's features into the ceiling's forest, as Table 1's row: training/depth_geometry.py);
    None when the dataset does not record the fit."""
    store = Dataset(data)
    features = depth_geometry.fit_features(store, np.asarray(trials))
    if features is None:
        return None
    feature_of = dict(zip(np.asarray(trials).tolist(), features))
    labels = store.column("label").astype(int)

    def accuracy(train_trials, test_trials) -> float:
        model = ceiling.fit(np.array([feature_of[t] for t in train_trials]), labels[np.asarray(train_trials)],
                            seed=config.evaluate.seed)
        predicted = model.predict(np.array([feature_of[t] for t in test_trials]))
        return float(np.mean(predicted == labels[np.asarray(test_trials)]))

    return accuracy


def dataset_trials(data) -> tuple:
    """(the Dataset, its valid trials), refusing a dataset without any."""
    store = Dataset(data)
    trials = valid_trials(store)
    if len(trials) == 0:
        raise ValueError(f"{data}: no valid trials")
    return store, trials


def trainable(store: Dataset, variants, where: str) -> list:
    """The variants the dataset records every input of; the others are named on stdout."""
    skipped = untrainable(store, [v for v in variants if v not in SCRIPTED])
    for variant, names in skipped.items():
        print(f"{where}: not running {variant} (reads {', '.join(names)}, which the dataset does not record)")
    return [v for v in variants if v not in skipped]


def cell(accuracies) -> str:
    """'61.9 +- 3.1' (%, mean +- standard error over the splits; 'n/a' without any)."""
    if not len(accuracies):
        return "n/a"
    mean, stderr = mean_and_stderr(accuracies)
    return f"{100 * mean:.1f} +- {100 * stderr:.1f}"


def add_config_arguments(parser) -> None:
    """The training config options both studies take: --config and repeatable --set overrides."""
    parser.add_argument("--config", default="cpu", help="preset, training/configs name or YAML file (default cpu)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a training-config override (e.g. train.epochs=1)")
