"""Drake adapter: a GelSight fingertip as a LeafSystem fed by MultibodyPlant's contact results.

.. pydrake_system::

    name: GelSightSensor
    input_ports:
    - contact_results
    - body_poses
    output_ports:
    - rgb_image
    - pressure_map
    - contact_area
    - normal_force

Inputs: `contact_results` (abstract ContactResults, from plant.get_contact_results_output_port())
and `body_poses` (abstract list of RigidTransform, from plant.get_body_poses_output_port()).
Outputs: `rgb_image` (abstract read-only numpy uint8 (H, W, 3), RGB, rows along y_S, columns
along x_S), `pressure_map` (abstract read-only numpy float32 (H, W), Pa), `contact_area` (size 1,
m^2: the imprint's area projected on the face) and `normal_force` (size 1, N: Drake's contact
force pushing into the pad along -z_S, summed over the gel's contact surfaces and the backing's
that show in the image).

All four come from one cache entry that is computed only when an output is evaluated (a
snapshot), never on a time step; it depends on the two inputs and the numeric parameter
[gel_generation, snapshot_index]. Those two are context parameters so data collection can swap
gels and advance the noise stream between trials without rebuilding the diagram:
`set_gel_generation(context, g)`, `set_snapshot_index(context, k)`.

Per snapshot: every hydroelastic contact surface involving the gel geometry, or the backing
behind it (the other collision geometries of the gel's body: the finger box), is taken to the
face frame S, fan-triangulated, and the per-vertex pressure of its triangles that face the
sensing side rasterised at the image's pixel centres (vectorised barycentric over each
triangle's bounding box), or, for an object piece with a smooth description, replaced by that
smooth surface's imprint (tactile_geometry.py). The pressure map is the gel's pressure plus the
backing's (where an object has gone through the whole gel), so it integrates to the force on the
pad. Pressure becomes indentation through PadSpec's law (d = p / K, and d = t where the backing
carries load), object micro-texture sampled in the object's body frame modulates that
indentation, the elastomer spreads it beyond the contact (layer.py: an elastic layer bonded to
its backing), and the renderer turns the gel's surface into an image.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import (
    BasicVector,
    LeafSystem,
    NumericParameterIndex,
    ValueProducer,
)

from drake_grasp.gelsight.identity import make_gel_identity
from drake_grasp.gelsight.layer import LayerSpreading
from drake_grasp.gelsight.optics import OpticsConfig
from drake_grasp.gelsight.pad import PadSpec
from drake_grasp.gelsight.renderer import GelSightRenderer
from drake_grasp.gelsight.surface import (
    _make_reader,
    _union,
    extract_surface,
    facing_triangles,
    fan_triangles,
    rasterise,
)
from drake_grasp.gelsight.tactile_geometry import TactileGeometry

_GENERATION, _SNAPSHOT = 0, 1  # entries of the numeric parameter
_RENDERER_CACHE_SIZE = 4  # gel instances kept (a 960 x 1280 renderer holds about 60 MB)


@dataclass
class TactileFrame:
    """One snapshot: what the four output ports report."""

    rgb: np.ndarray  # (H, W, 3) uint8
    pressure_pa: np.ndarray  # (H, W) float32
    indentation_m: np.ndarray  # (H, W) float32, the object's imprint after texture, before the gel spreads it
    contact_area_m2: float
    normal_force_n: float


@dataclass
class _PadLoad:
    """What one snapshot's contact surfaces leave on the face's pixels, gathered surface by surface."""

    pressure_pa: np.ndarray  # (H, W) float32, the gel's
    backing_pa: np.ndarray | None = None  # (H, W) float32, the backing's, where an object went through the gel
    relief_m: np.ndarray | None = None  # (H, W) float32, texture relief where a textured object touches
    normal_force_n: float = 0.0
    box: tuple | None = None  # (row0, row1, col0, col1) of every pixel in contact


class GelSightSensor(LeafSystem):
    def __init__(
        self,
        *,
        plant,
        gel_geometry_id,
        face_frame,
        pad_spec: PadSpec = PadSpec(),
        optics: OpticsConfig | None = None,
        textures: dict | None = None,
        smooth: dict | None = None,
        seed: int = 0,
        side: str = "left",
        fast_extraction: bool = True,
    ):
        """plant: the finalized MultibodyPlant whose contact results feed this sensor.
        gel_geometry_id: GeometryId of the pad's compliant collision box.
        face_frame: the plant Frame S at the centre of the sensing face, +z_S out of the gel.
        textures: {GeometryId of an object geometry: SurfaceTexture}, sampled in the frame of
          the body that geometry belongs to.
        smooth: {GeometryId of an object geometry: Primitive in its body's frame}: where such
          a piece touches the gel, the imprint is its smooth surface's (tactile_geometry.py).
        seed, side: with the gel generation in the context, pick the gel instance (identity.py).
        fast_extraction: read contact surfaces in bulk (SurfaceReader) rather than per vertex.
        """
        super().__init__()
        self._locate_pad(plant, gel_geometry_id, face_frame)
        self._pad = pad_spec
        optics = optics if optics is not None else OpticsConfig()
        self._optics = optics
        self._seed, self._side = int(seed), side
        make_gel_identity(self._seed, side, 0, optics)  # validate seed and side now, not at the first snapshot
        self._renderers = {}  # generation -> GelSightRenderer, most recent last
        self._textures = self._texture_table(plant, textures or {})
        self._reader = _make_reader(plant) if fast_extraction else None
        self._lay_out_pixels(plant, smooth or {})
        self._declare_inputs(plant)
        self._declare_snapshot_outputs()

    # ---- construction ----

    def _locate_pad(self, plant, gel_geometry_id, face_frame) -> None:
        """The gel, its backing (what else the gel's body collides with: the finger box behind the
        gel) and the face frame's place on their body."""
        self._gel_id = gel_geometry_id
        self._backing_ids = set(plant.GetCollisionGeometriesForBody(face_frame.body())) - {gel_geometry_id}
        self._pad_ids = self._backing_ids | {gel_geometry_id}
        self._face_body_index = int(face_frame.body().index())
        self._X_BS = face_frame.GetFixedPoseInBodyFrame()

    def _lay_out_pixels(self, plant, smooth: dict) -> None:
        """The image's pixel grid on the face, and what works on it: smooth imprints, the layer."""
        pad_spec = self._pad
        h, w = self._shape
        self._pixel = (pad_spec.face_length_m / w, pad_spec.face_width_m / h)  # metres along (x, y)
        self._tactile = TactileGeometry(plant, smooth, pad_spec, self._pixel, (h, w))
        self._layer = LayerSpreading((h, w), self._pixel, pad_spec.thickness_m, pad_spec.youngs_modulus_pa,
                                     pad_spec.poisson_ratio)
        # x_S, y_S of every pixel centre, flattened (H W,): textures look points up by index.
        x = (np.arange(w) + 0.5) * self._pixel[0] - 0.5 * pad_spec.face_length_m
        y = (np.arange(h) + 0.5) * self._pixel[1] - 0.5 * pad_spec.face_width_m
        self._pixel_x, self._pixel_y = (grid.ravel() for grid in np.meshgrid(x, y))

    def _declare_inputs(self, plant) -> None:
        # Model values allocated by the plant's own ports, so the C++ value types match exactly.
        self._contact_port = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate()
        )
        self._poses_port = self.DeclareAbstractInputPort("body_poses", plant.get_body_poses_output_port().Allocate())
        self._param_index = self.DeclareNumericParameter(BasicVector([0.0, 0.0]))

    def _declare_snapshot_outputs(self) -> None:
        """The snapshot's cache entry, and the four outputs read from it."""
        h, w = self._shape
        empty = TactileFrame(
            np.zeros((h, w, 3), np.uint8), np.zeros((h, w), np.float32), np.zeros((h, w), np.float32), 0.0, 0.0
        )
        self._frame_cache = self.DeclareCacheEntry(
            description="gelsight snapshot",
            value_producer=ValueProducer(allocate=lambda: AbstractValue.Make(empty), calc=self._calc_frame),
            prerequisites_of_calc={
                self._contact_port.ticket(),
                self._poses_port.ticket(),
                self.numeric_parameter_ticket(NumericParameterIndex(self._param_index)),
            },
        )
        after = {self._frame_cache.ticket()}
        self.DeclareAbstractOutputPort(
            "rgb_image", lambda: AbstractValue.Make(empty.rgb), lambda c, out: out.set_value(self._frame(c).rgb), after
        )
        self.DeclareAbstractOutputPort(
            "pressure_map",
            lambda: AbstractValue.Make(empty.pressure_pa),
            lambda c, out: out.set_value(self._frame(c).pressure_pa),
            after,
        )
        self.DeclareVectorOutputPort(
            "contact_area", 1, lambda c, out: out.SetAtIndex(0, self._frame(c).contact_area_m2), after
        )
        self.DeclareVectorOutputPort(
            "normal_force", 1, lambda c, out: out.SetAtIndex(0, self._frame(c).normal_force_n), after
        )

    @property
    def _shape(self) -> tuple:
        """(H, W) of the image, pixels."""
        return self._optics.height_px, self._optics.width_px

    # ---- ports and parameters ----

    def get_contact_results_input_port(self):
        return self._contact_port

    def get_body_poses_input_port(self):
        return self._poses_port

    def set_gel_generation(self, context, generation: int) -> None:
        """Replace the gel: generation g is the pad after g replacements (a new gel instance)."""
        if generation < 0:
            raise ValueError(f"gel generation must be non-negative, got {generation}")
        self._own(context).get_mutable_numeric_parameter(self._param_index).SetAtIndex(_GENERATION, float(generation))

    def set_snapshot_index(self, context, index: int) -> None:
        """Select the noise stream of the next snapshot (e.g. a running frame counter)."""
        self._own(context).get_mutable_numeric_parameter(self._param_index).SetAtIndex(_SNAPSHOT, float(index))

    def gel_generation(self, context) -> int:
        return int(self._own(context).get_numeric_parameter(self._param_index).GetAtIndex(_GENERATION))

    def renderer(self, generation: int = 0) -> GelSightRenderer:
        """The (cached) renderer of gel instance `generation`: its .background, .identity."""
        renderer = self._renderers.pop(generation, None)
        if renderer is None:
            identity = make_gel_identity(self._seed, self._side, generation, self._optics)
            face = (self._pad.face_length_m, self._pad.face_width_m)
            renderer = GelSightRenderer(self._optics, identity, face)
        self._renderers[generation] = renderer  # re-insert: most recently used last
        while len(self._renderers) > _RENDERER_CACHE_SIZE:
            self._renderers.pop(next(iter(self._renderers)))
        return renderer

    def frame(self, context) -> TactileFrame:
        """Every output of one snapshot at once (context: this system's or the root's)."""
        return self._frame(self._own(context))

    def _own(self, context):
        try:
            self.ValidateContext(context)
            return context
        except RuntimeError:
            return self.GetMyMutableContextFromRoot(context)

    def _frame(self, context) -> TactileFrame:
        return self._frame_cache.Eval(context)

    # ---- the snapshot ----

    def _calc_frame(self, context, value) -> None:
        params = context.get_numeric_parameter(self._param_index).value()
        generation, snapshot = int(params[_GENERATION]), int(params[_SNAPSHOT])
        results = self._contact_port.Eval(context)
        poses = self._poses_port.Eval(context)
        X_WS = poses[self._face_body_index] @ self._X_BS
        load = self._gather_load(results, poses, X_WS)
        indentation = self._indentation(load)
        pressure = load.pressure_pa
        if load.backing_pa is not None:
            pressure += load.backing_pa  # the pad's load: the gel's and, past it, the backing's
        # The gel's surface: the imprint, spread by the elastomer beyond the contact.
        surface, region, far = self._layer.deflect(indentation, pressure, load.box)
        rgb = self.renderer(generation).render(surface, snapshot, region=region, far=far)
        area = self._contact_area_m2(pressure, load.box)
        for array in (rgb, pressure, indentation):
            array.flags.writeable = False  # shared with the cache: consumers must copy to modify
        value.set_value(TactileFrame(rgb, pressure, indentation, area, load.normal_force_n))

    def _gather_load(self, results, poses, X_WS) -> _PadLoad:
        """Every hydroelastic contact surface on the gel or its backing, rasterised on the face."""
        mine = [i for i in range(results.num_hydroelastic_contacts())
                if self._touches_pad(results.hydroelastic_contact_info(i).contact_surface())]
        bulk = self._reader.read(results, set(mine)) if (mine and self._reader is not None) else None
        load = _PadLoad(np.zeros(self._shape, np.float32))
        for i in mine:
            self._add_contact(load, results.hydroelastic_contact_info(i), bulk.get(i) if bulk else None, poses, X_WS)
        return load

    def _touches_pad(self, surface) -> bool:
        return surface.id_M() in self._pad_ids or surface.id_N() in self._pad_ids

    def _add_contact(self, load: _PadLoad, info, bulk, poses, X_WS) -> None:
        """One contact surface's force and pixels, added to `load`."""
        surface = info.contact_surface()
        gel_is_m = surface.id_M() in self._pad_ids
        p_WV, p_V, triangles = self._surface_arrays(surface, bulk)
        p_SV = (p_WV - X_WS.translation()) @ X_WS.rotation().matrix()  # (n, 3), R_SW p = p^T R_WS
        triangles = facing_triangles(p_SV, triangles, pad_is_m=gel_is_m)
        on_backing = (surface.id_M() if gel_is_m else surface.id_N()) in self._backing_ids
        if on_backing:  # only where it backs the gel, not the rest of the finger
            triangles = self._behind_face(p_SV, triangles)
        if not triangles.size:
            return
        # F_Ac_W acts on M's body; the pad is pushed along -z_S.
        f_on_pad = info.F_Ac_W().translational() * (1.0 if gel_is_m else -1.0)
        load.normal_force_n -= float(f_on_pad @ X_WS.rotation().matrix()[:, 2])
        other = surface.id_N() if gel_is_m else surface.id_M()
        textured = other in self._textures
        # A smooth piece against the gel: its own surface, carrying Drake's load. Against the
        # backing the gel is fully compressed (d = t) wherever Drake's surface says, so the
        # facets' rasterised pressure serves there.
        if other in self._tactile and not on_backing:
            flat, values, surface_box = self._tactile.imprint(other, poses, X_WS, p_SV, p_V, triangles, textured)
        else:
            field = np.stack([p_V, p_SV[:, 2]], axis=1) if textured else p_V
            flat, values, surface_box = rasterise(p_SV, field, triangles, self._pixel, self._shape)
        if surface_box is None:
            return
        load.box = _union(load.box, surface_box)
        if on_backing:
            load.backing_pa = np.zeros(self._shape, np.float32) if load.backing_pa is None else load.backing_pa
            load.backing_pa.ravel()[flat] = values[:, 0]
            return
        load.pressure_pa.ravel()[flat] = values[:, 0]
        if textured:
            load.relief_m = np.zeros(self._shape, np.float32) if load.relief_m is None else load.relief_m
            load.relief_m.ravel()[flat] = self._texture_relief(other, poses, X_WS, flat, values[:, 1])

    def _indentation(self, load: _PadLoad) -> np.ndarray:
        """(H, W) float32 the object's imprint (metres): PadSpec's law on the load, then texture."""
        indentation = np.zeros(self._shape, np.float32)
        if load.box is not None:
            r0, r1, c0, c1 = load.box
            backing = None if load.backing_pa is None else load.backing_pa[r0:r1, c0:c1]
            depth = self._pad.indentation_from_pressure(load.pressure_pa[r0:r1, c0:c1], backing)
            if load.relief_m is not None:
                # Only where the mesh is in contact: outside it the gap is unknown.
                depth = np.where(depth > 0, np.maximum(depth + load.relief_m[r0:r1, c0:c1], 0.0), 0.0)
            indentation[r0:r1, c0:c1] = depth
        return indentation

    def _contact_area_m2(self, pressure, box) -> float:
        """The imprint's area projected on the face: its loaded pixels."""
        if not box:
            return 0.0
        return float(np.count_nonzero(pressure[box[0] : box[1], box[2] : box[3]])) * self._pixel[0] * self._pixel[1]

    def _behind_face(self, p_SV, triangles):
        """The triangles whose centroid lies in the sensing face's footprint."""
        centroid = p_SV[triangles].mean(axis=1)
        inside = (np.abs(centroid[:, 0]) <= 0.5 * self._pad.face_length_m) & (
            np.abs(centroid[:, 1]) <= 0.5 * self._pad.face_width_m)
        return triangles[inside]

    def _surface_arrays(self, surface, bulk):
        if bulk is not None:
            p_WV, pressure, poly_data = bulk
            triangles, n_polygons = fan_triangles(poly_data)
            if n_polygons == surface.num_faces():
                return p_WV, pressure, triangles
        return extract_surface(surface)

    def _texture_table(self, plant, textures: dict) -> dict:
        """{GeometryId: (texture, body index)}: a texture is sampled in its body's frame."""
        body_of = {}
        for i in range(plant.num_bodies()):
            for geometry_id in plant.GetCollisionGeometriesForBody(plant.get_body(BodyIndex(i))):
                body_of[geometry_id] = i
        table = {}
        for geometry_id, texture in textures.items():
            if geometry_id not in body_of:
                raise ValueError(f"textured geometry {geometry_id} is not a collision geometry of the plant")
            if texture is not None and texture.kind != "none" and texture.amplitude_m > 0:
                table[geometry_id] = (texture, body_of[geometry_id])
        return table

    def _texture_relief(self, geometry_id, poses, X_WS, flat, z_S) -> np.ndarray:
        """Zero-mean texture height (metres) at the contact points of pixels `flat` (indices)."""
        texture, body_index = self._textures[geometry_id]
        X_OS = poses[body_index].inverse() @ X_WS
        p_SQ = np.stack([self._pixel_x[flat], self._pixel_y[flat], z_S], axis=1)  # (N, 3)
        p_OQ = p_SQ @ X_OS.rotation().matrix().T + X_OS.translation()
        # Heights lie in [0, amplitude]; the contact mesh is the texture's mean surface.
        return texture.height_at(p_OQ) - 0.5 * texture.amplitude_m
