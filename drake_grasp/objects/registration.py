"""Registering a user's mesh: `add_user_object` validates it, builds its model and records it, or
raises with a clear message and writes nothing.

Above both user.py (the registry, a registered mesh's info and geometry) and library.py (ids ->
cached models, which finds user objects through user.py): registering needs the model builder.
"""

import hashlib
import re
from pathlib import Path

import trimesh

from drake_grasp import paths
from drake_grasp.objects.catalog import GRIPPER_OPENING_M, MASS_RANGE_KG, atomic_write_text
from drake_grasp.objects.library import build_model
from drake_grasp.objects.materials import material as get_material
from drake_grasp.objects.user import (
    MASS_LIMITS_KG,
    load_registry,
    user_info,
    validate_mesh,
    write_registry,
)


def _mesh_id(path: Path, registry: dict, digest: str) -> str:
    stem = re.sub(r"[^a-z0-9]+", "_", path.stem.lower()).strip("_") or "mesh"
    for n in range(1, 1000):
        candidate = f"user-{stem}" + ("" if n == 1 else f"-{n}")
        entry = registry.get(candidate)
        if entry is None or entry["sha256"] == digest:
            return candidate
    raise ValueError(f"too many user objects named {stem!r}")


def add_user_object(mesh_path, material: str, mass_kg: float | None = None, scale: float = 1.0):
    """Validates, builds and registers a mesh; returns (ObjectInfo, warnings). Nothing is written
    unless every step succeeds."""
    get_material(material)  # raises ValueError listing the materials
    if mass_kg is not None and not MASS_LIMITS_KG[0] <= mass_kg <= MASS_LIMITS_KG[1]:
        raise ValueError(f"--mass {mass_kg} kg is outside {MASS_LIMITS_KG[0]}-{MASS_LIMITS_KG[1]} kg")
    mesh, notes = validate_mesh(mesh_path, scale)
    path = Path(mesh_path)
    data = trimesh.exchange.obj.export_obj(mesh, include_normals=False)
    digest = hashlib.sha256(f"{material}|{mass_kg}|".encode() + data.encode()).hexdigest()
    registry = load_registry()
    object_id = _mesh_id(path, registry, digest)
    meshes = paths.cache_dir() / "objects" / "user_meshes"
    final_mesh = meshes / f"{object_id}.obj"
    entry = {"source": str(path.resolve()), "material": material, "mass_kg": mass_kg,
             "scale": float(scale), "sha256": digest, "mesh_file": str(final_mesh)}
    existed = final_mesh.exists()
    atomic_write_text(final_mesh, data)
    try:
        info = user_info(object_id, entry)
        if info.min_grasp_width_m >= GRIPPER_OPENING_M:
            notes.append(f"too wide for the gripper: its narrowest horizontal width is "
                         f"{info.min_grasp_width_m * 1000:.0f} mm, the opening {GRIPPER_OPENING_M * 1000:.0f} mm")
        if not MASS_RANGE_KG[0] <= info.mass_kg <= MASS_RANGE_KG[1]:
            notes.append(f"mass {info.mass_kg:.3f} kg is outside the catalog's {MASS_RANGE_KG} kg")
        build_model(info)  # the decomposition and files now, so failures surface here
    except BaseException:
        if not existed:
            final_mesh.unlink(missing_ok=True)
        raise
    registry[object_id] = entry
    write_registry(registry)
    return user_info(object_id, entry), notes
