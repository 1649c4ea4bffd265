"""One scripted grasp: the station, the grasp sequencer, a simulator, and a physics verdict."""

import dataclasses as dc
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus

from drake_grasp.controllers import GraspPlan, GraspSequencer, Mode
from drake_grasp.motion import default_kinematics
from drake_grasp.scenario import Scenario, check_force
from drake_grasp.station import Station, build_station, gel_geometry_ids

# Labels from physics (the data-collection issue's rule): lifted by at least 80% of the
# commanded lift with both gels still touching the object.
LIFT_SUCCESS_FRACTION = 0.8
APPROACH_HEIGHT_M = 0.10  # the pre-grasp pose is this far above the grasp pose
# The grasp centre is the gel-face centre, 14 mm above the fingertips (wsg50_gelsight.sdf);
# keep the tips 4 mm off the table.
FINGERTIP_BELOW_CENTER_M = 0.014
MIN_GRASP_HEIGHT_M = FINGERTIP_BELOW_CENTER_M + 0.004
SIM_TIMEOUT_S = 30.0


@dc.dataclass(frozen=True)
class GraspTarget:
    """The paper's grasp parameters theta = [x, y, z, phi, F] (z: grasp centre above the table)."""

    x: float
    y: float
    z: float
    yaw: float
    force_n: float
    lift_m: float = 0.10
    hold_s: float = 2.0
    open_gap_m: float = 0.10
    # The pre-grasp pose is APPROACH_HEIGHT_M above the grasp, and at least high enough that
    # the fingertips clear this height (m above the table; e.g. the object's top).
    clear_height_m: float = 0.0

    def __post_init__(self):
        check_force("force", self.force_n)
        if self.z < MIN_GRASP_HEIGHT_M:
            raise ValueError(f"grasp height z = {self.z} m puts the fingertips into the table; "
                             f"the lowest is {MIN_GRASP_HEIGHT_M} m")
        if self.lift_m <= 0:
            raise ValueError(f"lift must be positive, got {self.lift_m} m")


@dc.dataclass
class GraspResult:
    lifted: bool
    lift_height_m: float
    both_pads_in_contact: bool
    grip_width_m: float
    grip_force_n: float
    pad_forces_n: dict
    sim_seconds: float
    wall_seconds: float
    mode_times_s: dict


def plan_grasp(target: GraspTarget, kinematics=None) -> GraspPlan:
    """IK for the pre-grasp, grasp and lift poses (each seeded by the one before)."""
    kinematics = kinematics or default_kinematics()
    z_above = max(target.z + APPROACH_HEIGHT_M, target.clear_height_m + FINGERTIP_BELOW_CENTER_M + 0.02)
    above = [target.x, target.y, z_above]
    q_pregrasp = kinematics.solve(above, target.yaw)
    q_grasp = kinematics.solve([target.x, target.y, target.z], target.yaw, q_seed=q_pregrasp)
    q_lift = kinematics.solve([target.x, target.y, target.z + target.lift_m], target.yaw, q_seed=q_grasp)
    return GraspPlan(q_pregrasp=q_pregrasp, q_grasp=q_grasp, q_lift=q_lift, force_n=target.force_n,
                     open_gap_m=target.open_gap_m, hold_s=target.hold_s)


def pad_contact_forces(station: Station, plant_context) -> dict:
    """{"left": N, "right": N}: magnitude of each gel's hydroelastic force on the object."""
    gels = gel_geometry_ids(station)
    object_geometries = set(station.plant.GetCollisionGeometriesForBody(station.object_body))
    results = station.plant.get_contact_results_output_port().Eval(plant_context)
    forces = {"left": 0.0, "right": 0.0}
    for i in range(results.num_hydroelastic_contacts()):
        info = results.hydroelastic_contact_info(i)
        ids = {info.contact_surface().id_M(), info.contact_surface().id_N()}
        for side, gel in gels.items():
            if gel in ids and ids & object_geometries:
                forces[side] += float(np.linalg.norm(info.F_Ac_W().translational()))
    return forces


def build_grasp_diagram(station: Station, plan: GraspPlan):
    builder = DiagramBuilder()
    builder.AddNamedSystem("station", station.diagram)
    sequencer = builder.AddNamedSystem("sequencer", GraspSequencer(plan=plan))
    d = station.diagram
    builder.Connect(sequencer.GetOutputPort("arm_position"), d.GetInputPort("sawyer.position"))
    builder.Connect(sequencer.GetOutputPort("wsg_position"), d.GetInputPort("wsg.position"))
    builder.Connect(sequencer.GetOutputPort("wsg_force_limit"), d.GetInputPort("wsg.force_limit"))
    builder.Connect(d.GetOutputPort("wsg.state_measured"), sequencer.GetInputPort("wsg_state"))
    builder.Connect(d.GetOutputPort("wsg.force_measured"), sequencer.GetInputPort("wsg_force"))
    return builder.Build(), sequencer


def advance_until(simulator: Simulator, done, t_max: float):
    """Steps until done(root_context) is true or t_max; returns whether done happened."""
    simulator.set_monitor(lambda context: EventStatus.ReachedTermination(None, "done")
                          if done(context) else EventStatus.DidNothing())
    simulator.AdvanceTo(t_max)
    simulator.clear_monitor()
    return done(simulator.get_context())


def run_scripted_grasp(target: GraspTarget, scenario: Scenario | None = None, *, meshcat=None) -> GraspResult:
    wall_start = time.perf_counter()
    station = build_station(scenario or Scenario(), meshcat=meshcat)
    plan = plan_grasp(target)
    diagram, sequencer = build_grasp_diagram(station, plan)
    simulator = Simulator(diagram)
    if meshcat is not None:
        simulator.set_target_realtime_rate(1.0)
    root = simulator.get_mutable_context()
    station.initialize(root)
    simulator.Initialize()
    sequencer_context = sequencer.GetMyContextFromRoot(root)
    plant_context = station.plant_context(root)

    def reached(mode):
        return lambda context: sequencer.mode(sequencer_context) >= mode

    advance_until(simulator, reached(Mode.LIFT), SIM_TIMEOUT_S)
    z_before_lift = station.object_pose(root).translation()[2]
    advance_until(simulator, reached(Mode.DONE), SIM_TIMEOUT_S)
    lift_height = station.object_pose(root).translation()[2] - z_before_lift
    forces = pad_contact_forces(station, plant_context)
    both = forces["left"] > 0 and forces["right"] > 0
    gap = station.diagram.GetOutputPort("wsg.state_measured").Eval(
        station.diagram.GetMyContextFromRoot(root))[0]
    grip_force = station.diagram.GetOutputPort("wsg.force_measured").Eval(
        station.diagram.GetMyContextFromRoot(root))[0]
    state = sequencer.state(sequencer_context)
    return GraspResult(
        lifted=bool(lift_height >= LIFT_SUCCESS_FRACTION * target.lift_m and both),
        lift_height_m=float(lift_height), both_pads_in_contact=bool(both), grip_width_m=float(gap),
        grip_force_n=float(grip_force), pad_forces_n=forces, sim_seconds=float(root.get_time()),
        wall_seconds=time.perf_counter() - wall_start,
        mode_times_s={name: round(t, 4) for name, t in state.mode_times.items()})
