"""Table 1's networks -> the inputs each one reads (models.py builds them), with each one's row.

The registry is drake_grasp/variants.py (the core, so that the simulation's Table 2 reads the
labels without this package): NETWORKS maps each key to its Variant (inputs, label, group) and
VARIANTS each key to its inputs. Like it, this module imports no torch, so that the command line
can offer the names as choices without importing torch (seconds) to build `drake-grasp --help`.
Adding a network is one entry in drake_grasp/variants.py NETWORKS.
"""

from drake_grasp.variants import CAMERA, GROUPS, NETWORKS, TOUCH, VARIANTS, Variant, label, of_group

__all__ = ["CAMERA", "GROUPS", "NETWORKS", "TOUCH", "VARIANTS", "Variant", "label", "of_group"]
