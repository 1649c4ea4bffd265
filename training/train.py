"""Training as in the paper (section 3): Adam at 1e-4, ten times smaller after half the steps,
a fixed number of epochs (20 in the paper; see config.py for the CPU preset), binary cross-entropy
on the success logit.

`train(...)` writes to its output folder (holding its lock, drake_grasp/locking.py):
    checkpoint.safetensors  the weights, the full config, the variant, the seed, the trials the
                            weights were fitted on and those the temperature was fitted on, the
                            temperature, as data (checkpoint.py: loading one runs no code)
    metrics.json    per-epoch loss / running accuracy / samples per second; the calibration
                    (temperature, held-out objects, NLL before and after); if a test set was
                    given the test accuracy, the calibration error with and without the
                    temperature, how often p reaches evaluate.lift_threshold and the success
                    rate there, and the predictions (logits, calibrated probabilities, labels);
                    device and timings, and where it trained (`machine`: torch version,
                    threads, CPU model; machine_record) (rewritten after every epoch)
    events.out.tfevents.*  the same scalars for TensorBoard, when it is installed
                    (training/tensorboard_log.py)
The checkpoint and metrics are written whole or not at all (drake_grasp/storage.py); the
checkpoint first, so a metrics.json with a test accuracy (what Table 1 takes as finished) always
has its checkpoint.

After the last epoch the BatchNorm statistics are re-estimated with the final weights over up to
train.bn_recalibration_batches training batches (0: off, as the paper). This is a deviation: on
small datasets the running averages trail the weights and evaluation-mode predictions can
collapse to one class (seen on 190-trial synthetic data: tactile test accuracy 36% -> 100%); at
paper scale it costs about a third of an epoch and changes little.

Then, with train.calibration: temperature (the default), the success probability is calibrated
(training/calibration.py): the training trials of train.calibration_fraction of the training
objects (split 0 of training/splits.py over the training objects, with the run's seed) are held
out of the fit from the start, and one temperature T is fitted to the final network's logits on
them. The checkpoint stores T; every probability it gives is sigmoid(logit / T). Per-epoch test
figures (train.eval_every_epoch) are of the plain sigmoid: T exists only after the last epoch.

On one machine a config and a seed give bit-identical weights (training/machine.py
reproducible_kernels: the config's thread count, deterministic algorithms on CPU; every random
draw from the seed); other CPUs may differ in the last bits, which the README states as a spread.

CUDA with bfloat16 autocast when a GPU is present (config train.device / train.amp), CPU
otherwise. Launched by torchrun (WORLD_SIZE > 1) it trains with DistributedDataParallel, each
rank on its share of every epoch (training/epochs.py); rank 0 evaluates and writes.
"""

import contextlib
import dataclasses as dc
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from drake_grasp import storage
from drake_grasp.dataset import Dataset
from drake_grasp.dataset.reader import require_same_sensors
from drake_grasp.locking import output_lock
from drake_grasp.variants import network
from training import checkpoint as checkpoint_file
from training.calibration import calibration_record
from training.config import Config
from training.dataset import GraspDataset, valid_trials
from training.epochs import rank_loader, recalibrate_batchnorm, run_epoch, seeded_model, shared_resize_cache
from training.evaluate import evaluate_trials
from training.frozen import train_frozen
from training.machine import (
    end_processes,
    machine_record,
    reproducible_kernels,
    select_device,
    start_processes,
    writes_here,
)
from training.models import VARIANTS, GraspNet
from training.splits import object_splits
from training.tensorboard_log import RunLog
from training.trunk_cache import TrunkCache

CHECKPOINT = checkpoint_file.FILE
METRICS = "metrics.json"


def save_checkpoint(path, model, *, variant: str, config: Config, seed: int, train_trials, extra=None,
                    temperature: float = 1.0):
    """`temperature`: what the network's logits are divided by before the sigmoid (its calibration)."""
    module = model.module if hasattr(model, "module") else model
    meta = {"variant": variant, "config": config.to_dict(), "seed": seed,
            "train_trials": np.asarray(train_trials).tolist(), **(extra or {}), "temperature": float(temperature)}
    checkpoint_file.write(path, module.state_dict(), meta)


