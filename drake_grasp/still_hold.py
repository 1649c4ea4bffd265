"""Ending a hold once nothing moves any more (`ProcedureConfig.end_still_hold`).

The hold is two simulated seconds of a grasp's three and a half (data collection, no transit) and
most of a trial's contact work. Once the object and the gripper are both at rest in the world, and
have been for a window, the state is a fixed point of the dynamics: the lifted object hangs in a
still grip (or lies still on the table, dropped), the contact forces are constant, and the rest of
the hold would simulate nothing new. `StillnessWatch` says when that point is reached; the hold then
ends there (Tc), or, with the setting off, the moment is only reported (a convergence study).

Whether "still" is still enough is an empirical question the rule cannot settle by itself (SAP's
regularised friction lets a held object creep): docs/decisions.md ("Collection speed: the profile
and ending a still hold early") gives the paired convergence study behind the setting's default.
"""

import numpy as np

# Still: every speed below these for the whole window. A creep at 1 mm/s over the rest of a
# 2 s hold moves the object under 2 mm: a tenth of the 20 mm between a full lift and the success
# rule's 80%, and a sixth of the gel's 12 mm half-length along the slip.
STILL_SPEED_M_PER_S = 1e-3
STILL_ANGULAR_SPEED_RAD_PER_S = 0.01  # 0.6 deg/s
STILL_FINGER_SPEED_M_PER_S = 1e-4  # each finger's slide: the squeeze has stopped
STILL_WINDOW_S = 0.2  # 100 steps of 2 ms at rest, sustained
# The hold is never cut shorter than this: the arm's PD comes to rest after the lift's end.
MIN_HOLD_S = 0.3


class StillnessWatch:
    """Follows a hold step by step; `still(root_context)` is True once the object, the gripper
    body and the finger gap have been at rest (module constants) for STILL_WINDOW_S, at least
    MIN_HOLD_S into the hold."""

    def __init__(self, station, hold_start_s: float):
        self._station, self._hold_start_s = station, hold_start_s
        self._gripper = station.plant.GetBodyByName("body", station.wsg)
        self._rest_since_s = None

    def at_rest(self, root_context) -> bool:
        station = self._station
        plant, plant_context = station.plant, station.plant_context(root_context)
        for body in (station.object_body, self._gripper):
            V_WB = plant.EvalBodySpatialVelocityInWorld(plant_context, body)
            if (np.linalg.norm(V_WB.translational()) >= STILL_SPEED_M_PER_S
                    or np.linalg.norm(V_WB.rotational()) >= STILL_ANGULAR_SPEED_RAD_PER_S):
                return False
        finger_rates = plant.GetVelocities(plant_context, station.wsg)  # each finger's slide, m/s
        return bool(np.all(np.abs(finger_rates) < STILL_FINGER_SPEED_M_PER_S))

    def still(self, root_context) -> bool:
        t = root_context.get_time()
        if not self.at_rest(root_context):
            self._rest_since_s = None
            return False
        if self._rest_since_s is None:
            self._rest_since_s = t
        return t - self._rest_since_s >= STILL_WINDOW_S and t - self._hold_start_s >= MIN_HOLD_S
