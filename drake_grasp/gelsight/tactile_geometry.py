"""Tactile geometry: the gel reads an object's smooth surface, not its collision facets.

A rigid catalog object collides as a tessellated mesh (facets of about 5 mm, objects/geometry.py)
and Drake's hydroelastic contact surface against the gel is that mesh's triangles, so a
rasterised imprint shows the facets as flat plateaus bounded by straight ridge lines. No real
gel sees them. Where a piece of the object carries a smooth `Primitive` (sphere, ellipsoid,
cylinder, capsule, frustum; in its body's frame) and Drake reports that piece in contact with
the gel, the imprint comes from the primitive instead:

1. each pixel of the gel face casts a ray along the face normal z_S; its analytic entry into the
   primitive gives the smooth surface's penetration delta below the face (negative: a gap);
2. the primitive circumscribes the collision mesh (its vertices lie on it), so at the pose the
   dynamics found it reaches up to a facet's sag (0.1-0.5 mm) deeper than the mesh. The smooth
   surface is therefore moved along z_S by the one offset c that makes its imprint carry the
   load Drake's contact surface of that piece carries (the integral of Drake's pressure over its
   projection on the face): sum_px P(delta + c) A_px = integral p dA. The gel's reading stays
   consistent with the dynamics' force, while its shape is the smooth object's;
3. P is the gel's own pressure law (PadSpec.pressure_from_indentation), so the adapter's
   inversion of the pressure map gives back delta + c.

Pieces without a smooth description (boxes, whose flat faces the mesh already has exactly;
hulls, mug and bowl walls, user meshes) and compliant objects (whose contact surface is an
equal-pressure surface Drake computes from both bodies' compliance) keep the rasterised surface.
docs/contact-model.md ("Tactile geometry") has the measurements and the reasoning.
"""

import numpy as np
from pydrake.multibody.tree import BodyIndex

SMOOTH_KINDS = ("sphere", "ellipsoid", "cylinder", "capsule", "frustum")
_INITIAL_MARGIN_M = 0.002  # around Drake's contact surface: where the smooth imprint is sought
_BINS = 2048  # penetration histogram that solves for the offset
_ITERATIONS = 60


# ---- analytic ray entries, in the primitive's frame -------------------------------------------

def _quadric_entry(A, B, C, s0, s1):
    """First s in [s0, s1] where A s^2 + 2 B s + C <= 0 (a convex solid's entry), else nan.

    A is a scalar (every ray shares its direction); B, C, s0, s1 are arrays (s0 nan: the ray
    misses the slab). Inside the slab the solid is one interval of the ray, so its entry is the
    slab's own entry where the quadric holds there, else the first root inside the slab."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        f0 = A * s0 * s0 + 2 * B * s0 + C
        if abs(A) < 1e-12:  # the ray runs along a cone's generator: one root
            roots = [-C / (2 * B)]
        else:
            root = np.sqrt(B * B - A * C)
            roots = [(-B - root) / A, (-B + root) / A] if A > 0 else [(-B + root) / A, (-B - root) / A]
        entry = np.full(np.broadcast(B, C).shape, np.nan, B.dtype)
        for r in reversed(roots):  # the smaller root last, so it wins
            entry = np.where((r >= s0) & (r <= s1), r, entry)
        return np.where(f0 <= 0, s0, entry)  # f0 is nan where s0 is infinite or nan


def _frustum_entry(o, d, r0, r1, z0, z1):
    """Entry into {x^2 + y^2 <= r(z)^2, z0 <= z <= z1}, r linear from r0 at z0 to r1 at z1."""
    ox, oy, oz = o
    if abs(d[2]) > 1e-12:
        sa, sb = (z0 - oz) / d[2], (z1 - oz) / d[2]
        s0, s1 = np.minimum(sa, sb), np.maximum(sa, sb)
    else:
        inside = (oz >= z0) & (oz <= z1)
        s0 = np.where(inside, -np.inf, np.nan).astype(oz.dtype)
        s1 = np.where(inside, np.inf, np.nan).astype(oz.dtype)
    k = (r1 - r0) / (z1 - z0)
    q = r0 + k * (oz - z0)
    A = d[0] ** 2 + d[1] ** 2 - (k * d[2]) ** 2
    B = ox * d[0] + oy * d[1] - (k * d[2]) * q
    C = ox * ox + oy * oy - q * q
    return _quadric_entry(A, B, C, s0, s1)


def _ellipsoid_entry(o, d, radii):
    o = [oi / ri for oi, ri in zip(o, radii)]
    d = [di / ri for di, ri in zip(d, radii)]
    A = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    B = o[0] * d[0] + o[1] * d[1] + o[2] * d[2]
    C = o[0] * o[0] + o[1] * o[1] + o[2] * o[2] - 1.0
    with np.errstate(invalid="ignore"):
        return (-B - np.sqrt(B * B - A * C)) / A


def ray_entry(kind: str, dims, o, d) -> np.ndarray:
    """Ray parameter s where the rays o + s d enter the primitive (nan: a miss), in its frame.

    o: the rays' origins as three broadcastable arrays (x, y, z); d: their shared unit direction.
    Scalars are made Python floats so they keep the arrays' precision (float32 stays float32)."""
    d, dims = tuple(float(v) for v in d), tuple(float(v) for v in dims)
    if kind == "sphere":
        return _ellipsoid_entry(o, d, (dims[0],) * 3)
    if kind == "ellipsoid":
        return _ellipsoid_entry(o, d, dims)
    if kind == "cylinder":
        return _frustum_entry(o, d, dims[0], dims[0], -dims[1] / 2, dims[1] / 2)
    if kind == "frustum":
        return _frustum_entry(o, d, dims[0], dims[1], 0.0, dims[2])
    if kind == "capsule":  # a convex union: its entry is the first of its parts'
        r, half = dims[0], dims[1] / 2
        entry = _frustum_entry(o, d, r, r, -half, half)
        for z in (-half, half):
            entry = np.fmin(entry, _ellipsoid_entry((o[0], o[1], o[2] - z), d, (r, r, r)))
        return entry
    raise ValueError(f"no smooth surface for primitive kind {kind!r}")


