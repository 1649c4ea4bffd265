"""The smooth shapes a catalog object's gel contact reads, keyed by the plant's geometry ids.

Each collision piece of a generated shape carries the smooth `Primitive` it tessellates
(geometry.py); the GelSight traces its pixels into that primitive rather than the facets
(gelsight/tactile_geometry.py, which knows primitives only by kind, dims and pose). Pairing a
piece with its collision geometry in a plant is the object library's knowledge: sdf.write_model
writes piece k as the body's k-th collision geometry. ObjectModel.smooth_descriptions applies it
to a loaded model.
"""

from drake_grasp.gelsight.tactile_geometry import SMOOTH_KINDS


def smooth_descriptions(plant, body, geometry) -> dict:
    """{GeometryId: Primitive} of a catalog object's body: piece k of `geometry` (ShapeGeometry)
    is the body's k-th collision geometry (sdf.write_model writes them in that order; the count
    is checked). Pieces without a smooth description are left out."""
    ids = plant.GetCollisionGeometriesForBody(body)
    if len(ids) != len(geometry.pieces):
        raise ValueError(f"{len(ids)} collision geometries for {len(geometry.pieces)} pieces")
    return {geometry_id: piece.primitive for geometry_id, piece in zip(ids, geometry.pieces)
            if piece.primitive is not None and piece.primitive.kind in SMOOTH_KINDS}
