"""`drake-grasp study`: the paper end to end (issue 8).

    drake-grasp study [--scale small|paper|smoke] [--out DIR] [--workers K] [--redo STAGE]
                      [--train-config cpu|gpu|FILE] [--set key=value ...] [--device cpu|cuda]
                      [--backend local|ray] [--ray-address ADDR] [--train-launcher local|torchrun]
                      [--nproc-per-node N] [--gelsight-sensor NAME_OR_FILE] [--regrasp | --no-regrasp]
"""

import argparse
from pathlib import Path

from drake_grasp.commands import command_parser
from drake_grasp.commands.options import add_option, add_options, backend_of, check_workers, launcher_of
from studies.reproduction.scales import SCALES

# What the command runs is imported inside it: the CLI imports every command module to build its
# parser, and `drake-grasp --help` should not wait for torch and the simulation.


def register(subparsers):
    parser = command_parser(subparsers, "study", run=run,
                            summary="the whole study: collect, Table 1, retrain, Table 2, figures, report.md")
    parser.add_argument("--scale", default="small", choices=list(SCALES),
                        help="how big a study (studies/reproduction/scales.py; default small, ~40 min on 2 cores)")
    add_option(parser, "out", required=False, default=None, help="output folder (default study-<scale>)")
    add_option(parser, "workers")
    parser.add_argument("--redo", default=None, help="discard this stage and all later ones, then run them "
                                                     "(collect, table1, train, table2, figures; with --regrasp also "
                                                     "regrasp_collect, regrasp_train)")
    parser.add_argument("--train-config", default=None, help="training preset or YAML instead of the scale's")
    add_option(parser, "set")
    add_option(parser, "device", help="where Table 2 runs the models: cpu | cuda | auto (default %(default)s)")
    add_options(parser, "backend", "ray-address")
    add_options(parser, "train-launcher", "nproc-per-node")
    parser.add_argument("--gelsight-sensor", default="hand-set", metavar="NAME_OR_FILE",
                        help="the GelSight sensor on both fingers, in collection and Table 2: hand-set (default), "
                             "taxim-ball-4mm (calibrated on real ball presses), or a file of `drake-grasp gelsight "
                             "calibrate`; another sensor is another dataset (another study folder)")
    parser.add_argument("--regrasp", action=argparse.BooleanOptionalAction, default=None,
                        help="regrasping (issue 32): regrasp trials paired with the collection's, the regrasp "
                             "models, and their policy in Table 2 (default: the scale's; on at paper, off at small)")
    add_option(parser, "no-progress")


def run(args) -> int:
    """Collects the dataset on the training objects, runs Table 1 by object-wise 5-fold
    cross-validation, retrains the vision and tactile + vision networks on every object, runs
    Table 2 on the 12 held-out objects (each model under its calibrated probability and the
    paper's plain sigmoid), draws the figures and writes report.md beside the paper's numbers. Stage by
    stage: rerun the same command after an interruption and it continues; a stage made from other
    inputs is an error until --redo."""
    from studies.reproduction.pipeline import StudyOptions, run_study
    from studies.reproduction.scales import get_scale

    check_workers(args.workers)
    scale = get_scale(args.scale)
    options = StudyOptions(out=Path(args.out or f"study-{scale.name}"), scale=scale, workers=args.workers,
                           train_config=args.train_config, train_overrides=tuple(args.set), device=args.device,
                           redo=args.redo, progress=not args.no_progress, backend=backend_of(args),
                           train_launcher=launcher_of(args), gelsight_sensor=args.gelsight_sensor,
                           regrasp=args.regrasp)
    try:
        run_study(options)
    except KeyboardInterrupt:
        print(f"\nstudy interrupted; run the same command again to continue from where it stopped "
              f"({options.out})", flush=True)
        return 130
    return 0
