"""The network registry: every model variant of Table 1, in one place.

A variant has a key (its name on the command line, its run folder, its Table 1 row's key), the
inputs it reads (modality names, drake_grasp/modalities.py), its label (the row's name in the
paper's Table 1; Table 2 names its schemes by it) and its group, the kind of sensor its row
stands for when Table 1 and the study's summary read the rows against chance and the ceiling:

- "touch": the row reads a GelSight (touch + vision among them: the paper's question is what
  touch adds);
- "camera": the row reads a front camera only, and is read against vision's ceiling too.

Adding a network is one entry in NETWORKS: training builds it (training/models.py), Table 1
trains and tests it as a row after the others (training/table1_rows.py), Table 2 and the report
print its label. It lives in the core and imports nothing of the project, so that the
simulation's Table 2 reads the labels without the training package and the command line offers
the keys as choices without importing torch; training/variants.py gives the training package the
same names. Processes that Table 1 spawns to train side by side import this module afresh: an
entry added at run time (a test's) is seen by runs in the process that added it only.
"""

import dataclasses as dc
from collections.abc import Mapping

TOUCH = "touch"
CAMERA = "camera"
GROUPS = (TOUCH, CAMERA)  # in the order Table 1 compares its rows with chance


@dc.dataclass(frozen=True)
class Variant:
    """One network of Table 1 (module docstring)."""

    inputs: tuple  # modality names it reads
    label: str  # its Table 1 row's name (the paper's)
    group: str  # one of GROUPS

    def __post_init__(self):
        if self.group not in GROUPS:
            raise ValueError(f"variant {self.label!r}: group must be one of {GROUPS}, got {self.group!r}")


NETWORKS = {  # in Table 1's order
    "tactile_vision": Variant(("rgb", "gelsight_left", "gelsight_right"), "Tactile + vision", TOUCH),
    "vision": Variant(("rgb",), "Vision only", CAMERA),
    "vision_pose": Variant(("rgb", "pose"), "Vision + gripper pose", CAMERA),
    "depth": Variant(("depth",), "Depth", CAMERA),
    "tactile": Variant(("gelsight_left", "gelsight_right"), "Tactile (both)", TOUCH),
    "tactile_left": Variant(("gelsight_left",), "Tactile (GelSight L)", TOUCH),
    "tactile_right": Variant(("gelsight_right",), "Tactile (GelSight R)", TOUCH),
}


# The action-conditioned outcome models of regrasping (issue 32; Calandra et al., "More Than a
# Feeling", RA-L 2018): the Tb observation of the current grasp and a candidate adjustment of it
# (drake_grasp/adjustments.py) -> the adjusted grasp's success. Not Table 1 rows: they are trained
# on regrasp trials (training/regrasp.py) and compared in the loop (the regrasp table), with the
# touch-only, vision-only and fused inputs the 2018 paper compared.
REGRASP_NETWORKS = {
    "regrasp_tactile_vision": Variant(("rgb", "gelsight_left", "gelsight_right", "adjustment"),
                                      "Regrasp: tactile + vision", TOUCH),
    "regrasp_tactile": Variant(("gelsight_left", "gelsight_right", "adjustment"), "Regrasp: tactile", TOUCH),
    "regrasp_vision": Variant(("rgb", "adjustment"), "Regrasp: vision", CAMERA),
}


def network(key: str) -> Variant:
    """Any network the project builds: a Table 1 row's or a regrasp model's."""
    if key in NETWORKS:
        return NETWORKS[key]
    if key in REGRASP_NETWORKS:
        return REGRASP_NETWORKS[key]
    raise ValueError(f"unknown model {key!r} (known: {', '.join([*NETWORKS, *REGRASP_NETWORKS])})")


def inputs_of(key: str) -> tuple:
    """The modalities network `key` reads (network())."""
    return network(key).inputs


class _Inputs(Mapping):
    """key -> inputs of every network in NETWORKS, read from it on every access (so an entry
    added to NETWORKS, a test's among them, is seen by every reader of VARIANTS)."""

    def __getitem__(self, key: str) -> tuple:
        return NETWORKS[key].inputs

    def __iter__(self):
        return iter(NETWORKS)

    def __len__(self) -> int:
        return len(NETWORKS)

    def __repr__(self) -> str:
        return repr(dict(self))


VARIANTS = _Inputs()


def label(key: str) -> str:
    """A network's Table 1 row name (a regrasp model's label); a key the registries do not know
    is its own name."""
    known = {**NETWORKS, **REGRASP_NETWORKS}
    return known[key].label if key in known else key


def of_group(group: str) -> tuple:
    """The keys of the networks in `group`, in Table 1's order."""
    return tuple(key for key, variant in NETWORKS.items() if variant.group == group)
