"""Benchmark: where one data-collection trial's time goes (the plan for issue 16's speed work).

    python benchmarks/bench_trial_profile.py [--objects train:106] [--trials 3] [--sample-every 10]
                                             [--set procedure.hold_s=2.0 ...] [--json FILE]

For each trial (one per object, spread over the objects given) it prints:
- station build time (object model from the cache, build_station, the whole CollectionWorld with
  its grasp machine and simulator), once per object as collection pays it once per shard;
- CPU time per grasp-machine phase (REST, APPROACH, CLOSE, SETTLE, LIFT, HOLD) from a simulator
  monitor that stamps every step, and the rest of the trial (snapshots: rendering; reset);
  CPU time (time.process_time) rather than wall time, because the 2-core machine it runs on is
  shared and a descheduled process would charge its waits to whatever phase it was in;
- per phase, contact polygons (hydroelastic faces) and point pairs per step, which are the SAP
  contact constraints (one per polygon or point pair; the 7 arm PD actuators add 7 more), by
  contact-pair kind (gel-object, backing-object: the finger box behind the gel, object-table,
  gripper-table, other);
- per phase and pair kind, the cost of a time step attributed to that kind: at every
  `--sample-every`-th step of a second, measurement-only pass over the same trial, the plant's
  discrete update is timed on clones of the context with the collision filter set to keep only
  that kind (less the same update with every pair filtered: the step without contact), and the
  geometry query alone (ComputeContactSurfacesWithFallback) likewise.
The timed pass and the measurement pass simulate the same trial (its randomness is (seed, index)
alone), so the counts describe the timed run; the measurement pass's clones never feed back.
"""

import argparse
import collections
import dataclasses as dc
import json
import statistics
import time

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, HydroelasticContactRepresentation
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

import drake_grasp.world as world_module
from drake_grasp.collection.trial import CollectionWorld, TrialSpec, object_description
from drake_grasp.collection.wear import gel_generations
from drake_grasp.objects import load_object_model
from drake_grasp.scenario import load_scenario
from drake_grasp.station import build_station, gel_geometry_ids
from studies.reproduction.scales import resolve_object_ids

PAIR_KINDS = ("gel-object", "backing-object", "object-table", "gripper-table", "other")
PHASES = ("REST", "APPROACH", "CLOSE", "SETTLE", "LIFT", "HOLD")


# ---- which geometry is which -------------------------------------------------------------

def geometry_groups(station) -> dict:
    """{"gel" | "backing" | "object" | "table" | "arm": set of collision GeometryIds}."""
    plant = station.plant
    gels = set(gel_geometry_ids(station).values())
    fingers = set()
    for side in ("left", "right"):
        fingers |= set(plant.GetCollisionGeometriesForBody(plant.GetBodyByName(f"{side}_finger", station.wsg)))
    table = set()
    for index in plant.GetBodyIndices(plant.GetModelInstanceByName("table")):
        table |= set(plant.GetCollisionGeometriesForBody(plant.get_body(index)))
    obj = set(plant.GetCollisionGeometriesForBody(station.object_body))
    every = set(station.scene_graph.model_inspector().GetAllGeometryIds())
    collision = {g for g in every if station.scene_graph.model_inspector().GetProximityProperties(g) is not None}
    return {"gel": gels, "backing": fingers - gels, "object": obj, "table": table,
            "arm": collision - gels - fingers - obj - table}


def pair_kind(groups: dict, a, b) -> str:
    def group(g):
        return next(name for name, ids in groups.items() if g in ids)
    pair = {group(a), group(b)}
    if pair == {"gel", "object"}:
        return "gel-object"
    if pair == {"backing", "object"}:
        return "backing-object"
    if pair == {"object", "table"}:
        return "object-table"
    if "table" in pair and pair & {"gel", "backing", "arm"}:
        return "gripper-table"
    return "other"


def kind_sets(groups: dict) -> dict:
    """The two geometry sets whose pairs make up each kind (for AllowBetween), "other" aside."""
    gripper = groups["gel"] | groups["backing"] | groups["arm"]
    return {"gel-object": (groups["gel"], groups["object"]), "backing-object": (groups["backing"], groups["object"]),
            "object-table": (groups["object"], groups["table"]), "gripper-table": (gripper, groups["table"])}


