"""Benchmark: what a time step costs when nothing touches (docs/decisions.md, "Collection speed: the
profile and ending a still hold early (issue 16)", "A step with no contact at all").

    python benchmarks/bench_free_step.py [--object train-021-box-hard_plastic] [--steps 2000] [--mode hold|move]
    py-spy record --native --format raw -o free.txt -- python benchmarks/bench_free_step.py ...
    python benchmarks/bench_free_step.py --collapsed free.txt   # the profile's shares by function

A CollectionWorld is built and reset as a trial would be, every collision pair is filtered out
(the object lies where it was placed; it falls freely, the arm touches nothing), and the whole
diagram is advanced `--steps` time steps: with `--mode hold` the arm holds at rest; with
`--mode move` the grasp machine runs the trial's approach (the arm moves, its PD controller
tracks a trajectory). It prints the CPU time per step (time.process_time, so a shared machine's
waits are not counted) and per simulated second.

With `--collapsed FILE` (py-spy's raw output) it prints, instead, the share of the samples in
`Simulator.AdvanceTo` that fall in each of the largest native functions (inclusive and self),
naming where a contact-free step goes.
"""

import argparse
import collections
import time


def free_world(object_id: str):
    from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

    from drake_grasp.collection.trial import CollectionWorld, TrialSpec, object_description
    from drake_grasp.scenario import load_scenario

    scenario = load_scenario()
    scenario.object.catalog_id = object_id
    world = CollectionWorld(scenario, object_description(scenario))
    spec = TrialSpec(index=0, dataset_seed=0, object_id=object_id)
    world.world.reset(trial_words=(spec.dataset_seed, spec.index), placement=spec.placement(),
                      gel_generation=spec.gel_generation, snapshot=0)
    station = world.station
    inspector = station.scene_graph.model_inspector()
    everything = GeometrySet(list(inspector.GetAllGeometryIds()))
    sg_context = station.scene_graph.GetMyMutableContextFromRoot(world.world.context)
    station.scene_graph.collision_filter_manager(sg_context).Apply(
        CollisionFilterDeclaration().ExcludeWithin(everything))
    return world.world


def time_steps(world, steps: int, mode: str, warm_up: int = 1000) -> dict:
    simulator = world.simulator
    dt = world.station.plant.time_step()
    if mode == "move":  # through REST into APPROACH: the arm starts to move
        from drake_grasp.controllers import Mode
        world.advance_until(lambda s: s.mode >= Mode.APPROACH, 5.0)
    # A simulator's first steps pay one-off allocations and cache growth (measured: the first
    # 1,000 steps cost twice the next 1,000); the figure is the steady state after `warm_up`.
    simulator.AdvanceTo(world.context.get_time() + warm_up * dt)
    start_cpu, start_t = time.process_time(), world.context.get_time()
    simulator.AdvanceTo(start_t + steps * dt)
    cpu = time.process_time() - start_cpu
    simulated = world.context.get_time() - start_t
    return {"steps": steps, "ms_per_step": 1e3 * cpu / steps, "cpu_s_per_sim_s": cpu / simulated}


def shares(collapsed_path: str, top: int = 25) -> list:
    """[(function, inclusive share, self share)] of the samples under Simulator.AdvanceTo."""
    inclusive, own, total = collections.Counter(), collections.Counter(), 0
    for line in open(collapsed_path):
        stack, _, count = line.rstrip().rpartition(" ")
        frames = stack.split(";")
        inside = [i for i, frame in enumerate(frames) if "AdvanceTo" in frame]
        if not inside:
            continue
        frames = [frame.split(" (")[0] for frame in frames[inside[0]:]]
        n = int(count)
        total += n
        for frame in set(frames):
            inclusive[frame] += n
        own[frames[-1]] += n
    return [(name, inclusive[name] / total, own[name] / total) for name, _ in inclusive.most_common(top)]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--object", default="train-021-box-hard_plastic")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--mode", choices=("hold", "move"), default="move")
    parser.add_argument("--warm-up", type=int, default=1000, help="untimed steps first (default 1000)")
    parser.add_argument("--collapsed", help="py-spy raw output to summarise instead of running")
    args = parser.parse_args(argv)
    if args.collapsed:
        for name, inclusive, own in shares(args.collapsed):
            print(f"{100 * inclusive:5.1f}% {100 * own:5.1f}%  {name[:150]}")
        return
    world = free_world(args.object)
    figures = time_steps(world, args.steps, args.mode, args.warm_up)
    print(f"{args.object}, {args.mode}, no contact: {figures['ms_per_step']:.3f} ms CPU per step, "
          f"{figures['cpu_s_per_sim_s']:.2f} CPU-s per simulated s ({figures['steps']} steps)")


if __name__ == "__main__":
    main()
