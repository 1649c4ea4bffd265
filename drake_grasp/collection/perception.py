"""The paper's hand-engineered perception: a rough vertical cylinder fitted to the depth image.

Depth pixels are back-projected to the world, the table plane and everything outside the
workspace are removed, and what remains (the object's visible front and top) gives a
cylinder: its centre, radius and top. The camera sees the object from the front (+x side), so
the centre is placed one radius behind the visible front face. It is deliberately rough: the
data-collection baseline's grasps inherit its errors, which the study measures (`centre_error`).
"""

import dataclasses as dc

import numpy as np

# Points lower than this above the table are the table (depth noise, contact patch).
TABLE_MARGIN_M = 0.004
# Where objects are placed (the paper's workspace, x 0.45-0.65, y -0.25..0.25, with margin).
WORKSPACE_X = (0.35, 0.80)
WORKSPACE_Y = (-0.35, 0.35)
MIN_POINTS = 5


@dc.dataclass(frozen=True)
class CylinderFit:
    x: float  # centre, world m
    y: float
    radius: float  # m
    top_z: float  # m above the table
    n_points: int

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.radius, self.top_z])


def depth_to_points(depth: np.ndarray, intrinsics, X_WC) -> np.ndarray:
    """World points (N, 3) of the valid pixels of a depth image (H, W) in metres.

    `intrinsics` is a Drake CameraInfo; pixel (u, v) spans [u, u+1) x [v, v+1)."""
    depth = np.asarray(depth, dtype=float).reshape(depth.shape[0], depth.shape[1])
    v, u = np.nonzero(np.isfinite(depth) & (depth > 0))
    z = depth[v, u]
    p_C = np.stack([(u + 0.5 - intrinsics.center_x()) / intrinsics.focal_x() * z,
                    (v + 0.5 - intrinsics.center_y()) / intrinsics.focal_y() * z, z])
    return (X_WC.rotation().matrix() @ p_C).T + X_WC.translation()


def fit_cylinder(points_W: np.ndarray, *, table_z: float = 0.0) -> CylinderFit:
    """Raises ValueError when no object is seen in the workspace."""
    p = points_W
    keep = ((p[:, 2] > table_z + TABLE_MARGIN_M) & (p[:, 0] > WORKSPACE_X[0]) & (p[:, 0] < WORKSPACE_X[1])
            & (p[:, 1] > WORKSPACE_Y[0]) & (p[:, 1] < WORKSPACE_Y[1]))
    p = p[keep]
    if len(p) < MIN_POINTS:
        raise ValueError(f"cylinder fit: no object seen in the workspace ({len(p)} points above the table)")
    # Robust extents: percentiles, so a stray pixel at a silhouette edge cannot inflate them.
    y_low, y_high = np.percentile(p[:, 1], [2, 98])
    radius = max(0.5 * (y_high - y_low), 0.005)
    x_front = np.percentile(p[:, 0], 98)
    top_z = float(np.percentile(p[:, 2], 98)) - table_z
    return CylinderFit(x=float(x_front - radius), y=float(0.5 * (y_low + y_high)), radius=float(radius),
                       top_z=top_z, n_points=int(len(p)))