def load_checkpoint(path, device="cpu") -> tuple:
    """(model in eval mode on `device`, its Config, the checkpoint's metadata with its weights
    under "model" and its calibration temperature under "temperature": 1 for a checkpoint
    written before calibration existed, said on stderr). Never needs the ImageNet file the model
    may have started from: the saved weights replace them. CheckpointError (naming the file) for
    anything that is not a sound checkpoint of this version; nothing in the file is ever executed."""
    state, meta = checkpoint_file.read(path)
    meta = {**meta, "temperature": checkpoint_file.temperature(meta, path)}
    try:
        config = Config.from_dict(meta["config"])
    except ValueError as error:
        raise checkpoint_file.CheckpointError(f"{path}: its config does not load here ({error})") from None
    try:
        network(meta["variant"])  # a Table 1 network or a regrasp model
    except ValueError as error:
        raise checkpoint_file.CheckpointError(f"{path}: {error}") from None
    model = GraspNet(meta["variant"], dc.replace(config.model, weights="none"))
    try:
        model.load_state_dict(state)
    except RuntimeError as error:
        raise checkpoint_file.CheckpointError(f"{path}: its weights do not fit the {meta['variant']} network "
                                              f"({str(error).splitlines()[0]})") from None
    return model.to(device).eval(), config, {**meta, "model": state}


