"""A grasping scheme over objects x trials on a process pool: the paper's Section 6.2 protocol.

A scheme is the data-collection baseline (`model="baseline"`) or a trained network (a RUN
folder, made a scorer by the scheme's `loader`: scorer.py), with a proposer, a threshold and a
cap on attempts. Trial t of object o is `EvalTrialSpec(o, t, seed)` for every scheme, so two
schemes run with the same plan are paired trial by trial, whatever the number of workers (each
trial resets the whole diagram).

`evaluate` writes into its output folder (holding its lock, drake_grasp/locking.py):
    trials.jsonl      one TrialOutcome per line (status, attempts, every score and theta, ...)
    evaluation.json   the summary: per-object success, total success, attempts per trial, wall time
A finished folder whose evaluation.json has the same plan and scheme is reused (`reuse=True`).
Both files are written whole or not at all (drake_grasp/storage.py), the summary last: an
interrupted or failed evaluation leaves no summary that could be taken as finished. The workers
(processes here, or Ray's on other machines) return outcomes and write nothing of them.
"""

import dataclasses as dc
import functools
import hashlib
import json
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from drake_grasp import __version__, storage
from drake_grasp.collection.portable import PortableScenario, portable
from drake_grasp.config_checks import check_run_plan
from drake_grasp.locking import output_lock
from drake_grasp.plans import DEFAULT_MAX_ATTEMPTS, DEFAULT_THRESHOLD, POLICIES, PROBABILITY_RULES, check_selection
from drake_grasp.pool import Backend, exit_if_orphaned, run_tasks, worker_state
from drake_grasp.scenario import load_scenario, resolved_scenario_hash
from drake_grasp.selection.proposers import PROPOSERS
from drake_grasp.selection.regrasp_policy import DEFAULT_REGRASPS, regrasp_judge
from drake_grasp.selection.scorer import ScorerLoader
from drake_grasp.selection.world import EvalTrialSpec, EvaluationWorld
from drake_grasp.variants import REGRASP_NETWORKS

TRIALS = "trials.jsonl"
SUMMARY = "evaluation.json"
DEFAULT_CHUNK = 5  # trials of one object per task: a worker builds a station per task at most