def count_contacts(results, groups: dict) -> dict:
    """{kind: [polygons, point pairs]} in a ContactResults."""
    counts = {kind: [0, 0] for kind in PAIR_KINDS}
    for i in range(results.num_hydroelastic_contacts()):
        surface = results.hydroelastic_contact_info(i).contact_surface()
        counts[pair_kind(groups, surface.id_M(), surface.id_N())][0] += surface.num_faces()
    for i in range(results.num_point_pair_contacts()):
        pair = results.point_pair_contact_info(i).point_pair()
        counts[pair_kind(groups, pair.id_A, pair.id_B)][1] += 1
    return counts


# ---- timing a step's contact work by pair kind (measurement only) ------------------------

class StepCosts:
    """Times the plant's discrete update and the geometry query on clones of a context, with the
    collision filter keeping all pairs, none, or one kind's."""

    def __init__(self, world, groups: dict, repeats: int = 2):
        self.world, self.repeats = world, repeats
        self.station = world.station
        everything = set().union(*groups.values())
        self.everything = GeometrySet(list(everything))
        self.kinds = kind_sets(groups)

    def _clone(self, keep):
        root = self.world.context.Clone()
        if keep != "all":
            sg_context = self.station.scene_graph.GetMyMutableContextFromRoot(root)
            declaration = CollisionFilterDeclaration().ExcludeWithin(self.everything)
            if keep != "none":
                a, b = self.kinds[keep]
                declaration = declaration.AllowBetween(GeometrySet(list(a)), GeometrySet(list(b)))
            self.station.scene_graph.collision_filter_manager(sg_context).Apply(declaration)
        return root

    def measure(self) -> dict:
        """{variant: (step s, geometry s)} for variants all, none and each kind. A step is one time
        step of the whole diagram (Simulator.AdvanceTo) from a clone of the current context,
        after one untimed step (a clone's first step pays one-off allocations); the figure is
        the least of `repeats` steps, and likewise the geometry query alone."""
        plant = self.station.plant
        time_step = plant.time_step()
        out = {}
        for keep in ("all", "none", *self.kinds):
            root = self._clone(keep)
            simulator = Simulator(self.world.diagram, root)
            simulator.Initialize()
            simulator.AdvanceTo(root.get_time() + time_step)
            steps, queries = [], []
            for _ in range(self.repeats):
                start = time.process_time()
                simulator.AdvanceTo(root.get_time() + time_step)
                steps.append(time.process_time() - start)
                query = plant.get_geometry_query_input_port().Eval(plant.GetMyContextFromRoot(root))
                start = time.process_time()
                query.ComputeContactSurfacesWithFallback(HydroelasticContactRepresentation.kPolygon)
                queries.append(time.process_time() - start)
            out[keep] = (min(steps), min(queries))
        return out


# ---- instrumented runs ------------------------------------------------------------------

@dc.dataclass
class PhaseLog:
    cpu_s: collections.Counter = dc.field(default_factory=collections.Counter)
    steps: collections.Counter = dc.field(default_factory=collections.Counter)
    sim_s: collections.Counter = dc.field(default_factory=collections.Counter)
    contacts: dict = dc.field(default_factory=lambda: collections.defaultdict(lambda: np.zeros((len(PAIR_KINDS), 2))))
    costs: dict = dc.field(default_factory=lambda: collections.defaultdict(list))  # phase -> [StepCosts.measure()]


def instrumented_advance_until(world, log: PhaseLog, *, on_step=None):
    """A drop-in for world.advance_until whose monitor also stamps each step by the machine's mode."""
    machine, machine_context = world.machine, None

    def advance_until(simulator, done, t_max):
        nonlocal machine_context
        machine_context = machine.GetMyContextFromRoot(simulator.get_context())
        last = [time.process_time(), simulator.get_context().get_time(), machine.mode(machine_context).name]

        def monitor(context):
            now, t = time.process_time(), context.get_time()
            if t > last[1]:  # a step was taken (the monitor also runs once at the start)
                log.cpu_s[last[2]] += now - last[0]
                log.sim_s[last[2]] += t - last[1]
                log.steps[last[2]] += 1
                if on_step is not None:
                    on_step(last[2])
            mode = machine.mode(machine_context).name
            last[:] = [time.process_time(), t, mode]
            return EventStatus.ReachedTermination(None, "done") if done(context) else EventStatus.DidNothing()

        simulator.set_monitor(monitor)
        simulator.AdvanceTo(t_max)
        simulator.clear_monitor()
        return done(simulator.get_context())

    return advance_until


