"""Benchmark: `drake-grasp train` in 2 gloo processes through torchrun against 1 process, on CPU.

    nice -n 19 python benchmarks/bench_torchrun_accuracy.py [--seeds 5] [--trials 96] [--objects 8]
                                                           [--model tactile_vision] [--set KEY=VALUE ...]

Writes a synthetic dataset (training/synthetic.py), then trains --model on object-wise split 0
with the `tiny` config once per training seed (train.seed = 0, 1, ...), as one process and as two
(python -m torch.distributed.run --standalone --nproc-per-node 2 -m drake_grasp.cli train ...).
Two processes take a batch on each rank, so their weights differ from one process's; what must
hold is that the test accuracy stays within the run-to-run noise. Prints each seed's two test
accuracies, the mean and standard deviation over the seeds of each (the seed-to-seed spread is
the noise: one seed on one machine reproduces bit for bit), and the mean paired difference.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from training.synthetic import write_synthetic_dataset

TORCHRUN = [sys.executable, "-m", "torch.distributed.run", "--standalone"]


def train_accuracy(data: Path, out: Path, model: str, seed: int, processes: int, overrides: list) -> float:
    command = ["-m", "drake_grasp.cli", "train", "--data", str(data), "--model", model, "--out", str(out),
               "--config", "tiny", "--quiet", "--set", f"train.seed={seed}"]
    for override in overrides:
        command += ["--set", override]
    launcher = [sys.executable] if processes == 1 else TORCHRUN + [f"--nproc-per-node={processes}"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    subprocess.run(launcher + command, check=True, stdout=subprocess.DEVNULL, env=env)
    return json.loads((out / "metrics.json").read_text())["test_accuracy"]


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--trials", type=int, default=96)
    parser.add_argument("--objects", type=int, default=8)
    parser.add_argument("--model", default="tactile_vision")
    parser.add_argument("--set", action="append", default=[], help="a training config override (repeatable)")
    args = parser.parse_args()
    accuracies = {1: [], 2: []}
    with tempfile.TemporaryDirectory() as scratch:
        data = write_synthetic_dataset(Path(scratch) / "data", trials=args.trials, objects=args.objects, seed=5,
                                       rgb_shape=(45, 80), depth_shape=(27, 32), gelsight_shape=(60, 80),
                                       invalid_fraction=0.0)
        print(f"{args.model}, tiny config {' '.join(args.set)}, {args.trials} synthetic trials of {args.objects} "
              f"objects, split 0")
        for seed in range(args.seeds):
            for processes in (1, 2):
                out = Path(scratch) / f"seed{seed}-p{processes}"
                accuracies[processes].append(train_accuracy(data, out, args.model, seed, processes, args.set))
            print(f"seed {seed}: 1 process {accuracies[1][-1]:.3f}, 2 processes {accuracies[2][-1]:.3f}", flush=True)
    for processes, values in accuracies.items():
        spread = statistics.stdev(values) if len(values) > 1 else 0.0
        print(f"{processes} process{'es' if processes > 1 else ''}: test accuracy {statistics.mean(values):.3f} "
              f"+- {spread:.3f} (standard deviation over {len(values)} seeds)")
    differences = [b - a for a, b in zip(accuracies[1], accuracies[2])]
    print(f"2 processes minus 1, paired by seed: mean {statistics.mean(differences):+.3f}, "
          f"largest {max(differences, key=abs):+.3f}")


if __name__ == "__main__":
    main()