@dc.dataclass(frozen=True)
class Scheme:
    model: str = "baseline"  # "baseline" (lift the first proposal) or a training RUN folder / checkpoint
    proposer: str = "random"  # random | cem
    threshold: float = DEFAULT_THRESHOLD
    max_attempts: int = DEFAULT_MAX_ATTEMPTS
    device: str = "cpu"  # where the model runs: cpu | cuda | cuda:N | auto
    # Re-image the scene after every rejected closure and re-fit when the object moved
    # (selection/selector.py; docs/decisions.md, "Re-observing the object between closures").
    reobserve: bool = True
    probability: str = "calibrated"  # one of PROBABILITY_RULES
    # "select": the paper's selection (proposer, threshold, max_attempts); "regrasp": the regrasp
    # policy with at most `regrasps` regrasps (regrasp_policy.py; a regrasp model's scheme).
    policy: str = "select"
    regrasps: int = DEFAULT_REGRASPS
    # How `model` becomes a scorer (training.scorer.CHECKPOINTS); needed unless baseline. Not part
    # of what the scheme is: excluded from equality and from to_dict().
    loader: ScorerLoader | None = dc.field(default=None, compare=False, repr=False)

    def __post_init__(self):
        check_selection(self.threshold, self.max_attempts)
        if self.proposer not in PROPOSERS:
            raise ValueError(f"--proposer must be one of {', '.join(PROPOSERS)}, got {self.proposer!r}")
        if self.device not in ("cpu", "cuda", "auto") and not (
                self.device.startswith("cuda:") and self.device[5:].isdigit()):
            raise ValueError(f"--device must be cpu, cuda, cuda:N or auto, got {self.device!r}")
        if self.probability not in PROBABILITY_RULES:
            raise ValueError(f"--probability must be one of {', '.join(PROBABILITY_RULES)}, got {self.probability!r}")
        if self.policy not in POLICIES:
            raise ValueError(f"--policy must be one of {', '.join(POLICIES)}, got {self.policy!r}")
        if self.policy == "regrasp":
            regrasp_judge(self.threshold, self.regrasps)  # checks the count
            if self.is_baseline:
                raise ValueError("--policy regrasp needs a regrasp model (--model RUN), not the baseline")
            if self.loader is not None and self.variant() not in REGRASP_NETWORKS:
                raise ValueError(f"--policy regrasp needs a regrasp model ({', '.join(REGRASP_NETWORKS)}); "
                                 f"{self.model} holds {self.variant()}")
        if not self.is_baseline:
            if self.loader is None:
                raise ValueError(f"scheme {self.model!r}: a model scheme needs a scorer loader "
                                 f"(training.scorer.CHECKPOINTS)")
            self.checkpoint()  # raises FileNotFoundError naming what is missing

    @property
    def is_baseline(self) -> bool:
        return self.model == "baseline"

    def variant(self) -> str:
        """'baseline', or the network's Table 1 variant from its checkpoint."""
        return "baseline" if self.is_baseline else self.loader.variant(self.checkpoint())

    def checkpoint(self) -> Path:
        """The file holding the scheme's model (not for the baseline)."""
        return self.loader.checkpoint(self.model)

    def to_dict(self) -> dict:
        """The scheme's settings (what evaluation.json records)."""
        return {f.name: getattr(self, f.name) for f in dc.fields(self) if f.name != "loader"}

    def name(self, variant: str | None = None) -> str:
        """A short label: baseline, or the variant (+cem with the cross-entropy proposer)."""
        return scheme_label(variant or self.variant(), self.proposer, self.probability, self.policy)

    def identity(self) -> dict:
        """What makes two runs of the scheme the same: the checkpoint's bytes, not its path."""
        values = self.to_dict()
        values.pop("device")  # a GPU and a CPU give the same verdicts up to rounding
        if self.is_baseline or self.probability == "calibrated":
            values.pop("probability")  # what evaluations made before the rule existed did: still reused
        if self.policy == "select":  # likewise for evaluations made before the regrasp policy
            values.pop("policy")
            values.pop("regrasps")
        else:  # the regrasp policy neither proposes at random after its first grasp nor re-observes
            values.pop("max_attempts")
        if not self.is_baseline:
            values["model"] = hashlib.sha256(self.checkpoint().read_bytes()).hexdigest()[:16]
        return values


def scheme_label(variant: str, proposer: str, probability: str = "calibrated", policy: str = "select") -> str:
    """'vision', 'vision+cem', 'vision+raw' (the plain sigmoid), 'vision+cem+raw'; 'baseline';
    a regrasp policy's 'regrasp_tactile+regrasp' (its proposer is not used)."""
    if variant == "baseline":
        return variant
    if policy == "regrasp":
        return variant + "+regrasp" + ("" if probability == "calibrated" else "+raw")
    return variant + ("" if proposer == "random" else f"+{proposer}") + ("" if probability == "calibrated" else "+raw")


@dc.dataclass(frozen=True)
class EvaluationPlan:
    object_ids: tuple
    trials_per_object: int = 10
    seed: int = 0
    scenario_yaml: str = ""  # the scenario, as yaml_dump_typed wrote it ("" = defaults)
    gel_generation: tuple = (0, 0)  # the gels the evaluation is run with (left, right)

    def __post_init__(self):
        check_run_plan({"trials-per-object": self.trials_per_object}, self.seed, self.object_ids, "evaluate")

    def specs(self, object_id: str):
        return [EvalTrialSpec(object_id, t, self.seed, tuple(self.gel_generation))
                for t in range(self.trials_per_object)]

    def identity(self) -> dict:
        scenario_hash = hashlib.sha256(self.scenario_yaml.encode()).hexdigest()[:16]
        return {"object_ids": list(self.object_ids), "trials_per_object": self.trials_per_object, "seed": self.seed,
                "scenario_hash": scenario_hash, "gel_generation": list(self.gel_generation),
                # the defaults the text is read over: a changed default is another evaluation
                "scenario_resolved_hash": resolved_scenario_hash(self.scenario_yaml),
                "software_version": __version__}