# ---- the gel's pressure law, from the pad ------------------------------------------------------

def pressure_law(pad, samples: int = 4096):
    """P(depth) -> pressure (Pa) of the gel, PadSpec.pressure_from_indentation tabulated at
    `samples` even steps of depth over the gel's thickness (0.7 um for 3 mm) and read by linear
    interpolation: an index, not a search, per pixel. The adapter's pressure -> indentation step
    (PadSpec.indentation_from_pressure, its inverse) then gives the depth back."""
    t = pad.thickness_m
    grid = np.linspace(0.0, t, samples + 1)
    table = np.asarray(pad.pressure_from_indentation(grid), float)
    table = table.astype(np.float32)  # pressures to 7 digits; float32 halves the memory traffic
    step = np.diff(table)
    scale, top = np.float32(samples / t), np.float32(samples - 1e-3)

    def law(depth):
        x = np.clip(np.asarray(depth, np.float32) * scale, np.float32(0.0), top)
        i = x.astype(np.int32)
        return table[i] + (x - i) * step[i]

    return law


def _offset_for_force(depth, law, force_n, pixel_area_m2, thickness_m) -> float:
    """The c with sum P(depth + c) pixel_area = force_n, solved on a histogram of depth."""
    deepest = float(depth.max())
    lo_depth = deepest - thickness_m  # no offset in range brings shallower pixels into contact
    near = depth[depth > lo_depth]
    width = thickness_m / _BINS
    counts = np.bincount(((near - lo_depth) / width).astype(np.intp).clip(0, _BINS - 1), minlength=_BINS)
    centres = lo_depth + (np.arange(_BINS) + 0.5) * width
    used = counts > 0
    counts, centres = counts[used], centres[used]

    def force(c):
        return float(counts @ law(np.maximum(centres + c, 0.0))) * pixel_area_m2

    lo, hi = -deepest, thickness_m - deepest  # zero load .. the deepest pixel at full depth
    f_lo, f_hi = -force_n, force(hi) - force_n
    if f_hi <= 0:
        return hi
    # Regula falsi with the Illinois modification: the load is monotone and nearly piecewise
    # quadratic in c, so this brackets to 1e-6 of the load in about ten evaluations.
    side = 0
    for _ in range(_ITERATIONS):
        c = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        f = force(c) - force_n
        if abs(f) <= 1e-6 * force_n:
            return c
        if f > 0:
            hi, f_hi = c, f
            f_lo = 0.5 * f_lo if side == -1 else f_lo
            side = -1
        else:
            lo, f_lo = c, f
            f_hi = 0.5 * f_hi if side == 1 else f_hi
            side = 1
    return c


def surface_load(p_SV, pressure, triangles) -> float:
    """Integral of Drake's pressure over the surface's projection on the face (newtons): per
    triangle the pressure is linear, so its mean times the projected area is exact."""
    a, b, c = (p_SV[triangles[:, k], :2] for k in range(3))
    area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]))
    return abs(float(area @ pressure[triangles].mean(axis=1)))


