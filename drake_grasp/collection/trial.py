"""One data-collection trial, from placing the object to its label.

A `CollectionWorld` runs the paper's data-collection procedure in a `world.GraspWorld` (one
station, one object): the grasp machine with the data-collection draw as its source and no
judge. Every trial starts from the diagram's default context (arm at rest, gripper open, machine
in REST) with the object placed at the trial's own random pose: re-placing the object by setting
its pose stands in for the robot putting it back. Resetting the whole context, rather than
carrying the previous trial's end state over, is what makes trial i depend on (dataset seed, i)
alone, whatever worker runs it and whatever ran before. The label is the world's success rule.
"""

import dataclasses as dc
import json
import time

import numpy as np

from drake_grasp import modalities
from drake_grasp.classifier import as_array
from drake_grasp.collection.planner import CollectionDraw, CylinderGraspPlanner
from drake_grasp.collection.regrasp import REGRASP_JUDGE, RegraspDraw
from drake_grasp.controllers import Mode
from drake_grasp.dataset.schema import LIFT_SERIES, TrialRecord
from drake_grasp.objects import load_object_model
from drake_grasp.rig import collection_placement  # where the object is put back
from drake_grasp.scenario import depth_camera, present_sensors
from drake_grasp.slip import SERIES_SAMPLES
from drake_grasp.world import LIFT_SUCCESS_FRACTION, GraspWorld

TRIAL_TIMEOUT_S = 20.0  # simulated; a normal trial takes about 6 s


@dc.dataclass(frozen=True)
class TrialSpec:
    index: int
    dataset_seed: int
    object_id: str
    gel_generation: tuple = (0, 0)

    @property
    def seed(self) -> int:
        """The trial's own seed, a pure function of (dataset seed, index), stored with the trial."""
        return int(np.random.SeedSequence([self.dataset_seed, self.index]).generate_state(1, np.uint64)[0])

    def placement(self):
        """(x, y, yaw) of the object for this trial."""
        return collection_placement(self.dataset_seed, self.index)