def scenario_for(plan: EvaluationPlan, object_id: str, sent: PortableScenario | None = None):
    """The scenario of `object_id`'s trials: the plan's, or the portable text the caller sent
    (drake_grasp/collection/portable.py: no sensor file is opened on a worker)."""
    text = sent.scenario_yaml if sent is not None else plan.scenario_yaml
    scenario = load_scenario(data=text) if text else load_scenario()
    scenario.object = dc.replace(scenario.object, catalog_id=object_id, file="")
    return scenario


# ---- worker side -------------------------------------------------------------------------

def _init_worker(threads: int, checkpoints: dict | None = None):
    """threads: torch's (when the model loads) and OpenCV's threads in this process. One, as
    training's data workers do: the simulation, the renderer and the model share the process.
    checkpoints: {model: the checkpoint file's bytes}, sent where the worker's node may not have
    the caller's files (a Ray cluster); None: the model's own path is read."""
    worker_state("evaluation").update(threads=threads, checkpoints=checkpoints or {})
    cv2.setNumThreads(threads)


def _scorer(scheme: Scheme, sensors: dict):
    """The scheme's model, checked against the sensors of the scenario it will see (a study run
    with a calibrated GelSight evaluates networks trained on that sensor's images). `sensors`: the
    sensor-model record of the scenario as given (PortableScenario.sensor_models)."""
    if scheme.is_baseline:
        return None
    state = worker_state("evaluation")
    scorers = state.setdefault("scorers", {})
    key = (scheme.model, json.dumps(sensors, sort_keys=True), scheme.probability)
    if key not in scorers:
        scorers[key] = scheme.loader.load(_checkpoint_here(scheme, state.get("checkpoints", {})),
                                          scheme.device, state.get("threads", 1), sensors,
                                          calibrated=scheme.probability == "calibrated")
    return scorers[key]


def _checkpoint_here(scheme: Scheme, sent: dict) -> Path:
    """The scheme's checkpoint as a file of this machine: its own path, or the bytes the caller
    sent, kept in this machine's temporary folder under their hash (never in the caller's folders)."""
    data = sent.get(scheme.model)
    if data is None:
        return scheme.checkpoint()
    path = Path(tempfile.gettempdir()) / "drake_grasp-checkpoints" / f"{hashlib.sha256(data).hexdigest()}.safetensors"
    if not path.is_file():
        storage.write_bytes(path, data)
    return path


def _world(plan: EvaluationPlan, scheme: Scheme, object_id: str, sent: PortableScenario, meshcat=None):
    state = worker_state("evaluation")
    key = (object_id, scheme, plan.scenario_yaml)
    if state.get("key") != key or meshcat is not None:
        scenario = scenario_for(plan, object_id, sent)
        scorer = _scorer(scheme, sent.sensor_models)
        state["world"] = EvaluationWorld(scenario, scorer=scorer,
                                         proposer=scheme.proposer, threshold=scheme.threshold,
                                         max_attempts=scheme.max_attempts, reobserve=scheme.reobserve,
                                         meshcat=meshcat,
                                         regrasps=scheme.regrasps if scheme.policy == "regrasp" else None,
                                         scheme_name=scheme_label(scorer.variant if scorer else "baseline",
                                                                  scheme.proposer, scheme.probability, scheme.policy))
        state["key"] = key
    return state["world"]


def run_task(plan: EvaluationPlan, scheme: Scheme, object_id: str, trials, sent: PortableScenario | None = None,
             meshcat=None) -> list:
    """The outcomes (as dicts) of `trials` of `object_id`; `sent`: the plan's scenario as
    portable(plan.scenario_yaml) gives it (computed here when not given)."""
    world = _world(plan, scheme, object_id, sent or portable(plan.scenario_yaml), meshcat)
    specs = plan.specs(object_id)
    outcomes = []
    for t in trials:
        exit_if_orphaned()  # the evaluation was killed: stop rather than simulate for nobody
        outcomes.append(world.run(specs[t]).to_dict())
    return outcomes


