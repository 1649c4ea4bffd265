"""Running a collection: shards of trials over drake_grasp.pool (processes or Ray), resumable, deterministic.

Workers simulate a shard and return its file's bytes with their SHA-256; the collector alone
writes shards and manifest (so a Ray cluster needs no shared filesystem, and a worker on a node
that dies takes nothing half-written with it).

Trial i uses object `object_ids[(i // shard_size) % len(object_ids)]`, so every shard holds one
object and a worker builds one station per shard; its randomness comes from (seed, i) alone
(TrialSpec), so the dataset is the same for any number of workers or backend.

Resume: finished shards are listed in `manifest.json` with their checksums; a shard is written
under a partial name and renamed into place only when complete, and the manifest is rewritten
atomically after each shard (drake_grasp/storage.py). Rerunning the same command after any
interruption (even SIGKILL) skips the finished shards and recomputes the rest: nothing is
duplicated, nothing lost. A full disk is a StorageError naming the shard and the space it needs,
raised before the shard is written; the shards already listed stay. One collector at a time
writes a directory (drake_grasp/locking.py): a second is refused.
"""

import dataclasses as dc
import hashlib
import os
import time
from pathlib import Path

from tqdm import tqdm

from drake_grasp import __version__, sensor_models, storage
from drake_grasp.collection.portable import PortableScenario, portable
from drake_grasp.collection.trial import CollectionWorld, TrialSpec, object_description
from drake_grasp.collection.wear import gel_generations
from drake_grasp.config_checks import check_run_plan
from drake_grasp.dataset.schema import (
    SCHEMA_VERSION,
    SENSOR_MODELS_ATTR,
    DatasetError,
    read_manifest,
    shard_bytes,
    verify_shard,
    write_manifest,
    write_shard_bytes,
)
from drake_grasp.locking import output_lock
from drake_grasp.pool import exit_if_orphaned, report, run_tasks, worker_state
from drake_grasp.scenario import Scenario, gelsight_sensors, load_scenario, resolved_scenario_hash

DEFAULT_SHARD_SIZE = 16


# Identity keys a manifest written before they existed lacks, with the value it then had: a
# dataset collected before regrasp trials existed is a single-grasp one.
IDENTITY_DEFAULTS = {"regrasp": False}

