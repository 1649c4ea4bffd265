"""Smooth objects feel smooth: catalog spheres and cylinders pressed into a gel (issue 14).

The catalog's rigid objects collide as tessellated meshes; the gel must read their smooth
surfaces (gelsight/tactile_geometry.py). Each press is compared with the analytic contact of the
smooth shape at the imprint's own depth, and the same press read from the collision facets
(today's rasterised contact surface) is shown to fail the same checks.
"""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from drake_grasp.gelsight.optics import OpticsConfig
from drake_grasp.gelsight.probe import ProbeSpec, build_probe_scene
from drake_grasp.gelsight.tactile_geometry import ray_entry
from drake_grasp.gelsight.texture import SurfaceTexture
from drake_grasp.objects import ObjectModel, catalog, load_object_model
from drake_grasp.objects.geometry import Primitive
from drake_grasp.objects.shapes import FAMILIES

RESOLUTION = (120, 160)  # 0.15 mm pixels: a 6 mm contact radius spans 40 of them


# ---- the analytic ray entries ------------------------------------------------------------------

def _inside(kind, dims, p):
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    if kind == "sphere":
        return x * x + y * y + z * z <= dims[0] ** 2
    if kind == "ellipsoid":
        return (x / dims[0]) ** 2 + (y / dims[1]) ** 2 + (z / dims[2]) ** 2 <= 1
    if kind == "cylinder":
        return (x * x + y * y <= dims[0] ** 2) & (np.abs(z) <= dims[1] / 2)
    if kind == "frustum":
        r = dims[0] + (dims[1] - dims[0]) * z / dims[2]
        return (x * x + y * y <= r * r) & (z >= 0) & (z <= dims[2])
    r, half = dims[0], dims[1] / 2  # capsule
    zc = np.clip(z, -half, half)
    return x * x + y * y + (z - zc) ** 2 <= r * r


@pytest.mark.parametrize("kind, dims", [("sphere", (0.02,)), ("ellipsoid", (0.03, 0.02, 0.012)),
                                        ("cylinder", (0.015, 0.05)), ("capsule", (0.01, 0.04)),
                                        ("frustum", (0.03, 0.008, 0.04))])
def test_ray_entry_is_where_the_ray_enters(kind, dims):
    rng = np.random.default_rng(3)
    for _ in range(4):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        o = rng.uniform(-0.04, 0.04, size=(1500, 3)) - 0.1 * d + [0.0, 0.0, 0.02 if kind == "frustum" else 0.0]
        s = ray_entry(kind, dims, (o[:, 0], o[:, 1], o[:, 2]), d)
        hit = np.isfinite(s)
        assert 100 < hit.sum() < len(s)  # the test rays meet the shape, and some miss it
        # At the entry: just before it outside, just after it inside.
        assert not _inside(kind, dims, o[hit] + (s[hit] - 1e-7)[:, None] * d).any()
        assert _inside(kind, dims, o[hit] + (s[hit] + 1e-7)[:, None] * d).all()
        # Nothing inside before the entry, nor anywhere along a ray that misses (samples 0.1 mm apart).
        t = np.linspace(0.0, 0.2, 2001)
        before = np.where(hit, np.nan_to_num(s, nan=0.0), 0.2)[:, None] - 1e-6
        inside = _inside(kind, dims, o[:, None, :] + t[None, :, None] * d) & (t[None, :] < before)
        assert not inside.any()


def test_frustum_primitive_leaves_collision_unchanged():
    """The cone's smooth description is new; its collision piece and compliant model are not."""
    geo = FAMILIES["cone"].build({"r_bottom": 0.04, "r_top": 0.01, "h": 0.05}, None)
    (piece,) = geo.pieces
    assert piece.primitive.kind == "frustum" and piece.primitive.stable_rest is False
    assert len(piece.mesh.vertices) == 2 * 42  # the same 42-gon frustum as before
    assert Primitive("frustum", (0.04, 0.01, 0.05)).stable_rest is False  # never a Drake shape
    assert Primitive("cylinder", (0.04, 0.05)).stable_rest is True


# ---- presses of catalog objects ----------------------------------------------------------------

def _rigid(family, **want):
    for info in catalog():
        if info.family == family and not info.material_sample.compliant and not info.hollow \
                and all(info.params.get(k) == v for k, v in want.items()):
            return info
    pytest.skip(f"no rigid {family} in the catalog")


