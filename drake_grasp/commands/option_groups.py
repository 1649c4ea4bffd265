"""The option groups two commands share, each written once: a training run's (`train` and
`table1`) and a grasp-selection run's (`evaluate` and `table2`). Options of many commands are in
options.py; the few only these groups take are defined here (GROUP_OPTIONS), in the same form.
"""

from drake_grasp.commands.options import add_option, add_options

GROUP_OPTIONS = {
    # train, table1, evaluate and table2 (drake_grasp/sensor_models.py).
    "allow-mixed-sensors": dict(action="store_true",
                                help="use data (or a model) made by different sensor-model versions together "
                                     "(refused by default: their images are not comparable)"),
    # evaluate and table2.
    "trials-per-object": dict(type=int, default=10, help="trials per object (default 10, the paper's)"),
    "no-reobserve": dict(action="store_true",
                         help="keep the Ta cylinder fit for every closure instead of re-imaging the scene after "
                              "each rejected closure and re-fitting when the object moved (docs/decisions.md)"),
}


def add_training_options(parser) -> None:
    """The options `train` and `table1` share: the dataset, the output and the training config."""
    add_options(parser, "data", "out", "config", "set", "quiet")
    _add_group_options(parser, "allow-mixed-sensors")


def add_selection_options(parser) -> None:
    """The options `evaluate` and `table2` share: what is grasped, how, and where it goes."""
    add_option(parser, "objects", default="heldout")
    _add_group_options(parser, "trials-per-object")
    add_options(parser, "out", "workers", "backend", "ray-address")
    add_option(parser, "seed", help="placements and proposals; the same seed pairs schemes trial by trial "
                                    "(default %(default)s)")
    add_options(parser, "threshold", "max-attempts", "device", "scenario", "no-progress")
    _add_group_options(parser, "allow-mixed-sensors", "no-reobserve")


def _add_group_options(parser, *names: str) -> None:
    for name in names:
        parser.add_argument(f"--{name}", **GROUP_OPTIONS[name])
