"""The grasp sequencer: a small state machine that drives the station through one grasp.

rest (the paper's Ta) -> [perceive and plan] -> approach (above the object, then down) ->
close with force F -> settle (Tb) -> lift -> hold (Tc at its end) -> done. The mode, the plan
and the current arm trajectory live in abstract state, advanced by a periodic unrestricted
update (the MIT manipulation course's pattern); the outputs are pure functions of that state
and time.

The plan is either fixed (`plan=`, the scripted grasp) or made at the end of the rest by a
`planner` from the depth image (data collection): `planner.plan(depth_image, rng)` returns
(GraspPlan, info) or raises; its randomness comes from the trial parameter in the context
(`set_trial`), never from global state.

.. pydrake_system::

    name: GraspSequencer
    input_ports:
    - wsg_state (2: gap m, gap rate m/s)
    - wsg_force (1: grip force the WSG controller applies, N)
    - depth_image (only with a planner: the front depth camera)
    output_ports:
    - arm_position (7)
    - wsg_position (1)
    - wsg_force_limit (1)
"""

import dataclasses as dc
import enum

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import ImageDepth32F

from drake_grasp.motion import REST_POSITIONS, WSG_OPEN_GAP_M, joint_trajectory
from drake_grasp.scenario import check_force

# The paper's rig closed the fingers at 80 mm/s (hardware.md).
CLOSING_SPEED_M_PER_S = 0.08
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


class Mode(enum.IntEnum):
    REST = 0  # arm at rest, out of the camera's view; Ta is its last moment
    APPROACH = 1  # above the object, then down to the grasp pose
    CLOSE = 2
    SETTLE = 3  # Tb is its last moment
    LIFT = 4
    HOLD = 5  # Tc is its last moment
    DONE = 6
    FAILED = 7  # planning failed (e.g. IK); the reason is in the state


def fingers_stopped_since(gap_rate: float, force: float, state, t: float):
    """When the closing fingers came to rest on the object at the full force (None: not yet).

    `state` is a controller state with `plan.force_n`, `mode_start_s` (the CLOSE start) and
    `stopped_since_s` (this function's previous answer)."""
    at_rest = abs(gap_rate) < STOPPED_GAP_RATE_M_PER_S and force >= 0.95 * state.plan.force_n
    if not at_rest or t - state.mode_start_s < 0.05:
        return None
    return state.stopped_since_s if state.stopped_since_s is not None else t


@dc.dataclass(frozen=True)
class GraspPlan:
    """Joint-space waypoints and gripper settings for one grasp."""

    q_pregrasp: np.ndarray
    q_grasp: np.ndarray
    q_lift: np.ndarray
    force_n: float
    open_gap_m: float = WSG_OPEN_GAP_M
    hold_s: float = 2.0
    q_rest: np.ndarray = dc.field(default_factory=lambda: REST_POSITIONS.copy())
    speed_fraction: float = 0.9

    def __post_init__(self):
        check_force("grasp force", self.force_n)
        if not 0 < self.open_gap_m <= 0.11:
            raise ValueError(f"open gap must be in (0, 0.11] m, got {self.open_gap_m}")
        if self.hold_s < 0:
            raise ValueError(f"hold time must be non-negative, got {self.hold_s} s")


@dc.dataclass
class SequencerState:
    mode: Mode
    mode_start_s: float
    plan: GraspPlan | None
    trajectory: object  # PiecewisePolynomial of the arm in this mode, or None: hold q_hold
    q_hold: np.ndarray
    close_start_s: float | None = None  # when the fingers began to close
    stopped_since_s: float | None = None
    mode_times: dict = dc.field(default_factory=dict)  # mode name -> time it began (s)
    plan_info: object = None  # what the planner reported (cylinder fit, theta, ...)
    failure: str = ""


class CommandOutputs:
    """The output calculations the sequencer and the selector share. Both keep `trajectory`,
    `q_hold` and `plan` in their state and define `state(context)` and `_commanded_gap`."""

    def _calc_arm_position(self, context, output: BasicVector):
        state = self.state(context)
        if state.trajectory is not None:
            t = min(context.get_time(), state.trajectory.end_time())
            output.SetFromVector(state.trajectory.value(t).ravel())
        else:
            output.SetFromVector(state.q_hold)

    def _calc_wsg_position(self, context, output: BasicVector):
        output.SetAtIndex(0, self._commanded_gap(self.state(context), context.get_time()))

    def _calc_force_limit(self, context, output: BasicVector):
        plan = self.state(context).plan
        output.SetAtIndex(0, plan.force_n if plan is not None else OPEN_FORCE_LIMIT_N)