def _run_task(args, meshcat=None):
    return run_task(*args, meshcat=meshcat)


# ---- the parent --------------------------------------------------------------------------

def tasks_for(plan: EvaluationPlan, scheme: Scheme, chunk: int = DEFAULT_CHUNK) -> list:
    """(plan, scheme, object id, trials, portable scenario) per chunk of an object's trials: the
    scenario's sensor files are read here, once, and travel as content (a Ray node has its own disk)."""
    sent = portable(plan.scenario_yaml)
    tasks = []
    for object_id in plan.object_ids:
        for first in range(0, plan.trials_per_object, chunk):
            trials = list(range(first, min(plan.trials_per_object, first + chunk)))
            tasks.append((plan, scheme, object_id, trials, sent))
    return tasks


def evaluate(plan: EvaluationPlan, scheme: Scheme, out_dir, *, workers: int = 1, progress: bool = True,
             meshcat=None, reuse: bool = True, chunk: int = DEFAULT_CHUNK, backend="local") -> dict:
    """Runs `scheme` over `plan` and returns the summary it writes to out_dir/evaluation.json.
    `backend`: drake_grasp.pool's; on Ray the model's checkpoint travels to the workers with the
    tasks, the outcomes come back, and only this process writes into out_dir. A task Ray had to
    retry (its worker or node died) is listed in the summary ("retried_tasks")."""
    with output_lock(out_dir, "evaluate"):
        return _evaluate(plan, scheme, Path(out_dir), workers=workers, progress=progress, meshcat=meshcat,
                         reuse=reuse, chunk=chunk, backend=Backend.of(backend))


def _evaluate(plan, scheme, out_dir: Path, *, workers, progress, meshcat, reuse, chunk, backend) -> dict:
    name = scheme.name()  # reads the model's checkpoint header: a bad file is an error before anything runs
    identity = {"plan": plan.identity(), "scheme": scheme.identity()}
    if reuse:
        summary = _finished_summary(out_dir)
        if summary is not None and summary.get("identity") == identity:
            return summary
    (out_dir / SUMMARY).unlink(missing_ok=True)  # a summary of other inputs never stands beside new trials
    if workers < 1:
        raise ValueError(f"--workers must be positive, got {workers}")
    if meshcat is not None:
        workers, backend = 1, Backend()  # one visualiser, in this process
    initargs = (1,)  # one torch and OpenCV thread per process, in this process too, beside the simulation
    if backend.name == "ray" and not scheme.is_baseline:
        initargs = (1, {scheme.model: scheme.checkpoint().read_bytes()})
    tasks = tasks_for(plan, scheme, chunk)
    total = len(plan.object_ids) * plan.trials_per_object

    bar = tqdm(total=total, unit="trial", desc=name, disable=not progress, smoothing=0.1)
    start = time.perf_counter()
    outcomes, retried = [], []

    def note_retry(index, attempts):  # a worker or node died under the task: its trials ran again, kept once
        _, _, object_id, trials, _ = tasks[index]
        retried.append({"object_id": object_id, "trials": trials, "attempts": attempts})
        tqdm.write(f"{name}: trials {trials[0]}-{trials[-1]} of {object_id} were retried ({attempts} attempts: "
                   f"their first worker or node died); kept once")

    try:
        for chunk_outcomes in run_tasks(functools.partial(_run_task, meshcat=meshcat), tasks, workers=workers,
                                        initializer=_init_worker, initargs=initargs, backend=backend,
                                        retried=note_retry):
            outcomes.extend(chunk_outcomes)
            bar.update(len(chunk_outcomes))
            bar.set_postfix(success=f"{np.mean([o['success'] for o in outcomes]):.0%}",
                            attempts=f"{np.mean([o['attempts'] for o in outcomes]):.1f}")
    finally:
        bar.close()
    wall = time.perf_counter() - start
    order = {object_id: i for i, object_id in enumerate(plan.object_ids)}
    outcomes.sort(key=lambda o: (order[o["object_id"]], o["trial"]))
    summary = summarise(outcomes, plan)
    summary.update(name=name, scheme=scheme.to_dict(), identity=identity, workers=workers, wall_seconds=wall,
                   worker_seconds=float(sum(o["wall_s"] for o in outcomes)),
                   seconds_per_attempt=float(sum(o["wall_s"] for o in outcomes)) / max(1, summary["attempts_total"]))
    if retried:
        summary["retried_tasks"] = retried
    storage.write_text(out_dir / TRIALS, "".join(json.dumps(outcome) + "\n" for outcome in outcomes))
    storage.write_json(out_dir / SUMMARY, summary, indent=1)
    return summary


