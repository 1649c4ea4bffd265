"""One simulated world: the station, the grasp machine (and a classifier), a simulator, the label.

`GraspWorld` is what the scripted grasp, data collection and closed-loop evaluation all run in:
it builds the station for one object, wires the grasp machine (controllers.GraspMachine) to it,
and, when a scorer is given, a `classifier.GraspOutcomeClassifier` between the station's sensors
and the machine's judge (station -> classifier -> grasp machine). It resets to a trial (the
diagram's default context with the object at the trial's pose, the gels and noise streams of the
trial, the machine's trial parameter), advances until a condition on the machine's state, and
labels a lifted grasp by the one success rule (`grasp_succeeded`).

Every trial starts from the diagram's default context rather than the previous trial's end state,
so a trial depends on its own parameters alone, whatever worker runs it and whatever ran before.
"""

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus

from drake_grasp import modalities
from drake_grasp.classifier import GraspOutcomeClassifier
from drake_grasp.controllers import TERMINAL_MODES, GraspMachine, GraspState, Mode
from drake_grasp.kinect_depth import noise_system_name
from drake_grasp.slip import SlipWatch
from drake_grasp.station import (
    DROP_CLEARANCE_M,
    TABLE_TOP_Z,
    Station,
    build_station,
    gel_geometry_ids,
)
from drake_grasp.still_hold import StillnessWatch

# The label (the paper's, made physical): lifted by at least 80% of the commanded lift with both
# gels still touching the object at the end of the hold.
LIFT_SUCCESS_FRACTION = 0.8
FINGERS = ("left", "right")  # the order of a trial's gel generations (left, right)



def machine_sources() -> dict:
    """The grasp machine's input ports -> the station ports that feed them."""
    return {"wsg_state": "wsg.state_measured", "wsg_force": "wsg.force_measured",
            "depth_image": modalities.get("depth").station_port}


def grasp_succeeded(lift_height_m: float, lift_m: float, pad_forces_n: dict) -> bool:
    """The success rule: the object rose at least 80% of the lift and every gel still touches it."""
    return bool(lift_height_m >= LIFT_SUCCESS_FRACTION * lift_m and all(f > 0 for f in pad_forces_n.values()))


def pad_contact_forces(station: Station, plant_context) -> dict:
    """{"left": N, "right": N}: magnitude of each gel's hydroelastic force on the object."""
    gels = gel_geometry_ids(station)
    object_geometries = set(station.plant.GetCollisionGeometriesForBody(station.object_body))
    results = station.plant.get_contact_results_output_port().Eval(plant_context)
    forces = {side: 0.0 for side in gels}
    for i in range(results.num_hydroelastic_contacts()):
        info = results.hydroelastic_contact_info(i)
        ids = {info.contact_surface().id_M(), info.contact_surface().id_N()}
        for side, gel in gels.items():
            if gel in ids and ids & object_geometries:
                forces[side] += float(np.linalg.norm(info.F_Ac_W().translational()))
    return forces


def advance_until(simulator: Simulator, done, t_max: float) -> bool:
    """Steps until done(root_context) is true or t_max; returns whether done happened."""
    simulator.set_monitor(lambda context: EventStatus.ReachedTermination(None, "done")
                          if done(context) else EventStatus.DidNothing())
    simulator.AdvanceTo(t_max)
    simulator.clear_monitor()
    return done(simulator.get_context())


