"""The `Scenario`: everything that defines one simulated rig, loadable from YAML.

Layering follows Drake's hardware_sim: defaults here -> a YAML file -> command-line overrides.
`load_scenario` rejects unknown keys (yaml_load_typed does) and `Scenario.validate` rejects
values that make no physical sense, each with a message naming the offending field.
"""

import dataclasses as dc
import hashlib
import math
from pathlib import Path

from pydrake.common.schema import Rotation, Transform
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.geometry import Rgba
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.sensors import CameraConfig

from drake_grasp import modalities, rig
from drake_grasp.config_checks import check_yaml_kinds, first_non_finite, parse_yaml
from drake_grasp.gelsight import sensor_file
from drake_grasp.gelsight.optics import OpticsConfig

# docs/hardware.md: WSG-50 grip force is settable 5-80 N (two-finger total, the force on the part).
WSG_FORCE_RANGE_N = (5.0, 80.0)
PRIMITIVE_SHAPES = ("box", "cylinder", "sphere")
# The largest image side a scenario may ask for: 8K. Beyond it a typo (an extra zero) would ask
# the renderer for gigabytes per frame rather than fail.
MAX_IMAGE_PX = 8192


def _plant_config() -> MultibodyPlantConfig:
    return MultibodyPlantConfig(
        # 2 ms: the hydroelastic grasp measurements in docs/contact-model.md held at 1-2 ms
        # and failed at 5 ms; 2 ms is the largest step that held.
        time_step=0.002,
        # Set explicitly. SAP, Drake's recommended approximation for hydroelastic contact: it
        # supports the arm's implicit PD actuators, and objects resting on the 1e7 Pa table
        # come to rest under it, where four soft catalog objects kept vibrating under "lagged"
        # (drake-grasp objects check: 118/118 at rest with sap, 114/118 with lagged).
        discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback",
        contact_surface_representation="polygon",
    )


def _kinect_pose(translation) -> Transform:
    # The camera frame's pose in the world (rig.py: +z the optical axis, +x image right).
    return Transform(base_frame="world", translation=list(translation),
                     rotation=Rotation(value=Rotation.Rpy(deg=list(rig.KINECT_RPY_DEG))))


def _kinect_camera(name: str, position_m, fov_deg, size_px, **image) -> CameraConfig:
    """One of the Kinect's two cameras (rig.py), rendered by the one "kinect" VTK renderer."""
    near, far = rig.KINECT_CLIPPING_M
    return CameraConfig(name=name, width=size_px[0], height=size_px[1],
                        focal=CameraConfig.FovDegrees(x=fov_deg[0], y=fov_deg[1]), X_PB=_kinect_pose(position_m),
                        renderer_name="kinect", clipping_near=near, clipping_far=far, **image)


def _kinect_color() -> CameraConfig:
    return _kinect_camera("kinect_color", rig.KINECT_COLOR_POSITION_M, rig.KINECT_COLOR_FOV_DEG,
                          rig.KINECT_COLOR_SIZE_PX, rgb=True, depth=False, label=True,
                          background=Rgba(0.45, 0.45, 0.48, 1.0))  # a grey lab wall behind the table


def _kinect_depth() -> CameraConfig:
    return _kinect_camera("kinect_depth", rig.KINECT_DEPTH_POSITION_M, rig.KINECT_DEPTH_FOV_DEG,
                          rig.KINECT_DEPTH_SIZE_PX, rgb=False, depth=True, label=False,
                          z_near=rig.KINECT_DEPTH_RANGE_M[0], z_far=rig.KINECT_DEPTH_RANGE_M[1])


