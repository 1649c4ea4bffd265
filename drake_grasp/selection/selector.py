"""The grasp selector: the paper's Section 4 loop as one state machine in the diagram.

rest (Ta: the front images and the unloaded gels are kept, the depth cylinder is fitted) ->
[propose theta, plan] -> approach -> close with force F -> settle (Tb) -> [score the Tb images
against Ta with the model] -> if the predicted success is at least the threshold: lift -> hold
-> done (the outcome is observed); otherwise: release (reopen) -> [propose again] -> retreat (up
to the old pre-grasp pose and over to the new one) -> approach (down) -> close ... After
`max_attempts` rejected closures the trial gives up (a failure). Without a scorer (the
data-collection baseline) the first closure is lifted.

With simulate_transit=False (the default procedure, as in data collection) the move over from
one pre-grasp pose to the next is not simulated: the driver puts the arm at the new pre-grasp pose
when the approach begins (Station.place_arm). Both pre-grasp poses clear the object's top, so that
move touches nothing; the retreat, where the open fingers leave the object, and the descent are
simulated. That move was 1.5 s of the 3.3 s a rejected closure simulated (the wrist turns to
the new phi).

Everything lives in abstract state and advances in one periodic unrestricted update, as in
controllers.GraspSequencer, whose constants and closing logic this follows. Randomness: proposal
k of a trial draws from a generator seeded by the trial parameter [seed, object key, trial] and
k, so every scheme that reaches proposal k makes the same draw, whatever ran before.

.. pydrake_system::

    name: GraspSelector
    input_ports:
    - wsg_state (2: gap m, gap rate m/s)
    - wsg_force (1: grip force the WSG controller applies, N)
    - depth_image (the front depth camera; ImageDepth32F)
    - rgb_image (only if the model reads it: the front colour camera; ImageRgba8U)
    - gelsight_left_image, gelsight_right_image (only if the model reads them; numpy uint8)
    - body_poses (only if the model reads the gripper pose)
    output_ports:
    - arm_position (7)
    - wsg_position (1)
    - wsg_force_limit (1)
"""

import dataclasses as dc
import enum
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from drake_grasp.controllers import (ARRIVAL_DWELL_S, CLOSING_SPEED_M_PER_S, GRIP_TARGET_GAP_M,
                                     REST_DWELL_S, SETTLE_S, UPDATE_PERIOD_S, CommandOutputs, GraspPlan,
                                     fingers_stopped_since)
from drake_grasp.motion import REST_POSITIONS, WSG_OPEN_GAP_M, joint_trajectory

DEFAULT_THRESHOLD = 0.9  # the paper's
DEFAULT_MAX_ATTEMPTS = 50  # the paper's longest trial needed 45 grasps
# Reopening after a rejection: just under the WSG-50's 420 mm/s (hardware.md); the fingers
# move away from the object, so nothing argues for opening slowly (and at 0.2 m/s the reopening
# was a sixth of a rejected closure's simulated time).
OPENING_SPEED_M_PER_S = 0.4
OPEN_TOLERANCE_M = 0.005  # "open" once the gap is this close to the commanded opening
RELEASE_TIMEOUT_S = 1.0  # move on even if something keeps the fingers from opening fully
PLAN_TRIES = 5  # redraws of a proposal whose IK fails before the trial fails


class Mode(enum.IntEnum):
    REST = 0  # arm at rest, out of the camera's view; Ta is its last moment
    APPROACH = 1  # down to the grasp pose (the first: from rest, if the transit is simulated)
    CLOSE = 2
    SETTLE = 3  # Tb is its last moment: the model scores the grasp here
    RELEASE = 4  # rejected: the fingers reopen
    RETREAT = 5  # straight up from the rejected grasp to its pre-grasp pose (then over, if simulated)
    LIFT = 6
    HOLD = 7  # Tc is its last moment
    DONE = 8  # a grasp was lifted and held: the outcome is the object's state
    GAVE_UP = 9  # max_attempts closures rejected: a failed trial
    FAILED = 10  # nothing could be proposed (no object seen, IK); the reason is in the state


TERMINAL_MODES = (Mode.DONE, Mode.GAVE_UP, Mode.FAILED)


@dc.dataclass(frozen=True)
class Attempt:
    theta: np.ndarray  # [x, y, z, phi, F]
    score: float | None  # predicted success at Tb (None: no model)
    accepted: bool
    tb_s: float  # simulated time of Tb
    pose_tb: np.ndarray | None = None  # grasp frame at Tb [x, y, z, qw, qx, qy, qz], if read


