"""Writing an object's model files: collision OBJs, a glTF visual, and the SDF tying them together.

Collision geometry, per convex piece (see shapes.py), following what Drake 1.51 does with each
shape (QueryObject::ComputeContactSurfaces' support table and the Mesh/Convex docs):
- Rigid objects: a `<mesh>` OBJ refined to contact resolution (meshing.refine_for_contact).
  Drake uses a rigid-hydroelastic OBJ's triangles as given, so the gel sees them; for point
  contact (rigid against rigid, e.g. the table) it uses the convex hull, which for a convex piece
  is the piece itself.
- Compliant objects: Drake primitives where the piece is one that rests stably (box, upright
  cylinder; its tetrahedral mesh then follows `mesh_resolution_hint`); other pieces (balls,
  lying rods, cones, hulls, compounds) as a `<mesh>` declared convex, whose compliant
  representation Drake builds from the convex hull (a compliant OBJ is always its hull).
The visual is one glTF with a PBR material, so gloss (roughness, metallic) and translucency
render; Drake reads glTF as y-up and turns it z-up, so vertices are written rotated to match.
"""

from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np
import trimesh

from drake_grasp.objects.meshing import CONTACT_EDGE_M, refine_for_contact

# Drake's glTF import rotates +y up to +z; writing (x, z, -y) undoes it.
_Z_UP_TO_GLTF = trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0])
_SMOOTH_ANGLE_RAD = np.deg2rad(25.0)  # shade across facets of curved surfaces, not box edges


def write_obj(mesh: trimesh.Trimesh, path: Path) -> None:
    lines = ["# drake_grasp object collision piece"]
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    path.write_text("\n".join(lines) + "\n")


def write_visual_gltf(mesh: trimesh.Trimesh, path: Path, *, rgba, roughness, metallic) -> None:
    shaded = trimesh.graph.smooth_shade(mesh, angle=_SMOOTH_ANGLE_RAD)
    shaded.apply_transform(_Z_UP_TO_GLTF)
    shaded.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        baseColorFactor=[float(c) for c in rgba], metallicFactor=float(metallic),
        roughnessFactor=float(roughness), alphaMode="BLEND" if rgba[3] < 1 else "OPAQUE"))
    files = trimesh.exchange.gltf.export_gltf(trimesh.Scene(shaded), include_normals=True,
                                              embed_buffers=True)
    (data,) = files.values()
    path.write_bytes(data)


def _pose(X: np.ndarray) -> str:
    R = X[:3, :3]
    # Roll-pitch-yaw (SDFormat's extrinsic x-y-z) from a rotation matrix.
    pitch = np.arcsin(-np.clip(R[2, 0], -1.0, 1.0))
    if abs(np.cos(pitch)) > 1e-9:
        roll, yaw = np.arctan2(R[2, 1], R[2, 2]), np.arctan2(R[1, 0], R[0, 0])
    else:
        roll, yaw = np.arctan2(-R[1, 2], R[1, 1]), 0.0
    x, y, z = X[:3, 3]
    return f"<pose>{x:.9g} {y:.9g} {z:.9g} {roll:.9g} {pitch:.9g} {yaw:.9g}</pose>"


def _primitive_geometry(prim) -> str:
    d = prim.dims
    if prim.kind == "box":
        return f"<box><size>{d[0]:.9g} {d[1]:.9g} {d[2]:.9g}</size></box>"
    if prim.kind == "cylinder":
        return f"<cylinder><radius>{d[0]:.9g}</radius><length>{d[1]:.9g}</length></cylinder>"
    if prim.kind == "sphere":
        return f"<sphere><radius>{d[0]:.9g}</radius></sphere>"
    if prim.kind == "capsule":
        return f"<capsule><radius>{d[0]:.9g}</radius><length>{d[1]:.9g}</length></capsule>"
    if prim.kind == "ellipsoid":
        return f"<ellipsoid><radii>{d[0]:.9g} {d[1]:.9g} {d[2]:.9g}</radii></ellipsoid>"
    raise ValueError(f"unknown primitive {prim.kind!r}")


