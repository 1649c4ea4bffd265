"""A minimal Drake scene for probing one gel: a welded gel pad with its backing, and a rigid probe.

Used by `drake-grasp render` and the GelSight tests. The pad is built from `pad.py` constants
exactly as the gripper model declares its fingers: the gel's compliant-hydroelastic box
(FACE_LENGTH_M x FACE_WIDTH_M x HYDROELASTIC_BOX_THICKNESS_M, its rear half behind the gel's back
face), a sensing-face frame S at the centre of the gel's outer face (+z_S out of the gel), and the
finger box behind it as the stiff compliant backing, so what the probe sees is what a fingertip
sees.

The plant is continuous (time_step = 0): its contact results are then a pure function of the
poses, F = integral of p n dA with no solver in the way, which is what the force checks compare
the rasterised pressure against. The probe is a free body posed by hand; nothing is simulated.
Probe poses are given as a depth delta (metres) of the probe's lowest point below the face, or
found by bisection on depth for a target normal force (newtons): a static press by force, the
force growing monotonically with depth through the gel and into the backing.
"""

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddRigidHydroelasticProperties,
    Box,
    Cylinder,
    HydroelasticContactRepresentation,
    ProximityProperties,
    Sphere,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    ContactModel,
    CoulombFriction,
    MultibodyPlant,
)
from pydrake.multibody.tree import FixedOffsetFrame, SpatialInertia, UnitInertia
from pydrake.systems.framework import DiagramBuilder

from drake_grasp.gelsight import pad
from drake_grasp.gelsight.adapter import GelSightSensor
from drake_grasp.gelsight.optics import OpticsConfig
from drake_grasp.gelsight.texture import SurfaceTexture

PROBE_KINDS = ("sphere", "cylinder", "box-edge", "textured-plate", "object")
# Box-edge and plate probes are shorter than the 24 mm face so their imprint ends inside it
# (the elongation test needs both ends of the imprint in view).
BOX_EDGE_LENGTH_M = 0.016
PLATE_SIZE_M = (0.016, 0.012)
PLATE_THICKNESS_M = 0.004
# How far a press by force may push a probe into the backing (several times what 80 N, the WSG's
# largest grip, needs on the smallest probe): beyond it the force is called out of reach.
MAX_BACKING_DEPTH_M = 0.002
# How fast a dragged probe slides when its friction is read (sliding_force_S). Drake's friction
# is regularised, mu 2/pi atan(v / v_s): measured on this plant (a flat punch) it is half its
# plateau at 0.1 mm/s, so v_s = 1e-4 m/s and at 1 cm/s it is 99.4% of mu. Slow enough that
# Hunt-Crossley damping, (1 - d v_n) with d = 5 s/m, changes the pressure on a sphere's slopes
# by under 3%.
DRAG_SPEED_M_PER_S = 0.01


@dataclass(frozen=True)
class ProbeSpec:
    """What presses into the gel.

    kind: "sphere" (radius), "cylinder" (a flat round punch of that radius, axis along z_S),
      "box-edge" (a square bar of half-width `radius` turned 45 degrees about x_S so one edge,
      along x_S, enters the gel first) or "textured-plate" (a flat plate carrying `texture`).
    radius_m: sphere / cylinder radius or box half-width, metres.
    resolution_hint_m: the rigid probe's surface mesh edge length, metres; it sets how finely
      the contact surface is tessellated (the gel is a compliant box, whose hint has no effect).
    texture: micro-texture of the probe surface, sampled in the probe body frame.
    object_model: for kind "object", a catalog model (drake_grasp.objects.ObjectModel: sdf_path,
      model_name, body_name, texture). Its link frame has the object's lowest point at z = 0 in
      its resting orientation, so the probe presses the face the object rests on into the gel;
      the object's own material (rigid or compliant, mesh hint) and texture apply.
    """

    kind: str = "sphere"
    radius_m: float = 0.005
    resolution_hint_m: float = 0.0005
    texture: SurfaceTexture | None = None
    object_model: object = None

    def __post_init__(self):
        if self.kind not in PROBE_KINDS:
            raise ValueError(f"unknown probe {self.kind!r}; expected one of {PROBE_KINDS}")
        if not self.radius_m > 0:
            raise ValueError(f"probe radius must be positive, got {self.radius_m} m")
        if (self.kind == "object") != (self.object_model is not None):
            raise ValueError("an object_model goes with kind 'object', and only with it")


