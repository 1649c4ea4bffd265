"""Benchmark: data-collection trials/s on N workers, an old setting against a new one, side by side.

    python benchmarks/bench_collection.py [--trials 12] [--workers 2] [--shard-size 3] [--rounds 2]
                                          [--old 'procedure: {end_still_hold: false}'] [--new '']
                                          [--objects train]

Collects `--trials` trials (shards of 3 trials, one object per shard, as the small study) into a
fresh temporary directory with the default scenario overridden by `--old` ("old": by default the
full 2 s hold, as before issue 16) and by `--new` ("new": by default the defaults as they are; YAML
as a scenario file takes it, "" for none; `--old ''` runs the defaults alone), alternating old and
new `--rounds` times in this one
process so that both see the same machine load. Per run it prints trials/s (wall), the workers'
CPU seconds per trial (time.process_time inside each trial: on a shared machine the steadier
figure), the share of the workers' time in simulation, rendering and writing, and the success
count; then the ratio new/old of both, and the projected time for the paper's 9,269 trials.
Station builds are in the wall time, not in the per-trial CPU.
"""

import argparse
import statistics
import tempfile
import time

from drake_grasp.collection.runner import CollectionPlan, collect
from drake_grasp.objects import resolve_objects

PAPER_TRIALS = 9269
SMALL_STUDY_SHARD = 3  # studies/reproduction/scales.py: the small scale's shards


def one_run(objects, args, scenario_yaml: str) -> dict:
    plan = CollectionPlan(object_ids=objects, trials=args.trials, seed=args.seed, shard_size=args.shard_size,
                          scenario_yaml=scenario_yaml)
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        manifest = collect(out, plan, workers=args.workers, progress=False)
        elapsed = time.perf_counter() - start
    shards = manifest["shards"].values()
    worker_s = sum(e["wall_s"] + e["write_s"] for e in shards)
    render_s, write_s = sum(e["render_s"] for e in shards), sum(e["write_s"] for e in shards)
    return {"rate": args.trials / elapsed, "wall_s": elapsed, "cpu_per_trial_s": sum(e["cpu_s"] for e in shards)
            / args.trials, "sim_share": (worker_s - render_s - write_s) / worker_s, "render_share": render_s / worker_s,
            "write_share": write_s / worker_s, "valid": sum(e["valid"] for e in shards),
            "successes": sum(e["successes"] for e in shards)}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=12)
    parser.add_argument("--objects", default="train")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--shard-size", type=int, default=SMALL_STUDY_SHARD)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--old", default="procedure: {end_still_hold: false}",
                        help="scenario YAML for the 'old' runs ('' for the defaults; default: the full hold)")
    parser.add_argument("--new", default="", help="scenario YAML for the 'new' runs ('' for the defaults)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    objects = resolve_objects(args.objects)
    settings = {"old": args.old} | ({"new": args.new} if args.new != args.old else {})
    print(f"{args.trials} trials in shards of {args.shard_size} (one object per shard), {args.workers} workers, "
          f"{args.rounds} rounds; old = {args.old!r}, new = {args.new!r}")
    runs = {name: [] for name in settings}
    for k in range(args.rounds):
        for name, scenario_yaml in settings.items():
            r = one_run(objects, args, scenario_yaml)
            runs[name].append(r)
            print(f"round {k} {name}: {r['rate']:.3f} trials/s ({r['wall_s']:.1f} s wall), {r['cpu_per_trial_s']:.2f} "
                  f"CPU-s per trial; simulation {r['sim_share']:.0%}, rendering {r['render_share']:.0%}, writing "
                  f"{r['write_share']:.0%}; success {r['successes']}/{r['valid']} valid", flush=True)
    for name in settings:
        rate = statistics.median(r["rate"] for r in runs[name])
        print(f"{name}: median {rate:.3f} trials/s, {statistics.median(r['cpu_per_trial_s'] for r in runs[name]):.2f} "
              f"CPU-s per trial; paper scale ({PAPER_TRIALS} trials) about {PAPER_TRIALS / rate / 60:.0f} min "
              f"at this rate")
    if "new" in runs:
        pairs = list(zip(runs["old"], runs["new"]))
        print(f"new/old: trials/s x{statistics.median(n['rate'] / o['rate'] for o, n in pairs):.2f}, CPU per trial "
              f"x{statistics.median(n['cpu_per_trial_s'] / o['cpu_per_trial_s'] for o, n in pairs):.2f} "
              f"(median over the {len(pairs)} rounds, each pair run back to back)")


if __name__ == "__main__":
    main()
