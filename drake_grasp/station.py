"""The simulated rig as one Drake diagram: Sawyer + WSG-50 with gel pads, table, object, Kinect.

.. pydrake_system::

    name: station
    input_ports:
    - sawyer.position        (7) desired joint positions, rad
    - wsg.position           (1) desired gap between the gel faces, m
    - wsg.force_limit        (1) grip force limit, N (the force on the part, 5-80 N)
    output_ports:
    - sawyer.state_estimated (14) joint positions and velocities
    - wsg.state_measured     (2) gap between the gel faces and its rate, m and m/s
    - wsg.force_measured     (1) grip force the WSG controller applies, N
    - kinect_color.rgb_image    Kinect colour (ImageRgba8U)
    - kinect_color.label_image  per-pixel body labels of the colour view (ImageLabel16I)
    - kinect_depth.depth_image  Kinect depth as the sensor reads it, metres, 0 = no return
                                (ImageDepth32F; drake_grasp/kinect_depth.py adds the Kinect v2 noise)
    - kinect_depth.depth_image_exact  the renderer's exact depth (analysis only, never recorded)
    - contact_results        ContactResults
    - body_poses             list of RigidTransform, by BodyIndex
    - query_object           the SceneGraph query object
    - plant_state            the whole plant's state
    - gelsight_left.rgb_image, gelsight_right.rgb_image        numpy (H, W, 3) uint8
    - gelsight_left.pressure_map, gelsight_right.pressure_map  numpy (H, W) float32, Pa
    - gelsight_{left,right}.contact_area (1, m^2), gelsight_{left,right}.normal_force (1, N)

The sensors come from configuration: one camera per `Scenario.cameras` entry (`<name>.rgb_image`,
`<name>.label_image` or `<name>.depth_image`) and one GelSight per `Scenario.gelsights` entry
(`<name>.rgb_image`, ...); the ports above are the default scenario's.

Cameras and GelSight sensors render only when their ports are evaluated (the study takes
snapshots), never per step.
"""

import dataclasses as dc
from pathlib import Path

