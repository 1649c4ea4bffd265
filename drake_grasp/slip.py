"""Slip during the lift and the hold, measured step by step (issue 30, item 5).

The slip indicator is the object's velocity relative to each gel, at the gel's face centre and
along the face (the component normal to the face, the squeeze, is not slip): the relative
velocity on the contact surface where the pad touches. Drake's hydroelastic contact has no
tangential compliance, so a grip that holds moves the object with the fingers up to SAP's
regularised creep; a grip that fails lets it slide. A trial keeps, from the lift's start at
SAMPLE_S spacing, the larger pad's slip speed (the largest of the steps in each sample) and the
object's lag behind the gripper's rise. Two moments follow from them:
  - slip onset: the first sample from which the slip speed stays above SLIP_SPEED_M_PER_S for
    SLIP_SUSTAIN_S;
  - fall: the first sample where the object lags the gripper by more than the success rule's
    margin, (1 - LIFT_SUCCESS_FRACTION) of the lift: past it the lift cannot count as a success
    unless the object climbs back (world.grasp_succeeded).
Both in seconds from the lift's start, NaN when they never happen (studies/slip_before_fall.py
reports how often failed lifts show slip before the fall, and how early).
"""

import numpy as np

from drake_grasp.still_hold import STILL_SPEED_M_PER_S

# Slipping: faster than the still-hold rule's "at rest" (still_hold.py: 1 mm/s, a creep that moves
# a held object under 2 mm over a whole hold), for two samples in a row.
SLIP_SPEED_M_PER_S = STILL_SPEED_M_PER_S
SLIP_SUSTAIN_S = 0.02
SAMPLE_S = 0.01  # the stored series' spacing: 5 steps of 2 ms
SERIES_SAMPLES = 300  # 3 s from the lift's start: the 0.10 m lift and the 2 s hold, with room to spare


class SlipWatch:
    """Follows a lifted grasp step by step (`sample(root_context)` after every step from the
    lift's start) and keeps the module's series; `series()`, `onset_s()` and `fall_s(lift_m,
    success_fraction)` read them."""

    def __init__(self, station, grasp_frame, lift_start_s: float, root_context):
        self._station, self._grasp_frame = station, grasp_frame
        plant = station.plant
        self._faces = [plant.GetFrameByName(f"{side}_gel_face", station.wsg) for side in ("left", "right")]
        self._lift_start_s = float(lift_start_s)
        self._speed = np.full(SERIES_SAMPLES, np.nan)
        self._lag = np.full(SERIES_SAMPLES, np.nan)
        plant_context = station.plant_context(root_context)
        self._z0 = (self._gripper_z(plant_context), self._object_z(plant_context))

    def _gripper_z(self, plant_context) -> float:
        return float(self._grasp_frame.CalcPoseInWorld(plant_context).translation()[2])

    def _object_z(self, plant_context) -> float:
        return float(self._station.plant.EvalBodyPoseInWorld(plant_context, self._station.object_body).translation()[2])

    def slip_speed(self, plant_context, X_WO=None) -> float:
        """The larger of the two pads' slip speeds now (m/s): the object's velocity relative to the
        pad at the pad's face centre, its component along the face (X_WO: the object's pose, if read)."""
        plant, body = self._station.plant, self._station.object_body
        X_WO = plant.EvalBodyPoseInWorld(plant_context, body) if X_WO is None else X_WO
        V_WO = plant.EvalBodySpatialVelocityInWorld(plant_context, body)
        fastest = 0.0
        for face in self._faces:
            X_WF = face.CalcPoseInWorld(plant_context)
            p = X_WF.translation()
            v_object = V_WO.translational() + np.cross(V_WO.rotational(), p - X_WO.translation())
            v_relative = v_object - face.CalcSpatialVelocityInWorld(plant_context).translational()
            normal = X_WF.rotation().matrix()[:, 2]
            fastest = max(fastest, float(np.linalg.norm(v_relative - normal * (normal @ v_relative))))
        return fastest

    def sample(self, root_context) -> None:
        k = int((root_context.get_time() - self._lift_start_s) / SAMPLE_S)
        if not 0 <= k < SERIES_SAMPLES:
            return
        plant_context = self._station.plant_context(root_context)
        X_WO = self._station.plant.EvalBodyPoseInWorld(plant_context, self._station.object_body)  # once a step
        speed = self.slip_speed(plant_context, X_WO)
        self._speed[k] = speed if np.isnan(self._speed[k]) else max(self._speed[k], speed)
        self._lag[k] = (self._gripper_z(plant_context) - self._z0[0]) - (float(X_WO.translation()[2]) - self._z0[1])

    def series(self) -> tuple:
        """(slip speed m/s, object lag m), each (SERIES_SAMPLES,) float32, NaN after the last sample."""
        return self._speed.astype(np.float32), self._lag.astype(np.float32)

    def onset_s(self) -> float:
        return slip_onset_s(self._speed)

    def fall_s(self, lift_m: float, success_fraction: float) -> float:
        return fall_s(self._lag, lift_m, success_fraction)


def slip_onset_s(speed) -> float:
    """Seconds from the lift's start to the first sample from which the speed stays above
    SLIP_SPEED_M_PER_S for SLIP_SUSTAIN_S (NaN: never)."""
    run = int(round(SLIP_SUSTAIN_S / SAMPLE_S))
    fast = np.nan_to_num(np.asarray(speed, float), nan=0.0) > SLIP_SPEED_M_PER_S
    for k in range(len(fast) - run + 1):
        if fast[k : k + run].all():
            return k * SAMPLE_S
    return float("nan")


def fall_s(lag, lift_m: float, success_fraction: float) -> float:
    """Seconds from the lift's start to the first sample where the object lags the gripper by
    more than (1 - success_fraction) lift_m (NaN: never)."""
    over = np.flatnonzero(np.nan_to_num(np.asarray(lag, float), nan=0.0) > (1.0 - success_fraction) * lift_m)
    return float(over[0] * SAMPLE_S) if len(over) else float("nan")
