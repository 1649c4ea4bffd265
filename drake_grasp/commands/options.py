"""The options several `drake-grasp` commands share, each defined once (OPTIONS).

A command adds them by name, where its help lists them, and may change a setting that is its own
(a default, or help that says what the option means there):

    add_options(parser, "workers", "scenario", "no-progress")
    add_option(parser, "out", help="dataset directory")

so a flag has one spelling, type and default in every command, and a default the library defines
(the grasp-selection threshold and cap) is taken from it rather than written again here.
"""

import os

from drake_grasp.plans import DEFAULT_MAX_ATTEMPTS, DEFAULT_THRESHOLD
from drake_grasp.pool import BACKENDS, Backend

# Light imports only: every command module imports this to build the parser, and `drake-grasp
# --help` must not load torch (tests/test_training_train.py checks it).

OPTIONS = {
    # Where a command's inputs and results are.
    "out": dict(required=True, help="output folder"),
    "data": dict(required=True, help="dataset folder (manifest.json + shards)"),
    "objects": dict(help="train | heldout | comma-separated object ids (default %(default)s)"),
    "scenario": dict(default=None, help="a scenario YAML to use instead of the defaults"),
    # How the work is spread and seeded.
    "workers": dict(type=int, default=os.cpu_count() or 1,
                    help="simulation processes (default: one per core); results do not depend on it"),
    "seed": dict(type=int, default=0, help="seed (default %(default)s)"),
    "backend": dict(choices=BACKENDS, default="local",
                    help="local: this machine's processes; ray: Ray's workers, on the cluster of --ray-address "
                         "(or $RAY_ADDRESS), else a local Ray (default %(default)s); results do not depend on it"),
    "ray-address": dict(default=None, metavar="ADDR",
                        help="the Ray cluster to join with --backend ray (`ray start --head` prints it; "
                             "default $RAY_ADDRESS); its nodes need this drake_grasp installed, not a shared disk"),
    "device": dict(default="cpu", help="where the models run: cpu | cuda | auto (default %(default)s)"),
    "train-launcher": dict(default="local", choices=("local", "torchrun"),
                           help="how the networks train: in this process (local), or each in --nproc-per-node "
                                "processes through torchrun (NCCL on GPUs, gloo on CPUs); with --backend ray, "
                                "each network on whichever node is free"),
    "nproc-per-node": dict(type=int, default=1,
                           help="torchrun's processes per network, one per GPU on a GPU machine (default 1)"),
    # Training configuration (training/config.py).
    "config": dict(default="auto", help="cpu, gpu, or a YAML file (see training/config.py); default auto: gpu "
                                        "when CUDA is available, else cpu"),
    "set": dict(action="append", default=[], metavar="KEY=VALUE",
                help="override one training config field, e.g. train.epochs=2 (repeatable)"),
    # Grasp selection (drake_grasp/plans.py).
    "threshold": dict(type=float, default=DEFAULT_THRESHOLD,
                      help="lift when the predicted success is at least this (default %(default)s, the paper's)"),
    "max-attempts": dict(type=int, default=DEFAULT_MAX_ATTEMPTS,
                         help="closures per trial before it counts as a failure (default %(default)s)"),
    # What a run shows. `train` and `table1` spell "no progress bars" --quiet, the others --no-progress.
    "no-progress": dict(action="store_true", help="no progress bars"),
    "quiet": dict(action="store_true", help="no progress bars"),
    "json": dict(action="store_true", help="print the result as JSON"),
    "meshcat": dict(action="store_true", help="watch it live in Meshcat (real time)"),
}


def add_option(parser, name: str, **changes):
    """Adds the shared option `--<name>` to `parser`, with `changes` replacing its settings."""
    return parser.add_argument(f"--{name}", **{**OPTIONS[name], **changes})


def add_options(parser, *names: str) -> None:
    """Adds the shared options `names`, in that order, as OPTIONS defines them."""
    for name in names:
        add_option(parser, name)


def check_workers(workers) -> None:
    """--workers must be positive: argparse takes 0 or a negative count as an int."""
    if workers is not None and workers <= 0:
        raise ValueError(f"--workers must be positive, got {workers}")


def launcher_of(args):
    """The training launcher of --train-launcher and --nproc-per-node (training/launch.py)."""
    from training.launch import TrainLauncher  # torch-free, but the training package: only when run

    return TrainLauncher(args.train_launcher, args.nproc_per_node)


def backend_of(args) -> Backend:
    """The pool backend of --backend and --ray-address (an address without --backend ray is an error)."""
    return Backend(args.backend, args.ray_address)