@dc.dataclass
class SelectionState:
    mode: Mode
    mode_start_s: float
    plan: GraspPlan | None = None
    trajectory: object = None  # PiecewisePolynomial of the arm in this mode, or None: hold q_hold
    q_hold: np.ndarray = dc.field(default_factory=lambda: REST_POSITIONS.copy())
    theta: np.ndarray | None = None  # the proposal being executed
    close_start_s: float | None = None  # when the fingers began to close
    stopped_since_s: float | None = None
    release_start_s: float | None = None  # when the fingers began to reopen ...
    release_gap_m: float = 0.0  # ... from this gap
    fit: object = None  # the CylinderFit made at Ta
    ta: dict = dc.field(default_factory=dict)  # modality -> image at Ta
    attempts: tuple = ()  # Attempt per closure so far
    plan_failures: int = 0  # proposals dropped because IK failed
    failure: str = ""
    score_seconds: float = 0.0  # wall time spent in the scorer

    def __deepcopy__(self, memo):
        # Drake clones abstract state on every update; every field here is replaced, never
        # mutated in place (tuples, images, trajectories), so a shallow copy is a safe clone and
        # spares copying the Ta images and the trajectory 100 times a simulated second.
        return dc.replace(self)

    @property
    def history(self) -> tuple:
        """((theta, score), ...): what a proposer learns from."""
        return tuple((a.theta, a.score) for a in self.attempts)


