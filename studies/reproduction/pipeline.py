"""The study's stages in order: collect -> table1 -> train -> table2 -> figures -> report; with
regrasping on (issue 32), collect -> regrasp_collect -> table1 -> train -> regrasp_train -> table2
-> figures -> report.

Each stage is a stages.Stage whose inputs include the fingerprints of the stages it reads, so a
changed collection makes every later stage stale (an error until --redo), and an interrupted
study (even by SIGKILL: tests/test_kill.py) continues where it stopped when the same command is
run again. One study at a time writes an output folder (drake_grasp/locking.py).
"""

import dataclasses as dc
import json
import os
import platform
import subprocess
import time
from pathlib import Path

import pydrake

# training's modules import torch and torchvision, which must be loaded before the first camera
# render in a process (training/scorer.py): importing this module does it.
import torch
import yaml
from pydrake.common.yaml import yaml_dump_typed

from drake_grasp.collection.runner import CollectionPlan, collect
from drake_grasp.dataset import Dataset, dataset_info
from drake_grasp.locking import output_lock
from drake_grasp.plans import PROBABILITY_RULES
from drake_grasp.pool import Backend
from drake_grasp.scenario import Scenario, load_scenario, resolved_scenario_hash
from drake_grasp.selection.runner import EvaluationPlan
from drake_grasp.selection.table2 import run_table2
from drake_grasp.sensor_models import DEFAULT_GELSIGHT_SENSOR, gelsight_sensor_version
from drake_grasp.variants import REGRASP_NETWORKS
from studies.reproduction.figures import write_figures
from studies.reproduction.report import duration, write_report
from studies.reproduction.scales import StudyScale, power_summary, resolve_object_ids
from studies.reproduction.stages import Stage
from studies.reproduction.summary import write_results
from training.cache import build_cache
from training.config import load_config
from training.dataset import valid_trials
from training.launch import TrainLauncher, run_jobs
from training.regrasp import train_regrasp
from training.remote import train_on_ray
from training.scorer import CHECKPOINTS
from training.table1 import run_table1
from training.train import CHECKPOINT, METRICS

STAGES = ("collect", "table1", "train", "table2", "figures")
# With regrasping on (issue 32): the regrasp trials after the collection, the regrasp models after
# the retraining, and Table 2 with the regrasp policy's rows.
REGRASP_STAGES = ("collect", "regrasp_collect", "table1", "train", "regrasp_train", "table2", "figures")
RETRAINED = ("vision", "tactile_vision")  # the paper's Table 2 models, retrained on every object

# Rates measured on this project's 2-core CPU machine, for the estimate printed at the start; a
# rough guide, not a promise (the load of the machine changes them by 2x). All from the README's
# main job on a clean clone at d144a21, 2026-12-23, cores otherwise idle (study-small/report.md:
# collect 15.5 min, table1 20.0, train 6.4, table2 20.9, figures 1.1).
# Collection, still holds ended early (procedure.end_still_hold): 318 trials in 106 shards of 3,
# 930 s on 2 workers; the trials took 5.6 worker-s each, which leaves 0.75 s per shard (the
# station build; 0.45-0.50 s CPU in benchmarks/bench_trial_profile.py).
COLLECT_S_PER_TRIAL = 5.6
COLLECT_S_PER_SHARD = 0.75
# Training seconds per (trial x network x split) for the whole schedule of a config, wall time
# with Table 1's two one-thread runs at once. cpu (the frozen ImageNet trunks of issue 28): Table 1
# of 636 grasps (600 valid; 7 networks x 5 folds on ~480 trials each, with the trunk cache, the
# SVM, depth-geometry and reference rows) took 331 s wall (288 CPU-s) on 2 cores shared with the
# test suite, 2026-12-24: 0.020 s, an upper bound. Most of it is the trunk cache, one pass per
# trial, so the figure scales with the trials and less than linearly with networks and folds.
# The retraining (vision and tactile + vision on every trial of those 636 grasps, side by side,
# `drake-grasp train --all-objects`, trunk caches included) took 27.7 s on 2 otherwise idle
# cores: 1.1 times the Table 1 rate (RETRAIN_FACTOR; the trained-trunk recipe's was 1.9,
# 2026-12-23). tiny: 2026-12-15. gpu on a CPU is
# the old ResNet-18 cpu figure (0.22 s) scaled by ResNet-50-at-224 over ResNet-18-at-84 FLOPs
# and 20/10 epochs: a guess.
TRAIN_S_PER_TRIAL_NETWORK = {"cpu": 0.020, "tiny": 0.004, "gpu": 9.2, "paper": 9.2}
RETRAIN_FACTOR = 1.1
# Table 2, per scheme and trial: the lift, hold and per-task station builds (the small study's
# baseline: 101 worker-s / 36 trials), then per closure of a model (worker seconds, each rejected
# closure re-imaging the scene: 2.13 vision, 2.22 tactile + vision), and the closures per trial of
# the small study's two models (20.2 vision, 9.0 tactile + vision: 14.6 on average).
BASELINE_S_PER_TRIAL = 2.8
SELECTION_S_PER_ATTEMPT = 2.2
EXPECTED_ATTEMPTS = 14.6
# The regrasp stages (issue 32), measured on the small scale's first 640 trials, 2026-12-25
# (docs/decisions.md, "Regrasping measured on the small scale"): a regrasp trial took 7.1 CPU-s
# (the plain trials of the same index 4.5); the three regrasp models with their shared trunk cache
# 30 s wall for 640 trials; Table 2's six regrasp rows 6.8-9.6 worker-s per trial, 7.8 on average
# (3.2-4.2 closures per trial at 1.8-2.4 s each).
REGRASP_COLLECT_S_PER_TRIAL = 7.1
REGRASP_TRAIN_S_PER_TRIAL = 0.047
REGRASP_S_PER_TRIAL = 7.8