def default_plate_texture() -> SurfaceTexture:
    """Ridges 1 mm apart along x of the plate, 0.1 mm high: clearly visible, well resolved."""
    return SurfaceTexture(kind="ridges", period_m=1e-3, amplitude_m=1e-4, direction=(1.0, 0.0, 0.0))


@dataclass
class ProbeScene:
    """Handles to a built probe scene. X_WS is the sensing-face pose; depths are along -z_S."""

    diagram: object
    plant: MultibodyPlant
    sensor: GelSightSensor
    probe: ProbeSpec
    probe_body: object
    gel_geometry_id: object
    backing_geometry_id: object
    probe_geometry_id: object  # the (first) collision geometry of the probe
    X_WS: RigidTransform
    context: object = field(default=None)

    def __post_init__(self):
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = self.plant.GetMyContextFromRoot(self.context)
        self.sensor_context = self.sensor.GetMyContextFromRoot(self.context)
        self.set_depth(-1e-3)  # start clear of the gel

    def set_depth(self, depth_m: float) -> None:
        """Pose the probe so its lowest point lies depth_m below the face (negative: a gap)."""
        X_SP = _probe_pose_in_face(self.probe, depth_m)
        self.plant.SetFreeBodyPose(self.plant_context, self.probe_body, self.X_WS @ X_SP)

    def normal_force(self) -> float:
        """Drake's contact force on the pad (gel and backing) along -z_S (the push into it), newtons."""
        results = self.plant.get_contact_results_output_port().Eval(self.plant_context)
        z_W = self.X_WS.rotation().matrix()[:, 2]
        pad_ids = (self.gel_geometry_id, self.backing_geometry_id)
        total = 0.0
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            f_W = info.F_Ac_W().translational()  # force on the body of geometry M
            # The force on the pad pushes it along -z_S, so the push magnitude is -f . z_S.
            sign = 1.0 if surface.id_M() in pad_ids else -1.0
            total += -sign * float(f_W @ z_W)
        return total

    def sliding_force_S(self, direction_S, speed_m_per_s: float = DRAG_SPEED_M_PER_S) -> np.ndarray:
        """Drake's contact force on the pad (gel and backing) in the face frame S, newtons, while
        the probe slides over it along direction_S (x_S, y_S) at speed_m_per_s; its pose, and so
        the pressure field and the image, stay as they are, and it is left at rest afterwards.

        The plant is continuous, so its friction is a function of the slip velocity: Drake's
        regularised Coulomb law, traction mu 2/pi atan(|v_t| / v_s) p along the slip on every
        face of the contact surface (its hydroelastic traction calculator)."""
        direction = np.array([direction_S[0], direction_S[1], 0.0], dtype=float)
        norm = float(np.linalg.norm(direction))
        if not norm > 0:
            raise ValueError("the sliding direction must be a non-zero vector")
        R_WS = self.X_WS.rotation().matrix()
        velocity = SpatialVelocity(np.zeros(3), R_WS @ (direction * (speed_m_per_s / norm)))
        self.plant.SetFreeBodySpatialVelocity(self.plant_context, self.probe_body, velocity)
        try:
            results = self.plant.get_contact_results_output_port().Eval(self.plant_context)
            pad_ids = (self.gel_geometry_id, self.backing_geometry_id)
            f_W = np.zeros(3)
            for i in range(results.num_hydroelastic_contacts()):
                info = results.hydroelastic_contact_info(i)
                sign = 1.0 if info.contact_surface().id_M() in pad_ids else -1.0  # F_Ac_W acts on M's body
                f_W += sign * info.F_Ac_W().translational()
        finally:
            self.plant.SetFreeBodySpatialVelocity(self.plant_context, self.probe_body, SpatialVelocity.Zero())
        return R_WS.T @ f_W

    def find_depth_for_force(self, force_n: float, tol_n: float = 1e-3) -> float:
        """Bisect the depth whose Drake normal force is force_n (monotonic in depth: the gel's
        pressure grows to its back face, and past it the backing's)."""
        if not force_n > 0:
            raise ValueError(f"target force must be positive, got {force_n} N")
        lo, hi = 0.0, pad.GEL_THICKNESS_M + MAX_BACKING_DEPTH_M
        self.set_depth(hi)
        if self.normal_force() < force_n:
            raise ValueError(
                f"{force_n} N is out of reach: {self.normal_force():.2f} N pushes the probe through the "
                f"{pad.GEL_THICKNESS_M * 1e3:.1f} mm gel and {MAX_BACKING_DEPTH_M * 1e3:.1f} mm into its backing")
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            self.set_depth(mid)
            force = self.normal_force()
            if abs(force - force_n) < tol_n:
                break
            lo, hi = (mid, hi) if force < force_n else (lo, mid)
        return mid


