"""Does an object load into the station and come to rest on the table without sinking into it?

The station drops the object from 1 mm above the table (station.DROP_CLEARANCE_M) with the arm
held at rest; after `duration_s` (1 s) of simulated time the object must be still, upright as
it was placed, and no collision vertex may lie deeper below the table top than the tolerance.
"""

import dataclasses as dc
import time
from dataclasses import asdict, dataclass

import numpy as np
from pydrake.systems.analysis import Simulator

from drake_grasp.motion import REST_POSITIONS, WSG_OPEN_GAP_M
from drake_grasp.objects.library import geometry_for, load_object_model
from drake_grasp.scenario import ObjectConfig, Scenario
from drake_grasp.station import TABLE_TOP_Z, build_station

# At rest: slower than 5 mm/s and 0.1 rad/s (a grasp's approach moves at ~100 mm/s).
REST_SPEED_M_S = 5e-3
REST_ANGULAR_SPEED_RAD_S = 0.1
# Deepest allowed point below the table top: a hydroelastic or point contact overlaps by
# micrometres to a fraction of a millimetre under an object's weight; a millimetre is sinking.
PENETRATION_TOLERANCE_M = 1e-3
TILT_TOLERANCE_RAD = np.deg2rad(5.0)  # the resting orientation is a stable one


@dataclass
class RestResult:
    object_id: str
    at_rest: bool
    no_penetration: bool
    upright: bool
    speed_m_s: float
    angular_speed_rad_s: float
    penetration_m: float  # deepest collision vertex below the table top (positive: below)
    tilt_rad: float
    drift_m: float  # horizontal travel while settling
    build_s: float
    sim_wall_s: float

    @property
    def ok(self) -> bool:
        return self.at_rest and self.no_penetration and self.upright

    def to_dict(self) -> dict:
        return {**asdict(self), "ok": self.ok}


def _collision_vertices(model) -> np.ndarray:
    """Vertices (N, 3) of the object's collision pieces in its link frame."""
    geometry, _ = geometry_for(model.info)
    return geometry.vertices()


def check_rest(object_id: str, duration_s: float = 1.0, *, scenario=None) -> RestResult:
    """Drops one object in the station (`scenario`: the default one, or a given one whose
    object is replaced) and measures it after `duration_s`."""

    model = load_object_model(object_id)
    scenario = dc.replace(scenario or Scenario(), object=ObjectConfig(catalog_id=object_id))
    start = time.perf_counter()
    station = build_station(scenario)
    build_s = time.perf_counter() - start
    root = station.diagram.CreateDefaultContext()
    station.diagram.GetInputPort("sawyer.position").FixValue(root, REST_POSITIONS)
    station.diagram.GetInputPort("wsg.position").FixValue(root, [WSG_OPEN_GAP_M])
    station.diagram.GetInputPort("wsg.force_limit").FixValue(root, [40.0])
    station.initialize(root)
    X_start = station.object_pose(root)
    simulator = Simulator(station.diagram, root)
    start = time.perf_counter()
    simulator.AdvanceTo(duration_s)
    sim_wall_s = time.perf_counter() - start
    X = station.object_pose(root)
    V = station.plant.EvalBodySpatialVelocityInWorld(station.plant_context(root), station.object_body)
    p_W = X.multiply(_collision_vertices(model).T).T
    penetration = float(TABLE_TOP_Z - p_W[:, 2].min())
    # Tilt: angle between the object's z axis now and when placed.
    cos_tilt = float(np.dot(X.rotation().matrix()[:, 2], X_start.rotation().matrix()[:, 2]))
    tilt = float(np.arccos(np.clip(cos_tilt, -1, 1)))
    speed = float(np.linalg.norm(V.translational()))
    angular = float(np.linalg.norm(V.rotational()))
    return RestResult(
        object_id=object_id, at_rest=speed < REST_SPEED_M_S and angular < REST_ANGULAR_SPEED_RAD_S,
        no_penetration=penetration < PENETRATION_TOLERANCE_M, upright=tilt < TILT_TOLERANCE_RAD,
        speed_m_s=speed, angular_speed_rad_s=angular, penetration_m=penetration, tilt_rad=tilt,
        drift_m=float(np.linalg.norm(X.translation()[:2] - X_start.translation()[:2])),
        build_s=build_s, sim_wall_s=sim_wall_s)