class TactileGeometry:
    """Smooth imprints of the pieces that have a smooth description.

    smooth: {GeometryId: Primitive-like (kind, dims, X = 4 x 4 pose in its body's frame)}.
    pixel_m = (size along x_S, along y_S), shape = (H, W) of the pressure map."""

    def __init__(self, plant, smooth: dict, pad, pixel_m, shape):
        body_of = {}
        for i in range(plant.num_bodies()):
            for geometry_id in plant.GetCollisionGeometriesForBody(plant.get_body(BodyIndex(i))):
                body_of[geometry_id] = i
        self._pieces = {}
        for geometry_id, prim in smooth.items():
            if geometry_id not in body_of:
                raise ValueError(f"smooth geometry {geometry_id} is not a collision geometry of the plant")
            if prim.kind in SMOOTH_KINDS:
                self._pieces[geometry_id] = (prim, body_of[geometry_id])
        self._law = pressure_law(pad)
        self._thickness = pad.thickness_m
        self._pixel = pixel_m
        self._shape = shape
        h, w = shape
        # float32 pixel grid: positions of a few cm to 3 nm, depths well under a micrometre.
        self._x = ((np.arange(w) + 0.5) * pixel_m[0] - 0.5 * pad.face_length_m).astype(np.float32)
        self._y = ((np.arange(h) + 0.5) * pixel_m[1] - 0.5 * pad.face_width_m).astype(np.float32)

    def __contains__(self, geometry_id) -> bool:
        return geometry_id in self._pieces

    def penetration(self, geometry_id, poses, X_WS, box):
        """(depth (rows, cols), entry z_S) of the smooth surface below the face over the pixel
        box (row0, row1, col0, col1); depth is -inf where the ray misses the primitive."""
        prim, body_index = self._pieces[geometry_id]
        X_SP = (X_WS.inverse() @ poses[body_index]).GetAsMatrix4() @ prim.X
        R_PS, p_SP = X_SP[:3, :3].T, X_SP[:3, 3]
        r0, r1, c0, c1 = box
        # Pixel origins (x, y, 0) in the primitive's frame, o = R_PS (p - p_SP), by broadcasting
        # a row of x against a column of y: no (N, 3) arrays.
        x, y = self._x[None, c0:c1], self._y[r0:r1, None]
        base = -R_PS @ p_SP
        o = tuple(float(base[i]) + float(R_PS[i, 0]) * x + float(R_PS[i, 1]) * y for i in range(3))
        entry = ray_entry(prim.kind, prim.dims, o, R_PS[:, 2])
        return np.where(np.isnan(entry), -np.inf, -entry), entry

    def imprint(self, geometry_id, poses, X_WS, p_SV, pressure, triangles, with_z: bool):
        """(flat, values, box) as surface.rasterise returns them: the smooth piece's pressure
        (and z_S of its surface, with_z) at the pixels it presses, carrying Drake's load."""
        load = surface_load(p_SV, pressure, triangles)
        h, w = self._shape
        margin = _INITIAL_MARGIN_M
        while True:
            box = self._pixel_box(p_SV, margin)
            depth, entry = self.penetration(geometry_id, poses, X_WS, box)
            if load <= 0 or not np.isfinite(depth).any():
                return np.zeros(0, np.intp), np.zeros((0, 2 if with_z else 1)), None
            offset = _offset_for_force(depth[np.isfinite(depth)], self._law, load,
                                       self._pixel[0] * self._pixel[1], self._thickness)
            pressed = depth + offset > 0
            # Pressed pixels on an edge of the box that is not the face's: the imprint is wider
            # than the margin allowed (a facet's vertex carried the load); look wider.
            r0, r1, c0, c1 = box
            cut = ((r0 > 0 and pressed[0].any()) or (r1 < h and pressed[-1].any())
                   or (c0 > 0 and pressed[:, 0].any()) or (c1 < w and pressed[:, -1].any()))
            if not cut or box == (0, h, 0, w):
                break
            margin *= 2
        shifted = (depth + np.float32(offset)).ravel()
        inside = np.flatnonzero(shifted > 0)
        if inside.size == 0:
            return np.zeros(0, np.intp), np.zeros((0, 2 if with_z else 1)), None
        values = self._law(shifted[inside])[:, None]
        if with_z:
            values = np.hstack([values, entry.ravel()[inside][:, None]])
        rows, cols = np.divmod(inside, c1 - c0)
        flat = (rows + r0) * w + (cols + c0)
        return flat, values, (int(rows[0] + r0), int(rows[-1] + r0) + 1, int(cols.min() + c0), int(cols.max() + c0) + 1)

    def _pixel_box(self, p_SV, margin):
        h, w = self._shape
        lo, hi = p_SV[:, :2].min(axis=0) - margin, p_SV[:, :2].max(axis=0) + margin
        c0, c1 = np.searchsorted(self._x, [lo[0], hi[0]])
        r0, r1 = np.searchsorted(self._y, [lo[1], hi[1]])
        return int(r0), int(min(r1, h)), int(c0), int(min(c1, w))