class GraspWorld:
    """A station for one object, wired to a grasp machine (module docstring)."""

    def __init__(self, scenario, *, source, judge=None, scorer=None, simulate_transit: bool | None = None,
                 meshcat=None):
        """source, judge: the grasp machine's parts (controllers.py); scorer: the model the
        classifier runs (required with a judge, else unused); simulate_transit: None takes the
        scenario's procedure.simulate_transit."""
        if (judge is not None and judge.reads_probability) != (scorer is not None):
            raise ValueError("a judge that reads the success probability needs a scorer, and a scorer such a judge")
        self.station = build_station(scenario, meshcat=meshcat)
        self.simulate_transit = (scenario.procedure.simulate_transit if simulate_transit is None
                                 else simulate_transit)
        self.end_still_hold = scenario.procedure.end_still_hold
        # Called with this world once, when a hold first becomes still (finish_hold); the hold goes
        # on unless end_still_hold ends it there: what a paired convergence study compares.
        self.on_still = None
        self.grasp_frame = self.station.plant.GetFrameByName("grasp_center")
        self.slip_watch = None  # the last finish_hold's (drake_grasp/slip.py)
        builder = DiagramBuilder()
        builder.AddNamedSystem("station", self.station.diagram)
        self.machine = builder.AddNamedSystem("grasp_machine", GraspMachine(
            source=source, judge=judge, simulate_transit=self.simulate_transit))
        self.classifier = None
        if scorer is not None:
            self.classifier = builder.AddNamedSystem("classifier", GraspOutcomeClassifier(
                scorer=scorer, grasp_frame=self.grasp_frame))
            builder.Connect(self.machine.GetOutputPort("take_reference"),
                            self.classifier.GetInputPort("take_reference"))
            builder.Connect(self.classifier.GetOutputPort("success_probability"),
                            self.machine.GetInputPort("success_probability"))
            if self.machine.HasInputPort("regrasp_advice"):  # a regrasp policy (selection/regrasp_policy.py)
                builder.Connect(self.classifier.GetOutputPort("regrasp_advice"),
                                self.machine.GetInputPort("regrasp_advice"))
        d = self.station.diagram
        for source_port, sink in (("arm_position", "sawyer.position"), ("wsg_position", "wsg.position"),
                                  ("wsg_force_limit", "wsg.force_limit")):
            builder.Connect(self.machine.GetOutputPort(source_port), d.GetInputPort(sink))
        for sink, station_port in machine_sources().items():
            if self.machine.HasInputPort(sink):
                builder.Connect(d.GetOutputPort(station_port), self.machine.GetInputPort(sink))
        if self.classifier is not None:
            for name in self.classifier.modalities:
                modality = modalities.get(name)
                if not modality.input_port:  # the adjustment: given by the policy, not sensed
                    continue
                builder.Connect(d.GetOutputPort(modality.station_port),
                                self.classifier.GetInputPort(modality.input_port))
            pose_port = modalities.get("pose")
            if self.classifier.HasInputPort(pose_port.input_port) and "pose" not in self.classifier.modalities:
                # A camera model's grasp window needs the grasp frame's pose (classifier.py).
                builder.Connect(d.GetOutputPort(pose_port.station_port),
                                self.classifier.GetInputPort(pose_port.input_port))
        self.diagram = builder.Build()
        self.simulator = Simulator(self.diagram)
        if meshcat is not None:
            self.simulator.set_target_realtime_rate(1.0)
        # The GelSight systems and the finger each sits on (a trial's gel generations are per finger).
        self.gelsight = {name: (d.GetSubsystemByName(name), config.finger)
                         for name, config in scenario.gelsights.items() if config.enabled}
        # The depth cameras' Kinect noise (kinect_depth.py), seeded per trial and snapshot like the gels.
        self.depth_noise = [d.GetSubsystemByName(noise_system_name(name))
                            for name, camera in scenario.cameras.items() if camera.depth]

    # ---- contexts and state ----

    @property
    def context(self):
        return self.simulator.get_context()

    def machine_context(self):
        return self.machine.GetMyContextFromRoot(self.simulator.get_context())

    def state(self) -> GraspState:
        return self.machine.state(self.machine_context())

    def station_context(self):
        return self.station.diagram.GetMyContextFromRoot(self.simulator.get_context())

    # ---- a trial ----

    def reset(self, *, trial_words=(), placement=None, gel_generation=None, snapshot: int | None = None,
              judge=None) -> None:
        """The default context, then: the object at placement (x, y, yaw) on the table, the gel
        instances (left, right) in use, the GelSight noise stream `snapshot`, the machine's trial
        words and judge settings (threshold, max attempts)."""
        context = self.simulator.get_mutable_context()
        self.diagram.SetDefaultContext(context)
        context.SetTime(0.0)
        if placement is not None:
            x, y, yaw = placement
            plant = self.station.plant
            plant.SetFreeBodyPose(plant.GetMyMutableContextFromRoot(context), self.station.object_body,
                                  RigidTransform(RollPitchYaw(0, 0, yaw), [x, y, TABLE_TOP_Z + DROP_CLEARANCE_M]))
        if gel_generation is not None:
            for sensor, finger in self.gelsight.values():
                sensor.set_gel_generation(sensor.GetMyMutableContextFromRoot(context),
                                          gel_generation[FINGERS.index(finger)])
        for noise in self.depth_noise:
            noise.set_trial(noise.GetMyMutableContextFromRoot(context), trial_words)
        if snapshot is not None:
            self.set_snapshot(snapshot)
        machine_context = self.machine.GetMyMutableContextFromRoot(context)
        self.machine.set_trial(machine_context, *trial_words)
        if judge is not None:
            self.machine.set_judge(machine_context, *judge)
        if self.classifier is not None:
            self.classifier.seconds = 0.0
        self.station.initialize(context)
        self.simulator.Initialize()

    def set_snapshot(self, index: int) -> None:
        """The GelSight and depth noise streams of the next images (a function of the trial alone)."""
        context = self.simulator.get_mutable_context()
        for sensor in [sensor for sensor, _ in self.gelsight.values()] + self.depth_noise:
            sensor.set_snapshot_index(sensor.GetMyMutableContextFromRoot(context), index)

    def advance_until(self, stop, t_max: float) -> GraspState:
        """Simulates until stop(machine state) holds; RuntimeError if t_max comes first."""
        machine_context = self.machine_context()
        if not advance_until(self.simulator, lambda c: stop(self.machine.state(machine_context)), t_max):
            raise RuntimeError(f"trial timed out in mode {self.machine.mode(machine_context).name}")
        return self.machine.state(machine_context)

    def run_closures(self, t_max: float, *, on_reference=None, on_close=None, on_tb=None) -> GraspState:
        """Simulates from REST until a grasp is lifted (mode LIFT) or the trial ends (a terminal
        mode). `on_reference(state)` runs once REST has ended (Ta), before the arm moves;
        `on_close(k)` as closure k begins; `on_tb(k)` at closure k's Tb, as the judge rules.
        Without a simulated transit the arm is put at each approach's pre-grasp pose as that
        approach begins, and at rest as a re-observation (REOBSERVE) begins."""
        place = not self.simulate_transit
        state = self.advance_until(lambda s: s.mode != Mode.REST, t_max)
        if on_reference is not None:
            on_reference(state)
        closure, placed = 0, -1  # closures begun; the last closure whose approach the arm was put above
        rested, ruled = 0, 0  # re-observations the arm was put at rest for; Tbs reported
        while True:
            if on_tb is not None and len(state.attempts) > ruled:
                on_tb(ruled)
                ruled += 1
            if state.mode in TERMINAL_MODES or state.mode == Mode.LIFT:
                break
            if state.mode == Mode.APPROACH and place and closure > placed:
                self.station.place_arm(self.simulator.get_mutable_context(), state.plan.q_pregrasp)
                placed = closure
            elif state.mode == Mode.REOBSERVE and place and len(state.observations) == rested:
                self.station.place_arm(self.simulator.get_mutable_context(), state.plan.q_rest)
                rested += 1
            elif state.mode == Mode.CLOSE:
                if on_close is not None:
                    on_close(closure)
                closure += 1

            def stop(s, k=closure, p=placed, r=rested, b=ruled):
                if s.mode in TERMINAL_MODES or s.mode == Mode.LIFT:
                    return True
                if on_tb is not None and len(s.attempts) > b:
                    return True
                if place and s.mode == Mode.REOBSERVE and len(s.observations) == r:
                    return True
                return len(s.attempts) == k and (s.mode == Mode.CLOSE or (place and k > p and s.mode == Mode.APPROACH))

            state = self.advance_until(stop, t_max)
        return state

    def finish_hold(self, t_max: float) -> GraspState:
        """From a lifted grasp (mode LIFT) to Tc: the end of the hold, or, with the scenario's
        procedure.end_still_hold, the moment the hold is still (drake_grasp/still_hold.py)."""
        watch, reported, ended = None, False, False
        start = self.state()
        # Slip from the lift's start (drake_grasp/slip.py): read by the trial as the hold ends.
        self.slip_watch = SlipWatch(self.station, self.grasp_frame, start.mode_start_s, self.context) \
            if start.mode == Mode.LIFT else None

        def stop(s):
            nonlocal watch, reported, ended
            if self.slip_watch is not None and s.mode in (Mode.LIFT, Mode.HOLD):
                self.slip_watch.sample(self.context)
            if s.mode in TERMINAL_MODES or ended:
                return True
            if s.mode != Mode.HOLD or reported or not (self.end_still_hold or self.on_still is not None):
                return False
            watch = watch or StillnessWatch(self.station, s.mode_start_s)
            if not watch.still(self.context):
                return False
            reported, ended = True, self.end_still_hold  # once; the hold ends here or goes on
            if self.on_still is not None:
                self.on_still(self)
            return ended

        return self.advance_until(stop, t_max)

    # ---- measurements ----

    def object_pose(self) -> RigidTransform:
        return self.station.object_pose(self.simulator.get_context())

    def grasp_pose(self) -> RigidTransform:
        return self.grasp_frame.CalcPoseInWorld(self.station.plant_context(self.simulator.get_context()))

    def gripper_reading(self) -> tuple:
        """(gap between the gels m, grip force N) as the WSG reports them."""
        d, context = self.station.diagram, self.station_context()
        return (float(d.GetOutputPort("wsg.state_measured").Eval(context)[0]),
                float(d.GetOutputPort("wsg.force_measured").Eval(context)[0]))

    def pad_forces(self) -> dict:
        return pad_contact_forces(self.station, self.station.plant_context(self.simulator.get_context()))

    def lift_outcome(self, X_WO_tb: RigidTransform) -> tuple:
        """(lift height m, success, pad forces) now, for an object that was at X_WO_tb at Tb."""
        forces = self.pad_forces()
        lift_height = float(self.object_pose().translation()[2] - X_WO_tb.translation()[2])
        return lift_height, grasp_succeeded(lift_height, self.station.scenario.procedure.lift_m, forces), forces
