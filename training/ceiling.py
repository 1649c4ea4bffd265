"""Vision's ceiling (issue 15): how well a simple model does on the simulator's ground truth of
what a camera could see, with and without the grip force that only touch perceives.

Not a sensor and not a network: it reads the simulator's truth, so its rows in Table 1 are an
upper reference for the camera rows (what the vision networks could reach if they recovered
these quantities perfectly), never a result to set beside the paper's. Per trial:

    along_m, across_m   the grasp centre's offset from the object's origin in the gripper frame:
                        along the finger stroke x_G (at yaw phi, motion.top_down_rotation) and
                        across it (theta x, y minus object_xy_true, the object's true position at Ta)
    height_m            grasp height above the table (theta z - rig.TABLE_TOP_Z; objects rest on it)
    height_fraction     height_m over the object's height (its size_m z)
    cos2_rel, sin2_rel  the jaw's angle to the object's yaw, phi - yaw, doubled (a parallel jaw
                        is the same grasp turned by pi)
    jaw_width_m         the object's extent along the stroke, as an ellipse of its x, y sizes
                        seen at phi - yaw (exact for cylinders and ellipsoids, between the sides
                        for a box): whether the object fits between the fingers
    size_x_m, size_y_m, size_z_m   the catalog's bounding box of the object
    material_<name>     one-hot over the materials of the dataset's objects (object_json; training
                        reads no catalog), sorted by name
    force_n             the commanded grip force F (theta's last entry): the "+ grip force" row only

The yaw is the placement's (rig.collection_placement, recomputed from the manifest's seed, as
placed, before the object settles); a dataset without a collection seed (synthetic data) gets no
yaw features. A dataset without theta or the object's position (the imported real data) gets no
reference rows at all. The model is scikit-learn's random forest with its defaults and the
evaluation seed: a simple learner that needs no scaling and finds thresholds (an offset that
misses, a width that does not fit) a linear model cannot.
"""

import json

import numpy as np
from sklearn.dummy import DummyClassifier
from sklearn.ensemble import RandomForestClassifier

from drake_grasp import rig

ROWS = (  # (label, key, uses the grip force)
    ("Camera-visible ground truth (ceiling)", "camera_truth", False),
    ("Camera-visible ground truth + grip force", "camera_truth_force", True),
)
NOTE = ("Reference rows, not sensors: a random forest on the simulator's true gripper offset, height "
        "and angle relative to the object, its size and material (training/ceiling.py); read the camera "
        "rows against the first, and the second for what the grip force adds.")


def _object_size(properties: dict) -> np.ndarray:
    size = np.asarray(properties.get("size_m", np.nan), float)
    return np.broadcast_to(size, 3).astype(float) if size.ndim == 0 else size.reshape(3)  # scalar: a cube


def visible_truth(store, trials) -> tuple[np.ndarray, list] | None:
    """((len(trials), k) features, their names; force_n last) for dataset indices `trials`, or
    None when the dataset does not record the grasp parameters and the object's position."""
    trials = np.asarray(trials, dtype=np.int64)
    theta, xy = store.column("theta")[trials], store.column("object_xy_true")[trials]
    if len(trials) == 0 or not (np.isfinite(theta).all() and np.isfinite(xy).all()):
        return None
    properties = [json.loads(text) for text in store.column("object_json")[trials]]
    phi = theta[:, 3]
    offset = theta[:, :2] - xy
    along = offset[:, 0] * np.cos(phi) + offset[:, 1] * np.sin(phi)
    across = -offset[:, 0] * np.sin(phi) + offset[:, 1] * np.cos(phi)
    size = np.array([_object_size(p) for p in properties])
    height = theta[:, 2] - rig.TABLE_TOP_Z
    columns = {"along_m": along, "across_m": across, "height_m": height, "height_fraction": height / size[:, 2]}
    seed = store.manifest.get("seed")  # a collection's (runner.py); synthetic data has none
    if seed is not None:
        yaw = np.array([rig.collection_placement(seed, int(i))[2] for i in store.column("trial_index")[trials]])
        relative = phi - yaw
        columns |= {"cos2_rel": np.cos(2 * relative), "sin2_rel": np.sin(2 * relative),
                    "jaw_width_m": np.hypot(size[:, 0] * np.cos(relative), size[:, 1] * np.sin(relative))}
    columns |= {"size_x_m": size[:, 0], "size_y_m": size[:, 1], "size_z_m": size[:, 2]}
    material = np.array([p.get("material", "") for p in properties])
    columns |= {f"material_{name}": (material == name).astype(float) for name in sorted(set(material) - {""})}
    columns["force_n"] = theta[:, 4]
    return np.column_stack(list(columns.values())), list(columns)


def fit(features: np.ndarray, labels: np.ndarray, *, seed: int):
    """A fitted random forest (scikit-learn defaults, `seed`); `predict` gives 0/1."""
    labels = labels.astype(int)
    if len(np.unique(labels)) < 2:  # one class only: predict it
        return DummyClassifier(strategy="most_frequent").fit(features, labels)
    return RandomForestClassifier(random_state=seed, n_jobs=1).fit(features, labels)


def split_predictions(features: np.ndarray, labels: np.ndarray, train: np.ndarray, test: np.ndarray, *,
                      seed: int) -> dict:
    """{row key: (len(test),) predicted 0/1} of both rows for one split; train and test index the
    feature rows."""
    result = {}
    for _, key, with_force in ROWS:
        x = features if with_force else features[:, :-1]  # force_n is the last column
        result[key] = fit(x[train], labels[train], seed=seed).predict(x[test]).astype(int)
    return result


def split_accuracies(features: np.ndarray, labels: np.ndarray, train: np.ndarray, test: np.ndarray, *,
                     seed: int) -> dict:
    """{row key: test accuracy} of both rows for one split; train and test index the feature rows."""
    truth = labels[test].astype(int)
    return {key: float((predicted == truth).mean())
            for key, predicted in split_predictions(features, labels, train, test, seed=seed).items()}