def train(*, data_dir, variant: str, out_dir, config: Config, train_trials=None, test_trials=None,
          seed=None, progress: bool = True, extra: dict = None, cache=None, test_data_dir=None,
          allow_mixed_sensors: bool = False, trunk_cache=None) -> dict:
    """Trains `variant` on `train_trials` (dataset indices; default every valid trial), tests on
    `test_trials` if given, and returns the metrics it wrote to out_dir/metrics.json. `cache`: a
    ResizedCache holding those trials; built in out_dir/resize_cache when the config asks for
    one and none is given. `test_data_dir`: another dataset the test trials come from (a model
    trained on simulated grasps tested on real ones, or the reverse); default data_dir.
    Shards and datasets of different sensor models (drake_grasp/sensor_models.py) are refused
    (SensorModelMismatch naming both) unless `allow_mixed_sensors`; the checkpoint records the
    training data's sensor models, which evaluation compares with the simulator's. `trunk_cache`:
    the folder of a trunk cache (training/trunk_cache.py) holding these trials, for frozen trunks
    (model.freeze_trunk: training/frozen.py trains the heads); built in out_dir when none is given."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown model {variant!r} (known: {', '.join(VARIANTS)})")
    for directory in {data_dir, test_data_dir or data_dir}:
        require_inputs(Dataset(directory), variant)
    train_store = Dataset(data_dir)
    require_same_sensors(train_store, Dataset(test_data_dir or data_dir), allow_mixed=allow_mixed_sensors)
    extra = {**(extra or {}), "sensor_models": train_store.sensor_models()}
    # Rank 0 writes (the other ranks of a torchrun launch only train): it holds the folder's lock.
    with output_lock(out_dir, "train") if writes_here() else contextlib.nullcontext():
        return _train_with_threads(data_dir=data_dir, variant=variant, out_dir=out_dir, config=config,
                                   train_trials=train_trials, test_trials=test_trials, seed=seed,
                                   progress=progress, extra=extra, cache=cache, test_data_dir=test_data_dir,
                                   trunk_cache=trunk_cache)


def missing_inputs(store: Dataset, variant: str) -> list:
    """The inputs `variant` reads that the dataset does not record (the real dataset has no depth
    and no gripper pose, for instance)."""
    recorded = store.modalities()
    return [name for name in VARIANTS[variant] if name not in recorded]


def require_inputs(store: Dataset, variant: str) -> None:
    """Raises ValueError naming the missing_inputs, and what the dataset says it lacks."""
    missing = missing_inputs(store, variant)
    if missing:
        lacks = store.manifest.get("lacks")
        raise ValueError(f"{store.directory}: model {variant!r} reads {', '.join(missing)}, which this dataset "
                         f"does not record" + (f" ({lacks})" if lacks else ""))


def _train_with_threads(*, config, seed, out_dir, extra, **run):
    with reproducible_kernels(config.train, select_device(config.train.device)):
        extra = {**extra, "machine": machine_record()}
        try:
            return _train(config=config, seed=config.train.seed if seed is None else seed, out_dir=Path(out_dir),
                          extra=extra, **run)
        finally:
            end_processes()



@dc.dataclass(frozen=True)
class _Run:
    """What the steps of one training by epochs read."""

    variant: str
    config: Config
    seed: int
    data_dir: object  # the dataset the training trials index
    cache: object  # a resize cache (training/cache.py) holding trials of data_dir, or None
    test_trials: object  # None: no test set
    test_data_dir: object  # the dataset the test trials index when it is another; None: data_dir
    out_dir: Path
    device: torch.device
    rank: int  # in a torchrun launch (0 alone): rank 0 evaluates and writes, the others only train
    world: int  # the processes training together
    progress: bool

    @property
    def writes(self) -> bool:
        return self.rank == 0

    @property
    def tests(self) -> bool:
        return self.test_trials is not None and len(self.test_trials) > 0

    def evaluate_test(self, model, **options) -> dict:
        """evaluate_trials of `model` on the test trials."""
        separate = self.test_data_dir is not None  # a cache holds trials of data_dir only
        return evaluate_trials(_bare(model), self.variant, self.test_data_dir if separate else self.data_dir,
                               self.test_trials, self.config, self.device, None if separate else self.cache,
                               **options)


def _train(*, data_dir, variant, out_dir, config, train_trials, test_trials, seed, progress, extra, cache,
           test_data_dir, trunk_cache=None):
    if config.model.freeze_trunk:  # the heads of frozen trunks, on their cached outputs (in one process)
        return _train_heads(data_dir=data_dir, variant=variant, out_dir=out_dir, config=config,
                            train_trials=train_trials, test_trials=test_trials, seed=seed, progress=progress,
                            extra=extra, test_data_dir=test_data_dir, trunk_cache=trunk_cache)
    device = select_device(config.train.device)
    rank, world = start_processes(device)
    given_trials = _trials_to_fit(data_dir, train_trials)
    train_trials, calibration = calibration_split(Dataset(data_dir), given_trials, config.train, seed)
    if cache is None and config.data.resize_cache:
        tested_here = test_trials is not None and test_data_dir is None  # the test trials are data_dir's too
        every = np.concatenate([given_trials, test_trials]) if tested_here else given_trials
        cache = shared_resize_cache(data_dir, every, config.data, out_dir / "resize_cache", rank=rank, world=world,
                                    progress=progress)
    run = _Run(variant=variant, config=config, seed=seed, data_dir=data_dir, cache=cache, test_trials=test_trials,
               test_data_dir=test_data_dir, out_dir=out_dir, device=device, rank=rank, world=world, progress=progress)
    dataset = GraspDataset(data_dir, train_trials, VARIANTS[variant], config.data, train=True, seed=seed, cache=cache)
    loader = rank_loader(dataset, batch_size=config.train.batch_size, num_workers=config.data.num_workers, seed=seed,
                         device=device, rank=rank, world=world)
    model = seeded_model(variant, config.model, seed=seed, device=device, world=world)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.train.lr)
    metrics = _opening_metrics(run, model, train_trials, calibration, extra)
    if run.writes:
        _make_room(out_dir, model)
    board = RunLog(out_dir, enabled=run.writes)
    start = time.perf_counter()
    _run_epochs(run, model, loader, optimizer, metrics, board)
    if run.writes and config.train.bn_recalibration_batches:
        loader.sampler.set_epoch(config.train.epochs)  # fresh augmentations, the whole training set
        recalibrate_batchnorm(_bare(model), loader, device, config.train.bn_recalibration_batches, config.train.amp)
    metrics["train_seconds"] = time.perf_counter() - start
    if run.writes:
        temperature = _calibrate(run, model, metrics, calibration)
        if run.tests:
            _test(run, model, metrics, temperature)
        _save(run, model, metrics, train_trials, calibration, extra)
        board.final(metrics, config.train.epochs)
    board.close()
    return metrics


def _train_heads(*, data_dir, train_trials, trunk_cache, **run) -> dict:
    """The heads of frozen trunks (training/frozen.py), trained by rank 0 alone: the other ranks
    of a torchrun launch return at once, with no metrics."""
    if not writes_here():
        return {}
    return train_frozen(data_dir=data_dir, train_trials=_trials_to_fit(data_dir, train_trials),
                        trunk_cache=None if trunk_cache is None else TrunkCache(trunk_cache), **run)


def _trials_to_fit(data_dir, train_trials) -> np.ndarray:
    """`train_trials` (default every valid trial of data_dir) as int64 indices; none is an error."""
    if train_trials is None:
        train_trials = valid_trials(Dataset(data_dir))
    train_trials = np.asarray(train_trials, np.int64)
    if len(train_trials) == 0:
        raise ValueError(f"{data_dir}: no valid trials to train on")
    return train_trials


def _opening_metrics(run: _Run, model, train_trials, calibration: dict, extra) -> dict:
    """metrics.json as it starts, before the first epoch."""
    metrics = {"variant": run.variant, "seed": run.seed, "config": run.config.name, "device": str(run.device),
               "world_size": run.world, "train_trials": len(train_trials),
               "test_trials": None if run.test_trials is None else len(run.test_trials),
               "calibration": _without_indices(calibration), "parameters": sum(p.numel() for p in model.parameters()),
               "epochs": [], **(extra or {})}
    if run.test_data_dir is not None:
        metrics["test_data"] = str(run.test_data_dir)
    return metrics


def _make_room(out_dir: Path, model) -> None:
    """The output folder, with room for the checkpoint: said now, not after the training."""
    out_dir.mkdir(parents=True, exist_ok=True)
    weights = sum(t.numel() * t.element_size() for t in _bare(model).state_dict().values())
    storage.require_space(out_dir / CHECKPOINT, weights, "the trained weights")


def _run_epochs(run: _Run, model, loader, optimizer, metrics: dict, board) -> None:
    """train.epochs passes over the training set, each recorded in `metrics` and on `board`; rank
    0 tests after each with train.eval_every_epoch, and rewrites metrics.json."""
    epochs = run.config.train.epochs
    total_steps, step = epochs * len(loader), 0
    for epoch in range(epochs):
        loader.sampler.set_epoch(epoch)
        bar = tqdm(loader, desc=f"{run.variant} epoch {epoch + 1}/{epochs}", leave=False,
                   disable=not run.progress or not run.writes, unit="batch")
        record, step = run_epoch(model, bar, optimizer, run.config.train, run.device, first_step=step,
                                 total_steps=total_steps, progress=run.progress)
        record = {"epoch": epoch + 1, **record, "samples": record["samples"] * run.world,
                  "samples_per_s": record["samples_per_s"] * run.world}
        if run.writes and run.config.train.eval_every_epoch and run.tests:
            result = run.evaluate_test(model)
            record["test_accuracy"] = result["accuracy"]
            record["test_calibration_error"] = result["calibration_error"]
        metrics["epochs"].append(record)
        board.epoch(record)
        if run.writes:
            _write_json(run.out_dir / METRICS, metrics)


def _calibrate(run: _Run, model, metrics: dict, calibration: dict) -> float:
    """Fits the temperature on the held-out training trials (if any) into `calibration` and
    `metrics`; returns it."""
    if calibration["trials"]:
        calibration.update(fit_calibration(_bare(model), run.variant, run.data_dir, calibration["trial_indices"],
                                           run.config, run.device, run.cache))
    metrics["calibration"] = _without_indices(calibration)
    metrics["temperature"] = calibration["temperature"]
    return calibration["temperature"]


def _test(run: _Run, model, metrics: dict, temperature: float) -> None:
    """The final network's test figures, its probabilities calibrated, into `metrics`."""
    start = time.perf_counter()
    result = run.evaluate_test(model, temperature=temperature)
    record_test(metrics, result, time.perf_counter() - start)


