"""One evaluation trial: a station with the grasp selector, reset to a seeded placement.

An `EvaluationWorld` runs the paper's Section 6.2 trial in a `world.GraspWorld` (one station,
one object): the grasp machine with proposed grasps as its source and, with a model, the
classifier as its judge. Every trial starts from the diagram's default context with the object
put at the trial's own pose. The pose, the proposals' random streams and the GelSight noise
streams depend on (seed, object, trial) alone, never on the scheme, so every scheme meets each
object in the same poses and, until their choices differ, makes the same proposals: schemes are
compared trial by trial.

The outcome uses the data-collection label, the world's success rule (`world.grasp_succeeded`).
A trial that gives up after `max_attempts` rejected closures, or finds nothing to propose, is a
failure.

For analysis only, the outcome also records how far the object had moved from its Ta pose at
each Tb (`object_shift_m`, `object_yaw_change_rad`), read from the plant: simulator truth that no
model and no proposer ever sees. What the robot itself saw is in `reobservations` (selector.py).
"""

import dataclasses as dc
import time
import zlib

import numpy as np

from drake_grasp.collection.planner import CylinderGraspPlanner
from drake_grasp.controllers import Mode
from drake_grasp.plans import DEFAULT_MAX_ATTEMPTS, DEFAULT_THRESHOLD, Judge
from drake_grasp.rig import draw_placement
from drake_grasp.scenario import depth_camera
from drake_grasp.selection.proposers import make_proposer
from drake_grasp.selection.regrasp_policy import RegraspPolicy, regrasp_judge
from drake_grasp.selection.selector import ProposedGrasps
from drake_grasp.world import GraspWorld

# GelSight noise stream of a snapshot: trial * stride + k, k = 0 at Ta, 1 + attempt at each Tb.
SNAPSHOT_STRIDE = 10_000
# Simulated seconds allowed per trial: the approach from rest plus a generous time per closure
# (one rejected closure takes about 3 s with the transit simulated: close, settle, reopen, up,
# over, down).
TRIAL_BASE_S, TRIAL_PER_ATTEMPT_S = 10.0, 8.0


@dc.dataclass(frozen=True)
class EvalTrialSpec:
    object_id: str
    trial: int  # 0 .. trials per object - 1
    seed: int = 0
    gel_generation: tuple = (0, 0)

    @property
    def object_key(self) -> int:
        """A stable number for the object (CRC-32 of its id), for the random streams."""
        return zlib.crc32(self.object_id.encode())

    def placement(self):
        """(x, y, yaw) of the object: the data-collection workspace, seeded by (seed, object, trial)."""
        rng = np.random.default_rng([self.seed, self.object_key, self.trial, 1])  # stream 1: placement
        return draw_placement(rng)


@dc.dataclass
class TrialOutcome:
    object_id: str
    trial: int
    seed: int
    scheme: str
    success: bool
    status: str  # lifted | gave_up | failed | error
    attempts: int  # closures made (the lifted one included)
    scores: list  # the model's prediction at each closure (None for the baseline)
    thetas: list  # [x, y, z, phi, F] of each closure
    lift_height_m: float
    placement: list  # [x, y, yaw] of the object
    plan_failures: int
    failure: str
    sim_s: float
    wall_s: float
    score_s: float  # wall time inside the model
    # Simulator truth, for analysis only (never seen by the model or the proposer): per closure,
    # the object's planar distance (m) and yaw change (rad, in (-pi, pi]) from its Ta pose at Tb.
    object_shift_m: list = dc.field(default_factory=list)
    object_yaw_change_rad: list = dc.field(default_factory=list)
    # Per re-observation after a rejected closure (selector.Reobservation): closures before it,
    # how far the fresh fit's centre lay from the fit in use (m), and whether it replaced it.
    reobservations: list = dc.field(default_factory=list)
    # A regrasp policy's advice at each rejected closure ([rated probability, dx, dy, dz, dphi, dF];
    # None where there was none): regrasp_policy.py.
    advice: list = dc.field(default_factory=list)

    def to_dict(self) -> dict:
        """The outcome's fields; `advice` only where some closure had one, so the trials of the
        paper's schemes are written as they were before regrasping existed."""
        values = dc.asdict(self)
        if all(a is None for a in values["advice"]):
            values.pop("advice")
        return values


def planar_displacement(X_WO_a, X_WO_b) -> tuple:
    """(distance m in the table plane, yaw change rad in (-pi, pi]) of the object from pose a to b;
    yaw is the heading of the object's x axis projected on the table."""
    shift = float(np.hypot(*(X_WO_b.translation()[:2] - X_WO_a.translation()[:2])))
    R_a, R_b = X_WO_a.rotation().matrix(), X_WO_b.rotation().matrix()
    change = np.arctan2(R_b[1, 0], R_b[0, 0]) - np.arctan2(R_a[1, 0], R_a[0, 0])
    return shift, float(np.pi - np.mod(np.pi - change, 2.0 * np.pi))