# Tetrahedron size of compliant primitives. Contact cost grows with the tetrahedra a contact
# surface must be clipped against (a rubber ellipsoid resting on the rigid table, 1 s simulated:
# 2048 tets at 5 mm, 1.26 s wall; 512 at 10 mm, 0.36 s; 128 at 20 mm, 0.13 s). A soft object's
# imprint is smooth, so 10 mm keeps its pressure field faithful at a quarter of the cost.
COMPLIANT_RESOLUTION_M = 0.01


def _proximity(sample) -> str:
    if sample.compliant:
        kind = ("<drake:compliant_hydroelastic/>"
                f"<drake:hydroelastic_modulus>{sample.hydroelastic_modulus_pa:.6g}</drake:hydroelastic_modulus>")
        hint = COMPLIANT_RESOLUTION_M
    else:
        kind = "<drake:rigid_hydroelastic/>"
        hint = CONTACT_EDGE_M  # documents the OBJ's refinement; Drake uses a rigid OBJ as given
    return ("<drake:proximity_properties>" + kind +
            f"<drake:mesh_resolution_hint>{hint:.6g}</drake:mesh_resolution_hint>"
            f"<drake:mu_dynamic>{sample.mu_dynamic:.6g}</drake:mu_dynamic>"
            f"<drake:mu_static>{sample.mu_static:.6g}</drake:mu_static>"
            f"<drake:hunt_crossley_dissipation>{sample.hunt_crossley_dissipation_s_per_m:.6g}"
            "</drake:hunt_crossley_dissipation></drake:proximity_properties>")


def write_model(directory: Path, *, model_name: str, body_name: str, info, geometry, visual_mesh) -> Path:
    """Writes model.sdf and its meshes into `directory`; returns the SDF's path."""
    sample = info.material_sample
    collisions = []
    for index, piece in enumerate(geometry.pieces):
        name = f"collision_{index:03d}"
        if sample.compliant and piece.primitive is not None and piece.primitive.stable_rest:
            geo, pose = _primitive_geometry(piece.primitive), _pose(piece.primitive.X)
        elif sample.compliant:
            write_obj(piece.mesh, directory / f"{name}.obj")
            geo, pose = f"<mesh><uri>{name}.obj</uri><drake:declare_convex/></mesh>", ""
        else:
            write_obj(refine_for_contact(piece.mesh), directory / f"{name}.obj")
            geo, pose = f"<mesh><uri>{name}.obj</uri></mesh>", ""
        collisions.append(f'    <collision name="{name}">{pose}<geometry>{geo}</geometry>\n'
                          f"      {_proximity(sample)}\n    </collision>")
    write_visual_gltf(visual_mesh, directory / "visual.gltf", rgba=sample.rgba,
                      roughness=sample.roughness, metallic=sample.metallic)
    I = info.inertia
    cx, cy, cz = info.com_m
    sdf = f"""<?xml version="1.0"?>
<!-- Generated by drake_grasp.objects for {escape(info.id)} ({escape(info.family)}, {escape(info.material)}).
     Link frame: lowest point at z = 0, xy bounding-box centre at the origin, resting orientation. -->
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="{model_name}">
   <link name="{body_name}">
    <inertial>
      <pose>{cx:.9g} {cy:.9g} {cz:.9g} 0 0 0</pose>
      <mass>{info.mass_kg:.9g}</mass>
      <inertia><ixx>{I[0, 0]:.9g}</ixx><ixy>{I[0, 1]:.9g}</ixy><ixz>{I[0, 2]:.9g}</ixz>
        <iyy>{I[1, 1]:.9g}</iyy><iyz>{I[1, 2]:.9g}</iyz><izz>{I[2, 2]:.9g}</izz></inertia>
    </inertial>
    <visual name="visual"><geometry><mesh><uri>visual.gltf</uri></mesh></geometry></visual>
{chr(10).join(collisions)}
   </link>
  </model>
</sdf>
"""
    path = directory / "model.sdf"
    path.write_text(sdf)
    return path