def _save(run: _Run, model, metrics: dict, train_trials, calibration: dict, extra) -> None:
    """The checkpoint, then metrics.json: a metrics.json with a test accuracy always has its checkpoint."""
    save_checkpoint(run.out_dir / CHECKPOINT, model, variant=run.variant, config=run.config, seed=run.seed,
                    train_trials=train_trials, temperature=metrics["temperature"],
                    extra={"epochs_done": run.config.train.epochs, "calibration_trials": calibration["trial_indices"],
                           "calibration": metrics["calibration"], **(extra or {})})
    _write_json(run.out_dir / METRICS, metrics)


def _without_indices(calibration: dict) -> dict:
    """The calibration record as metrics.json holds it: the held-out trials counted, not listed."""
    return {key: value for key, value in calibration.items() if key != "trial_indices"}


TEST_FIGURES = ("calibration_error", "calibration_error_uncalibrated", "confident", "confident_uncalibrated")


def record_test(metrics: dict, result: dict, seconds: float) -> None:
    """A run's test figures (evaluate.summarise's `result`) into its metrics, as metrics.json holds them."""
    metrics["test_accuracy"] = result["accuracy"]
    for key in TEST_FIGURES:
        metrics[f"test_{key}"] = result[key]
    metrics["test_seconds"] = seconds
    metrics["test_predictions"] = {k: result[k] for k in ("trial_indices", "logits", "probabilities", "labels")}


