"""Catalog objects in the real station: they come to rest on the table within 1 s, unsunk.

The station's table is compliant hydroelastic (1e7 Pa) and the contact approximation SAP, so
rigid and soft objects alike get a contact patch and settle (a rigid table gave rigid objects
point contact, about which they kept rattling).
"""

import pytest

from drake_grasp.object_checks.rest import check_rest
from drake_grasp.objects import catalog


def _first(predicate):
    return next(o.id for o in catalog() if predicate(o))


RIGID = {
    "box": lambda o: o.family == "box" and not o.compliant,
    "mug": lambda o: o.family == "mug" and not o.compliant,
    "ball": lambda o: o.family == "sphere" and not o.compliant,
}
COMPLIANT = {
    "rubber ellipsoid": lambda o: o.family == "ellipsoid" and o.material == "rubber",
    "foam box": lambda o: o.family == "box" and o.material == "foam",
}


@pytest.mark.parametrize("name", sorted({**RIGID, **COMPLIANT, "rubber hull": None}))
def test_objects_come_to_rest_on_the_station_table(name):
    predicates = {**RIGID, **COMPLIANT, "rubber hull": lambda o: o.family == "hull" and o.material == "rubber"}
    result = check_rest(_first(predicates[name]), 1.0)
    assert result.ok, result
    assert result.no_penetration and result.upright, result
    assert result.drift_m < 2e-3, result


def test_contact_sheet_tile_shows_the_object():
    from drake_grasp.object_checks.sheet import TILE_PX, render_object

    tile = render_object(_first(RIGID["mug"]))
    assert tile.shape == (TILE_PX[1], TILE_PX[0], 3)
    assert tile.std() > 5  # not a blank crop of table or wall
