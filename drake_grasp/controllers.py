"""The grasp machine: the one state machine that drives the station through grasps.

rest (the paper's Ta is its last moment) -> [observe the front depth image, take the next grasp
from the source] -> approach (down to the grasp pose; from rest first if the transit is
simulated) -> close with force F -> settle (Tb) -> [the judge's verdict] -> lift -> hold (Tc at
its end) -> done. A rejected grasp is released (the fingers reopen) and the arm retreats up to
its pre-grasp pose; the source gives the next grasp and the machine approaches again, until the
judge's cap on closures ends the trial (gave up). A source that re-observes (`source.reobserves`)
has the arm retreat on to rest, out of the camera's view, and re-images the scene there (mode
REOBSERVE) before it gives the next grasp: earlier closures may have pushed the object.

Two parts plug in:
- the *source* says where the grasps come from: a fixed plan (`FixedGrasp`, the scripted grasp),
  the data-collection draw (`collection.planner.CollectionDraw`) or a proposer fed by what was
  tried (`selection.selector.ProposedGrasps`);
- the *judge* says whether a closed grasp is lifted: none (lift every grasp: data collection is
  "no judge, one attempt") or `Judge(threshold, max_attempts)`, which reads the success
  probability on the `success_probability` input port at Tb (a `classifier.GraspOutcomeClassifier`
  wired from the station's sensors).

The mode, the current grasp and the arm trajectory live in abstract state, advanced by a periodic
unrestricted update (the MIT manipulation course's pattern); the outputs are pure functions of
that state and time. Randomness comes from the trial parameter in the context (`set_trial`),
never from global state: the source turns it into the random stream of each grasp.

With simulate_transit=False an approach starts at its pre-grasp pose, and whoever runs the
simulation must put the arm there when the approach begins, and at rest when REOBSERVE begins
(`Station.place_arm`; `world.GraspWorld` does): those free-space moves touch nothing.
"""

import dataclasses as dc
import enum

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import ImageDepth32F

from drake_grasp.motion import REST_POSITIONS, WSG_OPEN_GAP_M, joint_trajectory
from drake_grasp.plans import ADVICE_SIZE, GraspPlan, Judge, check_selection

# The paper's rig closed the fingers at 80 mm/s (docs/hardware.md).
CLOSING_SPEED_M_PER_S = 0.08
# Reopening after a rejection: just under the WSG-50's 420 mm/s (docs/hardware.md); the fingers
# move away from the object, so nothing argues for opening slowly (and at 0.2 m/s the reopening
# was a sixth of a rejected closure's simulated time).
OPENING_SPEED_M_PER_S = 0.4
# A grip command aims past fully closed, so the force limit (not the position error) sets the
# squeeze whatever the object's width; 40 mm x 2000 N/m is beyond the WSG's 80 N.
GRIP_TARGET_GAP_M = -0.04
# The fingers are "stopped" on the object when the gap changes slower than this.
STOPPED_GAP_RATE_M_PER_S = 0.004
SETTLE_S = 0.15  # after the squeeze, before Tb, so the contact forces are steady
# The PD arm lags its trajectory by a few mm at the end of a fast move; wait this long at the
# grasp pose before closing (measured: 5 mm lag at arrival, under 0.5 mm after 0.1 s).
ARRIVAL_DWELL_S = 0.1
REST_DWELL_S = 0.1  # lets a newly placed object settle on the table before Ta
UPDATE_PERIOD_S = 0.01
OPEN_FORCE_LIMIT_N = 40.0  # force limit while the fingers are open (nothing to squeeze)
OPEN_TOLERANCE_M = 0.005  # "open" once the gap is this close to the commanded opening
RELEASE_TIMEOUT_S = 1.0  # move on even if something keeps the fingers from opening fully