def calibration_split(store: Dataset, trials: np.ndarray, train_config, seed: int) -> tuple:
    """(the trials the weights are fitted on, the calibration record). With train.calibration:
    temperature, the record holds the objects held out for the temperature ("objects") and their
    trials ("trial_indices", "trials"): split 0 of training/splits.py over the training objects,
    train_config.calibration_fraction of them, seeded with the run's seed (so each Table 1 split,
    trained with its own seed, holds out its own). With none, every trial is fitted and T = 1."""
    record = {"method": train_config.calibration, "fraction": None, "objects": [], "trial_indices": [],
              "trials": 0, "temperature": 1.0}
    if train_config.calibration == "none":
        return trials, record
    objects = np.unique(store.column("object_id")[trials])
    if len(objects) < 2:
        raise ValueError(f"train.calibration=temperature holds training objects out of the fit to calibrate on, "
                         f"but the {len(trials)} training trials are of {len(objects)} object; set "
                         f"train.calibration=none")
    split = object_splits(trials, store.column("object_id"), splits=1,
                          test_fraction=train_config.calibration_fraction, seed=seed)[0]
    record.update(fraction=train_config.calibration_fraction, objects=list(split.test_objects),
                  trial_indices=split.test_trials.tolist(), trials=len(split.test_trials))
    return split.train_trials, record


def fit_calibration(model, variant, data_dir, trials, config, device, cache=None) -> dict:
    """The temperature of `model` on `trials` (training/calibration.py calibrate: T = 1 and a
    "note" where those trials cannot tell it), and their calibration error before and after."""
    result = evaluate_trials(model, variant, data_dir, trials, config, device, cache)
    return calibration_record(result["logits"], result["labels"])


def _bare(model):
    return model.module if hasattr(model, "module") else model


def _write_json(path: Path, values: dict) -> None:
    storage.write_json(path, values, indent=1)
