"""User objects: validating a mesh file, the registry, and a registered mesh's info and geometry.

The registry is one JSON file in the cache directory, replaced atomically; the mesh is stored
there too (as placed: resting orientation, lowest point at z = 0, xy-centred), so the
registration survives the original file moving. registration.py adds a mesh to it.

Collision geometry for an arbitrary (possibly concave) mesh: its convex hull if it is convex
(within 1% of the hull's volume), else an approximate convex decomposition by V-HACD (the
`vhacdx` package, which trimesh's `convex_decomposition` calls). Without vhacdx it falls back to
the convex hull and says so.
"""

import json
import warnings
from pathlib import Path

import numpy as np
import trimesh

from drake_grasp import paths
from drake_grasp.objects.catalog import (
    GRIPPER_OPENING_M,
    PROPERTY_COUPLING,
    ObjectInfo,
    atomic_write_text,
    object_generators,
)
from drake_grasp.objects.geometry import Piece, ShapeGeometry
from drake_grasp.objects.materials import sample_material
from drake_grasp.objects.meshing import (
    mass_properties,
    min_horizontal_width,
    resting_rotation,
)

# A graspable object: bigger than a coin's thickness, smaller than the table's workspace.
MIN_EXTENT_M, MAX_EXTENT_M = 0.005, 0.5
MIN_VOLUME_M3 = 1e-9  # 1 mm^3: below this the mesh is flat or degenerate
MASS_LIMITS_KG = (1e-3, 5.0)  # the Sawyer's payload is about 4 kg (docs/hardware.md)
CONVEX_TOLERANCE = 0.01
MAX_CONVEX_PIECES = 16


def registry_path() -> Path:
    return paths.cache_dir() / "objects" / "user_objects.json"


def load_registry() -> dict:
    path = registry_path()
    if not path.exists():
        return {}
    return json.loads(path.read_text())


def write_registry(registry: dict) -> None:
    atomic_write_text(registry_path(), json.dumps(registry, indent=1, sort_keys=True))


def validate_mesh(path, scale: float = 1.0):
    """(placed mesh, warnings): the mesh repaired, scaled, set on its most stable face, its
    lowest point at z = 0 and its xy bounding box centred. Raises FileNotFoundError or ValueError."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"mesh file not found: {path}")
    if not scale > 0:
        raise ValueError(f"--scale must be positive, got {scale}")
    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as error:  # trimesh raises many types for unreadable files
        raise ValueError(f"{path}: cannot read a triangle mesh ({error})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{path}: the file holds no triangles")
    notes = []
    mesh = mesh.copy()
    mesh.apply_scale(scale)
    # Repairs that cannot change the shape: merge duplicate vertices, drop repeated and
    # zero-area faces, fill small holes, make the winding consistent and outward.
    mesh.merge_vertices()
    mesh.update_faces(mesh.unique_faces())
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise ValueError(f"{path}: the mesh is degenerate (every triangle has zero area)")
    if not mesh.is_watertight:
        trimesh.repair.fill_holes(mesh)
        if mesh.is_watertight:
            notes.append("filled small holes to make the mesh watertight")
    if not mesh.is_watertight:
        open_edges = int((np.bincount(mesh.edges_unique_inverse) == 1).sum())
        raise ValueError(f"{path}: the mesh is not watertight ({open_edges} open edges) and could not be "
                         "repaired; close its holes in a mesh editor and try again")
    extents = mesh.extents
    with np.errstate(invalid="ignore", divide="ignore"):  # trimesh divides by a zero volume
        volume = float(mesh.volume)
    if abs(volume) < MIN_VOLUME_M3 or extents.min() < 1e-6:
        raise ValueError(f"{path}: the mesh has zero volume (flat or degenerate: extents "
                         f"{np.round(extents * 1000, 3).tolist()} mm, volume {abs(volume) * 1e9:.3g} mm^3)")
    trimesh.repair.fix_normals(mesh)
    if mesh.volume < 0:
        mesh.invert()
    if extents.max() > MAX_EXTENT_M or extents.max() < MIN_EXTENT_M:
        hint = " (a mesh in millimetres needs --scale 0.001)" if extents.max() > MAX_EXTENT_M else ""
        raise ValueError(f"{path}: after --scale {scale} the mesh is {extents.max() * 1000:.1f} mm across; "
                         f"objects must be {MIN_EXTENT_M * 1000:.0f}-{MAX_EXTENT_M * 1000:.0f} mm{hint}")
    T = np.eye(4)
    T[:3, :3] = resting_rotation(mesh)
    mesh.apply_transform(T)
    lo, hi = mesh.bounds
    mesh.apply_translation([-0.5 * (lo[0] + hi[0]), -0.5 * (lo[1] + hi[1]), -lo[2]])
    return mesh, notes


def user_info(object_id: str, entry: dict):
    """The ObjectInfo of a registered mesh (computed from the stored mesh, so it is never stale)."""
    mesh = trimesh.load(entry["mesh_file"], force="mesh", process=False)
    seed = int(entry["sha256"][:8], 16)
    rng, property_rng = object_generators(seed)
    sample = sample_material(entry["material"], rng, texture_seed=seed, property_rng=property_rng,
                             coupling=PROPERTY_COUPLING)
    volume = float(mesh.volume)
    if entry.get("mass_kg"):
        # The user's mass wins; the density follows from it.
        sample = type(sample)(**{**sample.__dict__, "density_kg_m3": entry["mass_kg"] / volume})
    mass, volume, com, inertia = mass_properties([mesh], [], sample.density_kg_m3)
    width = min_horizontal_width(mesh.vertices)
    return ObjectInfo(
        id=object_id, split="user", family="user", material=entry["material"], mass_kg=float(mass),
        size_m=tuple(float(s) for s in mesh.extents), friction_static=sample.mu_static,
        friction_dynamic=sample.mu_dynamic, compliant=sample.compliant,
        hydroelastic_modulus_pa=sample.hydroelastic_modulus_pa, density_kg_m3=sample.density_kg_m3,
        volume_m3=float(volume), com_m=tuple(float(c) for c in com),
        inertia_kg_m2=tuple(float(i) for i in inertia.ravel()), min_grasp_width_m=width,
        fits_gripper=bool(width < GRIPPER_OPENING_M), hollow=False, heldout_reason="",
        shape_params=(("scale", float(entry["scale"])),), material_sample=sample, seed=seed,
        mesh_file=entry["mesh_file"], scale=float(entry["scale"]))


def user_geometry(info):
    """(ShapeGeometry of convex collision pieces, visual mesh) for a registered mesh."""
    mesh = trimesh.load(info.mesh_file, force="mesh", process=False)
    hull = mesh.convex_hull
    if mesh.volume >= (1 - CONVEX_TOLERANCE) * hull.volume:
        return ShapeGeometry([Piece(hull)]), mesh
    try:
        parts = trimesh.decomposition.convex_decomposition(
            mesh, maxConvexHulls=MAX_CONVEX_PIECES, resolution=100_000)
    except ImportError:
        warnings.warn(f"{info.id}: vhacdx is not installed, so the concave mesh collides as its "
                      "convex hull (pip install vhacdx)", stacklevel=2)
        return ShapeGeometry([Piece(hull)]), mesh
    if isinstance(parts, dict):
        parts = [parts]
    pieces = [Piece(trimesh.Trimesh(**part).convex_hull) for part in parts]
    return ShapeGeometry([p for p in pieces if p.mesh.volume > 0]), mesh