def summarise(outcomes: list, plan: EvaluationPlan) -> dict:
    """Per-object and total success, attempts per trial, and how the failures ended."""
    per_object = {}
    for object_id in plan.object_ids:
        mine = [o for o in outcomes if o["object_id"] == object_id]
        per_object[object_id] = {
            "trials": len(mine), "successes": int(sum(o["success"] for o in mine)),
            "success_rate": float(np.mean([o["success"] for o in mine])) if mine else None,
            "mean_attempts": float(np.mean([o["attempts"] for o in mine])) if mine else None}
    attempts = np.array([o["attempts"] for o in outcomes], float)
    statuses = [o["status"] for o in outcomes]
    return {
        "per_object": per_object,
        "trials": len(outcomes),
        "successes": int(sum(o["success"] for o in outcomes)),
        "total_success": float(np.mean([o["success"] for o in outcomes])) if outcomes else None,
        "mean_attempts": float(attempts.mean()) if len(attempts) else None,
        "median_attempts": float(np.median(attempts)) if len(attempts) else None,
        "max_attempts_used": int(attempts.max()) if len(attempts) else None,
        "attempts_total": int(attempts.sum()),
        "status_counts": {s: statuses.count(s) for s in ("lifted", "gave_up", "failed", "error")},
        "lifted_success_rate": _rate([o["success"] for o in outcomes if o["status"] == "lifted"]),
        "score_seconds": float(sum(o["score_s"] for o in outcomes)),
        "reobservation": reobservation_summary(outcomes),
    }


def reobservation_summary(outcomes: list) -> dict:
    """How often the scene was re-imaged after a rejected closure, how often that replaced the
    fit and how far the replaced fits moved; and (simulator truth, analysis only) how far the
    objects had moved from Ta at their closures' Tb."""
    records = [r for o in outcomes for r in o.get("reobservations", [])]
    moved = [r["fit_shift_m"] for r in records if r["refit"]]
    shifts = [d for o in outcomes for d in o.get("object_shift_m", [])]
    return {"reobservations": len(records), "refits": len(moved),
            "trials_with_refit": sum(any(r["refit"] for r in o.get("reobservations", [])) for o in outcomes),
            "mean_refit_shift_m": float(np.mean(moved)) if moved else None,
            "max_refit_shift_m": float(np.max(moved)) if moved else None,
            "mean_object_shift_at_tb_m": float(np.mean(shifts)) if shifts else None,
            "max_object_shift_at_tb_m": float(np.max(shifts)) if shifts else None}


def _rate(values):
    return float(np.mean(values)) if values else None


def _finished_summary(out_dir: Path) -> dict | None:
    """The folder's evaluation.json, None when there is none or it cannot be read (then rerun)."""
    try:
        summary = json.loads((out_dir / SUMMARY).read_text())
    except (OSError, ValueError):
        return None
    return summary if isinstance(summary, dict) else None


def read_outcomes(out_dir) -> list:
    with open(Path(out_dir) / TRIALS) as f:
        return [json.loads(line) for line in f if line.strip()]