class GraspSelector(CommandOutputs, LeafSystem):
    def __init__(self, *, planner, proposer, scorer=None, threshold: float = DEFAULT_THRESHOLD,
                 max_attempts: int = DEFAULT_MAX_ATTEMPTS, grasp_frame=None, rest_dwell_s: float = REST_DWELL_S,
                 simulate_transit: bool = True):
        """planner: CylinderGraspPlanner (fit, plan_theta); proposer: proposers.*; scorer: None
        (lift the first proposal) or an object with `modalities` and `score(ta, tb, pose)`
        returning a probability; grasp_frame: the station plant's `grasp_center` frame (needed
        only by models that read the gripper pose). threshold and max_attempts are defaults of a
        context parameter (`set_selection`). simulate_transit=False: every approach starts at
        its pre-grasp pose and the driver must put the arm there (Station.place_arm) when the
        approach begins (the first from rest, the others after a retreat)."""
        super().__init__()
        check_selection(threshold, max_attempts)
        self._planner, self._proposer, self._scorer = planner, proposer, scorer
        self._rest_dwell_s, self._simulate_transit = rest_dwell_s, simulate_transit
        modalities = tuple(scorer.modalities) if scorer is not None else ()
        self._modalities = modalities
        self._wsg_state_port = self.DeclareVectorInputPort("wsg_state", 2)
        self._wsg_force_port = self.DeclareVectorInputPort("wsg_force", 1)
        self._depth_port = self.DeclareAbstractInputPort("depth_image", AbstractValue.Make(ImageDepth32F()))
        self._image_ports = {"depth": self._depth_port}
        if "rgb" in modalities:
            self._image_ports["rgb"] = self.DeclareAbstractInputPort("rgb_image", AbstractValue.Make(ImageRgba8U()))
        for side in ("left", "right"):
            if f"gelsight_{side}" in modalities:
                self._image_ports[f"gelsight_{side}"] = self.DeclareAbstractInputPort(
                    f"gelsight_{side}_image", AbstractValue.Make(np.zeros((1, 1, 3), np.uint8)))
        self._poses_port = None
        if "pose" in modalities:
            if grasp_frame is None:
                raise ValueError("a model that reads the gripper pose needs grasp_frame=")
            self._grasp_body_index = grasp_frame.body().index()
            self._X_BG = grasp_frame.GetFixedPoseInBodyFrame()
            self._poses_port = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        # [seed, object key, trial]: the proposals' random streams; [threshold, max attempts].
        self._trial_index = self.DeclareNumericParameter(BasicVector([0.0, 0.0, 0.0]))
        self._selection_index = self.DeclareNumericParameter(BasicVector([threshold, float(max_attempts)]))
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(SelectionState(Mode.REST, 0.0)))
        # Outputs depend on time and state only (no feedthrough), as in GraspSequencer.
        depends = {self.time_ticket(), self.all_state_ticket()}
        self.DeclareVectorOutputPort("arm_position", 7, self._calc_arm_position, prerequisites_of_calc=depends)
        self.DeclareVectorOutputPort("wsg_position", 1, self._calc_wsg_position, prerequisites_of_calc=depends)
        self.DeclareVectorOutputPort("wsg_force_limit", 1, self._calc_force_limit, prerequisites_of_calc=depends)
        self.DeclarePeriodicUnrestrictedUpdateEvent(UPDATE_PERIOD_S, 0.0, self._update)

    # ---- parameters and queries ----

    @property
    def modalities(self) -> tuple:
        return self._modalities

    def set_trial(self, context, seed: int, object_key: int, trial: int) -> None:
        context.get_mutable_numeric_parameter(self._trial_index).SetFromVector([seed, object_key, trial])

    def set_selection(self, context, threshold: float, max_attempts: int) -> None:
        check_selection(threshold, max_attempts)
        context.get_mutable_numeric_parameter(self._selection_index).SetFromVector([threshold, max_attempts])

    def selection(self, context) -> tuple:
        threshold, cap = context.get_numeric_parameter(self._selection_index).value()
        return float(threshold), int(cap)

    def proposal_rng(self, context, attempt: int, retry: int = 0) -> np.random.Generator:
        seed, key, trial = (int(v) for v in context.get_numeric_parameter(self._trial_index).value())
        return np.random.default_rng([seed, key, trial, 2, attempt, retry])  # stream 2: proposals

    def state(self, context) -> SelectionState:
        return context.get_abstract_state(self._state_index).get_value()

    def mode(self, context) -> Mode:
        return self.state(context).mode

    def finished(self, context) -> bool:
        return self.mode(context) in TERMINAL_MODES

    # ---- the state machine ----

    def _update(self, context, discrete_state):
        t = context.get_time()
        old = self.state(context)
        new = dc.replace(old)
        elapsed = t - old.mode_start_s
        next_mode = None
        if old.mode == Mode.REST and elapsed >= self._rest_dwell_s:
            next_mode = self._begin(context, new, t)
        elif old.mode == Mode.APPROACH and t >= old.trajectory.end_time() + ARRIVAL_DWELL_S:
            next_mode = Mode.CLOSE
            new.trajectory, new.q_hold, new.close_start_s, new.stopped_since_s = None, old.plan.q_grasp, t, None
        elif old.mode == Mode.CLOSE:
            new.stopped_since_s = self._stopped_since(context, old, t)
            stopped = new.stopped_since_s is not None and t - new.stopped_since_s >= 0.05
            if stopped or self._commanded_gap(old, t) <= GRIP_TARGET_GAP_M:
                next_mode = Mode.SETTLE
        elif old.mode == Mode.SETTLE and elapsed >= SETTLE_S:
            next_mode = self._judge(context, new, t)
        elif old.mode == Mode.RELEASE and self._released(context, old, t):
            next_mode = self._next_proposal(context, new, t)
        elif old.mode == Mode.RETREAT and t >= old.trajectory.end_time():
            next_mode = Mode.APPROACH  # old.plan is already the next proposal's (_next_proposal)
            new.trajectory = joint_trajectory([old.plan.q_pregrasp, old.plan.q_grasp], t,
                                              speed_fraction=old.plan.speed_fraction)
            new.q_hold = old.plan.q_grasp
        elif old.mode == Mode.LIFT and t >= old.trajectory.end_time():
            next_mode = Mode.HOLD
            new.trajectory, new.q_hold = None, old.plan.q_lift
        elif old.mode == Mode.HOLD and elapsed >= old.plan.hold_s:
            next_mode = Mode.DONE
        if next_mode is not None:
            new.mode, new.mode_start_s = next_mode, t
        discrete_state.get_mutable_abstract_state(self._state_index).set_value(new)

    def _begin(self, context, new: SelectionState, t: float) -> Mode:
        """End of REST (Ta): keep the unloaded images, fit the cylinder, make the first proposal."""
        new.ta = self._read_images(context)
        try:
            new.fit = self._planner.fit(self._depth_port.Eval(context))
        except ValueError as error:  # nothing seen in the workspace
            new.failure = str(error)
            return Mode.FAILED
        if not self._propose(context, new):
            return Mode.FAILED
        plan = new.plan
        waypoints = [plan.q_rest, plan.q_pregrasp, plan.q_grasp] if self._simulate_transit \
            else [plan.q_pregrasp, plan.q_grasp]
        new.trajectory = joint_trajectory(waypoints, t, speed_fraction=plan.speed_fraction)
        new.q_hold = plan.q_grasp
        return Mode.APPROACH

    def _propose(self, context, new: SelectionState) -> bool:
        """Draws the next theta and plans it (redrawing when IK fails); False: no plan found."""
        k = len(new.attempts)
        for retry in range(PLAN_TRIES):
            rng = self.proposal_rng(context, k, retry)
            theta = np.asarray(self._proposer.propose(new.fit, new.history, rng), float)
            try:
                new.plan, new.theta = self._planner.plan_theta(theta, new.fit), theta
                new.close_start_s = new.release_start_s = new.stopped_since_s = None
                return True
            except (RuntimeError, ValueError) as error:  # IK failure, a height below the table, ...
                new.plan_failures += 1
                new.failure = f"proposal {k}: {error}"
        new.failure = f"no plannable proposal in {PLAN_TRIES} draws; last: {new.failure}"
        return False

    def _judge(self, context, new: SelectionState, t: float) -> Mode:
        """Tb: the model's verdict on the closed grasp; lift it or let go."""
        threshold, _ = self.selection(context)
        score, pose = None, None
        if self._scorer is not None:
            tb = self._read_images(context)
            pose = self._grasp_pose(context) if self._poses_port is not None else None
            start = time.perf_counter()
            score = float(self._scorer.score(new.ta, tb, pose))
            new.score_seconds += time.perf_counter() - start
        accepted = score is None or score >= threshold
        new.attempts = new.attempts + (Attempt(new.theta, score, accepted, t, pose),)
        if accepted:
            new.trajectory = joint_trajectory([new.plan.q_grasp, new.plan.q_lift], t,
                                              speed_fraction=new.plan.speed_fraction)
            return Mode.LIFT
        new.release_start_s = t
        new.release_gap_m = float(self._wsg_state_port.Eval(context)[0])
        return Mode.RELEASE

    def _released(self, context, state: SelectionState, t: float) -> bool:
        if t - state.release_start_s >= RELEASE_TIMEOUT_S:
            return True
        gap = self._wsg_state_port.Eval(context)[0]
        return (self._commanded_gap(state, t) >= state.plan.open_gap_m
                and gap >= state.plan.open_gap_m - OPEN_TOLERANCE_M)

    def _next_proposal(self, context, new: SelectionState, t: float) -> Mode:
        _, cap = self.selection(context)
        if len(new.attempts) >= cap:
            new.failure = f"every one of {cap} closures was rejected"
            return Mode.GAVE_UP
        old_plan = new.plan
        if not self._propose(context, new):
            return Mode.FAILED
        # Straight up from the rejected grasp (and, when the transit is simulated, on over to
        # the new pre-grasp pose); the approach then goes down to the new grasp.
        waypoints = [old_plan.q_grasp, old_plan.q_pregrasp]
        if self._simulate_transit:
            waypoints.append(new.plan.q_pregrasp)
        new.trajectory = joint_trajectory(waypoints, t, speed_fraction=new.plan.speed_fraction)
        new.q_hold = waypoints[-1]
        return Mode.RETREAT

    # ---- sensing ----

    def _read_images(self, context) -> dict:
        """Copies of the images the model reads (rendered only now: cameras render on demand)."""
        images = {}
        for modality in self._modalities:
            if modality == "pose":
                continue
            value = self._image_ports[modality].Eval(context)
            images[modality] = _as_array(value, modality)
        return images

    def _grasp_pose(self, context) -> np.ndarray:
        X_WG = self._poses_port.Eval(context)[self._grasp_body_index] @ self._X_BG
        q = X_WG.rotation().ToQuaternion()
        return np.r_[X_WG.translation(), q.w(), q.x(), q.y(), q.z()]

    def _stopped_since(self, context, state: SelectionState, t: float):
        return fingers_stopped_since(self._wsg_state_port.Eval(context)[1], self._wsg_force_port.Eval(context)[0],
                                     state, t)

    def _commanded_gap(self, state: SelectionState, t: float) -> float:
        """Open on the way in; a ramp at the closing speed to past fully shut (the force limit
        sets the squeeze, as in GraspSequencer); after a rejection, a ramp back open from where
        the fingers stood."""
        if state.plan is None:
            return WSG_OPEN_GAP_M
        if state.release_start_s is not None:
            ramp = state.release_gap_m + OPENING_SPEED_M_PER_S * (t - state.release_start_s)
            return min(state.plan.open_gap_m, ramp)
        if state.close_start_s is None:
            return state.plan.open_gap_m
        ramp = state.plan.open_gap_m - CLOSING_SPEED_M_PER_S * (t - state.close_start_s)
        return max(GRIP_TARGET_GAP_M, ramp)



def _as_array(value, modality: str) -> np.ndarray:
    if modality == "rgb":
        return np.array(value.data[..., :3], copy=True)  # (H, W, 3) uint8
    if modality == "depth":
        return np.array(value.data[..., 0], copy=True)  # (H, W) float32 m
    return np.array(value, copy=True)  # GelSight (H, W, 3) uint8


def check_selection(threshold: float, max_attempts: int) -> None:
    if not 0.0 <= threshold <= 1.0:
        raise ValueError(f"--threshold must be in [0, 1], got {threshold}")
    if int(max_attempts) != max_attempts or max_attempts < 1:
        raise ValueError(f"--max-attempts must be a positive integer, got {max_attempts}")