def _probe_pose_in_face(probe: ProbeSpec, depth_m: float) -> RigidTransform:
    """X_SP: probe body P in face frame S with its lowest point at z_S = -depth_m."""
    r = probe.radius_m
    if probe.kind == "sphere":
        return RigidTransform([0.0, 0.0, r - depth_m])
    if probe.kind == "cylinder":
        return RigidTransform([0.0, 0.0, _CYLINDER_LENGTH_M / 2 - depth_m])
    if probe.kind == "box-edge":
        # A square bar of half-width r rolled 45 degrees: its lowest edge sits r sqrt(2) below
        # the centre.
        return RigidTransform(RollPitchYaw(np.pi / 4, 0.0, 0.0), [0.0, 0.0, r * np.sqrt(2) - depth_m])
    if probe.kind == "object":
        return RigidTransform([0.0, 0.0, -depth_m])  # the link frame sits at the lowest point
    return RigidTransform([0.0, 0.0, PLATE_THICKNESS_M / 2 - depth_m])


_CYLINDER_LENGTH_M = 0.01


def _probe_shape(probe: ProbeSpec):
    r = probe.radius_m
    if probe.kind == "sphere":
        return Sphere(r)
    if probe.kind == "cylinder":
        return Cylinder(r, _CYLINDER_LENGTH_M)
    if probe.kind == "box-edge":
        return Box(BOX_EDGE_LENGTH_M, 2 * r, 2 * r)
    return Box(PLATE_SIZE_M[0], PLATE_SIZE_M[1], PLATE_THICKNESS_M)


def _register_pad(plant, gel_body, X_GS, side):
    """The gel's compliant box and the finger box behind it (the backing), as the gripper has them."""
    gel_props = ProximityProperties()
    AddCompliantHydroelasticProperties(pad.GEL_THICKNESS_M, pad.HYDROELASTIC_MODULUS_PA, gel_props)
    gel_props.AddProperty("material", "hunt_crossley_dissipation", pad.HUNT_CROSSLEY_DISSIPATION_S_PER_M)
    gel_props.AddProperty("material", "coulomb_friction", CoulombFriction(pad.GEL_FRICTION, pad.GEL_FRICTION))
    gel_id = plant.RegisterCollisionGeometry(
        gel_body, RigidTransform(), Box(pad.FACE_LENGTH_M, pad.FACE_WIDTH_M, pad.HYDROELASTIC_BOX_THICKNESS_M),
        f"{side}_gel", gel_props)
    backing_props = ProximityProperties()
    AddCompliantHydroelasticProperties(pad.FINGER_BOX_SIZE_M[0], pad.BACKING_HYDROELASTIC_MODULUS_PA, backing_props)
    backing_props.AddProperty("material", "hunt_crossley_dissipation", pad.BACKING_DISSIPATION_S_PER_M)
    backing_props.AddProperty("material", "coulomb_friction", CoulombFriction(pad.FINGER_FRICTION, pad.FINGER_FRICTION))
    thickness, width, length = pad.FINGER_BOX_SIZE_M
    # In S: inner face at z_S = -t, tip at x_S = FINGER_TIP_BEYOND_FACE_CENTRE_M.
    p_SB = [pad.FINGER_TIP_BEYOND_FACE_CENTRE_M - length / 2, 0.0, -pad.GEL_THICKNESS_M - thickness / 2]
    backing_id = plant.RegisterCollisionGeometry(
        gel_body, X_GS @ RigidTransform(p_SB), Box(length, width, thickness), f"{side}_finger_collision", backing_props)
    return gel_id, backing_id


