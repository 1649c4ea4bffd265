"""The grasp sequencer: a small state machine that drives the station through one grasp.

rest -> approach (above the object) -> descend -> close with force F -> settle (the paper's Tb
moment) -> lift -> hold -> done. The mode and the current arm trajectory live in abstract
state, advanced by a periodic unrestricted update (the MIT manipulation course's pattern); the
outputs are pure functions of that state and time.

.. pydrake_system::

    name: GraspSequencer
    input_ports:
    - wsg_state (2: gap m, gap rate m/s)
    - wsg_force (1: grip force the WSG controller applies, N)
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
UPDATE_PERIOD_S = 0.01


class Mode(enum.IntEnum):
    APPROACH = 0  # from rest, above the object, then down to the grasp pose
    CLOSE = 1
    SETTLE = 2
    LIFT = 3
    HOLD = 4
    DONE = 5


@dc.dataclass(frozen=True)
class GraspPlan:
    """Joint-space waypoints and gripper settings for one grasp (from GraspPlanner)."""

    q_pregrasp: np.ndarray
    q_grasp: np.ndarray
    q_lift: np.ndarray
    force_n: float
    open_gap_m: float = WSG_OPEN_GAP_M
    hold_s: float = 2.0
    q_rest: np.ndarray = dc.field(default_factory=lambda: REST_POSITIONS.copy())
    rest_dwell_s: float = 0.1  # lets the object settle on the table before the arm moves
    speed_fraction: float = 0.9

    def __post_init__(self):
        check_force("grasp force", self.force_n)
        if not 0 < self.open_gap_m <= 0.11:
            raise ValueError(f"open gap must be in (0, 0.11] m, got {self.open_gap_m}")
        if self.hold_s < 0:
            raise ValueError(f"hold time must be non-negative, got {self.hold_s} s")


@dc.dataclass
class _State:
    mode: Mode
    mode_start_s: float
    trajectory: object  # PiecewisePolynomial of the arm for this mode (or None: hold q_hold)
    q_hold: np.ndarray
    close_start_s: float | None = None  # when the fingers began to close
    stopped_since_s: float | None = None
    # Times (s) at which each mode began, for the data collection's snapshots and reports.
    mode_times: dict = dc.field(default_factory=dict)


class GraspSequencer(LeafSystem):
    def __init__(self, *, plan: GraspPlan):
        super().__init__()
        self._plan = plan
        self._wsg_state_port = self.DeclareVectorInputPort("wsg_state", 2)
        self._wsg_force_port = self.DeclareVectorInputPort("wsg_force", 1)
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(self._initial_state(0.0)))
        # Outputs depend on time and state only (no feedthrough), which breaks the loop
        # sequencer -> WSG controller -> measured force -> sequencer.
        depends = {self.time_ticket(), self.all_state_ticket()}
        self.DeclareVectorOutputPort("arm_position", 7, self._calc_arm_position, prerequisites_of_calc=depends)
        self.DeclareVectorOutputPort("wsg_position", 1, self._calc_wsg_position, prerequisites_of_calc=depends)
        self.DeclareVectorOutputPort("wsg_force_limit", 1, self._calc_force_limit, prerequisites_of_calc=depends)
        self.DeclarePeriodicUnrestrictedUpdateEvent(UPDATE_PERIOD_S, 0.0, self._update)

    def _initial_state(self, t: float) -> _State:
        plan = self._plan
        trajectory = joint_trajectory([plan.q_rest, plan.q_pregrasp, plan.q_grasp], t,
                                      speed_fraction=plan.speed_fraction,
                                      dwell_s=[plan.rest_dwell_s, 0.0, 0.0])
        return _State(Mode.APPROACH, t, trajectory, plan.q_grasp, mode_times={Mode.APPROACH.name: t})

    def state(self, context) -> _State:
        return context.get_abstract_state(self._state_index).get_value()

    def mode(self, context) -> Mode:
        return self.state(context).mode

    def _update(self, context, discrete_state):
        t = context.get_time()
        old = self.state(context)
        new = dc.replace(old, mode_times=dict(old.mode_times))
        elapsed = t - old.mode_start_s
        next_mode = None
        if old.mode == Mode.APPROACH and t >= old.trajectory.end_time() + ARRIVAL_DWELL_S:
            next_mode = Mode.CLOSE
            new.trajectory, new.q_hold = None, self._plan.q_grasp
        elif old.mode == Mode.CLOSE:
            new.stopped_since_s = self._stopped_since(context, old, t)
            stopped = new.stopped_since_s is not None and t - new.stopped_since_s >= 0.05
            if stopped or self._commanded_gap(old, t) <= GRIP_TARGET_GAP_M:
                next_mode = Mode.SETTLE
        elif old.mode == Mode.SETTLE and elapsed >= SETTLE_S:
            next_mode = Mode.LIFT
            new.trajectory = joint_trajectory([self._plan.q_grasp, self._plan.q_lift], t,
                                              speed_fraction=self._plan.speed_fraction)
        elif old.mode == Mode.LIFT and t >= old.trajectory.end_time():
            next_mode = Mode.HOLD
            new.trajectory, new.q_hold = None, self._plan.q_lift
        elif old.mode == Mode.HOLD and elapsed >= self._plan.hold_s:
            next_mode = Mode.DONE
        if next_mode is not None:
            if next_mode == Mode.CLOSE:
                new.close_start_s = t
            new.mode, new.mode_start_s = next_mode, t
            new.mode_times[next_mode.name] = t
        discrete_state.get_mutable_abstract_state(self._state_index).set_value(new)

    def _stopped_since(self, context, state: _State, t: float):
        """When the fingers came to rest on the object at the full force (None: not yet)."""
        _, gap_rate = self._wsg_state_port.Eval(context)
        force = self._wsg_force_port.Eval(context)[0]
        at_rest = abs(gap_rate) < STOPPED_GAP_RATE_M_PER_S and force >= 0.95 * self._plan.force_n
        if not at_rest or t - state.mode_start_s < 0.05:
            return None
        return state.stopped_since_s if state.stopped_since_s is not None else t

    def _commanded_gap(self, state: _State, t: float) -> float:
        """Open until CLOSE; then a ramp at the closing speed to past fully shut, held there
        through the lift, so the force limit alone sets the squeeze and a lost object lets
        the fingers close (as the real WSG's grip command does)."""
        if state.close_start_s is None:
            return self._plan.open_gap_m
        ramp = self._plan.open_gap_m - CLOSING_SPEED_M_PER_S * (t - state.close_start_s)
        return max(GRIP_TARGET_GAP_M, ramp)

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
        output.SetAtIndex(0, self._plan.force_n)