import numpy as np
from pydrake.geometry import (
    CollisionFilterDeclaration,
    MakeRenderEngineVtk,
    RenderEngineVtkParams,
)
from pydrake.manipulation import (
    MakeMultibodyStateToWsgStateSystem,
    SchunkWsgPositionController,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import (
    LoadModelDirectives,
    Parser,
    ProcessModelDirectives,
)
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.multibody.tree import PdControllerGains
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import StateInterpolatorWithDiscreteDerivative
from pydrake.systems.sensors import RgbdSensor
from pydrake.visualization import AddDefaultVisualization

from drake_grasp import paths, rig
from drake_grasp.gelsight.adapter import GelSightSensor
from drake_grasp.gelsight.pad import PadSpec
from drake_grasp.gelsight.texture import SurfaceTexture
from drake_grasp.kinect_depth import KinectDepthNoise, noise_system_name
from drake_grasp.kinect_noise import DEFAULT_SURFACE
from drake_grasp.motion import REST_POSITIONS, WSG_OPEN_GAP_M
from drake_grasp.primitives import primitive_sdf
from drake_grasp.scenario import Scenario

TABLE_TOP_Z = rig.TABLE_TOP_Z
# Objects start this far above the table so they never begin in penetration; they settle in
# a few tens of milliseconds.
DROP_CLEARANCE_M = 0.001


@dc.dataclass
class Station:
    """The built rig: its diagram (ports in the module docstring) and the handles the worlds and
    tools need (plant, scene graph, model instances, the object's body and texture)."""

    diagram: object
    plant: object
    scene_graph: object
    scenario: Scenario
    sawyer: object  # ModelInstanceIndex
    wsg: object
    object_instance: object
    object_body: object
    arm_command: object  # the StateInterpolator, whose initial position must match the arm's
    object_texture: object = None  # SurfaceTexture of a catalog object, if any

    def plant_context(self, root_context):
        return self.plant.GetMyContextFromRoot(root_context)

    def initialize(self, root_context, q_arm=None):
        """Makes the arm command hold the arm's current (or given) joint positions.

        `root_context` is the root of whatever diagram contains the station."""
        plant_context = self.plant.GetMyMutableContextFromRoot(root_context)
        if q_arm is not None:
            self.plant.SetPositions(plant_context, self.sawyer, q_arm)
        q = self.plant.GetPositions(plant_context, self.sawyer)
        self.arm_command.set_initial_position(
            self.arm_command.GetMyMutableContextFromRoot(root_context), q)

    def place_arm(self, root_context, q_arm):
        """Puts the arm at q_arm, at rest, and makes the position command hold it there."""
        plant_context = self.plant.GetMyMutableContextFromRoot(root_context)
        self.plant.SetVelocities(plant_context, self.sawyer, np.zeros(7))
        self.initialize(root_context, q_arm)

    def object_pose(self, root_context) -> RigidTransform:
        return self.plant.EvalBodyPoseInWorld(self.plant_context(root_context), self.object_body)


def _add_object(plant, parser, scenario: Scenario):
    """(instance, body, GelSight texture, smooth tactile descriptions, near-IR surface for the depth
    camera) of the object."""
    cfg = scenario.object
    texture, smooth, surface = None, {}, DEFAULT_SURFACE  # primitives and SDF files: no material to read
    if cfg.catalog_id:
        from drake_grasp.objects import (  # the catalog is optional for primitives
            load_object_model,
        )
        from drake_grasp.objects.materials import nir_surface

        model = load_object_model(cfg.catalog_id)
        (instance,) = parser.AddModels(str(model.sdf_path))
        body = plant.GetBodyByName(model.body_name, instance)
        texture = model.texture
        smooth = model.smooth_descriptions(plant, body)
        surface = nir_surface(model.info.material_sample)
    elif cfg.file:
        texture = None
        (instance,) = parser.AddModels(cfg.file)
        body = plant.GetBodyByName("body", instance)
    else:
        sdf = primitive_sdf(cfg.shape, cfg.size, cfg.mass_kg, cfg.friction)
        (instance,) = parser.AddModelsFromString(sdf, "sdf")
        body = plant.GetBodyByName("body", instance)
        texture = SurfaceTexture(cfg.texture, cfg.texture_period_m, cfg.texture_amplitude_m, seed=scenario.seed)
    X_WO = RigidTransform(RollPitchYaw(0, 0, cfg.yaw), [cfg.x, cfg.y, TABLE_TOP_Z + DROP_CLEARANCE_M])
    plant.SetDefaultFloatingBaseBodyPose(body, X_WO)
    return instance, body, texture, smooth, surface


def _load_directives(parser, scenario: Scenario):
    filename = parser.package_map().ResolveUrl(scenario.directives) \
        if scenario.directives.startswith("package://") else scenario.directives
    if not Path(filename).is_file():
        raise FileNotFoundError(f"directives: model directives file not found: {scenario.directives}")
    ProcessModelDirectives(LoadModelDirectives(filename), parser.plant(), parser)


def _camera_mount(plant, scene_graph, config):
    """(parent geometry frame id, X_PB) of a camera: the world, or the body that carries the
    frame named by X_PB.base_frame ("wsg::body": the gripper, so the camera rides on the wrist)."""
    X_FB = config.X_PB.GetDeterministicValue()
    base = config.X_PB.base_frame
    if base in ("", "world"):
        return scene_graph.world_frame_id(), X_FB
    instance_name, _, frame_name = base.rpartition("::")
    if not instance_name or not plant.HasModelInstanceNamed(instance_name):
        raise ValueError(f"cameras.{config.name}: X_PB.base_frame must be 'world' or '<model>::<frame>', "
                         f"got {base!r}")
    frame = plant.GetFrameByName(frame_name, plant.GetModelInstanceByName(instance_name))
    return plant.GetBodyFrameIdOrThrow(frame.body().index()), frame.GetFixedPoseInBodyFrame() @ X_FB


def _add_cameras(builder, plant, scene_graph, scenario: Scenario, surfaces: dict) -> dict:
    """One RgbdSensor per `scenario.cameras` entry, exporting `<name>.rgb_image` (and
    `<name>.label_image` with labels) or `<name>.depth_image` (through the Kinect noise, which
    reads the camera's own labels and `surfaces` {render label: NirSurface}). One VTK renderer
    per renderer name; its clear colour is the background of the first colour camera using it."""
    sensors = {}
    for name, config in scenario.cameras.items():
        if not scene_graph.HasRenderer(config.renderer_name):
            background = config.background
            scene_graph.AddRenderer(config.renderer_name, MakeRenderEngineVtk(RenderEngineVtkParams(
                backend=scenario.render_backend,
                default_clear_color=[background.r(), background.g(), background.b()])))
        color_camera, depth_camera = config.MakeCameras()
        parent_id, X_PB = _camera_mount(plant, scene_graph, config)
        sensor = builder.AddNamedSystem(name, RgbdSensor(
            parent_id=parent_id, X_PB=X_PB, color_camera=color_camera, depth_camera=depth_camera))
        builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
        if config.rgb:
            builder.ExportOutput(sensor.color_image_output_port(), f"{name}.rgb_image")
        if config.label:
            builder.ExportOutput(sensor.label_image_output_port(), f"{name}.label_image")
        if config.depth:
            noise = builder.AddNamedSystem(noise_system_name(name), KinectDepthNoise(
                depth_camera.core().intrinsics(), surfaces))
            builder.Connect(sensor.depth_image_32F_output_port(), noise.get_input_port(0))
            builder.Connect(sensor.label_image_output_port(), noise.get_input_port(1))
            builder.ExportOutput(noise.get_output_port(), f"{name}.depth_image")
            builder.ExportOutput(sensor.depth_image_32F_output_port(), f"{name}.depth_image_exact")
        sensors[name] = sensor
    return sensors


def _add_gelsights(builder, plant, scene_graph, scenario, wsg, object_body, texture, smooth):
    """One GelSight system per `scenario.gelsights` entry, fed by the plant's contact results
    and body poses, exporting `<name>.rgb_image`, `.pressure_map`, `.contact_area`, `.normal_force`."""
    textures = {}
    if texture is not None and texture.kind != "none":
        textures = {geometry: texture for geometry in plant.GetCollisionGeometriesForBody(object_body)}
    inspector = scene_graph.model_inspector()
    for name, config in scenario.gelsights.items():
        if not config.enabled:
            continue
        side = config.finger
        finger = plant.GetBodyByName(f"{side}_finger", wsg)
        (gel,) = [g for g in plant.GetCollisionGeometriesForBody(finger)
                  if inspector.GetName(g).endswith(f"{side}_gel")]
        sensor = builder.AddNamedSystem(name, GelSightSensor(
            plant=plant, gel_geometry_id=gel, face_frame=plant.GetFrameByName(f"{side}_gel_face", wsg),
            pad_spec=PadSpec(), optics=config.resolved_optics(), textures=textures, smooth=smooth, seed=config.seed,
            side=side))
        builder.Connect(plant.get_contact_results_output_port(), sensor.get_contact_results_input_port())
        builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
        for port in ("rgb_image", "pressure_map", "contact_area", "normal_force"):
            builder.ExportOutput(sensor.GetOutputPort(port), f"{name}.{port}")


def _filter_arm_self_collisions(plant, scene_graph, sawyer, wsg):
    """The arm's primitive links overlap each other (the head sphere alone is 0.18 m) and the
    study's motions never fold the arm into itself, so arm-arm contact is switched off. The
    arm and gripper still collide with the table and the object, and the two fingers (gels)
    still collide with each other."""
    arm = [plant.get_body(index) for index in plant.GetBodyIndices(sawyer)]
    arm.append(plant.GetBodyByName("body", wsg))
    fingers = [plant.GetBodyByName(f"{side}_finger", wsg) for side in ("left", "right")]
    arm_set = plant.CollectRegisteredGeometries(arm)
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(arm_set).ExcludeBetween(
            arm_set, plant.CollectRegisteredGeometries(fingers)))