class GraspSequencer(CommandOutputs, LeafSystem):
    def __init__(self, *, plan: GraspPlan | None = None, planner=None, rest_dwell_s: float = REST_DWELL_S,
                 simulate_transit: bool = True):
        """simulate_transit=False: the approach starts at the pre-grasp pose instead of at rest;
        whoever runs the simulation must then put the arm there when APPROACH begins
        (`Station.place_arm`). The transit is free-space motion far from the object."""
        super().__init__()
        self._simulate_transit = simulate_transit
        if (plan is None) == (planner is None):
            raise ValueError("GraspSequencer needs exactly one of plan= or planner=")
        self._fixed_plan, self._planner, self._rest_dwell_s = plan, planner, rest_dwell_s
        self._wsg_state_port = self.DeclareVectorInputPort("wsg_state", 2)
        self._wsg_force_port = self.DeclareVectorInputPort("wsg_force", 1)
        self._depth_port = None
        if planner is not None:
            self._depth_port = self.DeclareAbstractInputPort("depth_image", AbstractValue.Make(ImageDepth32F()))
        # [dataset seed, trial index]: the planner's random stream for this trial.
        self._trial_index = self.DeclareNumericParameter(BasicVector([0.0, 0.0]))
        initial = SequencerState(Mode.REST, 0.0, plan, None, REST_POSITIONS.copy(), mode_times={"REST": 0.0})
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(initial))
        # Outputs depend on time and state only (no feedthrough), which breaks the loop
        # sequencer -> WSG controller -> measured force -> sequencer.
        depends = {self.time_ticket(), self.all_state_ticket()}
        self.DeclareVectorOutputPort("arm_position", 7, self._calc_arm_position, prerequisites_of_calc=depends)
        self.DeclareVectorOutputPort("wsg_position", 1, self._calc_wsg_position, prerequisites_of_calc=depends)
        self.DeclareVectorOutputPort("wsg_force_limit", 1, self._calc_force_limit, prerequisites_of_calc=depends)
        self.DeclarePeriodicUnrestrictedUpdateEvent(UPDATE_PERIOD_S, 0.0, self._update)

    def set_trial(self, context, dataset_seed: int, trial_index: int) -> None:
        context.get_mutable_numeric_parameter(self._trial_index).SetFromVector([dataset_seed, trial_index])

    def trial_rng(self, context) -> np.random.Generator:
        seed, index = context.get_numeric_parameter(self._trial_index).value()
        return np.random.default_rng([int(seed), int(index)])

    def state(self, context) -> SequencerState:
        return context.get_abstract_state(self._state_index).get_value()

    def mode(self, context) -> Mode:
        return self.state(context).mode

    def finished(self, context) -> bool:
        return self.mode(context) in (Mode.DONE, Mode.FAILED)

    def _update(self, context, discrete_state):
        t = context.get_time()
        old = self.state(context)
        new = dc.replace(old, mode_times=dict(old.mode_times))
        elapsed = t - old.mode_start_s
        next_mode = None
        if old.mode == Mode.REST and elapsed >= self._rest_dwell_s:
            next_mode = self._begin_approach(context, new, t)
        elif old.mode == Mode.APPROACH and t >= old.trajectory.end_time() + ARRIVAL_DWELL_S:
            next_mode = Mode.CLOSE
            new.trajectory, new.q_hold, new.close_start_s = None, old.plan.q_grasp, t
        elif old.mode == Mode.CLOSE:
            new.stopped_since_s = self._stopped_since(context, old, t)
            stopped = new.stopped_since_s is not None and t - new.stopped_since_s >= 0.05
            if stopped or self._commanded_gap(old, t) <= GRIP_TARGET_GAP_M:
                next_mode = Mode.SETTLE
        elif old.mode == Mode.SETTLE and elapsed >= SETTLE_S:
            next_mode = Mode.LIFT
            new.trajectory = joint_trajectory([old.plan.q_grasp, old.plan.q_lift], t,
                                              speed_fraction=old.plan.speed_fraction)
        elif old.mode == Mode.LIFT and t >= old.trajectory.end_time():
            next_mode = Mode.HOLD
            new.trajectory, new.q_hold = None, old.plan.q_lift
        elif old.mode == Mode.HOLD and elapsed >= old.plan.hold_s:
            next_mode = Mode.DONE
        if next_mode is not None:
            new.mode, new.mode_start_s = next_mode, t
            new.mode_times[next_mode.name] = t
        discrete_state.get_mutable_abstract_state(self._state_index).set_value(new)

    def _begin_approach(self, context, new: SequencerState, t: float) -> Mode:
        if self._planner is not None:
            depth = self._depth_port.Eval(context)
            try:
                new.plan, new.plan_info = self._planner.plan(depth, self.trial_rng(context))
            except (RuntimeError, ValueError) as error:  # IK failure, nothing seen, ...
                new.failure = str(error)
                return Mode.FAILED
        plan = new.plan
        waypoints = [plan.q_rest, plan.q_pregrasp, plan.q_grasp] if self._simulate_transit \
            else [plan.q_pregrasp, plan.q_grasp]
        new.trajectory = joint_trajectory(waypoints, t, speed_fraction=plan.speed_fraction)
        new.q_hold = plan.q_grasp
        return Mode.APPROACH

    def _stopped_since(self, context, state: SequencerState, t: float):
        return fingers_stopped_since(self._wsg_state_port.Eval(context)[1], self._wsg_force_port.Eval(context)[0],
                                     state, t)

    def _commanded_gap(self, state: SequencerState, t: float) -> float:
        """Open until CLOSE; then a ramp at the closing speed to past fully shut, held there
        through the lift, so the force limit alone sets the squeeze and a lost object lets
        the fingers close (as the real WSG's grip command does)."""
        if state.plan is None:
            return WSG_OPEN_GAP_M
        if state.close_start_s is None:
            return state.plan.open_gap_m
        ramp = state.plan.open_gap_m - CLOSING_SPEED_M_PER_S * (t - state.close_start_s)
        return max(GRIP_TARGET_GAP_M, ramp)
