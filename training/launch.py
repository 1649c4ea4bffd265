"""One training run in N processes through torchrun (DistributedDataParallel), for the study.

    metrics = launch(job, TrainLauncher("torchrun", nproc_per_node=2))

`job` holds train()'s keyword arguments (training/train.py). With the "local" launcher it is
train(**job) in this process, as before. With "torchrun" the job is written as data to
OUT/launch.json (the config as its dict, the trials as lists: nothing that runs code) and
`python -m torch.distributed.run --standalone --nproc-per-node N -m training.launch OUT/launch.json`
trains it: every rank reads the file, rank 0 writes the run (train.py), and this process returns
the metrics.json rank 0 wrote. train.py picks the process group's backend: NCCL on GPUs, gloo on
CPUs. A run in N processes takes batches of train.batch_size on each rank, so its weights are not
those of one process (the README states the measured difference in test accuracy).
"""

import dataclasses as dc
import functools
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from drake_grasp import storage
from drake_grasp.pool import run_tasks
from training.config import threads_per_job

LAUNCHERS = ("local", "torchrun")
JOB_FILE = "launch.json"


@dc.dataclass(frozen=True)
class TrainLauncher:
    name: str = "local"  # local: in this process; torchrun: nproc_per_node processes on this machine
    nproc_per_node: int = 1

    def __post_init__(self):
        if self.name not in LAUNCHERS:
            raise ValueError(f"--train-launcher must be one of {', '.join(LAUNCHERS)}, got {self.name!r}")
        if self.nproc_per_node < 1:
            raise ValueError(f"--nproc-per-node must be positive, got {self.nproc_per_node}")

    @property
    def world_size(self) -> int:
        return self.nproc_per_node if self.name == "torchrun" else 1


IN_PROCESS = TrainLauncher()  # the default: train() in the calling process, as before torchrun


def launch(job: dict, launcher: TrainLauncher, *, progress: bool = True) -> dict:
    """Trains `job` (train()'s keyword arguments; `cache` a ResizedCache or None) with `launcher`;
    returns the run's metrics."""
    from training.train import METRICS, train

    if launcher.name == "local":
        return train(**job, progress=progress)
    out = Path(job["out_dir"])
    storage.write_json(out / JOB_FILE, job_to_data(job), indent=1)
    command = [sys.executable, "-m", "torch.distributed.run", "--standalone",
               f"--nproc-per-node={launcher.nproc_per_node}", "-m", "training.launch", str(out / JOB_FILE)]
    if not progress:
        command.append("--quiet")
    done = subprocess.run(command, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    if done.returncode != 0:
        raise RuntimeError(f"torchrun training of {job['variant']} into {out} failed (exit {done.returncode}); "
                           f"its ranks' errors are printed above")
    return json.loads((out / METRICS).read_text())


def job_label(job: dict) -> str:
    """'vision split 2' for a Table 1 split's run, 'vision (all-objects)' for a retraining."""
    split = job.get("extra", {}).get("split")
    return f"{job['variant']} split {split['split']}" if isinstance(split, dict) else f"{job['variant']} ({split})"


def _run_job(job: dict, cache_dir, progress: bool, launcher: TrainLauncher = IN_PROCESS) -> str:
    from training.cache import ResizedCache  # imports torch: only where a run starts

    if progress:
        print(f"training {job_label(job)} on {len(job['train_trials'])} trials", flush=True)
    cache = None if cache_dir is None else ResizedCache(cache_dir)
    metrics = launch({**job, "cache": cache}, launcher, progress=progress)
    accuracy = metrics.get("test_accuracy")
    return job_label(job) + ("" if accuracy is None else f": test accuracy {accuracy:.3f}")


def run_jobs(jobs: list, config, *, cache_dir, progress: bool, launcher: TrainLauncher = IN_PROCESS) -> None:
    """Training runs (launch()'s jobs, without their cache: `cache_dir` is the ResizedCache
    folder they share, or None), one after another, or config.evaluate.jobs at a time in spawned
    processes that share the cores (each with config.train.threads torch threads, or cores / jobs
    when that is 0; loading in-process). A run's weights do not depend on which: the thread count
    is the config's and the augmentation is seeded per item (training/dataset.py). With torchrun,
    one after another, each in its N processes."""
    if launcher.name == "torchrun":
        for job in jobs:
            _run_job(job, cache_dir, progress, launcher)
        return
    together = config.evaluate.jobs > 1 and len(jobs) > 1
    if together:
        threads = threads_per_job(config.train, config.evaluate.jobs, os.cpu_count() or 1)
        workers = 0 if cache_dir is not None else config.data.num_workers
        for job in jobs:
            job["config"] = dc.replace(job["config"], train=dc.replace(job["config"].train, threads=threads),
                                       data=dc.replace(job["config"].data, num_workers=workers))
    # Runs side by side print one line each as they finish, not their interleaved progress bars.
    run = functools.partial(_run_job, cache_dir=cache_dir, progress=progress and not together)
    for done, line in enumerate(run_tasks(run, jobs, workers=config.evaluate.jobs if together else 1), 1):
        if progress and together:
            print(f"[{done}/{len(jobs)}] {line}", flush=True)


def job_to_data(job: dict) -> dict:
    """train()'s keyword arguments as JSON values (trials as lists, the config as its dict, the
    cache as its folder)."""
    data = {}
    for key, value in job.items():
        if key == "config":
            value = value.to_dict()
        elif key == "cache":
            value = None if value is None else str(value.folder)
        elif isinstance(value, np.ndarray):
            value = value.tolist()
        elif isinstance(value, Path):
            value = str(value)
        data[key] = value
    return data


def job_from_data(data: dict) -> dict:
    """The inverse of job_to_data."""
    from training.cache import ResizedCache
    from training.config import Config

    job = dict(data)
    job["config"] = Config.from_dict(data["config"])
    job["cache"] = None if data.get("cache") is None else ResizedCache(data["cache"])
    for key in ("train_trials", "test_trials"):
        if job.get(key) is not None:
            job[key] = np.asarray(job[key], np.int64)
    return job


def main(argv=None) -> int:
    """What each torchrun rank runs: the job of the JSON file given."""
    argv = sys.argv[1:] if argv is None else argv
    from training.train import train

    data = json.loads(Path(argv[0]).read_text())
    train(**job_from_data(data), progress="--quiet" not in argv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