def _set_arm_gains(plant, scenario: Scenario, sawyer, wsg):
    """The arm's joint-level PD inside the plant (implicit in SAP, so stiff gains stay stable at
    2 ms) and, where the scenario says so, the arm's and gripper's gravity off. Before Finalize."""
    # By name: GetJointActuatorIndices() is empty before Finalize().
    for index in range(7):
        plant.GetJointActuatorByName(f"right_j{index}", sawyer).set_controller_gains(
            PdControllerGains(p=scenario.arm.kp[index], d=scenario.arm.kd[index]))
    if scenario.compensate_arm_gravity:
        plant.set_gravity_enabled(sawyer, False)
        plant.set_gravity_enabled(wsg, False)


def _add_arm_command(builder, plant, scenario: Scenario, sawyer):
    """The arm: position command -> desired state (q, qdot) for the plant's implicit PD."""
    arm_command = builder.AddNamedSystem("sawyer.command", StateInterpolatorWithDiscreteDerivative(
        7, scenario.plant_config.time_step, suppress_initial_transient=True))
    builder.Connect(arm_command.get_output_port(), plant.get_desired_state_input_port(sawyer))
    builder.ExportInput(arm_command.get_input_port(), "sawyer.position")
    builder.ExportOutput(plant.get_state_output_port(sawyer), "sawyer.state_estimated")
    return arm_command