@dc.dataclass
class ObjectConfig:
    """The object on the table: a catalog object (`catalog_id`), an SDF file, or a primitive."""

    catalog_id: str = ""  # an id from `drake-grasp objects list`; wins over the fields below
    file: str = ""  # an SDF file with one model and one link named "body" whose origin is its lowest point
    shape: str = "box"  # primitive: box | cylinder | sphere
    size: list[float] = dc.field(default_factory=lambda: [0.05, 0.05, 0.10])  # box x,y,z; cylinder r,L; sphere r (m)
    mass_kg: float = 0.2
    friction: float = 0.8  # static = dynamic Coulomb coefficient of the object's surface
    x: float = 0.55  # resting position on the table (m, world); the paper's workspace is x 0.45-0.65
    y: float = 0.0
    yaw: float = 0.0  # rad about world z
    # Micro-texture of a primitive's surface for the GelSight renderer (catalog objects take
    # their material's): none | ridges | bumps | grain, period and peak-to-peak height in metres.
    texture: str = "none"
    texture_period_m: float = 1e-3
    texture_amplitude_m: float = 0.0


@dc.dataclass
class GelSightConfig:
    """One fingertip GelSight sensor (drake_grasp/gelsight), the way a CameraConfig is a camera."""

    # The WSG finger that carries it: its gel is the collision geometry "<finger>_gel" of the
    # body "<finger>_finger", imaged from the frame "<finger>_gel_face" (models/wsg50_gelsight.sdf).
    finger: str = "left"
    enabled: bool = True
    seed: int = 0  # picks the gel instances (tint, LED balance, blemishes, noise)
    # The camera (240 x 320 of the real sensor's 960 x 1280), LEDs, background and noise.
    optics: OpticsConfig = dc.field(default_factory=OpticsConfig)
    # Which sensor: "hand-set" uses `optics` as given; another name of sensor_models.GELSIGHT_SENSORS
    # (or a sensor file from `drake-grasp gelsight calibrate`) replaces all of `optics` but its image size.
    sensor: str = "hand-set"

    def resolved_optics(self) -> OpticsConfig:
        return self.optics if self.sensor == "hand-set" else sensor_file.sensor_optics(self.sensor, self.optics)


def gelsight_sensors(scenario) -> list:
    """The named sensors (or sensor files) of the scenario's enabled GelSights."""
    return [gel.sensor for gel in scenario.gelsights.values() if gel.enabled]


def _gelsights() -> dict:
    return {f"gelsight_{side}": GelSightConfig(finger=side) for side in ("left", "right")}


@dc.dataclass
class ArmConfig:
    """Sawyer joint PD gains (SAP implicit PD actuators) and the trajectory limits."""

    # Stiff enough that a 1.5 kg payload at 0.6 m sags under 5 mm, soft enough to stay within
    # the published effort limits (80, 80, 40, 40, 9, 9, 9 N m) during motions.
    kp: list[float] = dc.field(default_factory=lambda: [1500.0, 1500.0, 800.0, 800.0, 200.0, 200.0, 200.0])
    kd: list[float] = dc.field(default_factory=lambda: [60.0, 60.0, 30.0, 30.0, 6.0, 6.0, 4.0])
    # Fraction of the published velocity and acceleration limits that trajectories may use.
    speed_fraction: float = 0.9


@dc.dataclass
class WsgConfig:
    """Gains of Drake's SchunkWsgPositionController, in N/m and N s/m on the finger gap."""

    # The command gain is raised from Drake's 200 N/m so that a closing command saturates at the
    # force limit within about 20 mm of squeeze (35 N / 2000 N/m), as the real gripper's
    # force-controlled grasp does.
    kp_command: float = 2000.0
    kd_command: float = 20.0
    kp_constraint: float = 2000.0
    kd_constraint: float = 5.0
    default_force_n: float = 40.0


@dc.dataclass
class ProcedureConfig:
    """The grasp procedure's timing (the paper's Section 5)."""

    lift_m: float = 0.10  # how far the gripper lifts
    hold_s: float = 2.0  # how long it waits in the air before Tc (the paper: two seconds)
    # Simulate the arm's free-space move from rest to above the object (about 2 s of the 6 s a
    # trial simulates), or start each approach at the pre-grasp pose once Ta is taken. Nothing
    # touches anything during that move, so skipping it changes no contact; data collection
    # skips it by default for speed.
    simulate_transit: bool = False
    # End the hold (Tc) once the object, the gripper and the fingers have been at rest for a
    # window (drake_grasp/still_hold.py) rather than after the full hold_s: the rest of the hold
    # would simulate a fixed point. It can change outcomes, so it is on because a paired
    # convergence study backs it (docs/decisions.md, "Collection speed: the profile and ending a
    # still hold early": labels agree on every one of over 300 paired trials); false simulates
    # every hold in full.
    end_still_hold: bool = True


