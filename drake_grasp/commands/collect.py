"""`drake-grasp collect`: the paper's automated data collection, sharded, parallel, resumable."""

import json

from drake_grasp.commands import command_parser
from drake_grasp.commands.options import add_option, add_options, backend_of, check_workers

# What the commands run is imported inside them: the CLI imports every command module to build
# its parser, and `drake-grasp --help` should not wait for pydrake and the object library.


def register(subparsers):
    parser = command_parser(subparsers, "collect", run=run_collect,
                            summary="simulate data-collection trials into a sharded HDF5 dataset")
    add_option(parser, "objects", default="train")
    parser.add_argument("--trials", type=int, required=True, help="number of trials")
    add_option(parser, "workers")
    add_option(parser, "out", help="dataset directory")
    add_option(parser, "seed", help="dataset seed (default %(default)s)")
    add_options(parser, "backend", "ray-address")
    parser.add_argument("--shard-size", type=int, default=None, help="trials per shard (default 16)")
    parser.add_argument("--regrasp", action="store_true",
                        help="regrasp trials: each trial's grasp observed at Tb and released, then adjusted in its "
                             "gripper frame and lifted; the dataset stores the adjustment (issue 32)")
    add_options(parser, "scenario", "no-progress")

    dataset = command_parser(subparsers, "dataset", summary="inspect a collected dataset")
    dataset_sub = dataset.add_subparsers(dest="dataset_command", required=True)
    dataset.subcommands = dataset_sub  # drake_grasp/commands/dataset_tools.py adds show, export, import-real
    info = command_parser(dataset_sub, "info", summary="trials, success rate, per object, invalid reasons, gel wear",
                          run=run_dataset_info)
    info.add_argument("directory", help="a dataset folder (drake-grasp collect --out DIR)")
    add_option(info, "json")


def run_collect(args) -> int:
    """Runs the paper's data-collection procedure (Section 5). Rerun the same command after an
    interruption to finish the dataset: finished shards are kept."""
    from pydrake.common.yaml import yaml_dump_typed

    from drake_grasp.collection.runner import (
        DEFAULT_SHARD_SIZE,
        CollectionPlan,
        collect,
    )
    from drake_grasp.objects import resolve_objects
    from drake_grasp.scenario import Scenario, load_scenario

    check_workers(args.workers)
    backend = backend_of(args)
    scenario_yaml = ""
    if args.scenario:
        scenario_yaml = yaml_dump_typed(load_scenario(args.scenario), schema=Scenario)
    plan = CollectionPlan(object_ids=resolve_objects(args.objects), trials=args.trials, seed=args.seed,
                          shard_size=DEFAULT_SHARD_SIZE if args.shard_size is None else args.shard_size,
                          scenario_yaml=scenario_yaml, regrasp=args.regrasp)
    print(plan.coverage_note(), flush=True)
    manifest = collect(args.out, plan, workers=args.workers, backend=backend, progress=not args.no_progress)
    done = sum(entry["count"] for entry in manifest["shards"].values())
    successes = sum(entry["successes"] for entry in manifest["shards"].values())
    valid = sum(entry["valid"] for entry in manifest["shards"].values())
    rate = f"{successes / valid:.1%}" if valid else "n/a"
    print(f"{args.out}: {done} trials ({valid} valid), success rate {rate}")
    retried = [entry["file"] for entry in manifest["shards"].values() if entry.get("attempts", 1) > 1]
    if retried:
        print(f"retried after a worker or node died (each kept once): {', '.join(sorted(retried))}")
    return 0


def run_dataset_info(args) -> int:
    from drake_grasp.dataset import dataset_info

    info = dataset_info(args.directory)
    if args.json:
        print(json.dumps(info))
        return 0
    print(f"{args.directory}: {info['trials']} of {info['planned_trials']} trials, {info['valid']} valid, "
          f"success rate {info['success_rate']:.1%}" if info["success_rate"] is not None else
          f"{args.directory}: {info['trials']} trials, none valid")
    print(f"schema version {info['schema_version']}; sensor models: {info['sensors']}")
    for mismatch in info["sensor_model_mismatches"]:
        print(f"mixed sensor models: {mismatch}")
    print(f"gel replacements: left {info['gel_replacements']['left']}, right {info['gel_replacements']['right']}")
    if info.get("cylinder_fit_centre_error_m"):
        e = info["cylinder_fit_centre_error_m"]
        print(f"cylinder fit centre error: mean {e['mean'] * 1000:.1f} mm, median {e['median'] * 1000:.1f} mm, "
              f"90th percentile {e['p90'] * 1000:.1f} mm")
    for reason, count in info["invalid_reasons"].items():
        print(f"invalid: {count} x {reason}")
    for obj, stats in info["per_object"].items():
        rate = f"{stats['success_rate']:.0%}" if stats["success_rate"] is not None else "n/a"
        print(f"  {obj:40s} {stats['trials']:5d} trials  success {rate}")
    return 0
