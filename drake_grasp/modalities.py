"""The modality registry: every signal a trial records and a model may read, in one place.

A modality has a name (the dataset's group, "rgb" -> "rgb/ta", "rgb/tb", ...; a model variant's
input; the classifier's input port), a kind that says what its values are and how a network reads
them, the scenario sensor it comes from and the station port that carries it, and the moments the
dataset stores. The station, the classifier, the data-collection trial, the dataset writer and
reader, the model variants and the scorer all read this table; nothing else names a modality.

Kinds:
- "color": (H, W, 3) uint8, a camera's colour image; a network sees it at Ta and Tb.
- "depth": (H, W) float32 metres (0: out of range); a network sees it at Ta and Tb.
- "tactile": (H, W, 3) uint8, a GelSight image; a network sees the difference Tb - Ta.
- "pressure": (H, W) float32 Pa, a GelSight pad's contact pressure (recorded, not a model input).
- "pose": the grasp frame at Tb, [x, y, z (m), qw, qx, qy, qz] (the dataset's gripper_pose_tb).
- "adjustment": a regrasp's change of the grasp, [dx, dy, dz (m), dphi (rad), dF (N)] in the gripper
  frame (drake_grasp/adjustments.py; the dataset's regrasp_adjustment, absent -> no change). It is
  not sensed: an action-conditioned model reads it beside the Tb observation (issue 32).

Adding a sensor: add its camera (or GelSight pad) to the scenario (`Scenario.cameras`,
`Scenario.gelsights`) and one `Modality` here (or `register` it before the world is built); a
model variant that lists the new name then reads it (drake_grasp/variants.py NETWORKS). This module
imports nothing from pydrake or torch: the dataset and training packages read it.
"""

import dataclasses as dc

KINDS = ("color", "depth", "tactile", "pressure", "pose", "adjustment")
VECTOR_KINDS = ("pose", "adjustment")  # what a network reads as a vector, not an image
IMAGE_KINDS = ("color", "depth", "tactile")  # what a network reads as images
SNAPSHOTS = ("ta", "tb", "tc")  # the paper's moments: before, during (closed, before the lift), after
POSE_KEY = "gripper_pose_tb"  # where the dataset keeps the pose modality
ADJUSTMENT_KEY = "regrasp_adjustment"  # where a regrasp dataset keeps the adjustment (absent: none)
VECTOR_KEYS = {"pose": POSE_KEY, "adjustment": ADJUSTMENT_KEY}
VECTOR_WIDTHS = {"pose": 7, "adjustment": 5}


@dc.dataclass(frozen=True)
class Modality:
    """One recorded signal (module docstring): what it is, where it comes from, what is stored."""

    name: str
    kind: str
    sensor: str = ""  # the scenario's camera or GelSight pad it comes from ("" for the pose)
    station_port: str = ""  # the station's output port that carries it
    snapshots: tuple = SNAPSHOTS  # moments the dataset stores
    # Front cameras are cropped to the workspace box (training/transforms.py crop_box, the camera
    # geometry in training/config.py); other images are used whole.
    table_crop: bool = False

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"modality {self.name!r}: kind must be one of {KINDS}, got {self.kind!r}")
        unknown = set(self.snapshots) - set(SNAPSHOTS)
        if unknown:
            raise ValueError(f"modality {self.name!r}: unknown snapshots {sorted(unknown)} (known: {SNAPSHOTS})")

    @property
    def is_image(self) -> bool:
        return self.kind in IMAGE_KINDS or self.kind == "pressure"

    @property
    def is_vector(self) -> bool:
        return self.kind in VECTOR_KINDS

    @property
    def model_input(self) -> bool:
        return self.kind != "pressure"

    @property
    def input_port(self) -> str:
        """The classifier's input port for this modality."""
        if self.kind == "adjustment":
            return ""  # not sensed: an action-conditioned scorer is given it (classifier.py)
        return "body_poses" if self.kind == "pose" else f"{self.name}_image"

    def keys(self) -> tuple:
        """The dataset keys holding it ("rgb/ta", ...; the pose's one column)."""
        if self.is_vector:
            return (VECTOR_KEYS[self.kind],)
        return tuple(f"{self.name}/{moment}" for moment in self.snapshots)

    @property
    def dtype(self) -> str:
        return "uint8" if self.kind in ("color", "tactile") else "float32"


def _builtin() -> dict:
    entries = [
        Modality("rgb", "color", sensor="kinect_color", station_port="kinect_color.rgb_image", table_crop=True),
        Modality("depth", "depth", sensor="kinect_depth", station_port="kinect_depth.depth_image", table_crop=True),
    ]
    for side in ("left", "right"):
        entries.append(Modality(f"gelsight_{side}", "tactile", sensor=f"gelsight_{side}",
                                station_port=f"gelsight_{side}.rgb_image"))
    for side in ("left", "right"):
        entries.append(Modality(f"pressure_{side}", "pressure", sensor=f"gelsight_{side}",
                                station_port=f"gelsight_{side}.pressure_map", snapshots=("tb",)))
    entries.append(Modality("pose", "pose", station_port="body_poses"))
    entries.append(Modality("adjustment", "adjustment", snapshots=("tb",)))
    return {entry.name: entry for entry in entries}


MODALITIES = _builtin()


def register(modality: Modality) -> Modality:
    """Adds (or replaces) a modality. Worker processes import this module afresh: a modality
    a collection's workers must record belongs in `_builtin` (or a module they import)."""
    MODALITIES[modality.name] = modality
    return modality


def get(name: str) -> Modality:
    if name not in MODALITIES:
        raise ValueError(f"unknown modality {name!r} (known: {', '.join(MODALITIES)})")
    return MODALITIES[name]


def recorded(sensors) -> list:
    """The modalities a rig with these sensor names records (their sensor is present), in
    registry order; the pose is always recorded."""
    sensors = set(sensors)
    return [m for m in MODALITIES.values() if m.kind == "pose" or (m.sensor and m.sensor in sensors)]


def of_kind(kind: str) -> list:
    return [m for m in MODALITIES.values() if m.kind == kind]