@dc.dataclass
class StudyOptions:
    out: Path
    scale: StudyScale
    workers: int = os.cpu_count() or 1
    train_config: str | None = None  # overrides the scale's
    train_overrides: tuple = ()
    device: str = "cpu"  # where Table 2 runs the models
    redo: str | None = None  # discard this stage and every later one first
    progress: bool = True
    backend: Backend = Backend()  # where collection and Table 2 simulate (drake_grasp/pool.py)
    train_launcher: TrainLauncher = TrainLauncher()  # how Table 1's and the retrained networks train
    # The GelSight sensor both fingers carry, in collection and in Table 2: "hand-set" (the default
    # optics) or a named or calibrated one (drake_grasp/sensor_models.py GELSIGHT_SENSORS).
    gelsight_sensor: str = DEFAULT_GELSIGHT_SENSOR
    regrasp: bool | None = None  # regrasp trials, models and Table 2 rows (issue 32); None: the scale's

    def __post_init__(self):
        gelsight_sensor_version(self.gelsight_sensor)  # an unknown name or a bad file fails here, before any work

    def regrasp_on(self) -> bool:
        return self.scale.regrasp if self.regrasp is None else self.regrasp

    def scenario_yaml(self) -> str:
        """The scenario the study simulates, as text: "" (the defaults) unless another sensor.

        Written out whole, as `drake-grasp collect --scenario FILE` records a scenario file, so a
        study and a collection made by hand with the same sensor are one dataset (one scenario
        hash) and either resumes the other."""
        if self.gelsight_sensor == DEFAULT_GELSIGHT_SENSOR:
            return ""
        sensors = {name: {"sensor": self.gelsight_sensor} for name in Scenario().gelsights}
        choice = yaml.safe_dump({"gelsights": sensors})
        return yaml_dump_typed(load_scenario(data=choice), schema=Scenario)


def training_config(options: StudyOptions):
    spec = options.train_config or options.scale.train_config
    return load_config(spec, tuple(options.scale.train_overrides) + tuple(options.train_overrides))


