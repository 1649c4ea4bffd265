"""`drake-grasp train` and `drake-grasp table1` (issue 6): the training package's networks.

    drake-grasp train --data DIR --model tactile_vision --out RUN [--config cpu|gpu|FILE]
                      [--all-objects] [--split K] [--test-data DIR] [--set train.epochs=2 ...]
    drake-grasp train --data DIR --regrasp-data DIR --model regrasp_tactile_vision --out RUN [...]
    drake-grasp table1 --data DIR --out DIR [--config cpu|gpu|FILE] [--models a,b] [--set ...]
                       [--backend local|ray] [--ray-address ADDR] [--train-launcher local|torchrun]
                       [--nproc-per-node N]

--config defaults to `auto`: the gpu preset when CUDA is available, else the cpu preset.
With the cpu preset, table1 runs two trainings at once in spawned processes, so a script that
calls it must guard its entry point with `if __name__ == "__main__":` (the console script does).
"""

import json
from pathlib import Path

from drake_grasp.commands import command_parser
from drake_grasp.commands.option_groups import add_training_options
from drake_grasp.commands.options import add_options, backend_of, launcher_of
from drake_grasp.variants import REGRASP_NETWORKS
from training.variants import VARIANTS

# What the commands run is imported inside them: the CLI imports every command module to build
# its parser, and `drake-grasp --help` should not wait seconds for torch.


def register_train(subparsers):
    parser = command_parser(subparsers, "train", run=run_train,
                            summary="train one grasp-outcome network")
    add_training_options(parser)
    parser.add_argument("--model", required=True, choices=sorted(VARIANTS) + list(REGRASP_NETWORKS),
                        help="a Table 1 network, or a regrasp model (with --regrasp-data)")
    parser.add_argument("--all-objects", action="store_true",
                        help="train on every valid trial (no test set), as the paper did before its grasping test")
    parser.add_argument("--split", type=int, default=0, help="which object-wise split to hold out (default 0)")
    parser.add_argument("--test-data", metavar="DIR",
                        help="train on every valid trial of --data and test on every valid trial of this other "
                             "dataset (simulated -> real grasps, or the reverse)")
    parser.add_argument("--regrasp-data", metavar="DIR",
                        help="a regrasp model's regrasp trials (drake-grasp collect --regrasp), paired trial by "
                             "trial with --data collected with the same seed and shard size; trains on every "
                             "paired trial (issue 32)")


def register_table1(subparsers):
    parser = command_parser(subparsers, "table1", run=run_table1,
                            summary="reproduce Table 1: every model over object-wise splits")
    add_training_options(parser)
    parser.add_argument("--models", default=",".join(VARIANTS),
                        help=f"comma-separated networks to include (default all: {','.join(VARIANTS)})")
    add_options(parser, "backend", "ray-address", "train-launcher", "nproc-per-node")


def register(subparsers):
    """Both commands, for drake_grasp.cli's COMMAND_MODULES convention."""
    register_train(subparsers)
    register_table1(subparsers)


def _load(args):
    from training.config import load_config

    if not Path(args.data).is_dir():
        raise FileNotFoundError(f"--data {args.data}: no such folder")
    spec = args.config
    if spec == "auto":
        import torch

        spec = "gpu" if torch.cuda.is_available() else "cpu"
    return load_config(spec, args.set)


def run_train(args) -> int:
    """Trains one of the paper's Table 1 networks on an object-wise split of the dataset (default
    split 0), or on every object with --all-objects, and writes checkpoint.safetensors and metrics.json to
    --out."""
    from drake_grasp.dataset import Dataset
    from training.dataset import valid_trials
    from training.splits import evaluation_splits
    from training.train import train

    config = _load(args)
    if (args.model in REGRASP_NETWORKS) != bool(args.regrasp_data):
        raise ValueError("--regrasp-data goes with a regrasp model and a regrasp model needs it "
                         f"(regrasp models: {', '.join(REGRASP_NETWORKS)})")
    if args.regrasp_data:
        return _train_regrasp(args, config)
    store = Dataset(args.data)
    trials = valid_trials(store)
    if args.test_data:
        if not Path(args.test_data).is_dir():
            raise FileNotFoundError(f"--test-data {args.test_data}: no such folder")
        train_trials, extra = trials, {"split": "all-objects"}
        test_trials = valid_trials(Dataset(args.test_data))
    elif args.all_objects:
        train_trials, test_trials, extra = trials, None, {"split": "all-objects"}
    else:
        if not 0 <= args.split < config.evaluate.splits:
            raise ValueError(f"--split must be 0..{config.evaluate.splits - 1}, got {args.split}")
        splits = evaluation_splits(trials, store.column("object_id"), config.evaluate)
        split = splits[args.split]
        train_trials, test_trials, extra = split.train_trials, split.test_trials, {"split": split.summary()}
    metrics = train(data_dir=args.data, variant=args.model, out_dir=args.out, config=config,
                    train_trials=train_trials, test_trials=test_trials, progress=not args.quiet, extra=extra,
                    test_data_dir=args.test_data, allow_mixed_sensors=args.allow_mixed_sensors)
    summary = {key: metrics.get(key) for key in ("variant", "train_trials", "test_trials", "test_accuracy",
                                                 "test_calibration_error", "temperature", "train_seconds", "device")}
    summary["calibration_trials"] = metrics["calibration"]["trials"]  # held out of the fit for the temperature
    if args.test_data:
        summary["test_data"] = args.test_data
    print(json.dumps(summary))
    return 0


def _train_regrasp(args, config) -> int:
    from training.regrasp import train_regrasp

    if not Path(args.regrasp_data).is_dir():
        raise FileNotFoundError(f"--regrasp-data {args.regrasp_data}: no such folder")
    metrics = train_regrasp(plain_dir=args.data, regrasp_dir=args.regrasp_data, variant=args.model,
                            out_dir=args.out, config=config, progress=not args.quiet)
    summary = {key: metrics.get(key) for key in ("variant", "paired_trials", "fit_trials", "train_accuracy",
                                                 "temperature", "held_out", "train_seconds")}
    print(json.dumps(summary))
    return 0


def run_table1(args) -> int:
    """Trains and tests every Table 1 network over the config's object-wise splits (default 5-fold
    cross-validation, every object tested once), plus the indentation-feature SVM, the depth-geometry
    row, chance and the camera-visible reference rows, with paired comparisons; writes table1.md,
    table1.json, table1.png. Finished runs are reused, so an interrupted table resumes."""
    from training.table1 import run_table1 as run

    config = _load(args)
    networks = tuple(name.strip() for name in args.models.split(",") if name.strip())
    unknown = set(networks) - set(VARIANTS)
    if unknown:
        raise ValueError(f"--models: unknown {sorted(unknown)} (known: {', '.join(VARIANTS)})")
    result = run(data_dir=args.data, out_dir=args.out, config=config, networks=networks, progress=not args.quiet,
                 allow_mixed_sensors=args.allow_mixed_sensors, launcher=launcher_of(args), backend=backend_of(args))
    print((Path(args.out) / "table1.md").read_text(), end="")
    print(f"{result['seconds']:.0f} s; wrote {args.out}/table1.md, table1.json, table1.png")
    return 0
