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

On one machine a config and a seed give bit-identical weights (reproducible_kernels: the
config's thread count, deterministic algorithms on CPU; every random draw from the seed); other
CPUs may differ in the last bits, which the README states as a spread.

CUDA with bfloat16 autocast when a GPU is present (config train.device / train.amp), CPU
otherwise. Launched by torchrun (WORLD_SIZE > 1) it trains with DistributedDataParallel, each
rank on its share of every epoch; rank 0 evaluates and writes.
"""

import contextlib
import dataclasses as dc
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from drake_grasp import storage
from drake_grasp.dataset import Dataset
from drake_grasp.dataset.reader import require_same_sensors
from drake_grasp.locking import output_lock
from training import checkpoint as checkpoint_file
from training.cache import build_cache
from training.calibration import calibration_record
from training.config import Config
from training.dataset import GraspDataset, make_loader, valid_trials
from training.evaluate import autocast, evaluate_trials, to_device
from training.frozen import train_frozen
from training.models import VARIANTS, GraspNet
from training.splits import object_splits
from training.tensorboard_log import RunLog
from training.trunk_cache import TrunkCache

CHECKPOINT = checkpoint_file.FILE
METRICS = "metrics.json"


def lr_at(step: int, total_steps: int, *, lr: float, decay_at: float = 0.5, factor: float = 0.1) -> float:
    """The learning rate for optimiser step `step` of `total_steps`: `lr`, then `lr * factor`
    from step decay_at * total_steps on."""
    return lr * factor if step >= decay_at * total_steps else lr


def select_device(name: str) -> torch.device:
    if name == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("config train.device is cuda but no CUDA device is available")
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and "LOCAL_RANK" in os.environ:
        return torch.device("cuda", int(os.environ["LOCAL_RANK"]))
    return torch.device(name)


def _distributed(device: torch.device) -> tuple:
    """(rank, world size); starts the process group when launched by torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not torch.distributed.is_initialized():
        torch.distributed.init_process_group("nccl" if device.type == "cuda" else "gloo")
    return (torch.distributed.get_rank(), world) if world > 1 else (0, 1)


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
    if meta["variant"] not in VARIANTS:
        raise checkpoint_file.CheckpointError(f"{path}: unknown model {meta['variant']!r} "
                                              f"(known: {', '.join(VARIANTS)})")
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
    writer = int(os.environ.get("RANK", "0")) == 0
    with output_lock(out_dir, "train") if writer else contextlib.nullcontext():
        return _train_with_threads(data_dir=data_dir, variant=variant, out_dir=out_dir, config=config,
                                   train_trials=train_trials, test_trials=test_trials, seed=seed,
                                   progress=progress, extra=extra, cache=cache, test_data_dir=test_data_dir,
                                   trunk_cache=trunk_cache)


def _train_with_threads(*, data_dir, variant, out_dir, config, train_trials, test_trials, seed, progress, extra,
                        cache, test_data_dir, trunk_cache):
    with reproducible_kernels(config.train, select_device(config.train.device)):
        extra = {**extra, "machine": machine_record()}
        try:
            return _train(data_dir=data_dir, variant=variant, out_dir=Path(out_dir), config=config,
                          train_trials=train_trials, test_trials=test_trials,
                          seed=config.train.seed if seed is None else seed, progress=progress, extra=extra,
                          cache=cache, test_data_dir=test_data_dir, trunk_cache=trunk_cache)
        finally:
            if int(os.environ.get("WORLD_SIZE", "1")) > 1 and torch.distributed.is_initialized():
                torch.distributed.destroy_process_group()


@contextlib.contextmanager
def reproducible_kernels(train_config, device: torch.device):
    """For the training: the config's intra-op thread count; on CPU, torch's deterministic
    algorithms (every op the networks use has one; an op without would raise, naming itself).
    The process's settings are restored afterwards.
    One machine, one config and one seed then give bit-identical weights whatever else runs;
    another CPU may pick other oneDNN/MKL kernels (docs/decisions.md, "Reproducible training
    (issue 15)", measures the spread)."""
    threads, deterministic = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    if train_config.threads:
        torch.set_num_threads(train_config.threads)
    if device.type == "cpu":
        torch.use_deterministic_algorithms(True)
    try:
        yield
    finally:
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(deterministic)


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo on Linux, else platform.processor())."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass  # not Linux
    return platform.processor() or platform.machine()


