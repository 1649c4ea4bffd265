"""The object library: generated shapes x a material library, held-out split, user meshes.

    from drake_grasp.objects import catalog, load_object_model
    info = catalog()[0]                    # ObjectInfo: id, split, family, material, mass, ...
    model = load_object_model(info.id)     # ObjectModel: sdf_path, model_name, body_name, texture

Modules: materials (material properties, which are coupled and which drawn independently, and
their sources), shapes (families as convex pieces), meshing (contact refinement, mass properties,
resting pose), catalog (the 106 + 12 objects, the property coupling and its measure), sdf (model
files), user (registered meshes: the registry, their info and geometry), library (ids -> cached
models), registration (adding a user's mesh), smooth (the smooth shapes the gel reads, by the
plant's geometry ids).

The package needs no station: the station loads objects. What tries objects in the station (the
rest check, scripted grasps, the contact sheet) is drake_grasp.object_checks, above it.
"""

from drake_grasp.objects.catalog import (
                                         DEFAULT_SEED,
                                         GRIPPER_OPENING_M,
                                         HELDOUT,
                                         N_HELDOUT,
                                         N_TRAIN,
                                         PROPERTY_COUPLING,
                                         ObjectInfo,
                                         catalog,
                                         property_correlations,
)
from drake_grasp.objects.library import (
                                         BODY_NAME,
                                         ObjectModel,
                                         find_object,
                                         list_objects,
                                         load_object_model,
                                         resolve_objects,
                                         user_objects,
)
from drake_grasp.objects.materials import MATERIALS, MaterialSample
from drake_grasp.objects.registration import add_user_object
from drake_grasp.objects.shapes import FAMILIES

__all__ = [
    "BODY_NAME", "DEFAULT_SEED", "FAMILIES", "GRIPPER_OPENING_M", "HELDOUT", "MATERIALS", "N_HELDOUT",
    "N_TRAIN", "PROPERTY_COUPLING", "MaterialSample", "ObjectInfo", "ObjectModel", "add_user_object", "catalog",
    "find_object", "list_objects", "load_object_model", "property_correlations", "resolve_objects",
    "user_objects",
]
