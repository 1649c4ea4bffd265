"""Finding objects by id and loading their models (generated into the cache at first use)."""

import json
import os
import re
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from drake_grasp.gelsight.texture import SurfaceTexture
from drake_grasp.objects.catalog import (
    DEFAULT_SEED,
    PROPERTY_COUPLING,
    ObjectInfo,
    catalog,
    objects_cache_dir,
)
from drake_grasp.objects.sdf import write_model
from drake_grasp.objects.shapes import build_shape
from drake_grasp.objects.user import load_registry, user_geometry, user_info

BODY_NAME = "body"  # the same link name the station's primitive objects use


@dataclass(frozen=True)
class ObjectModel:
    """What the station needs to add an object: one model with one link, placed by the link."""

    object_id: str
    sdf_path: Path
    model_name: str
    body_name: str
    texture: SurfaceTexture
    info: ObjectInfo

    def smooth_descriptions(self, plant, body) -> dict:
        """{GeometryId: Primitive} of the smooth pieces of this model's `body` in `plant`
        (smooth.py); {} for compliant and user objects, whose gels keep Drake's contact surface."""
        if self.info.split == "user" or self.info.material_sample.compliant:
            return {}
        from drake_grasp.objects.smooth import (
            smooth_descriptions,  # here: it loads pydrake, which listing objects never needs
        )

        geometry, _ = geometry_for(self.info)
        return smooth_descriptions(plant, body, geometry)


def user_objects() -> list:
    return [user_info(object_id, entry) for object_id, entry in sorted(load_registry().items())]


def list_objects(split: str | None = None, seed: int = DEFAULT_SEED,
                 property_coupling: float = PROPERTY_COUPLING) -> list:
    """Catalog objects for `seed` (and `property_coupling`, catalog.py) and the user's registered
    objects, optionally of one split."""
    if split == "user":
        return user_objects()
    objects = catalog(seed, property_coupling) + user_objects()
    return [o for o in objects if split is None or o.split == split]


def find_object(object_id: str, seed: int = DEFAULT_SEED) -> ObjectInfo:
    for info in catalog(seed):
        if info.id == object_id:
            return info
    entry = load_registry().get(object_id)
    if entry is not None:
        return user_info(object_id, entry)
    raise ValueError(f"unknown object id {object_id!r}; `drake-grasp objects list` shows the valid ids "
                     "(catalog objects, and any registered with `drake-grasp objects add`)")


def model_name_for(object_id: str) -> str:
    return "object_" + re.sub(r"[^A-Za-z0-9_]", "_", object_id)


def model_dir(info: ObjectInfo, seed: int | None) -> Path:
    if info.split == "user":
        return objects_cache_dir() / "user" / f"{info.id}-{info.spec_hash()}"
    return objects_cache_dir() / f"seed{seed}" / info.id


def geometry_for(info: ObjectInfo):
    """(ShapeGeometry of convex pieces, visual mesh) of any object."""
    if info.split == "user":
        return user_geometry(info)
    hollow_or_walled = info.hollow or info.family in ("mug", "bowl")
    geo = build_shape(info.family, info.params, info.material_sample.wall_m if hollow_or_walled else None)
    return geo, geo.visual_mesh()


def build_model(info: ObjectInfo, seed: int | None = DEFAULT_SEED) -> Path:
    """Generates the object's model directory if it is not cached; returns the SDF path.

    Files are written to a private temporary directory that is renamed into place, so a
    concurrent worker (or an interrupted run) never sees a half-written model."""
    directory = model_dir(info, seed)
    sdf_path = directory / "model.sdf"
    if sdf_path.exists():
        return sdf_path
    directory.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=directory.parent, prefix=f".{info.id}."))
    try:
        geometry, visual = geometry_for(info)
        write_model(staging, model_name=model_name_for(info.id), body_name=BODY_NAME, info=info,
                    geometry=geometry, visual_mesh=visual)
        (staging / "info.json").write_text(json.dumps(info.to_dict(), indent=1))
        try:
            os.rename(staging, directory)
        except OSError:
            if not sdf_path.exists():  # not a lost race: a real failure
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return sdf_path


def load_object_model(object_id: str, seed: int = DEFAULT_SEED) -> ObjectModel:
    """The model of a catalog or user object, generated into the cache at first use.

    The SDF holds one model (`model_name`) with one link (`body_name`) whose frame has the
    object's lowest point at z = 0 and its xy bounding-box centre at the origin, in its resting
    orientation: set the link pose at (x, y, table top + ~1 mm) to place it."""
    info = find_object(object_id, seed)
    sdf_path = build_model(info, seed)
    return ObjectModel(object_id=object_id, sdf_path=sdf_path, model_name=model_name_for(object_id),
                       body_name=BODY_NAME, texture=info.texture, info=info)


def resolve_objects(text: str) -> tuple:
    """Object ids from a command line's `--objects`: train | heldout (the catalog's splits) or
    comma-separated ids, each loaded once (ValueError naming an unknown id)."""
    if text in ("train", "heldout"):
        return tuple(info.id for info in catalog() if info.split == text)
    ids = tuple(part.strip() for part in text.split(",") if part.strip())
    if not ids:
        raise ValueError("--objects is empty")
    for object_id in ids:
        load_object_model(object_id)
    return ids
