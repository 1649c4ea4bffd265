"""Where a training run computes: its device, its torchrun processes, its kernels, and the record
of the machine that metrics.json keeps (training/train.py).

On one machine a config and a seed give bit-identical weights (reproducible_kernels); other CPUs
may differ in the last bits, which the README states as a spread.
"""

import contextlib
import os
import platform
from pathlib import Path

import torch


def select_device(name: str) -> torch.device:
    if name == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("config train.device is cuda but no CUDA device is available")
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and "LOCAL_RANK" in os.environ:
        return torch.device("cuda", int(os.environ["LOCAL_RANK"]))
    return torch.device(name)


def writes_here() -> bool:
    """Whether this process writes the run's files: rank 0 of a torchrun launch (the others only
    train), or the only process."""
    return int(os.environ.get("RANK", "0")) == 0


def start_processes(device: torch.device) -> tuple:
    """(rank, world size); starts the process group when launched by torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not torch.distributed.is_initialized():
        torch.distributed.init_process_group("nccl" if device.type == "cuda" else "gloo")
    return (torch.distributed.get_rank(), world) if world > 1 else (0, 1)


def end_processes() -> None:
    """Ends the process group start_processes started, if any."""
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