class Mode(enum.IntEnum):
    REST = 0  # arm at rest, out of the camera's view; Ta is its last moment
    APPROACH = 1  # down to the grasp pose (the first: from rest, if the transit is simulated)
    CLOSE = 2
    SETTLE = 3  # Tb is its last moment: the judge rules here
    RELEASE = 4  # rejected: the fingers reopen
    RETREAT = 5  # straight up from the rejected grasp to its pre-grasp pose (then over, if simulated)
    LIFT = 6
    HOLD = 7  # Tc is its last moment
    DONE = 8  # a grasp was lifted and held: the outcome is the object's state
    GAVE_UP = 9  # the judge's cap on closures was reached: a failed trial
    FAILED = 10  # no grasp could be made (nothing seen, IK); the reason is in the state
    REOBSERVE = 11  # back at rest after a rejected closure; the source re-images the scene at its end


TERMINAL_MODES = (Mode.DONE, Mode.GAVE_UP, Mode.FAILED)


@dc.dataclass(frozen=True)
class Attempt:
    theta: np.ndarray | None  # [x, y, z, phi, F]
    score: float | None  # predicted success at Tb (None: no judge)
    accepted: bool
    tb_s: float  # simulated time of Tb
    # A regrasp policy's: the classifier's regrasp_advice at a rejected Tb, [rated probability,
    # dx, dy, dz, dphi, dF] (classifier.py); None otherwise.
    advice: np.ndarray | None = None


@dc.dataclass
class GraspState:
    mode: Mode
    mode_start_s: float
    plan: GraspPlan | None = None
    trajectory: object = None  # PiecewisePolynomial of the arm in this mode, or None: hold q_hold
    q_hold: np.ndarray = dc.field(default_factory=lambda: REST_POSITIONS.copy())
    theta: np.ndarray | None = None  # the grasp being executed
    close_start_s: float | None = None  # when the fingers began to close
    stopped_since_s: float | None = None
    release_start_s: float | None = None  # when the fingers began to reopen ...
    release_gap_m: float = 0.0  # ... from this gap
    fit: object = None  # what the source observed at Ta (the CylinderFit)
    plan_info: object = None  # what the source reported with the current grasp
    attempts: tuple = ()  # Attempt per closure so far
    plan_failures: int = 0  # proposals dropped because IK failed
    reobserving: bool = False  # the current retreat ends at rest, for a re-observation
    observations: tuple = ()  # what the source reported of each re-observation (REOBSERVE)
    failure: str = ""
    mode_times: dict = dc.field(default_factory=dict)  # mode name -> time it began (s); replaced, never mutated

    def __deepcopy__(self, memo):
        # Drake clones abstract state on every update; every field here is replaced, never
        # mutated in place (tuples, dicts, trajectories), so a shallow copy is a safe clone and
        # spares copying the trajectory 100 times a simulated second.
        return dc.replace(self)

    @property
    def history(self) -> tuple:
        """((theta, score), ...): what a proposer learns from."""
        return tuple((a.theta, a.score) for a in self.attempts)


def fingers_stopped_since(gap_rate: float, force: float, state: GraspState, t: float):
    """When the closing fingers came to rest on the object at the full force (None: not yet)."""
    at_rest = abs(gap_rate) < STOPPED_GAP_RATE_M_PER_S and force >= 0.95 * state.plan.force_n
    if not at_rest or t - state.mode_start_s < 0.05:
        return None
    return state.stopped_since_s if state.stopped_since_s is not None else t


def commanded_gap(state: GraspState, t: float) -> float:
    """Open on the way in; a ramp at the closing speed to past fully shut, held there through the
    lift, so the force limit alone sets the squeeze and a lost object lets the fingers close (as
    the real WSG's grip command does); after a rejection, a ramp back open from where the fingers
    stood."""
    if state.plan is None:
        return WSG_OPEN_GAP_M
    if state.release_start_s is not None:
        ramp = state.release_gap_m + OPENING_SPEED_M_PER_S * (t - state.release_start_s)
        return min(state.plan.open_gap_m, ramp)
    if state.close_start_s is None:
        return state.plan.open_gap_m
    ramp = state.plan.open_gap_m - CLOSING_SPEED_M_PER_S * (t - state.close_start_s)
    return max(GRIP_TARGET_GAP_M, ramp)


