"""The depth-geometry row (issue 28): what a classic depth pipeline recovers of a grasp, scripted
rather than learned, so the learned depth and camera rows can be read against it.

The data-collection planner already fits a cylinder to the front depth image at Ta
(drake_grasp/collection/perception.py; the dataset's `cylinder_fit`, [x, y, radius, top z]) and
draws the grasp theta about it (drake_grasp/collection/planner.py). This row's features are the
proposal measured against that fit, everything a robot holding the depth image and its own
command knows, nothing of the simulator's truth:

    along_m, across_m   theta's x, y offset from the fitted axis in the gripper frame: along
                        the finger stroke (at yaw phi) and across it
    fit_width_m         the fitted diameter, 2 radius
    height_m            the grasp height above the table (theta z - rig.TABLE_TOP_Z)
    fit_top_m           the fitted top above the table
    height_fraction     height_m over fit_top_m

The learner is the ceiling's (training/ceiling.py `fit`: a random forest with scikit-learn's
defaults and the evaluation seed), so the two rows differ only in what they read: the ceiling
the simulator's truth, this row the depth camera's fit. The grip force is left out, as from the
ceiling's first row and from every camera network. The opening the planner commands is a
function of the fitted diameter alone (planner.py), so it adds nothing a forest on the diameter
lacks, and is not a feature.
"""

import numpy as np

from drake_grasp import rig

KEY = "depth_geometry"
LABEL = "Depth geometry (cylinder fit, random forest)"
FEATURES = ("along_m", "across_m", "fit_width_m", "height_m", "fit_top_m", "height_fraction")


def fit_features(store, trials) -> np.ndarray | None:
    """(len(trials), len(FEATURES)) for dataset indices `trials`, or None when the dataset does
    not record the grasp parameters and the cylinder fit (the imported real data)."""
    trials = np.asarray(trials, dtype=np.int64)
    if len(trials) == 0 or not store.has("cylinder_fit"):
        return None
    theta, fit = store.column("theta")[trials], store.column("cylinder_fit")[trials]
    if not (np.isfinite(theta).all() and np.isfinite(fit).all()):
        return None
    return geometry(theta, fit)


def geometry(theta: np.ndarray, fit: np.ndarray) -> np.ndarray:
    """FEATURES of grasps theta (N, 5) [x, y, z, phi, F] against cylinder fits (N, 4) [x, y, radius, top z]."""
    phi = theta[:, 3]
    dx, dy = theta[:, 0] - fit[:, 0], theta[:, 1] - fit[:, 1]
    along = dx * np.cos(phi) + dy * np.sin(phi)
    across = -dx * np.sin(phi) + dy * np.cos(phi)
    width = 2.0 * fit[:, 2]
    height, top = theta[:, 2] - rig.TABLE_TOP_Z, fit[:, 3] - rig.TABLE_TOP_Z
    fraction = np.divide(height, top, out=np.zeros_like(height), where=top > 0)
    return np.column_stack([along, across, width, height, top, fraction])