def machine_record() -> dict:
    """Where a run trained, for its metrics.json: what its floating-point sums depend on."""
    return {"torch": torch.__version__, "threads": torch.get_num_threads(), "cpu": cpu_model(),
            "cpus": os.cpu_count(), "deterministic_algorithms": torch.are_deterministic_algorithms_enabled(),
            "mkldnn": torch.backends.mkldnn.enabled, "platform": platform.platform()}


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


def _train(*, data_dir, variant, out_dir, config, train_trials, test_trials, seed, progress, extra, cache,
           test_data_dir, trunk_cache=None):
    if config.model.freeze_trunk:  # the heads of frozen trunks, on their cached outputs (in one process)
        if int(os.environ.get("RANK", "0")) != 0:
            return {}  # a torchrun launch: rank 0 trains the heads alone (training/frozen.py)
        if train_trials is None:
            train_trials = valid_trials(Dataset(data_dir))
        if len(train_trials) == 0:
            raise ValueError(f"{data_dir}: no valid trials to train on")
        return train_frozen(data_dir=data_dir, variant=variant, out_dir=out_dir, config=config,
                            train_trials=np.asarray(train_trials, np.int64), test_trials=test_trials, seed=seed,
                            progress=progress, extra=extra, test_data_dir=test_data_dir,
                            trunk_cache=None if trunk_cache is None else TrunkCache(trunk_cache))
    device = select_device(config.train.device)
    rank, world = _distributed(device)
    if train_trials is None:
        train_trials = valid_trials(Dataset(data_dir))
    train_trials = np.asarray(train_trials, np.int64)
    if len(train_trials) == 0:
        raise ValueError(f"{data_dir}: no valid trials to train on")
    given_trials = train_trials
    train_trials, calibration = calibration_split(Dataset(data_dir), train_trials, config.train, seed)

    separate_test = test_data_dir is not None  # the test trials index another dataset
    test_dir = test_data_dir if separate_test else data_dir
    if cache is None and config.data.resize_cache:
        every = given_trials if test_trials is None or separate_test else np.concatenate([given_trials, test_trials])
        if rank == 0:
            cache = build_cache(data_dir, every, config.data, out_dir / "resize_cache",
                                num_workers=config.data.num_workers, progress=progress)
        if world > 1:  # the other ranks open what rank 0 wrote
            torch.distributed.barrier()
            cache = build_cache(data_dir, every, config.data, out_dir / "resize_cache", progress=False)
    test_cache = None if separate_test else cache  # a cache holds trials of data_dir only
    dataset = GraspDataset(data_dir, train_trials, VARIANTS[variant], config.data, train=True, seed=seed,
                           cache=cache)
    batch_size = config.train.batch_size
    loader = make_loader(dataset, batch_size=batch_size, shuffle=True, seed=seed,
                         num_workers=config.data.num_workers, pin_memory=device.type == "cuda",
                         rank=rank, world_size=world, drop_last=len(dataset) > batch_size * world)
    with torch.random.fork_rng(devices=[]):  # the initial weights from the seed; the global generator untouched
        torch.manual_seed(seed)
        model = GraspNet(variant, config.model).to(device)
    if device.type == "cuda":
        model = model.to(memory_format=torch.channels_last)
    if world > 1:
        model = nn.parallel.DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.train.lr)
    total_steps = config.train.epochs * len(loader)

    metrics = {"variant": variant, "seed": seed, "config": config.name, "device": str(device), "world_size": world,
               "train_trials": len(train_trials), "test_trials": None if test_trials is None else len(test_trials),
               "calibration": {key: value for key, value in calibration.items() if key != "trial_indices"},
               "parameters": sum(p.numel() for p in model.parameters()), "epochs": [], **(extra or {})}
    if separate_test:
        metrics["test_data"] = str(test_data_dir)
    if rank == 0:
        out_dir.mkdir(parents=True, exist_ok=True)
        # The checkpoint must fit when training ends: say so now, not after the training.
        weights = sum(t.numel() * t.element_size() for t in _bare(model).state_dict().values())
        storage.require_space(out_dir / CHECKPOINT, weights, "the trained weights")
    board = RunLog(out_dir, enabled=rank == 0)
    start, step = time.perf_counter(), 0
    for epoch in range(config.train.epochs):
        loader.sampler.set_epoch(epoch)
        bar = tqdm(loader, desc=f"{variant} epoch {epoch + 1}/{config.train.epochs}", leave=False,
                   disable=not progress or rank != 0, unit="batch")
        record, step = run_epoch(model, bar, optimizer, config.train, device, first_step=step,
                                 total_steps=total_steps, progress=progress)
        record = {"epoch": epoch + 1, **record, "samples": record["samples"] * world,
                  "samples_per_s": record["samples_per_s"] * world}
        if rank == 0 and config.train.eval_every_epoch and test_trials is not None and len(test_trials):
            result = evaluate_trials(_bare(model), variant, test_dir, test_trials, config, device, test_cache)
            record["test_accuracy"] = result["accuracy"]
            record["test_calibration_error"] = result["calibration_error"]
        metrics["epochs"].append(record)
        board.epoch(record)
        if rank == 0:
            _write_json(out_dir / METRICS, metrics)
    if rank == 0 and config.train.bn_recalibration_batches:
        loader.sampler.set_epoch(config.train.epochs)  # fresh augmentations, the whole training set
        recalibrate_batchnorm(_bare(model), loader, device, config.train.bn_recalibration_batches, config.train.amp)
    metrics["train_seconds"] = time.perf_counter() - start
    if rank == 0:
        if calibration["trials"]:
            calibration.update(fit_calibration(_bare(model), variant, data_dir, calibration["trial_indices"], config,
                                               device, cache))
        temperature = calibration["temperature"]
        metrics["calibration"] = {key: value for key, value in calibration.items() if key != "trial_indices"}
        metrics["temperature"] = temperature
        if test_trials is not None and len(test_trials):
            eval_start = time.perf_counter()
            result = evaluate_trials(_bare(model), variant, test_dir, test_trials, config, device, test_cache,
                                     temperature=temperature)
            record_test(metrics, result, time.perf_counter() - eval_start)
        save_checkpoint(out_dir / CHECKPOINT, model, variant=variant, config=config, seed=seed,
                        train_trials=train_trials, temperature=temperature,
                        extra={"epochs_done": config.train.epochs, "calibration_trials": calibration["trial_indices"],
                               "calibration": metrics["calibration"], **(extra or {})})
        _write_json(out_dir / METRICS, metrics)
        board.final(metrics, config.train.epochs)
    board.close()
    return metrics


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


