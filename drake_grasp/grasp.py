"""One scripted grasp: theta -> IK plan -> the grasp machine with that fixed plan in a GraspWorld -> the label."""

import dataclasses as dc
import time

from drake_grasp.controllers import Mode
from drake_grasp.motion import default_kinematics
from drake_grasp.plans import FixedGrasp, GraspPlan
from drake_grasp.scenario import Scenario, check_force
from drake_grasp.world import GraspWorld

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


def run_scripted_grasp(target: GraspTarget, scenario: Scenario | None = None, *, meshcat=None) -> GraspResult:
    """One grasp of `target` from rest (the transit simulated), lifted whatever it feels like."""
    wall_start = time.perf_counter()
    world = GraspWorld(scenario or Scenario(), source=FixedGrasp(plan_grasp(target)), simulate_transit=True,
                       meshcat=meshcat)
    world.reset()
    world.advance_until(lambda s: s.mode >= Mode.LIFT, SIM_TIMEOUT_S)
    X_WO_tb = world.object_pose()
    world.finish_hold(SIM_TIMEOUT_S)
    lift_height, lifted, forces = world.lift_outcome(X_WO_tb)
    gap, grip_force = world.gripper_reading()
    return GraspResult(
        lifted=lifted, lift_height_m=lift_height, both_pads_in_contact=all(f > 0 for f in forces.values()),
        grip_width_m=gap, grip_force_n=grip_force, pad_forces_n=forces, sim_seconds=float(world.context.get_time()),
        wall_seconds=time.perf_counter() - wall_start,
        mode_times_s={name: round(t, 4) for name, t in world.state().mode_times.items()})