@dc.dataclass(frozen=True)
class CollectionPlan:
    object_ids: tuple
    trials: int
    seed: int = 0
    shard_size: int = DEFAULT_SHARD_SIZE
    scenario_yaml: str = ""  # the scenario, as yaml_dump_typed wrote it ("" = defaults)
    regrasp: bool = False  # regrasp trials (collection/regrasp.py) instead of single grasps

    def __post_init__(self):
        check_run_plan({"trials": self.trials, "shard-size": self.shard_size}, self.seed, self.object_ids, "collect")

    @property
    def shard_count(self) -> int:
        return -(-self.trials // self.shard_size)

    def shard_trials(self, shard: int) -> range:
        return range(shard * self.shard_size, min(self.trials, (shard + 1) * self.shard_size))

    def object_for_trial(self, i: int) -> str:
        return self.object_ids[(i // self.shard_size) % len(self.object_ids)]

    def objects_covered(self) -> int:
        """How many of the chosen objects the trials reach (one object per shard, in order)."""
        return min(self.shard_count, len(self.object_ids))

    def coverage_note(self) -> str:
        """What a user should know before a long run: how many objects it covers, and if not all,
        how to cover them all. Spreading trials differently would change which trial simulates
        which object, and with it every collected dataset and result, so it is not done here."""
        chosen, covered = len(self.object_ids), self.objects_covered()
        shards = f"{self.shard_count} shard{'s' if self.shard_count > 1 else ''}"
        note = (f"collect: {self.trials} trials in {shards} of {self.shard_size}, one object per shard in catalog "
                f"order: {covered} of the {chosen} chosen objects")
        if covered == chosen:
            return note
        if self.trials >= chosen:  # fewer trials per shard reach every object with the same trial count
            spread = (f"--shard-size {self.trials // chosen} (about {self.trials / chosen:.1f} trials per object; "
                      f"each shard builds its own station, so small shards add setup time)")
        else:
            spread = f"--trials {chosen} --shard-size 1 (one trial per object)"
        return f"{note}. To cover all {chosen}: {spread} or --trials {chosen * self.shard_size} " \
               f"({self.shard_size} per object)"

    def identity(self) -> dict:
        """What a resumed run must agree on (trial count may grow: more trials extend it), the
        sensor models included: one dataset never mixes shards of two versions."""
        return {"object_ids": list(self.object_ids), "seed": self.seed, "shard_size": self.shard_size,
                "scenario_hash": self.scenario_hash(), "software_version": __version__,
                SENSOR_MODELS_ATTR: self.sensor_models(), "regrasp": self.regrasp}

    def scenario_hash(self) -> str:
        """Of the scenario's text (it reads no sensor file: a worker computes it too)."""
        return hashlib.sha256(self.scenario_yaml.encode()).hexdigest()[:16]

    def sensor_models(self) -> dict:
        """What the scenario's sensors record (drake_grasp/sensor_models.py): its GelSight sensor included."""
        scenario = load_scenario(data=self.scenario_yaml) if self.scenario_yaml else Scenario()
        return sensor_models.current(gelsight_sensors(scenario))


def scenario_for(plan: CollectionPlan, object_id: str, scenario_yaml: str | None = None):
    """The scenario the plan simulates `object_id` in; `scenario_yaml`: the plan's, as a task carries
    it (portable.py)."""
    scenario_yaml = plan.scenario_yaml if scenario_yaml is None else scenario_yaml
    scenario = load_scenario(data=scenario_yaml) if scenario_yaml else load_scenario()
    scenario.object = dc.replace(scenario.object, catalog_id=object_id, file="")
    return scenario


# ---- worker side -------------------------------------------------------------------------

def _world_for(plan: CollectionPlan, object_id: str, scenario_yaml: str):
    """This process's station for the object: built once per object, reused by its shards."""
    state = worker_state("collection")
    world_key = (object_id, plan.regrasp)
    if state.get("world_key") != world_key:
        scenario = scenario_for(plan, object_id, scenario_yaml)
        state["world"] = CollectionWorld(scenario, object_description(scenario), regrasp=plan.regrasp)
        state["world_key"] = world_key
    return state["world"]


def simulate_shard(plan: CollectionPlan, shard: int, sent: PortableScenario | None = None) -> tuple:
    """Simulates one shard's trials; returns (its manifest entry, its HDF5 file's bytes). It
    writes nothing: on a cluster this runs on a node with its own disk, and the collector alone
    writes the dataset (write_shard_entry). `sent`: the plan's scenario as the collector read it
    (portable.py: a sensor file's content, not its path); default: read here."""
    sent = sent or portable(plan.scenario_yaml)
    trials = plan.shard_trials(shard)
    world = _world_for(plan, plan.object_for_trial(trials.start), sent.scenario_yaml)
    records = []
    for i in trials:
        exit_if_orphaned()  # the collector was killed: stop rather than simulate for nobody
        spec = TrialSpec(index=i, dataset_seed=plan.seed, object_id=plan.object_for_trial(i),
                         gel_generation=gel_generations(plan.seed, i))
        record = world.run(spec)
        records.append(record)
        report((record.valid, record.label))
    attrs = {"software_version": __version__, "dataset_seed": plan.seed, "first_trial": trials.start,
             "scenario_hash": plan.scenario_hash(), SENSOR_MODELS_ATTR: sent.sensor_models}
    encode_start = time.perf_counter()
    data = shard_bytes(records, image_shapes=world.image_shapes(), attrs=attrs)
    entry = {"file": f"shard-{shard:06d}.h5", "first": trials.start, "count": len(trials),
             "sha256": hashlib.sha256(data).hexdigest(), "valid": sum(r.valid for r in records),
             "successes": sum(r.label == 1 for r in records), "wall_s": sum(r.timings["wall_s"] for r in records),
             "cpu_s": sum(r.timings["cpu_s"] for r in records),
             "render_s": sum(r.timings.get("render_s", 0.0) for r in records),
             "write_s": time.perf_counter() - encode_start}  # the collector adds its writing time
    return entry, data


def _simulate_shard_task(args):
    plan, shard, sent = args
    return (shard, *simulate_shard(plan, shard, sent))


# ---- collector side ----------------------------------------------------------------------

def _open_manifest(out_dir: Path, plan: CollectionPlan) -> dict:
    identity = plan.identity()
    if (out_dir / "manifest.json").is_file():
        manifest = read_manifest(out_dir)
        different = [key for key, value in identity.items()
                     if manifest.get(key, IDENTITY_DEFAULTS.get(key)) != value]
        if different:
            raise ValueError(f"{out_dir} holds a different collection ({', '.join(different)} differ); "
                             f"use another --out or the original options")
        # The same scenario text over other defaults is other physics: never one dataset.
        resolved, here = manifest.get("scenario_resolved_hash"), resolved_scenario_hash(plan.scenario_yaml)
        if resolved is not None and resolved != here:
            raise ValueError(f"{out_dir} was collected with other scenario defaults (a default changed since: "
                             f"resolved scenario {resolved} there, {here} here); use another --out")
        manifest["trials"] = max(manifest.get("trials", 0), plan.trials)
        manifest.setdefault("scenario_yaml", plan.scenario_yaml)  # its hash matched: the same text
        return manifest
    # The scenario itself, so that any trial can be re-simulated (drake-grasp replay).
    return {**identity, "scenario_yaml": plan.scenario_yaml,
            "scenario_resolved_hash": resolved_scenario_hash(plan.scenario_yaml),
            "trials": plan.trials, "schema_version": SCHEMA_VERSION, "shards": {}}


def pending_shards(out_dir: Path, plan: CollectionPlan, manifest: dict) -> list:
    """Shards still to simulate: not in the manifest, or listed but missing or damaged."""
    todo = []
    for shard in range(plan.shard_count):
        entry = manifest["shards"].get(str(shard))
        if entry is None or entry["count"] != len(plan.shard_trials(shard)):
            todo.append(shard)
            continue
        try:
            verify_shard(out_dir / entry["file"], entry["sha256"], plan.shard_trials(shard))
        except DatasetError as error:
            print(f"collect: {error}; simulating it again")
            del manifest["shards"][str(shard)]
            todo.append(shard)
    return todo


def collect(out_dir, plan: CollectionPlan, *, workers: int | None = None, backend="local",
            progress: bool = True) -> dict:
    """Simulates the plan's missing shards into `out_dir` (holding its lock); returns the manifest.
    `backend`: drake_grasp.pool's (a name or a Backend: this machine's processes, or Ray). The
    workers return their shards and this process writes them, so no worker needs `out_dir`.
    A shard Ray had to retry (its worker or node died) says so in its entry ("attempts")."""
    if workers is not None and workers < 1:
        raise ValueError(f"--workers must be positive, got {workers}")
    with output_lock(out_dir, "collect"):
        return _collect(Path(out_dir), plan, workers=workers, backend=backend, progress=progress)


def _collect(out_dir: Path, plan: CollectionPlan, *, workers, backend, progress) -> dict:
    for stale in out_dir.glob("*.tmp"):
        stale.unlink()  # what drake_grasp 0.1.0 left half-written when killed
    storage.remove_partials(out_dir)  # a shard or manifest a killed run left half-written
    manifest = _open_manifest(out_dir, plan)
    write_manifest(out_dir, manifest)
    todo = pending_shards(out_dir, plan, manifest)
    workers = workers or os.cpu_count() or 1
    done_trials = sum(e["count"] for e in manifest["shards"].values())
    bar = _Progress(total=plan.trials, initial=done_trials, enabled=progress)
    retried = {}
    sent = portable(plan.scenario_yaml)  # read here: a worker's node may not have the scenario's sensor file
    results = run_tasks(_simulate_shard_task, [(plan, shard, sent) for shard in todo], workers=workers,
                        progress=bar.put, backend=backend,
                        retried=lambda index, attempts: retried.__setitem__(todo[index], attempts))
    try:
        for shard, entry, data in results:
            write_shard_entry(out_dir, entry, data)
            if shard in retried:  # a worker or node died under it: its trials were simulated again, once
                entry["attempts"] = retried[shard]
                bar.note(f"collect: shard {shard} ({entry['file']}) was retried: {retried[shard]} attempts "
                         f"(its first worker or node died); kept once")
            manifest["shards"][str(shard)] = entry
            write_manifest(out_dir, manifest)
    finally:
        bar.close()
    return manifest


def write_shard_entry(out_dir: Path, entry: dict, data: bytes) -> None:
    """Writes a shard a worker returned into the dataset (before the manifest lists it), checking
    that its bytes are those the worker hashed, and adds the time it took to the entry."""
    start = time.perf_counter()
    digest = write_shard_bytes(out_dir / entry["file"], data, entry["count"])
    if digest != entry["sha256"]:
        (out_dir / entry["file"]).unlink(missing_ok=True)
        raise DatasetError(f"{entry['file']}: the shard arrived damaged (SHA-256 {digest[:12]}, its worker "
                           f"hashed {entry['sha256'][:12]}); run the same command again to simulate it again")
    entry["write_s"] += time.perf_counter() - start


class _Progress:
    """tqdm bar of trials with trials/s and the running success rate."""

    def __init__(self, *, total, initial, enabled):
        self._bar = tqdm(total=total, initial=initial, unit="trial", disable=not enabled, smoothing=0.1)
        self._valid = self._success = 0

    def put(self, item):
        """One trial's (valid, label), as run_shard reports it."""
        valid, label = item
        self._valid += int(valid)
        self._success += int(label == 1)
        self._bar.update(1)
        if self._valid:
            self._bar.set_postfix(success=f"{self._success / self._valid:.0%}")

    def note(self, text: str):
        """A line above the bar (printed with or without one)."""
        tqdm.write(text)

    def close(self):
        self._bar.close()