def run_epoch(model, batches, optimizer, train_config, device, *, first_step: int, total_steps: int,
              progress: bool = False) -> tuple:
    """One pass over `batches` (a loader, or a tqdm around one); returns (metrics, next step)."""
    loss_fn = nn.BCEWithLogitsLoss()
    model.train()
    start, step = time.perf_counter(), first_step
    loss_sum, correct, seen = 0.0, 0, 0
    for batch in batches:
        for group in optimizer.param_groups:
            group["lr"] = lr_at(step, total_steps, lr=train_config.lr, decay_at=train_config.lr_decay_at,
                                factor=train_config.lr_decay_factor)
        batch = to_device(batch, device)
        with autocast(device, train_config.amp):
            logits = model(batch)  # (B,)
            loss = loss_fn(logits.float(), batch["label"])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        step += 1
        n = len(batch["label"])
        loss_sum += loss.detach() * n  # on the device: no synchronisation per step
        correct += ((logits.detach() >= 0) == (batch["label"] >= 0.5)).sum()
        seen += n
        if progress and step % 10 == 0 and hasattr(batches, "set_postfix"):
            batches.set_postfix(loss=f"{float(loss_sum) / seen:.3f}", acc=f"{int(correct) / seen:.3f}")
    seconds = time.perf_counter() - start
    return {"lr": optimizer.param_groups[0]["lr"], "loss": float(loss_sum) / max(seen, 1),
            "train_accuracy_running": int(correct) / max(seen, 1), "samples": seen, "seconds": seconds,
            "samples_per_s": seen / seconds if seconds else 0.0}, step


@torch.no_grad()
def recalibrate_batchnorm(model, loader, device, max_batches: int, amp: bool = False) -> None:
    """Re-estimates every BatchNorm's running mean and variance with the final weights, as the
    plain average over up to `max_batches` training batches ("precise BN"). The running averages
    kept during training trail the weights: on small datasets (tens of steps) evaluation-mode
    predictions can collapse to one class although training-mode ones are right."""
    norms = [m for m in model.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)]
    if not norms:
        return
    momenta = [m.momentum for m in norms]
    for m in norms:
        m.reset_running_stats()
        m.momentum = None  # cumulative average
    was_training = model.training
    model.train()
    for count, batch in enumerate(loader):
        if count == max_batches:
            break
        with autocast(device, amp):
            model(to_device(batch, device))
    for m, momentum in zip(norms, momenta):
        m.momentum = momentum
    model.train(was_training)


def _bare(model):
    return model.module if hasattr(model, "module") else model


def _write_json(path: Path, values: dict) -> None:
    storage.write_json(path, values, indent=1)
