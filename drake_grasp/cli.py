"""The `drake-grasp` console script: one parser, one module per subcommand.

Each module in COMMAND_MODULES (all in drake_grasp/commands/) exposes `register(subparsers)`,
which adds its parser and sets `func` (called with the parsed arguments; its return value is the
exit status). Every module is imported to build the parser, so each imports what its commands
run inside them, keeping `drake-grasp --help` fast.
"""

import argparse
import importlib
import sys

COMMAND_MODULES = [
    "drake_grasp.commands.grasp",
    "drake_grasp.commands.render",
    "drake_grasp.commands.gelsight",
    "drake_grasp.commands.objects",
    "drake_grasp.commands.collect",
    "drake_grasp.commands.dataset_tools",  # after collect: it adds to collect's `dataset` group
    "drake_grasp.commands.train",
    "drake_grasp.commands.evaluate",
    "drake_grasp.commands.replay",
    "drake_grasp.commands.study",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="drake-grasp",
        description="Simulated rerun of 'The Feeling of Success' (Calandra et al. 2017) in Drake.",
    )
    subparsers = parser.add_subparsers(dest="command", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError, RuntimeError) as error:  # DatasetError, StorageError: RuntimeErrors
        # User-facing problems (bad input, missing files, a full disk, a locked output folder)
        # get one clear line, not a traceback.
        print(f"drake-grasp {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
