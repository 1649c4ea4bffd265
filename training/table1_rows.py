"""Table 1's rows, in order: every network of the registry (drake_grasp/variants.py NETWORKS,
in its order), then the rows that are not networks (SCRIPTED); and the groups that the paired
comparisons (training/table1_results.py) and the study's summary read the sensor rows by.

Read from the registry on every call, so that a network added to it is a row with no edit here.
Vision's ceiling (training/ceiling.py) is not a row but a reference beside them.
"""

from drake_grasp.variants import CAMERA, GROUPS, NETWORKS, TOUCH, of_group
from training import ceiling, depth_geometry

CHANCE = "chance"
SVM = "indentation_svm"
SCRIPTED = (  # (label, key, group or None) of the rows that are not networks
    ("Indentation features", SVM, TOUCH),
    (depth_geometry.LABEL, depth_geometry.KEY, CAMERA),  # not in the paper: a scripted depth pipeline (issue 28)
    ("Chance", CHANCE, None),
)
CEILING = ceiling.ROWS[0][1]  # the camera-visible ground truth, which camera rows are read against
REFERENCE_KEYS = tuple(key for _, key, _ in ceiling.ROWS)


def rows() -> tuple:
    """(label, key) of every Table 1 row: the networks, then SCRIPTED."""
    return (tuple((variant.label, key) for key, variant in NETWORKS.items())
            + tuple((label, key) for label, key, _ in SCRIPTED))


def networks() -> tuple:
    """The keys of the rows that are trained networks."""
    return tuple(NETWORKS)


def group_keys(group: str) -> tuple:
    """The rows of `group` (drake_grasp/variants.py GROUPS): its networks, then its scripted rows."""
    return of_group(group) + tuple(key for _, key, row_group in SCRIPTED if row_group == group)


def touch_keys() -> tuple:
    """Rows that read a GelSight (touch + vision among them: the paper's question is what touch adds)."""
    return group_keys(TOUCH)


def camera_keys() -> tuple:
    """Rows that read a front camera only."""
    return group_keys(CAMERA)


def sensor_keys() -> tuple:
    """Every row that reads a sensor: the touch rows, then the camera rows."""
    return tuple(key for group in GROUPS for key in group_keys(group))