class GraspMachine(LeafSystem):
    """The grasp state machine (module docstring): a source of grasps and an optional judge.

    .. pydrake_system::

        name: GraspMachine
        input_ports:
        - wsg_state
        - wsg_force
        - depth_image (only if the source observes the scene)
        - success_probability (only with a judge that reads it)
        - regrasp_advice (only with a source that reads it: a regrasp policy)
        output_ports:
        - arm_position
        - wsg_position
        - wsg_force_limit
        - take_reference

    wsg_state (2): gap m, gap rate m/s; wsg_force (1): grip force the WSG controller applies, N;
    depth_image: the front depth camera (ImageDepth32F); success_probability (1): the classifier's
    prediction for the closed grasp. arm_position (7): joint positions, rad; wsg_position (1): the
    commanded gap, m; wsg_force_limit (1): N; take_reference (1): 1 during the update that ends
    REST (Ta), when a classifier keeps its reference images, else 0.
    """

    def __init__(self, *, source, judge: Judge | None = None, rest_dwell_s: float = REST_DWELL_S,
                 simulate_transit: bool = True):
        super().__init__()
        self._source, self._judge = source, judge
        self._rest_dwell_s, self._simulate_transit = rest_dwell_s, simulate_transit
        self._wsg_state_port = self.DeclareVectorInputPort("wsg_state", 2)
        self._wsg_force_port = self.DeclareVectorInputPort("wsg_force", 1)
        self._depth_port = None
        if source.needs_depth:
            self._depth_port = self.DeclareAbstractInputPort("depth_image", AbstractValue.Make(ImageDepth32F()))
        self._probability_port = None
        if judge is not None and judge.reads_probability:
            self._probability_port = self.DeclareVectorInputPort("success_probability", 1)
        self._advice_port = None
        if getattr(source, "reads_advice", False):
            self._advice_port = self.DeclareVectorInputPort("regrasp_advice", ADVICE_SIZE)
        # The trial's seed words (the source turns them into random streams); [threshold, cap].
        self._trial_index = self.DeclareNumericParameter(BasicVector(np.zeros(source.seed_words)))
        judge_values = [judge.threshold, float(judge.max_attempts)] if judge is not None else [0.0, 1.0]
        self._judge_index = self.DeclareNumericParameter(BasicVector(judge_values))
        initial = GraspState(Mode.REST, 0.0, plan=getattr(source, "initial_plan", None), mode_times={"REST": 0.0})
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(initial))
        # Outputs depend on time and state only (no feedthrough), which breaks the loop
        # machine -> WSG controller -> measured force -> machine.
        depends = {self.time_ticket(), self.all_state_ticket()}
        self.DeclareVectorOutputPort("arm_position", 7, self._calc_arm_position, prerequisites_of_calc=depends)
        self.DeclareVectorOutputPort("wsg_position", 1, self._calc_wsg_position, prerequisites_of_calc=depends)
        self.DeclareVectorOutputPort("wsg_force_limit", 1, self._calc_force_limit, prerequisites_of_calc=depends)
        self.DeclareVectorOutputPort("take_reference", 1, self._calc_take_reference, prerequisites_of_calc=depends)
        self.DeclarePeriodicUnrestrictedUpdateEvent(UPDATE_PERIOD_S, 0.0, self._update)

    # ---- parameters and queries ----

    @property
    def source(self):
        return self._source

    def set_trial(self, context, *seed_words) -> None:
        context.get_mutable_numeric_parameter(self._trial_index).SetFromVector(np.asarray(seed_words, float))

    def trial_words(self, context) -> tuple:
        return tuple(int(v) for v in context.get_numeric_parameter(self._trial_index).value())

    def set_judge(self, context, threshold: float, max_attempts: int) -> None:
        check_selection(threshold, max_attempts)
        context.get_mutable_numeric_parameter(self._judge_index).SetFromVector([threshold, max_attempts])

    def judge_settings(self, context) -> tuple:
        threshold, cap = context.get_numeric_parameter(self._judge_index).value()
        return float(threshold), int(cap)

    def state(self, context) -> GraspState:
        return context.get_abstract_state(self._state_index).get_value()

    def mode(self, context) -> Mode:
        return self.state(context).mode

    def finished(self, context) -> bool:
        return self.mode(context) in TERMINAL_MODES

    # ---- outputs ----

    def _calc_arm_position(self, context, output: BasicVector):
        state = self.state(context)
        if state.trajectory is not None:
            t = min(context.get_time(), state.trajectory.end_time())
            output.SetFromVector(state.trajectory.value(t).ravel())
        else:
            output.SetFromVector(state.q_hold)

    def _calc_wsg_position(self, context, output: BasicVector):
        output.SetAtIndex(0, commanded_gap(self.state(context), context.get_time()))

    def _calc_force_limit(self, context, output: BasicVector):
        plan = self.state(context).plan
        output.SetAtIndex(0, plan.force_n if plan is not None else OPEN_FORCE_LIMIT_N)

    def _calc_take_reference(self, context, output: BasicVector):
        output.SetAtIndex(0, float(self._rest_ends(self.state(context), context.get_time())))

    def _rest_ends(self, state: GraspState, t: float) -> bool:
        return state.mode == Mode.REST and t - state.mode_start_s >= self._rest_dwell_s

    # ---- the state machine ----

    def _update(self, context, discrete_state):
        t = context.get_time()
        old = self.state(context)
        new = dc.replace(old)
        elapsed = t - old.mode_start_s
        next_mode = None
        if self._rest_ends(old, t):
            next_mode = self._begin(context, new, t)
        elif old.mode == Mode.APPROACH and t >= old.trajectory.end_time() + ARRIVAL_DWELL_S:
            next_mode = Mode.CLOSE
            new.trajectory, new.q_hold, new.close_start_s, new.stopped_since_s = None, old.plan.q_grasp, t, None
        elif old.mode == Mode.CLOSE:
            new.stopped_since_s = fingers_stopped_since(self._wsg_state_port.Eval(context)[1],
                                                        self._wsg_force_port.Eval(context)[0], old, t)
            stopped = new.stopped_since_s is not None and t - new.stopped_since_s >= 0.05
            if stopped or commanded_gap(old, t) <= GRIP_TARGET_GAP_M:
                next_mode = Mode.SETTLE
        elif old.mode == Mode.SETTLE and elapsed >= SETTLE_S:
            next_mode = self._rule(context, new, t)
        elif old.mode == Mode.RELEASE and self._released(context, old, t):
            next_mode = self._next_grasp(context, new, t)
        elif old.mode == Mode.RETREAT and t >= old.trajectory.end_time() and old.reobserving:
            next_mode = Mode.REOBSERVE
            new.trajectory, new.q_hold, new.reobserving = None, old.plan.q_rest, False
        elif old.mode == Mode.REOBSERVE and elapsed >= self._rest_dwell_s:
            next_mode = self._reobserve(context, new, t)
        elif old.mode == Mode.RETREAT and t >= old.trajectory.end_time():
            next_mode = Mode.APPROACH  # old.plan is already the next grasp's (_next_grasp)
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
            new.mode_times = {**old.mode_times, next_mode.name: t}
        discrete_state.get_mutable_abstract_state(self._state_index).set_value(new)

    def _begin(self, context, new: GraspState, t: float) -> Mode:
        """End of REST (Ta): the source observes the scene and gives the first grasp."""
        depth = self._depth_port.Eval(context) if self._depth_port is not None else None
        try:
            new.fit = self._source.observe(depth)
        except ValueError as error:  # nothing seen in the workspace
            new.failure = str(error)
            return Mode.FAILED
        return self._approach_from_rest(context, new, t)

    def _reobserve(self, context, new: GraspState, t: float) -> Mode:
        """End of REOBSERVE: the source re-images the scene (it may keep its fit), then the next grasp."""
        try:
            new.fit, report = self._source.reobserve(new.fit, self._depth_port.Eval(context), len(new.attempts))
        except ValueError as error:  # nothing seen: the object left the workspace
            new.failure = str(error)
            return Mode.FAILED
        new.observations = new.observations + (report,)
        return self._approach_from_rest(context, new, t)

    def _approach_from_rest(self, context, new: GraspState, t: float) -> Mode:
        if not self._take_next(context, new):
            return Mode.FAILED
        plan = new.plan
        waypoints = [plan.q_rest, plan.q_pregrasp, plan.q_grasp] if self._simulate_transit \
            else [plan.q_pregrasp, plan.q_grasp]
        new.trajectory = joint_trajectory(waypoints, t, speed_fraction=plan.speed_fraction)
        new.q_hold = plan.q_grasp
        return Mode.APPROACH

    def _take_next(self, context, new: GraspState) -> bool:
        """The source's next grasp into `new`; False: it has none (the reason is kept)."""
        advice = {"advice": new.attempts[-1].advice if new.attempts else None} if self._advice_port is not None else {}
        proposal = self._source.next(new.fit, new.history, self.trial_words(context), len(new.attempts), **advice)
        new.plan_failures += proposal.plan_failures
        new.failure = proposal.failure or new.failure
        if proposal.plan is None:
            return False
        new.plan, new.theta, new.plan_info = proposal.plan, proposal.theta, proposal.info
        new.close_start_s = new.release_start_s = new.stopped_since_s = None
        return True

    def _rule(self, context, new: GraspState, t: float) -> Mode:
        """Tb: the judge's verdict on the closed grasp; lift it or let go."""
        score = None
        if self._probability_port is not None:
            score = float(self._probability_port.Eval(context)[0])
        threshold, cap = self.judge_settings(context)
        if self._judge is not None and not self._judge.reads_probability:
            accepted = len(new.attempts) == self._judge.lift_at  # scripted (plans.Judge)
        else:
            accepted = score is None or score >= threshold
            # A regrasp policy lifts its last allowed closure whatever the score (plans.Judge).
            accepted = accepted or (self._judge is not None and self._judge.lift_last and len(new.attempts) + 1 >= cap)
        advice = None
        if not accepted and self._advice_port is not None:
            advice = np.array(self._advice_port.Eval(context), float)
        new.attempts = new.attempts + (Attempt(new.theta, score, accepted, t, advice),)
        if accepted:
            new.trajectory = joint_trajectory([new.plan.q_grasp, new.plan.q_lift], t,
                                              speed_fraction=new.plan.speed_fraction)
            return Mode.LIFT
        new.release_start_s = t
        new.release_gap_m = float(self._wsg_state_port.Eval(context)[0])
        return Mode.RELEASE

    def _released(self, context, state: GraspState, t: float) -> bool:
        if t - state.release_start_s >= RELEASE_TIMEOUT_S:
            return True
        gap = self._wsg_state_port.Eval(context)[0]
        return commanded_gap(state, t) >= state.plan.open_gap_m and gap >= state.plan.open_gap_m - OPEN_TOLERANCE_M

    def _next_grasp(self, context, new: GraspState, t: float) -> Mode:
        _, cap = self.judge_settings(context)
        if len(new.attempts) >= cap:
            new.failure = f"every one of {cap} closures was rejected"
            return Mode.GAVE_UP
        old_plan = new.plan
        if getattr(self._source, "reobserves", False):
            # Straight up, then (simulated or put there) back to rest for a fresh image.
            waypoints = [old_plan.q_grasp, old_plan.q_pregrasp] + ([old_plan.q_rest] if self._simulate_transit else [])
            new.trajectory = joint_trajectory(waypoints, t, speed_fraction=old_plan.speed_fraction)
            new.q_hold, new.reobserving = waypoints[-1], True
            return Mode.RETREAT
        if not self._take_next(context, new):
            return Mode.FAILED
        # Straight up from the rejected grasp (and, when the transit is simulated, on over to
        # the new pre-grasp pose); the approach then goes down to the new grasp.
        waypoints = [old_plan.q_grasp, old_plan.q_pregrasp]
        if self._simulate_transit:
            waypoints.append(new.plan.q_pregrasp)
        new.trajectory = joint_trajectory(waypoints, t, speed_fraction=new.plan.speed_fraction)
        new.q_hold = waypoints[-1]
        return Mode.RETREAT
