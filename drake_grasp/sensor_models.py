"""The sensor models that make a dataset's signals, each with a version: what shards record.

A trial's images are only comparable with another's if the same models made them: a network
trained on exact depth and tested on Kinect-noised depth, or on GelSight images of two gel
mechanics, measures the change of simulator, not the grasp. So every shard and manifest records
`current()`, and training and evaluation refuse to mix records that differ (`require_same`)
unless told to (`--allow-mixed-sensors`).

Bump a model's version whenever a change alters what its sensor outputs for the same scene (a
new noise model, resolution, optics or mechanics); leave it for changes that do not (speed,
refactoring). Real datasets (dataset/real.py) come from the real sensors and record none: they
are never "another version" of the simulated ones, so training on one and testing on the other
stays a deliberate transfer (train --test-data). No pydrake here: training imports this module.
"""

SENSOR_MODELS = {
    # The front colour camera: Drake's VTK renderer at rig.py's resolution and crop geometry.
    # 1: 320 x 180; 2: 640 x 360 (Kinect v2 1/3, issue 14's camera that sees the grasp).
    "color_camera": "2-640x360",
    # The front depth camera: Drake's VTK depth + the Kinect v2 noise (kinect_noise.py). 1: exact.
    # 2: the noise at 128 x 106; 3: the noise at the full 512 x 424.
    "depth_camera": "3-kinect-v2-noise-512x424",
    # The gel's mechanics: pressure field -> indentation (gelsight/pad.py, adapter.py). 1: a 3 mm
    # box (hollow past 1.5 mm), Gaussian blur; 2: the 6 mm box bonded at its mid-plane, the
    # compliant backing, the bonded-layer spreading (layer.py).
    "gelsight_mechanics": "2-bonded-layer",
    # The GelSight's image formation: lights, background, noise (gelsight/renderer.py, optics.py),
    # of the default named sensor (GELSIGHT_SENSORS below; a scenario may select another).
    "gelsight_optics": "1",
    # What the gel touches: the objects' tactile geometry. 1: the collision facets; 2: the smooth
    # generating shapes where a piece has one (gelsight/tactile_geometry.py).
    "tactile_geometry": "2-smooth-primitives",
}
# Named GelSight sensors a scenario selects (Scenario.gelsights.<name>.sensor): name -> (the
# gelsight_optics version it records, its sensor file under drake_grasp/gelsight/sensors/ or None
# for OpticsConfig's own defaults). "hand-set": the optics set by hand in gelsight/optics.py.
# "taxim-ball-4mm": fitted by `drake-grasp gelsight calibrate` to 40 real presses of a 4 mm ball
# (docs/contact-model.md, "Calibrated sensor": the data, the command, the date).
# "taxim-ball-4mm-converged": the same presses, fitted by the fit that stops on its tolerance and
# meets every held-out rule (docs/contact-model.md, "A fit that converges").
GELSIGHT_SENSORS = {
    "hand-set": ("1", None),
    "taxim-ball-4mm": ("2-calibrated-taxim-ball-4mm", "taxim_ball_4mm.yaml"),
    "taxim-ball-4mm-converged": ("3-calibrated-taxim-ball-4mm-converged", "taxim_ball_4mm_converged.yaml"),
}
DEFAULT_GELSIGHT_SENSOR = "hand-set"
assert GELSIGHT_SENSORS[DEFAULT_GELSIGHT_SENSOR][0] == SENSOR_MODELS["gelsight_optics"]
# A dataset collected before sensor models were recorded (schema_version 1).
UNRECORDED = "unrecorded (schema_version 1)"


class SensorModelMismatch(ValueError):
    """Data (or a model) made by different sensor-model versions, mixed without being allowed."""


def current(gelsight_sensors=()) -> dict:
    """The sensor models of this drake_grasp, {name: version}; gelsight_sensors: the named GelSight
    sensors a scenario uses (default: the default one)."""
    record = dict(SENSOR_MODELS)
    versions = sorted({gelsight_sensor_version(name) for name in gelsight_sensors})
    if versions:
        record["gelsight_optics"] = "+".join(versions)
    return record


def gelsight_sensor_version(name: str) -> str:
    """The gelsight_optics version a named sensor (or a sensor file, "file:<sha256 prefix>") records."""
    if name in GELSIGHT_SENSORS:
        return GELSIGHT_SENSORS[name][0]
    import hashlib
    from pathlib import Path

    path = Path(name)
    if not path.is_file():
        raise ValueError(f"unknown GelSight sensor {name!r}: expected one of {sorted(GELSIGHT_SENSORS)} or a "
                         f"sensor file (drake-grasp gelsight calibrate --out FILE)")
    return f"file:{hashlib.sha256(path.read_bytes()).hexdigest()[:12]}"


def describe(record) -> str:
    """'depth_camera 2-kinect-v2-noise, ...' or UNRECORDED."""
    if record is None:
        return UNRECORDED
    return ", ".join(f"{name} {version}" for name, version in sorted(record.items()))


def differences(a, b) -> list:
    """The models whose versions differ between two records ("name: a != b"); a missing record
    differs from any recorded one as a whole."""
    if a is None or b is None:
        return [] if a is None and b is None else [f"{describe(a)} != {describe(b)}"]
    names = sorted(set(a) | set(b))
    return [f"{name} {a.get(name, 'absent')} != {b.get(name, 'absent')}" for name in names
            if a.get(name) != b.get(name)]


def require_same(first, second, *, first_name: str, second_name: str, allow_mixed: bool = False) -> list:
    """Raises SensorModelMismatch naming both records when they differ and mixing is not allowed;
    returns the differences (empty when the records agree)."""
    different = differences(first, second)
    if different and not allow_mixed:
        raise SensorModelMismatch(
            f"{first_name} was made by sensor models [{describe(first)}] and {second_name} by "
            f"[{describe(second)}] ({'; '.join(different)}): their images are not comparable. "
            f"Use data of one version, or pass --allow-mixed-sensors to mix them anyway")
    return different
