"""Benchmark: collection throughput on a Ray cluster of 1 and then 2 worker nodes, in one run.

    nice -n 19 python benchmarks/bench_ray_cluster.py [--trials 8] [--shard-size 2] [--cpus-per-node 1]
                                                     [--scenario FILE] [--objects train]

Starts a ray.cluster_utils.Cluster on this machine (a head without CPUs, so every task runs on a
worker node) and joins it by address, as `--ray-address` joins a real cluster. With one worker
node it collects the plan once untimed (the node's worker starts, imports pydrake, builds its
station) and once timed into a fresh folder; then it adds a second node, warms it the same way
and times the same plan again. Prints trials/s for each, their ratio, and whether the two timed
datasets are identical (studies/reproduction/digest.py: they must be). On a machine with fewer
cores than nodes x CPUs the nodes share the cores, and the ratio says so.
"""

import argparse
import os
import tempfile
import time
from pathlib import Path

import ray
from ray.cluster_utils import Cluster

from drake_grasp.collection.runner import CollectionPlan, collect
from drake_grasp.objects import resolve_objects
from drake_grasp.pool import Backend
from studies.reproduction.digest import collection_digest


def timed_collection(plan, backend, folder: Path) -> float:
    collect(folder / "warm-up", plan, backend=backend, progress=False)  # the new node's workers start
    start = time.perf_counter()
    collect(folder / "timed", plan, backend=backend, progress=False)
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=8)
    parser.add_argument("--shard-size", type=int, default=2)
    parser.add_argument("--cpus-per-node", type=int, default=1)
    parser.add_argument("--objects", default="train")
    parser.add_argument("--scenario", default=None, help="a scenario YAML (default: the default scenario)")
    args = parser.parse_args()
    scenario_yaml = Path(args.scenario).read_text() if args.scenario else ""
    plan = CollectionPlan(object_ids=resolve_objects(args.objects), trials=args.trials, shard_size=args.shard_size,
                          scenario_yaml=scenario_yaml)
    print(f"{args.trials} trials in shards of {args.shard_size}, {args.cpus_per_node} CPU per node, "
          f"{os.cpu_count()} cores on this machine, scenario {args.scenario or 'default'}")
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
    seconds = {}
    try:
        with tempfile.TemporaryDirectory() as scratch:
            for nodes in (1, 2):
                cluster.add_node(num_cpus=args.cpus_per_node)
                cluster.wait_for_nodes()
                backend = Backend("ray", cluster.address)
                seconds[nodes] = timed_collection(plan, backend, Path(scratch) / f"nodes-{nodes}")
                print(f"{nodes} worker node{'s' if nodes > 1 else ''}: {args.trials / seconds[nodes]:.3f} trials/s "
                      f"({seconds[nodes]:.1f} s)", flush=True)
            same = (collection_digest(Path(scratch) / "nodes-1" / "timed")
                    == collection_digest(Path(scratch) / "nodes-2" / "timed"))
    finally:
        ray.shutdown()
        cluster.shutdown()
    print(f"throughput ratio, 2 nodes over 1: {seconds[1] / seconds[2]:.2f}; datasets identical: {same}")


if __name__ == "__main__":
    main()