def _add_gripper_control(builder, plant, wsg_cfg, wsg):
    """The gripper: Drake's WSG position controller with a force limit, and its measured state."""
    wsg_controller = builder.AddNamedSystem("wsg.controller", SchunkWsgPositionController(
        kp_command=wsg_cfg.kp_command, kd_command=wsg_cfg.kd_command, kp_constraint=wsg_cfg.kp_constraint,
        kd_constraint=wsg_cfg.kd_constraint, default_force_limit=wsg_cfg.default_force_n))
    builder.Connect(plant.get_state_output_port(wsg), wsg_controller.get_state_input_port())
    builder.Connect(wsg_controller.get_generalized_force_output_port(), plant.get_actuation_input_port(wsg))
    builder.ExportInput(wsg_controller.get_desired_position_input_port(), "wsg.position")
    builder.ExportInput(wsg_controller.get_force_limit_input_port(), "wsg.force_limit")
    wsg_state = builder.AddNamedSystem("wsg.measure", MakeMultibodyStateToWsgStateSystem())
    builder.Connect(plant.get_state_output_port(wsg), wsg_state.get_input_port())
    builder.ExportOutput(wsg_state.get_output_port(), "wsg.state_measured")
    builder.ExportOutput(wsg_controller.get_grip_force_output_port(), "wsg.force_measured")


def _export_plant_outputs(builder, plant, scene_graph):
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    builder.ExportOutput(plant.get_state_output_port(), "plant_state")


def build_station(scenario: Scenario | None = None, *, meshcat=None) -> Station:
    """The rig as one diagram; with `meshcat`, also drawn there (illustration and contacts)."""
    scenario = (scenario or Scenario()).validate()
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(paths.PACKAGE_XML))
    _load_directives(parser, scenario)
    sawyer = plant.GetModelInstanceByName("sawyer")
    wsg = plant.GetModelInstanceByName("wsg")
    object_instance, object_body, texture, smooth, surface = _add_object(plant, parser, scenario)
    _set_arm_gains(plant, scenario, sawyer, wsg)
    plant.Finalize()
    _filter_arm_self_collisions(plant, scene_graph, sawyer, wsg)
    plant.SetDefaultPositions(sawyer, REST_POSITIONS)
    plant.SetDefaultPositions(wsg, [-0.5 * WSG_OPEN_GAP_M, 0.5 * WSG_OPEN_GAP_M])

    arm_command = _add_arm_command(builder, plant, scenario, sawyer)
    _add_gripper_control(builder, plant, scenario.wsg, wsg)
    _add_gelsights(builder, plant, scene_graph, scenario, wsg, object_body, texture, smooth)
    # Render labels are body indices (MultibodyPlant's default perception label).
    _add_cameras(builder, plant, scene_graph, scenario, {int(object_body.index()): surface})
    _export_plant_outputs(builder, plant, scene_graph)
    if meshcat is not None:
        AddDefaultVisualization(builder, meshcat)
    diagram = builder.Build()
    diagram.set_name("station")
    return Station(diagram=diagram, plant=plant, scene_graph=scene_graph, scenario=scenario,
                   sawyer=sawyer, wsg=wsg, object_instance=object_instance, object_body=object_body,
                   arm_command=arm_command, object_texture=texture)


def arm_bodies(plant, station: Station):
    """Body indices of the moving arm and gripper (everything the camera must not see at rest)."""
    indices = []
    for instance in (station.sawyer, station.wsg):
        for index in plant.GetBodyIndices(instance):
            name = plant.get_body(index).name()
            if name not in ("pedestal", "right_arm_base_link", "right_l0", "head"):
                indices.append(int(index))
    return indices


def gel_geometry_ids(station: Station) -> dict:
    """{"left": GeometryId, "right": GeometryId} of the two compliant gel pads."""
    inspector = station.scene_graph.model_inspector()
    ids = {}
    for side in ("left", "right"):
        body = station.plant.GetBodyByName(f"{side}_finger", station.wsg)
        for geometry_id in station.plant.GetCollisionGeometriesForBody(body):
            if inspector.GetName(geometry_id).endswith(f"{side}_gel"):
                ids[side] = geometry_id
    return ids


def np_image(image) -> np.ndarray:
    """A Drake image as a numpy array (copy): rgb (H, W, 3) uint8, depth (H, W) float, label (H, W)."""
    data = np.array(image.data, copy=True)
    if data.shape[-1] == 4:
        return data[..., :3]
    return data[..., 0]