def profile_trial(collection_world, spec: TrialSpec, *, sample_every: int, measure: bool):
    """(record, its CPU s, PhaseLog of the timed pass, PhaseLog of the measurement pass or None)."""
    timed = PhaseLog()
    original = world_module.advance_until
    try:
        world_module.advance_until = instrumented_advance_until(collection_world.world, timed)
        start = time.process_time()
        record = collection_world.run(spec)
        cpu_s = time.process_time() - start
        if not measure:
            return record, cpu_s, timed, None
        counted, station = PhaseLog(), collection_world.station
        groups = geometry_groups(station)
        costs = StepCosts(collection_world.world, groups)
        step = [0]

        def on_step(phase):
            plant_context = station.plant_context(collection_world.world.context)
            results = station.plant.get_contact_results_output_port().Eval(plant_context)
            counts = count_contacts(results, groups)
            counted.contacts[phase] += np.array([counts[k] for k in PAIR_KINDS], float)
            if step[0] % sample_every == 0:
                counted.costs[phase].append(costs.measure())
            step[0] += 1

        world_module.advance_until = instrumented_advance_until(collection_world.world, counted, on_step=on_step)
        again = collection_world.run(spec)
        if (again.label, again.lift_height_m) != (record.label, record.lift_height_m):
            raise RuntimeError(f"the measurement pass simulated another trial ({again.invalid_reason})")
        return record, cpu_s, timed, counted
    finally:
        world_module.advance_until = original


# ---- reporting ----------------------------------------------------------------------------

def build_times(scenario) -> dict:
    start = time.process_time()
    load_object_model(scenario.object.catalog_id)
    model_s = time.process_time() - start
    start = time.process_time()
    build_station(scenario)
    station_s = time.process_time() - start
    start = time.process_time()
    world = CollectionWorld(scenario, object_description(scenario))
    world_s = time.process_time() - start
    return world, {"object_model_s": model_s, "build_station_s": station_s, "collection_world_s": world_s}


def summarize(record, trial_cpu_s: float, timed: PhaseLog, counted: PhaseLog | None, builds: dict) -> dict:
    phases = [p for p in PHASES if timed.steps[p]]
    in_steps = sum(timed.cpu_s.values())
    out = {"object_id": record.object_id, "trial_index": record.trial_index, "label": record.label,
           "valid": record.valid, "cpu_s": trial_cpu_s, "wall_s": record.timings["wall_s"],
           "sim_s": record.timings["sim_s"], "render_wall_s": record.timings.get("render_s", 0.0),
           "outside_steps_cpu_s": trial_cpu_s - in_steps, **builds, "phases": {}}
    for phase in phases:
        row = {"sim_s": timed.sim_s[phase], "cpu_s": timed.cpu_s[phase], "steps": timed.steps[phase]}
        if counted is not None and counted.steps[phase]:
            per_step = counted.contacts[phase] / counted.steps[phase]
            row["polygons_per_step"] = dict(zip(PAIR_KINDS, per_step[:, 0].tolist()))
            row["point_pairs_per_step"] = dict(zip(PAIR_KINDS, per_step[:, 1].tolist()))
            row["contact_constraints_per_step"] = float(per_step.sum())
            samples = counted.costs[phase]
            if samples:
                none_step = statistics.mean(s["none"][0] for s in samples)
                row["step_s"] = {"all": statistics.mean(s["all"][0] for s in samples), "no_contact": none_step}
                row["contact_step_s_by_kind"] = {
                    k: statistics.mean(s[k][0] for s in samples) - none_step for k in kind_sets_names()}
                row["geometry_s_by_kind"] = {
                    k: statistics.mean(s[k][1] for s in samples) for k in ("all", *kind_sets_names())}
                row["samples"] = len(samples)
        out["phases"][phase] = row
    return out


def kind_sets_names():
    return PAIR_KINDS[:-1]


