"""A GelSight sensor as a file: the OpticsConfig fields in YAML, each with its unit in a comment.

Written by `drake-grasp gelsight calibrate` and read wherever a sensor is selected by name or by
file (drake_grasp/sensor_models.py). The file is data: it is parsed with a safe loader, its keys
must be OpticsConfig's and its values of the kinds OpticsConfig's defaults have.
"""

import dataclasses
import inspect
from pathlib import Path

import yaml

from drake_grasp import sensor_models
from drake_grasp.config_checks import check_yaml_kinds, first_non_finite, parse_yaml
from drake_grasp.gelsight import optics as optics_module
from drake_grasp.gelsight.optics import OpticsConfig


def _field_comments() -> dict:
    """{field: its comment in optics.py (on its line, or the comment lines just above it)}: the
    units live there, once."""
    names = {f.name for f in dataclasses.fields(OpticsConfig)}
    comments, above, in_header = {}, [], False
    for line in inspect.getsource(optics_module).splitlines():
        stripped = line.strip()
        if stripped.startswith("#"):
            text = stripped.lstrip("# ")
            # Section headers ("# --- LEDs ---", maybe over two lines) are not a field's comment.
            in_header = text.startswith("---") or (in_header and not above)
            if in_header:
                in_header = not text.endswith("---")
            else:
                above.append(text)
            continue
        head, _, comment = line.partition("#")
        name = head.strip().split(":")[0]
        if name in names and ":" in head:
            comments[name] = comment.strip() or " ".join(above)
        above = []
    return comments


def _number(value):
    if isinstance(value, float):
        return float(f"{value:.6g}")
    if isinstance(value, list):
        return [_number(v) for v in value]
    return value


def dump_sensor(optics: OpticsConfig, header_lines=()) -> str:
    """YAML text of every OpticsConfig field, with optics.py's comment (its unit) beside it."""
    comments = _field_comments()
    lines = [f"# {line}" for line in header_lines]
    for f in dataclasses.fields(OpticsConfig):
        value = yaml.safe_dump({f.name: _number(getattr(optics, f.name))}, default_flow_style=True, width=1000)
        text = value.strip()[1:-1]  # "{name: value}" -> "name: value"
        comment = comments.get(f.name)
        lines.append(f"{text}  # {comment}" if comment else text)
    return "\n".join(lines) + "\n"


def write_sensor(path, optics: OpticsConfig, header_lines=()) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dump_sensor(optics, header_lines))
    return path


def load_sensor(path) -> OpticsConfig:
    """The OpticsConfig in a sensor file; errors name the file and the field."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such sensor file")
    node = parse_yaml(path.read_text(), str(path))
    if not isinstance(node, dict):
        raise ValueError(f"{path}: a sensor file is a mapping of OpticsConfig fields")
    known = {f.name for f in dataclasses.fields(OpticsConfig)}
    unknown = sorted(set(node) - known)
    if unknown:
        raise ValueError(f"{path}: unknown sensor fields {unknown}")
    check_yaml_kinds(node, OpticsConfig(), str(path))
    optics = OpticsConfig(**node)
    bad = first_non_finite(optics)
    if bad:
        raise ValueError(f"{path}: {bad} is not a finite number")
    return optics


def sensor_optics(name: str, image_like=None) -> OpticsConfig:
    """The OpticsConfig of a named sensor (drake_grasp/sensor_models.py GELSIGHT_SENSORS) or a
    sensor file, at the image size of image_like (an OpticsConfig; default the sensor's own). It
    lives here, not in sensor_models (the pydrake-free core), because optics are the simulation's."""
    sensor_models.gelsight_sensor_version(name)  # names an unknown sensor
    named = name in sensor_models.GELSIGHT_SENSORS
    file = sensor_models.GELSIGHT_SENSORS[name][1] if named else name
    optics = OpticsConfig() if file is None else load_sensor(
        Path(__file__).parent / "sensors" / file if named else Path(file))
    return optics if image_like is None else optics.with_resolution(image_like.height_px, image_like.width_px)
