"""drake_grasp: a Drake rebuild of 'The Feeling of Success' (Calandra et al., CoRL 2017).

The project's packages form layers; a module imports only from its own layer and the ones it is
allowed to lean on (tests/test_architecture.py checks every import, inside functions too):

(a) core, no pydrake: this package's __init__, `paths`, `rig` (the rig's cameras, table and
    placements as plain numbers), `camera_view` (the front cameras'
    projection and the training crop box), `dataset` (the on-disk format, its reader and summaries),
    `pool`, `modalities`, `storage` (files written whole or not at all, clear errors on a full
    disk), `locking` (one writer per output folder), `stats` (the intervals, tests and verdicts
    the tables report), `variants` (the registry of Table 1's networks and the regrasp models) and
    `adjustments` (a regrasp's change of a grasp in the gripper frame). Imports nothing of the project outside (a).
(b) `training` (torch): the grasp-outcome networks. Imports (a) only, so it never loads pydrake.
(c) the simulation: every other module of drake_grasp (scenario, station, gelsight, objects,
    object_checks, collection, selection, ...) except the commands. Imports (a), never training or
    studies: a trained model reaches grasp selection through selection.scorer's small interface.
    Its parts import one another in one order, without cycles (gelsight below objects, objects
    below station, station below grasp and object_checks; the test checks it at each level of
    packages, and between the modules inside each).
(d) `studies`: experiments built from (a), (b) and (c).
(e) `drake_grasp.commands` and `drake_grasp.cli`: the command line, which may import anything
    and wires the layers together (e.g. hands training's scorer loader to selection).
"""

__version__ = "0.1.0"