def print_summary(s: dict) -> None:
    print(f"\n{s['object_id']} trial {s['trial_index']}: label {s['label']}, {s['sim_s']:.2f} s simulated, "
          f"{s['cpu_s']:.2f} s CPU ({s['wall_s']:.2f} s wall), outside the steps {s['outside_steps_cpu_s']:.2f} s CPU "
          f"(snapshots {s['render_wall_s']:.2f} s wall); build: object model {s['object_model_s']:.2f} s, "
          f"build_station {s['build_station_s']:.2f} s, CollectionWorld {s['collection_world_s']:.2f} s CPU")
    print(f"{'phase':9s} {'sim s':>6s} {'CPU s':>6s} {'share':>6s} {'ms/step':>7s} {'constr':>7s}  "
          f"polygons/step (gel-obj, backing-obj, obj-table, gripper-table, other) + point pairs")
    for phase, row in s["phases"].items():
        line = (f"{phase:9s} {row['sim_s']:6.2f} {row['cpu_s']:6.2f} {row['cpu_s'] / s['cpu_s']:6.0%} "
                f"{1000 * row['cpu_s'] / row['steps']:7.2f}")
        if "polygons_per_step" in row:
            polys = ", ".join(f"{v:.0f}" for v in row["polygons_per_step"].values())
            pairs = sum(row["point_pairs_per_step"].values())
            line += f" {row['contact_constraints_per_step']:7.0f}  ({polys}) + {pairs:.1f}"
        print(line)
    rows = [(p, r) for p, r in s["phases"].items() if "step_s" in r]
    if rows:
        print(f"{'phase':9s} sampled step ms: all / no contact | extra ms per step with only: "
              f"{', '.join(kind_sets_names())} | geometry query ms: all, then only each kind")
        for phase, row in rows:
            kinds = ", ".join(f"{1000 * v:.2f}" for v in row["contact_step_s_by_kind"].values())
            geometry = ", ".join(f"{1000 * v:.2f}" for v in row["geometry_s_by_kind"].values())
            print(f"{phase:9s} {1000 * row['step_s']['all']:.2f} / {1000 * row['step_s']['no_contact']:.2f} | "
                  f"{kinds} | {geometry}")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--objects", default="train")
    parser.add_argument("--trials", type=int, default=3, help="trials, one per object spread over --objects")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sample-every", type=int, default=10, help="time pair kinds at every Nth step")
    parser.add_argument("--no-measure", action="store_true", help="only the timed pass (no counts, no per-kind costs)")
    parser.add_argument("--set", action="append", default=[], help="scenario override as YAML, e.g. "
                        "'procedure: {hold_s: 1.0}'")
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    objects = resolve_object_ids(args.objects)
    chosen = [objects[k * len(objects) // args.trials] for k in range(args.trials)]
    summaries = []
    for object_id in chosen:
        scenario = load_scenario(data="\n".join(args.set) or None)
        scenario.object = dc.replace(scenario.object, catalog_id=object_id, file="")
        world, builds = build_times(scenario)
        index = objects.index(object_id)  # a trial index that is this object's in a shard-of-1 plan
        spec = TrialSpec(index=index, dataset_seed=args.seed, object_id=object_id,
                         gel_generation=gel_generations(args.seed, index))
        record, cpu_s, timed, counted = profile_trial(world, spec, sample_every=args.sample_every,
                                               measure=not args.no_measure)
        summaries.append(summarize(record, cpu_s, timed, counted, builds))
        print_summary(summaries[-1])
    total_cpu = sum(s["cpu_s"] for s in summaries)
    by_phase = collections.Counter()
    for s in summaries:
        for phase, row in s["phases"].items():
            by_phase[phase] += row["cpu_s"]
        by_phase["outside steps"] += s["outside_steps_cpu_s"]
    build = statistics.mean(s["collection_world_s"] for s in summaries)
    print(f"\nall {len(summaries)} trials: {total_cpu / len(summaries):.2f} s CPU per trial, "
          f"CollectionWorld build {build:.2f} s CPU per object; share of trial CPU: "
          + ", ".join(f"{p} {v / total_cpu:.0%}" for p, v in by_phase.items()))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summaries, f, indent=1)


if __name__ == "__main__":
    main()