def estimate_seconds(scale: StudyScale, config_name: str, workers: int, cuda: bool, regrasp: bool = False) -> dict:
    """Seconds per stage on a machine like this one (None where no rate was measured); with
    `regrasp`, the regrasp stages too and Table 2's regrasp rows."""
    workers = max(1, min(workers, os.cpu_count() or 1))
    rate = None if cuda else TRAIN_S_PER_TRIAL_NETWORK.get(config_name)
    splits = load_config(config_name).evaluate.splits
    train_fraction = (splits - 1) / splits  # k-fold: each fold trains on the other k - 1 folds' objects
    heldout = len(resolve_object_ids(scale.heldout))
    trials2 = heldout * scale.trials_per_object
    attempts = min(EXPECTED_ATTEMPTS, scale.max_attempts)
    seconds = {
        "collect": (scale.trials * COLLECT_S_PER_TRIAL
                    + -(-scale.trials // scale.shard_size) * COLLECT_S_PER_SHARD) / workers,
        "table1": None if rate is None else rate * scale.trials * train_fraction * len(scale.networks) * splits,
        "train": None if rate is None else rate * scale.trials * len(RETRAINED) * RETRAIN_FACTOR,
        # every model under both probability rules; the plain sigmoid's closures per trial are taken
        # to be the calibrated rule's (not measured apart)
        "table2": trials2 * (BASELINE_S_PER_TRIAL * 3 + attempts * SELECTION_S_PER_ATTEMPT * len(RETRAINED)
                             * len(PROBABILITY_RULES)) / workers,
        "figures": 60.0,
    }
    if regrasp:
        seconds["regrasp_collect"] = scale.trials * REGRASP_COLLECT_S_PER_TRIAL / workers
        seconds["regrasp_train"] = None if rate is None else REGRASP_TRAIN_S_PER_TRIAL * scale.trials
        seconds["table2"] += (trials2 * REGRASP_S_PER_TRIAL * len(REGRASP_NETWORKS) * len(PROBABILITY_RULES)
                              / workers)
    return seconds


def say(text: str) -> None:
    print(text, flush=True)  # progress lines reach a log file as they happen


def run_study(options: StudyOptions, log=say) -> dict:
    with output_lock(options.out, "study"):
        return _run_study(options, log)


def _run_study(options: StudyOptions, log) -> dict:
    scale = options.scale
    out = Path(options.out)
    config = training_config(options)
    train_objects = resolve_object_ids(scale.objects)
    heldout = resolve_object_ids(scale.heldout)
    cuda = torch.cuda.is_available()

    # Another sensor is another dataset; the default keeps the inputs of studies run before.
    sensor = options.gelsight_sensor
    sensor = {} if sensor == DEFAULT_GELSIGHT_SENSOR else {
        "gelsight_sensor": sensor, "gelsight_sensor_version": gelsight_sensor_version(sensor)}
    # The scenario with every default filled in: a changed default (say, how a hold ends) is other
    # physics, so other data; Table 2 simulates it too and inherits it through train -> collect.
    physics = {"scenario_resolved_hash": resolved_scenario_hash(options.scenario_yaml())}
    collect = Stage(out, "collect", {"objects": list(train_objects), "trials": scale.trials,
                                     "shard_size": scale.shard_size, "seed": scale.seed, **sensor, **physics})
    # Networks trained in N processes take N batches a step: other weights, so other stages
    # (one process, the default, keeps the inputs, and the stages, of a study run before).
    world = {"train_world_size": options.train_launcher.world_size} if options.train_launcher.world_size > 1 else {}
    table1 = Stage(out, "table1", {"collect": collect.fingerprint, "config": config.to_dict(),
                                   "networks": list(scale.networks), **world})
    train = Stage(out, "train", {"collect": collect.fingerprint, "config": config.to_dict(),
                                 "models": list(RETRAINED), **world})
    regrasp = options.regrasp_on()
    if regrasp:  # the regrasp trials pair with the collection's: its inputs, regrasping on
        regrasp_collect = Stage(out, "regrasp_collect", {**collect.inputs, "regrasp": True})
        regrasp_train = Stage(out, "regrasp_train", {"collect": collect.fingerprint,
                                                     "regrasp_collect": regrasp_collect.fingerprint,
                                                     "config": config.to_dict(), "models": list(REGRASP_NETWORKS)})
        regrasp_inputs = {"regrasp_train": regrasp_train.fingerprint, "regrasps": scale.regrasps}
    else:
        regrasp_inputs = {}  # a study without regrasping keeps the inputs of studies run before
    table2 = Stage(out, "table2", {"train": train.fingerprint, "objects": list(heldout),
                                   "trials_per_object": scale.trials_per_object, "max_attempts": scale.max_attempts,
                                   "threshold": scale.threshold, "seed": scale.seed, **regrasp_inputs})
    figures = Stage(out, "figures", {"collect": collect.fingerprint, "table1": table1.fingerprint,
                                     "table2": table2.fingerprint})
    names = REGRASP_STAGES if regrasp else STAGES
    stages = ([collect, regrasp_collect, table1, train, regrasp_train, table2, figures] if regrasp
              else [collect, table1, train, table2, figures])
    if options.redo:
        if options.redo not in names:
            raise ValueError(f"--redo must be one of {', '.join(names)}, got {options.redo!r}")
        for stage in stages[names.index(options.redo):]:
            log(f"stage {stage.name}: discarded (--redo {options.redo})")
            stage.discard()
    for stage in stages:  # fail before any work if a stage holds results from other inputs
        stage.check_fresh()

    estimate = estimate_seconds(scale, config.name, options.workers, cuda, regrasp)
    power = power_summary(scale.name, len(heldout) * scale.trials_per_object)
    log(f"study {scale.name} -> {out}: {scale.summary}. {power}")
    log(f"simulation on {options.backend.describe()}; training "
        + (f"through torchrun, {options.train_launcher.nproc_per_node} processes per network"
           if options.train_launcher.name == "torchrun" else "in this process"))
    log("estimated time on a 2-core machine like the one it was measured on: "
        + ", ".join(f"{stage.name} {duration(estimate[stage.name], unknown='no measured rate')}"
                    + ("" if stage.status() != "done" else " (done)")
                    for stage in stages))
    started = time.perf_counter()
    data = collect.folder
    work = {"collect": lambda folder: _collect(folder, scale, train_objects, options),
            "table1": lambda folder: _table1(folder, data, config, scale, options),
            "train": lambda folder: _retrain(folder, data, config, options),
            "table2": lambda folder: _table2(folder, train.folder, heldout, scale, options,
                                             regrasp_train.folder if regrasp else None),
            "figures": lambda folder: _figures(folder, data, table1.folder, table2.folder, options)}
    if regrasp:
        work["regrasp_collect"] = lambda folder: _collect(folder, scale, train_objects, options, regrasp=True)
        work["regrasp_train"] = lambda folder: _train_regrasp(folder, data, regrasp_collect.folder, config)
    for k, stage in enumerate(stages):
        log(f"[{k + 1}/{len(stages)}] {stage.name} ({stage.status()})")
        stage.run(work[stage.name], log)

    context = {"scale": dc.asdict(scale), "config": config.to_dict(), "workers": options.workers,
               "command": study_command(options), "written": time.strftime("%Y-%m-%d %H:%M"),
               "machine": machine_facts(cuda), "estimate_s": estimate, "table2_power": power,
               "stages": {stage.name: stage.record() for stage in stages},
               "command_seconds": time.perf_counter() - started}
    report = write_report(out, context)
    write_results(out, context)  # the README's Results section (python -m studies.reproduction.readme)
    log(f"study finished: {report}")
    return context


def study_command(options: StudyOptions) -> str:
    """The command line that runs this study again (the options that change its results), run
    from the study folder's parent: the folder by its name, not this machine's path to it."""
    words = ["drake-grasp study", f"--scale {options.scale.name}", f"--out {Path(options.out).name}"]
    if options.train_config:
        words.append(f"--train-config {options.train_config}")
    words += [f"--set {override}" for override in options.train_overrides]
    if options.train_launcher.world_size > 1:  # other weights (the table1 stage's inputs say so too)
        words.append(f"--train-launcher torchrun --nproc-per-node {options.train_launcher.nproc_per_node}")
    if options.gelsight_sensor != DEFAULT_GELSIGHT_SENSOR:
        words.append(f"--gelsight-sensor {options.gelsight_sensor}")
    if options.regrasp is not None and options.regrasp != options.scale.regrasp:
        words.append("--regrasp" if options.regrasp else "--no-regrasp")
    return " ".join(words + [f"--workers {options.workers}"])


def source_commit() -> str:
    """The git commit of the code running, with '+changes' when its checkout has uncommitted
    edits; 'unknown' outside a git checkout (an installed wheel)."""
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+changes" if dirty else "")


def machine_facts(cuda: bool) -> dict:
    facts = {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
             "cuda": cuda, "drake": getattr(pydrake, "__version__", "?"), "torch": torch.__version__,
             "commit": source_commit()}
    if cuda:
        facts["gpu"] = torch.cuda.get_device_name(0)
    return facts


# ---- the stages' work ---------------------------------------------------------------------

def _collect(folder: Path, scale: StudyScale, objects: tuple, options: StudyOptions, regrasp: bool = False) -> dict:
    plan = CollectionPlan(object_ids=objects, trials=scale.trials, seed=scale.seed, shard_size=scale.shard_size,
                          scenario_yaml=options.scenario_yaml(), regrasp=regrasp)
    collect(folder, plan, workers=options.workers, progress=options.progress, backend=options.backend)
    info = dataset_info(folder)
    return {key: info[key] for key in ("trials", "valid", "success_rate", "invalid_reasons", "gel_replacements")}


def _table1(folder: Path, data: Path, config, scale: StudyScale, options: StudyOptions) -> dict:
    result = run_table1(data_dir=data, out_dir=folder, config=config, networks=scale.networks,
                        progress=options.progress, launcher=options.train_launcher, backend=options.backend)
    return {row["key"]: {"mean": row["mean"], "stderr": row["stderr"]} for row in result["rows"]}


def _retrain(folder: Path, data: Path, config, options: StudyOptions) -> dict:
    """The Table 2 networks on every valid trial (the paper retrained on train + test)."""
    trials = valid_trials(Dataset(data))
    cache_dir = None
    if config.data.resize_cache:  # one cache for both networks
        cache_dir = folder / "resize_cache"
        build_cache(data, trials, config.data, cache_dir, num_workers=config.data.num_workers,
                    progress=options.progress)
    jobs = []
    for variant in RETRAINED:
        run = folder / variant
        metrics = _finished_run(run, config, len(trials))
        if metrics is None:
            jobs.append(dict(data_dir=str(data), variant=variant, out_dir=str(run), config=config,
                             train_trials=trials, test_trials=None,
                             extra={"split": "all-objects", "config_dict": config.to_dict()}))
    if options.backend.name == "ray":  # the networks side by side, on whichever nodes are free
        train_on_ray(jobs, options.train_launcher, options.backend, workers=options.workers,
                     progress=options.progress)
    else:  # side by side as Table 1's runs (config.evaluate.jobs at once): the same weights, sooner
        run_jobs(jobs, config, cache_dir=cache_dir, progress=options.progress, launcher=options.train_launcher)
    summary = {}
    for variant in RETRAINED:
        metrics = _finished_run(folder / variant, config, len(trials))
        summary[variant] = {"train_trials": metrics["train_trials"], "train_seconds": metrics["train_seconds"]}
    return summary


def _finished_run(run: Path, config, trials: int) -> dict | None:
    """The metrics of a finished retraining of `trials` trials with `config` in `run`, else None."""
    metrics_path = run / METRICS
    metrics = json.loads(metrics_path.read_text()) if metrics_path.is_file() else None
    # train_seconds: only a finished run's metrics have it (per-epoch ones are rewritten as it goes).
    if (metrics is None or "train_seconds" not in metrics or not (run / CHECKPOINT).is_file()
            or metrics.get("config_dict") != config.to_dict() or _trials_given(metrics) != trials):
        return None
    return metrics


def _trials_given(metrics: dict) -> int:
    """The trials a run was given: those its weights were fitted on and those held out for its
    temperature (training/train.py calibration_split)."""
    return metrics.get("train_trials", 0) + metrics.get("calibration", {}).get("trials", 0)


def _train_regrasp(folder: Path, data: Path, regrasp_data: Path, config) -> dict:
    """The regrasp models (touch, vision, both: as the 2018 paper compared) on every paired trial."""
    summary = {}
    for variant in REGRASP_NETWORKS:
        metrics = train_regrasp(plain_dir=data, regrasp_dir=regrasp_data, variant=variant, out_dir=folder / variant,
                                config=config, trunk_cache_dir=folder / "trunk_cache")
        summary[variant] = {key: metrics[key] for key in ("paired_trials", "train_accuracy", "held_out",
                                                          "train_seconds")}
    return summary


def _table2(folder: Path, models: Path, heldout: tuple, scale: StudyScale, options: StudyOptions,
            regrasp_models: Path | None = None) -> dict:
    plan = EvaluationPlan(object_ids=heldout, trials_per_object=scale.trials_per_object, seed=scale.seed,
                          scenario_yaml=options.scenario_yaml())
    regrasp = [str(regrasp_models / variant) for variant in REGRASP_NETWORKS] if regrasp_models else []
    # Both probability rules (issue 28): whether a model that never lifts is the model or its calibration.
    result = run_table2([str(models / variant) for variant in RETRAINED], plan, folder, loader=CHECKPOINTS,
                        probabilities=PROBABILITY_RULES, threshold=scale.threshold,
                        max_attempts=scale.max_attempts, device=options.device, workers=options.workers,
                        progress=options.progress, backend=options.backend, regrasp_models=regrasp,
                        regrasps=scale.regrasps)
    return {row["scheme"]: {"total_success": row["total_success"], "mean_attempts": row["mean_attempts"]}
            for row in result["rows"]}


def _figures(folder: Path, data: Path, table1: Path, table2: Path, options: StudyOptions) -> dict:
    return write_figures(folder, data, table1_dir=table1, table2_dir=table2)