@dc.dataclass
class Scenario:
    """Everything that defines one simulated rig: physics, models, sensors, object, procedure.

    Load it with `load_scenario` (defaults <- a YAML file <- a YAML string); scenarios/default.yaml
    writes every field out. `validate()` names the first impossible field."""

    plant_config: MultibodyPlantConfig = dc.field(default_factory=_plant_config)
    directives: str = "package://drake_grasp/scene.dmd.yaml"
    # Cameras by name (each CameraConfig's name is its key), as Drake's hardware_sim declares
    # them; the modality registry (drake_grasp/modalities.py) says which image each one records.
    cameras: dict[str, CameraConfig] = dc.field(default_factory=lambda: {
        "kinect_color": _kinect_color(), "kinect_depth": _kinect_depth()})
    # RenderEngineVtk backend: "" (Drake's default) or "EGL" (headless GPU/CPU via libEGL).
    render_backend: str = ""
    object: ObjectConfig = dc.field(default_factory=ObjectConfig)
    arm: ArmConfig = dc.field(default_factory=ArmConfig)
    wsg: WsgConfig = dc.field(default_factory=WsgConfig)
    gelsights: dict[str, GelSightConfig] = dc.field(default_factory=_gelsights)  # by name, like cameras
    procedure: ProcedureConfig = dc.field(default_factory=ProcedureConfig)
    # Ideal gravity compensation of the arm and gripper, as Sawyer's own controller does for its
    # configured end-effector payload; the object keeps its weight.
    compensate_arm_gravity: bool = True
    seed: int = 0

    def validate(self) -> "Scenario":
        """Raises ValueError naming the first field with an impossible value."""
        where = first_non_finite(self)
        if where:
            raise ValueError(f"{where} must be a finite number (not NaN or infinite)")
        obj = self.object
        if not (math.isfinite(self.plant_config.time_step) and self.plant_config.time_step > 0):
            raise ValueError(f"plant_config.time_step must be positive and finite, got {self.plant_config.time_step}")
        if not obj.catalog_id and not obj.file:
            if obj.shape not in PRIMITIVE_SHAPES:
                raise ValueError(f"object.shape must be one of {PRIMITIVE_SHAPES}, got {obj.shape!r}")
            expected = {"box": 3, "cylinder": 2, "sphere": 1}[obj.shape]
            if len(obj.size) != expected:
                raise ValueError(f"object.size for a {obj.shape} needs {expected} values, got {obj.size}")
            if min(obj.size) <= 0:
                raise ValueError(f"object.size must be positive, got {obj.size}")
            if obj.mass_kg <= 0:
                raise ValueError(f"object.mass_kg must be positive, got {obj.mass_kg}")
            if obj.friction <= 0:
                raise ValueError(f"object.friction must be positive, got {obj.friction}")
        if obj.file and not Path(obj.file).is_file():
            raise FileNotFoundError(f"object.file: model file not found: {obj.file}")
        check_force("wsg.default_force_n", self.wsg.default_force_n)
        for name, gains in (("arm.kp", self.arm.kp), ("arm.kd", self.arm.kd)):
            if len(gains) != 7 or min(gains) < 0:
                raise ValueError(f"{name} needs 7 non-negative gains, got {gains}")
        if self.procedure.lift_m <= 0 or self.procedure.hold_s < 0:
            raise ValueError(f"procedure.lift_m must be positive and procedure.hold_s non-negative, "
                             f"got {self.procedure.lift_m} m and {self.procedure.hold_s} s")
        for name, camera in self.cameras.items():
            camera.name = name  # the key names the camera (and its station ports)
            if camera.rgb == camera.depth:
                raise ValueError(f"cameras.{name}: set exactly one of rgb and depth (one image per camera; "
                                 f"a colour and a depth camera are two entries)")
            _check_camera(name, camera)
        for name, gel in self.gelsights.items():
            optics = gel.optics
            if min(optics.height_px, optics.width_px) < 8 or max(optics.height_px, optics.width_px) > MAX_IMAGE_PX:
                raise ValueError(f"gelsights.{name}.optics: image must be 8 x 8 to {MAX_IMAGE_PX} x {MAX_IMAGE_PX} px, "
                                 f"got {optics.height_px} x {optics.width_px}")
            if gel.sensor != "hand-set":
                from drake_grasp import sensor_models

                try:
                    sensor_models.gelsight_sensor_version(gel.sensor)
                except ValueError as error:
                    raise ValueError(f"gelsights.{name}.sensor: {error}") from None
            if gel.finger not in ("left", "right"):
                raise ValueError(f"gelsights.{name}.finger must be left or right (the WSG's fingers), "
                                 f"got {gel.finger!r}")
        if not 0 < self.arm.speed_fraction <= 1:
            raise ValueError(f"arm.speed_fraction must be in (0, 1], got {self.arm.speed_fraction}")
        return self