class CollectionWorld:
    """The data-collection procedure on one object: a `GraspWorld` with the data-collection draw
    as its source and no judge (one closure, always lifted), and what a trial records."""

    def __init__(self, scenario, object_json: str = "{}", *, meshcat=None, regrasp: bool = False):
        """meshcat: also draw the trials there (drake-grasp replay); it changes no result.
        regrasp: every trial is a regrasp trial (collection/regrasp.py): its first grasp observed at
        Tb and released, that grasp adjusted, the adjusted one lifted and labelled."""
        planner = CylinderGraspPlanner(depth_camera_config=depth_camera(scenario),
                                       lift_m=scenario.procedure.lift_m, hold_s=scenario.procedure.hold_s)
        self.regrasp = regrasp
        source, judge = (RegraspDraw(planner), REGRASP_JUDGE) if regrasp else (CollectionDraw(planner), None)
        self.world = GraspWorld(scenario, source=source, judge=judge, meshcat=meshcat)
        self.station = self.world.station
        self.object_json = object_json
        # What a trial stores: the images of the registry's modalities whose sensors this rig has.
        self.recorded = [m for m in modalities.recorded(present_sensors(scenario)) if m.is_image]

    # ---- one trial ----

    def run(self, spec: TrialSpec) -> TrialRecord:
        wall_start, cpu_start = time.perf_counter(), time.process_time()
        record = self._blank_record(spec)
        try:
            # Noise stream per snapshot: a function of the trial alone (3 per trial: Ta, Tb, Tc).
            self.world.reset(trial_words=(spec.dataset_seed, spec.index), placement=spec.placement(),
                             gel_generation=spec.gel_generation, snapshot=3 * spec.index)
            self._run_phases(record)
        except RuntimeError as error:  # a simulation that failed (e.g. the solver diverged)
            record.valid, record.label, record.invalid_reason = False, -1, f"simulation failed: {error}"
            record.images = {}
        record.timings["sim_s"] = float(self.world.context.get_time())
        record.timings["wall_s"] = time.perf_counter() - wall_start
        # This process's CPU time (not stored in the shard: benchmarks on a shared machine read it).
        record.timings["cpu_s"] = time.process_time() - cpu_start
        return record

    def _run_phases(self, record: TrialRecord):
        world = self.world
        record.object_xy_true = world.object_pose().translation()[:2].copy()
        # The draw is made at the end of REST; Ta is taken before the arm moves. A regrasp trial
        # records its first closure's Tb (what a regrasp policy reads) as that closure is ruled.
        on_tb = (lambda k: self._observe_tb(record) if k == 0 else None) if self.regrasp else None
        state = world.run_closures(TRIAL_TIMEOUT_S, on_reference=lambda s: self._snapshot(record, "ta", snapshot=0),
                                   on_tb=on_tb)
        if state.mode == Mode.FAILED:
            record.valid, record.label, record.invalid_reason = False, -1, f"planning failed: {state.failure}"
            record.images = {}
            return
        info = state.plan_info
        record.theta = (info.first_theta if self.regrasp else info.theta).copy()
        record.cylinder_fit = info.fit.as_array()
        if self.regrasp:
            record.regrasp_adjustment = info.adjustment.copy()
        else:
            self._observe_tb(record)  # the end of SETTLE: Tb
        X_WG_tb, X_WO_tb = world.grasp_pose(), world.object_pose()  # the lifted closure's Tb
        world.finish_hold(TRIAL_TIMEOUT_S)  # the end of HOLD: Tc
        self._snapshot(record, "tc", snapshot=2)
        X_WG_tc, X_WO_tc = world.grasp_pose(), world.object_pose()
        record.lift_height_m, success, _ = world.lift_outcome(X_WO_tb)
        record.label = int(success)
        X_GO_tb, X_GO_tc = X_WG_tb.inverse() @ X_WO_tb, X_WG_tc.inverse() @ X_WO_tc
        record.slip_m = float(np.linalg.norm(X_GO_tc.translation() - X_GO_tb.translation()))
        record.rotation_rad = float(X_GO_tb.rotation().inverse().multiply(X_GO_tc.rotation()).ToAngleAxis().angle())
        self._record_slip(record)

    def _record_slip(self, record: TrialRecord):
        """The lift's slip series and its onset and fall (drake_grasp/slip.py)."""
        watch = self.world.slip_watch
        if watch is None:
            return
        speed, lag = watch.series()
        record.lift_series = {"slip_speed": speed, "object_lag": lag}
        record.slip_onset_s = watch.onset_s()
        record.fall_s = watch.fall_s(self.station.scenario.procedure.lift_m, LIFT_SUCCESS_FRACTION)

    def _observe_tb(self, record: TrialRecord):
        """Tb's images, the grasp frame's pose and the gripper's reading."""
        self._snapshot(record, "tb", snapshot=1)
        X_WG_tb = self.world.grasp_pose()
        q = X_WG_tb.rotation().ToQuaternion()
        record.gripper_pose_tb = np.r_[X_WG_tb.translation(), q.w(), q.x(), q.y(), q.z()]
        record.gripper_width_tb, record.gripper_force_tb = self.world.gripper_reading()

    def _snapshot(self, record: TrialRecord, moment: str, *, snapshot: int):
        """Every recorded modality the registry stores at this moment (rendered only now)."""
        start = time.perf_counter()
        self.world.set_snapshot(3 * record.trial_index + snapshot)  # the GelSight noise stream
        d, station_context = self.station.diagram, self.world.station_context()
        for modality in self.recorded:
            if moment in modality.snapshots:
                value = d.GetOutputPort(modality.station_port).Eval(station_context)
                record.images[f"{modality.name}/{moment}"] = as_array(value, modality.kind)
        record.timings["render_s"] = record.timings.get("render_s", 0.0) + time.perf_counter() - start

    def _blank_record(self, spec: TrialSpec) -> TrialRecord:
        return TrialRecord(
            trial_index=spec.index, trial_seed=spec.seed, object_id=spec.object_id, object_json=self.object_json,
            valid=True, invalid_reason="", label=-1, theta=np.full(5, np.nan), gripper_pose_tb=np.full(7, np.nan),
            gripper_width_tb=np.nan, gripper_force_tb=np.nan, cylinder_fit=np.full(4, np.nan),
            object_xy_true=np.full(2, np.nan), lift_height_m=np.nan, slip_m=np.nan, rotation_rad=np.nan,
            gel_generation=tuple(spec.gel_generation), images={}, timings={},
            regrasp_adjustment=np.full(5, np.nan) if self.regrasp else None,
            lift_series={name: np.full(SERIES_SAMPLES, np.nan, np.float32) for name in LIFT_SERIES})

    def image_shapes(self) -> dict:
        """(shape, dtype) of every stored image, for the shard writer."""
        shapes = {}
        for modality in self.recorded:
            shape = sensor_image_shape(self.station.scenario, modality)
            for key in modality.keys():
                shapes[key] = (shape, np.dtype(modality.dtype))
        return shapes


def sensor_image_shape(scenario, modality) -> tuple:
    """(H, W[, 3]) of a modality's images in this scenario."""
    if modality.kind in ("color", "depth"):
        camera = scenario.cameras[modality.sensor]
        height, width = camera.height, camera.width
    else:
        optics = scenario.gelsights[modality.sensor].optics
        height, width = optics.height_px, optics.width_px
    return (height, width, 3) if modality.kind in ("color", "tactile") else (height, width)


def object_description(scenario) -> str:
    """The object's properties as JSON (analysis only, never a model input)."""
    cfg = scenario.object
    if cfg.catalog_id:
        info = load_object_model(cfg.catalog_id).info
        return json.dumps(dc.asdict(info) if dc.is_dataclass(info) else dict(info), default=str)
    return json.dumps(dc.asdict(cfg))