def build_probe_scene(
    *,
    probe: ProbeSpec,
    optics: OpticsConfig | None = None,
    seed: int = 0,
    side: str = "left",
    X_WS: RigidTransform | None = None,
    representation: str = "polygon",
) -> ProbeScene:
    """A gel with face frame at X_WS (default: the world frame) and a free rigid probe."""
    optics = optics or OpticsConfig()
    X_WS = X_WS if X_WS is not None else RigidTransform()
    builder = DiagramBuilder()
    plant = _add_contact_plant(builder, representation)
    gel_id, backing_id, face_frame = _add_pad(plant, X_WS, side)
    probe_body, probe_ids, texture, smooth = _add_probe(plant, probe)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    textures = {geometry_id: texture for geometry_id in probe_ids} if texture is not None else {}
    sensor = _add_sensor(builder, plant, gel_id=gel_id, face_frame=face_frame, optics=optics, textures=textures,
                         smooth=smooth, seed=seed, side=side)
    diagram = builder.Build()
    return ProbeScene(
        diagram=diagram,
        plant=plant,
        sensor=sensor,
        probe=ProbeSpec(probe.kind, probe.radius_m, probe.resolution_hint_m, texture, probe.object_model),
        probe_body=probe_body,
        gel_geometry_id=gel_id,
        backing_geometry_id=backing_id,
        probe_geometry_id=probe_ids[0],
        X_WS=X_WS,
    )


def _add_contact_plant(builder, representation: str) -> MultibodyPlant:
    """A continuous plant (contact results a pure function of the poses) with hydroelastic contact."""
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    plant.set_contact_model(ContactModel.kHydroelasticWithFallback)
    plant.set_contact_surface_representation(
        HydroelasticContactRepresentation.kPolygon
        if representation == "polygon"
        else HydroelasticContactRepresentation.kTriangle
    )
    return plant


def _unsimulated_inertia() -> SpatialInertia:
    # Nothing is simulated: any valid inertia serves, for the gel's body and the probe alike.
    return SpatialInertia(0.05, np.zeros(3), UnitInertia.SolidSphere(0.01))


def _add_pad(plant, X_WS: RigidTransform, side: str):
    """(gel GeometryId, backing GeometryId, face frame S): the pad welded with its face at X_WS."""
    gel_body = plant.AddRigidBody(f"{side}_gel_pad", _unsimulated_inertia())
    # The gel box is centred on the gel's back face, t below the face: X_GS = [0, 0, t].
    X_GS = RigidTransform([0.0, 0.0, pad.GEL_THICKNESS_M])
    plant.WeldFrames(plant.world_frame(), gel_body.body_frame(), X_WS @ X_GS.inverse())
    gel_id, backing_id = _register_pad(plant, gel_body, X_GS, side)
    face_frame = plant.AddFrame(FixedOffsetFrame(f"{side}_gel_face", gel_body.body_frame(), X_GS))
    return gel_id, backing_id, face_frame


def _add_probe(plant, probe: ProbeSpec):
    """(probe body, its collision GeometryIds, its texture or None, its smooth descriptions)."""
    if probe.kind == "object":
        model = probe.object_model
        (instance,) = Parser(plant).AddModels(str(model.sdf_path))
        probe_body = plant.GetBodyByName(model.body_name, instance)
        probe_ids = plant.GetCollisionGeometriesForBody(probe_body)
        texture = probe.texture if probe.texture is not None else model.texture
        return probe_body, probe_ids, texture, model.smooth_descriptions(plant, probe_body)
    probe_body = plant.AddRigidBody("probe", _unsimulated_inertia())
    probe_props = ProximityProperties()
    AddRigidHydroelasticProperties(probe.resolution_hint_m, probe_props)
    probe_props.AddProperty("material", "coulomb_friction", CoulombFriction(pad.GEL_FRICTION, pad.GEL_FRICTION))
    probe_ids = [
        plant.RegisterCollisionGeometry(probe_body, RigidTransform(), _probe_shape(probe), "probe", probe_props)
    ]
    texture = probe.texture
    if probe.kind == "textured-plate" and texture is None:
        texture = default_plate_texture()
    return probe_body, probe_ids, texture, {}


def _add_sensor(builder, plant, *, gel_id, face_frame, optics, textures, smooth, seed, side) -> GelSightSensor:
    """The GelSight sensor on the pad, fed by the plant's contact results and body poses."""
    sensor = builder.AddSystem(
        GelSightSensor(
            plant=plant,
            gel_geometry_id=gel_id,
            face_frame=face_frame,
            pad_spec=pad.PadSpec(),
            optics=optics,
            textures=textures,
            smooth=smooth,
            seed=seed,
            side=side,
        )
    )
    sensor.set_name(f"{side}_gelsight")
    builder.Connect(plant.get_contact_results_output_port(), sensor.get_contact_results_input_port())
    builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
    return sensor