def _check_camera(name: str, camera: CameraConfig) -> None:
    """Drake's own checks of a camera (size, focal length, principal point, clipping and depth
    range: CameraConfig::ValidateOrThrow, run by MakeCameras), as a ValueError naming the camera."""
    if max(camera.width, camera.height) > MAX_IMAGE_PX:
        raise ValueError(f"cameras.{name}: width and height must be at most {MAX_IMAGE_PX} px, "
                         f"got {camera.width} x {camera.height}")
    try:
        camera.MakeCameras()
    except RuntimeError as error:
        problems = " ".join(line.strip() for line in str(error).splitlines() if line.strip())
        raise ValueError(f"cameras.{name}: {problems}") from None


def depth_camera(scenario: Scenario) -> CameraConfig:
    """The front depth camera the data-collection planner fits its cylinder in."""
    return scenario.cameras[modalities.get("depth").sensor]


def present_sensors(scenario: Scenario) -> list:
    """The names of the sensors the rig carries: its cameras and its enabled GelSight pads."""
    return [*scenario.cameras, *(name for name, gel in scenario.gelsights.items() if gel.enabled)]


def check_force(name: str, force_n: float) -> float:
    low, high = WSG_FORCE_RANGE_N
    if not low <= force_n <= high:
        raise ValueError(f"{name} = {force_n} N is outside the WSG-50's settable {low}-{high} N")
    return force_n


def load_scenario(filename: str | None = None, *, data: str | None = None) -> Scenario:
    """Defaults, overlaid by a YAML file and/or a YAML string; validated."""
    scenario = Scenario()
    if filename is not None:
        if not Path(filename).is_file():
            raise FileNotFoundError(f"scenario file not found: {filename}")
        text = Path(filename).read_text()
        scenario = _load(text, scenario, lambda: yaml_load_typed(filename=filename, defaults=scenario), filename)
    if data is not None:
        scenario = _load(data, scenario, lambda: yaml_load_typed(data=data, defaults=scenario), "scenario data")
    return scenario.validate()


def resolved_scenario_hash(scenario_yaml: str) -> str:
    """The hash of the scenario every field of which is filled in (the YAML given over this
    drake_grasp's defaults): it changes when a default changes, which the YAML's own hash cannot
    see. Recorded in a collection's manifest (collection/runner.py, read by `drake-grasp replay`) and
    in an evaluation's identity (selection/runner.py), so a changed default is never resumed into old data."""
    scenario = load_scenario(data=scenario_yaml) if scenario_yaml else load_scenario()
    return hashlib.sha256(yaml_dump_typed(scenario, schema=Scenario).encode()).hexdigest()[:16]


def _load(text: str, defaults: Scenario, read, where: str) -> Scenario:
    check_yaml_kinds(parse_yaml(text, where) or {}, defaults, where)  # names the field pydrake would not
    try:
        return read()
    except (RuntimeError, ValueError, TypeError, AttributeError, AssertionError) as error:
        # yaml_load_typed names the unknown key ("... has no member named 'frobnicate'").
        raise ValueError(f"{where}: {error}") from None