def _press(object_id, depth_m, rotation, faceted=False):
    """A frame of the catalog object pressed depth_m (its smooth surface, at the pose) into the
    gel with the side `rotation` turns towards it; faceted: the gel reads the collision facets."""
    model = load_object_model(object_id)
    with pytest.MonkeyPatch.context() as patch:
        if faceted:  # the scene's gel gets no smooth descriptions
            patch.setattr(ObjectModel, "smooth_descriptions", lambda *args: {})
        scene = build_probe_scene(probe=ProbeSpec("object", texture=SurfaceTexture(), object_model=model),
                                  optics=OpticsConfig().with_resolution(*RESOLUTION))
    (prim,) = model.smooth_descriptions(scene.plant, scene.probe_body).values()
    r = prim.dims[0]
    centre_S = np.array([0.0, 0.0, r - depth_m])
    X_SO = RigidTransform(rotation, centre_S - rotation.matrix() @ prim.X[:3, 3])
    scene.plant.SetFreeBodyPose(scene.plant_context, scene.probe_body, scene.X_WS @ X_SO)
    return scene.sensor.frame(scene.sensor_context), scene.sensor._pixel, r


def _measures(frame, pixel, r, kind):
    """(measured / analytic contact radius or half-width, interior Laplacian's relative spread)."""
    depth = frame.indentation_m.astype(float)
    peak = depth.max()
    analytic = np.sqrt(2 * r * peak - peak**2)  # the smooth shape's contact at that depth
    pressed = depth > 0
    if kind == "sphere":
        measured = np.sqrt(np.count_nonzero(pressed) * pixel[0] * pixel[1] / np.pi)
    else:  # the cylinder lies along x_S: its half-width along y_S
        widths = np.count_nonzero(pressed, axis=0)
        measured = 0.5 * np.median(widths[widths > 0]) * pixel[1]
    # The Laplacian of the indentation: constant (-2/r, -1/r) on a smooth sphere or cylinder,
    # zero on a flat facet and a spike along each ridge between facets (a line feature).
    lap = ((depth[2:, 1:-1] + depth[:-2, 1:-1] - 2 * depth[1:-1, 1:-1]) / pixel[1] ** 2
           + (depth[1:-1, 2:] + depth[1:-1, :-2] - 2 * depth[1:-1, 1:-1]) / pixel[0] ** 2)
    core = pressed.copy()
    for axis in (0, 1):
        for shift in (-2, -1, 1, 2):
            core &= np.roll(pressed, shift, axis)
    lap = lap[core[1:-1, 1:-1]]
    curvature = (2.0 if kind == "sphere" else 1.0) / r
    return measured / analytic, lap.std() / curvature, peak


CASES = {
    "sphere": ("sphere", {}, RotationMatrix.MakeXRotation(np.pi / 2)),  # its side, not its flat spot
    "cylinder": ("cylinder", {"lying": 0.0}, RotationMatrix.MakeYRotation(np.pi / 2)),  # axis along x_S
}


@pytest.mark.parametrize("case", list(CASES))
def test_smooth_imprint_matches_the_analytic_contact(case):
    family, want, rotation = CASES[case]
    info = _rigid(family, **want)
    frame, pixel, r = _press(info.id, 0.0008, rotation)
    ratio, ridges, peak = _measures(frame, pixel, r, case)
    assert 0.2e-3 < peak < 0.8e-3
    assert abs(ratio - 1) < 0.05, f"contact radius {ratio:.3f} x the analytic one"
    assert ridges < 0.15, f"Laplacian spread {ridges:.2f} x the curvature: line features"
    # The imprint carries the load Drake's contact surface carries on that gel.
    load = float(frame.pressure_pa.astype(float).sum()) * pixel[0] * pixel[1]
    assert load == pytest.approx(frame.normal_force_n, rel=0.01)


@pytest.mark.parametrize("case", list(CASES))
def test_faceted_imprint_fails_the_same_checks(case):
    """Today's reading of the collision facets: the measure above does see its ridges."""
    family, want, rotation = CASES[case]
    info = _rigid(family, **want)
    frame, pixel, r = _press(info.id, 0.0008, rotation, faceted=True)
    ratio, ridges, _ = _measures(frame, pixel, r, case)
    assert ridges > 1.0