class EvaluationWorld:
    """The closed-loop evaluation on one object: a `GraspWorld` whose grasp machine takes its
    grasps from a proposer and, with a model, is judged by the classifier at Tb."""

    def __init__(self, scenario, *, scorer=None, proposer: str = "random", threshold: float = DEFAULT_THRESHOLD,
                 max_attempts: int = DEFAULT_MAX_ATTEMPTS, scheme_name: str = "", reobserve: bool = True,
                 meshcat=None, regrasps: int | None = None):
        """regrasps: None, the paper's selection (proposer, threshold, max_attempts); K, the regrasp
        policy with at most K regrasps (regrasp_policy.py; an action-conditioned scorer)."""
        procedure = scenario.procedure
        planner = CylinderGraspPlanner(depth_camera_config=depth_camera(scenario), lift_m=procedure.lift_m,
                                       hold_s=procedure.hold_s)
        if regrasps is not None:
            if not getattr(scorer, "rates_adjustments", False):
                raise ValueError("the regrasp policy needs an action-conditioned model (a regrasp model: "
                                 "drake-grasp train --model regrasp_...)")
            judge, source = regrasp_judge(threshold, regrasps), RegraspPolicy(planner)
        else:
            judge = Judge(threshold, max_attempts) if scorer is not None else None
            source = ProposedGrasps(planner, make_proposer(proposer, planner), reobserve=reobserve)
        self.threshold = threshold
        self.max_attempts = judge.max_attempts if judge is not None else max_attempts
        self.scheme_name = scheme_name or (getattr(scorer, "variant", "model") if scorer else "baseline")
        self.world = GraspWorld(scenario, source=source, judge=judge, scorer=scorer, meshcat=meshcat)
        self.station = self.world.station

    def run(self, spec: EvalTrialSpec) -> TrialOutcome:
        wall_start = time.perf_counter()
        world = self.world
        outcome = TrialOutcome(object_id=spec.object_id, trial=spec.trial, seed=spec.seed, scheme=self.scheme_name,
                               success=False, status="error", attempts=0, scores=[], thetas=[],
                               lift_height_m=float("nan"), placement=[float(v) for v in spec.placement()],
                               plan_failures=0, failure="", sim_s=0.0, wall_s=0.0, score_s=0.0)
        try:
            world.reset(trial_words=(spec.seed, spec.object_key, spec.trial), placement=spec.placement(),
                        gel_generation=spec.gel_generation, snapshot=SNAPSHOT_STRIDE * spec.trial,
                        judge=(self.threshold, self.max_attempts))
            self._run(spec, outcome)
        except RuntimeError as error:  # a simulation that failed (solver divergence, timeout)
            outcome.status, outcome.success, outcome.failure = "error", False, f"simulation failed: {error}"
        state = world.state()
        outcome.attempts = len(state.attempts)
        outcome.scores = [a.score for a in state.attempts]
        outcome.thetas = [[float(v) for v in a.theta] for a in state.attempts]
        outcome.plan_failures = state.plan_failures
        outcome.reobservations = [r.to_dict() for r in state.observations]
        outcome.advice = [None if a.advice is None else [float(v) for v in a.advice] for a in state.attempts]
        outcome.score_s = world.classifier.seconds if world.classifier is not None else 0.0
        outcome.failure = outcome.failure or state.failure
        outcome.sim_s = float(world.context.get_time())
        outcome.wall_s = time.perf_counter() - wall_start
        return outcome

    def _run(self, spec: EvalTrialSpec, outcome: TrialOutcome):
        t_max = TRIAL_BASE_S + TRIAL_PER_ATTEMPT_S * self.max_attempts
        poses = {}

        def record_tb(k):
            shift_m, yaw_rad = planar_displacement(poses["ta"], self.world.object_pose())
            outcome.object_shift_m.append(shift_m)
            outcome.object_yaw_change_rad.append(yaw_rad)

        # Each closure's Tb gets its own GelSight noise stream, set as the closure begins.
        state = self.world.run_closures(
            t_max, on_reference=lambda s: poses.update(ta=self.world.object_pose()),
            on_close=lambda k: self.world.set_snapshot(SNAPSHOT_STRIDE * spec.trial + 1 + k), on_tb=record_tb)
        if state.mode == Mode.LIFT:
            X_WO_tb = self.world.object_pose()
            self.world.finish_hold(t_max)
            outcome.lift_height_m, outcome.success, _ = self.world.lift_outcome(X_WO_tb)
            outcome.status = "lifted"
            return
        outcome.status = {Mode.GAVE_UP: "gave_up", Mode.FAILED: "failed"}.get(state.mode, "error")
