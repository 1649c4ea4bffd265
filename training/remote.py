"""Training runs on Ray's nodes, which share no disk with the driver (issue 17).

    train_on_ray(jobs, launcher, backend)

Each job (train()'s keyword arguments, training/launch.py) becomes one Ray task, so the runs of
Table 1's splits, and the two retrained networks, go to whichever nodes have a free CPU. The
dataset travels once through Ray's object store (its manifest and shards, as bytes); each worker
writes it into a folder of its own, trains there with `launcher` (in this process, or torchrun's
N processes on that node), and returns the run's files as bytes. Only the driver writes them,
into the job's `out_dir`, metrics last, so a run is finished on the driver exactly when it would
be after a local run. A worker that dies costs its run, which Ray retries (drake_grasp/pool.py).
The runs see the same trials, config and seed as local ones; the resize cache is not sent (each
run reads and resizes its trials itself, which gives the same inputs: training/cache.py).
"""

import dataclasses as dc
import shutil
import tempfile
from pathlib import Path

from drake_grasp import storage
from drake_grasp.dataset.schema import read_manifest
from drake_grasp.pool import Backend, connect_ray, run_tasks
from training.config import threads_per_job
from training.launch import JOB_FILE, TrainLauncher, job_from_data, job_to_data, launch
from training.train import METRICS

NOT_RETURNED = ("resize_cache", JOB_FILE)  # the node's own cache and torchrun job file stay there
_received = {}  # in a worker: the dataset's local folder
# What a run asks Ray for besides its GPUs. One CPU (the run's one thread, _one_thread_unless_set).
# SPREAD: runs go to different nodes where there are free ones, rather than packing one node.
# max_calls=1: the worker process ends with its run, so its memory (and GPU memory, as Ray
# does for GPU tasks by default) is given back, and a queued run cannot reuse the process of a
# run just finished on a busy node while another node is free and still starting its worker.
RUN_RESOURCES = {"num_cpus": 1, "max_calls": 1, "scheduling_strategy": "SPREAD"}


def dataset_files(data_dir) -> dict:
    """The files a Dataset opens (the manifest and every shard it lists), as bytes by name."""
    data_dir = Path(data_dir)
    names = ["manifest.json"] + sorted(entry["file"] for entry in read_manifest(data_dir)["shards"].values())
    return {name: (data_dir / name).read_bytes() for name in names}


def _receive_dataset(files: dict) -> None:
    """A worker's initializer: the dataset written once into a folder of its own."""
    folder = Path(tempfile.mkdtemp(prefix="drake-grasp-dataset-"))
    for name, data in files.items():
        (folder / name).write_bytes(data)
    _received["data_dir"] = folder


def _train_here(task) -> dict:
    """One job on this node: its run's files (path relative to the run -> bytes)."""
    job_data, launcher = task
    out = Path(tempfile.mkdtemp(prefix="drake-grasp-run-"))
    try:
        job = job_from_data({**job_data, "data_dir": str(_received["data_dir"]), "out_dir": str(out), "cache": None})
        launch(job, TrainLauncher(*launcher), progress=False)
        return {"out_dir": job_data["out_dir"], "variant": job_data["variant"], "node": _node(),
                "files": {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*"))
                          if p.is_file() and p.relative_to(out).parts[0] not in NOT_RETURNED}}
    finally:
        shutil.rmtree(out, ignore_errors=True)


def _node() -> str:
    import ray

    return ray.get_runtime_context().get_node_id()


def train_on_ray(jobs: list, launcher: TrainLauncher, backend: Backend, *, workers: int = 1,
                 progress: bool = True) -> None:
    """Trains every job (all on one dataset) on Ray's nodes; the driver writes each run."""
    if not jobs:
        return
    data_dirs = {str(job["data_dir"]) for job in jobs}
    if len(data_dirs) != 1:
        raise ValueError(f"train_on_ray: the jobs read {len(data_dirs)} datasets; give it one")
    # A task holds one CPU: a config that leaves the thread count to the machine gets one thread.
    tasks = [(job_to_data({**job, "cache": None, "config": _one_thread_unless_set(job["config"])}),
              (launcher.name, launcher.nproc_per_node)) for job in jobs]
    gpus = _gpus_per_run(jobs[0]["config"], launcher, connect_ray(workers, backend.address))
    if progress:
        print(f"training {len(jobs)} networks on {backend.describe()}"
              + (f", {gpus} GPUs each" if gpus else ""), flush=True)
    runs = run_tasks(_train_here, tasks, workers=workers, initializer=_receive_dataset,
                     initargs=(dataset_files(data_dirs.pop()),), backend=backend,
                     ray_resources=RUN_RESOURCES | {"num_gpus": gpus})
    for done, run in enumerate(runs, 1):
        out = Path(run["out_dir"])
        files = run["files"]
        for name in sorted(files, key=lambda name: name == METRICS):
            storage.write_bytes(out / name, files[name])
        if progress:
            print(f"[{done}/{len(jobs)}] {run['variant']} trained on node {run['node']}, written to {out}", flush=True)


def _gpus_per_run(config, launcher: TrainLauncher, ray) -> int:
    """GPUs a run asks Ray for: one per torchrun process where the run trains on CUDA (the config
    says cuda, or auto on a cluster that has GPUs), so each run waits for a node with that many
    free; none on CPUs."""
    cuda = config.train.device == "cuda" or (config.train.device == "auto" and ray.cluster_resources().get("GPU", 0))
    return launcher.world_size if cuda else 0


def _one_thread_unless_set(config):
    return dc.replace(config, train=dc.replace(config.train, threads=threads_per_job(config.train, 1, 1)))
