"""Values onto configuration dataclasses (training/config.py): a YAML file's mapping or a
`--set key=value` override, merged field by field and coerced to each field's type. Every
error names the key, as the file or the command line spells it.
"""

import dataclasses as dc
import typing

import yaml


def merge(target, values: dict, where: str):
    """A copy of dataclass `target` with `values` (a nested dict) applied; unknown keys raise."""
    if not isinstance(values, dict):
        raise ValueError(f"config {where or 'file'}: expected a mapping, got {values!r}")
    fields = {f.name: f for f in dc.fields(target)}
    changes = {}
    for key, value in values.items():
        path = f"{where}.{key}" if where else key
        if key not in fields:
            raise ValueError(f"config: unknown key {path!r} (known: {', '.join(fields)})")
        current = getattr(target, key)
        if dc.is_dataclass(current):
            changes[key] = merge(current, value, path)
        else:
            changes[key] = _coerce(current, value, path, fields[key].type)
    return dc.replace(target, **changes)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _coerce(current, value, path, declared=None):
    optional = type(None) in typing.get_args(declared)
    if value is None:
        if optional:
            return None
        raise ValueError(f"config {path}: expected a value, got null")
    if isinstance(current, list) or (current is None and list in typing.get_args(declared)):
        if not isinstance(value, list) or not all(_is_number(v) for v in value):
            raise ValueError(f"config {path}: expected a list of numbers, got {value!r}")
        return value
    if current is None:
        return value
    if isinstance(current, bool):
        if isinstance(value, str):
            if value.lower() in ("true", "1", "yes"):
                return True
            if value.lower() in ("false", "0", "no"):
                return False
        if isinstance(value, bool):
            return value
        raise ValueError(f"config {path}: expected true/false, got {value!r}")
    if isinstance(current, int) and isinstance(value, float) and not value.is_integer():
        raise ValueError(f"config {path}: expected an integer, got {value!r}")
    if isinstance(current, (int, float)) and isinstance(value, (list, dict, bool)):
        raise ValueError(f"config {path}: expected {type(current).__name__}, got {value!r}")
    try:
        return type(current)(value)
    except (TypeError, ValueError):
        raise ValueError(f"config {path}: expected {type(current).__name__}, got {value!r}") from None


def read_yaml(text: str, where: str):
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ValueError(f"{where}: not valid YAML ({str(error).splitlines()[0]})") from None


def parse_override(text: str) -> dict:
    """'train.epochs=2' -> {"train": {"epochs": 2}} (the value parsed as YAML)."""
    if "=" not in text:
        raise ValueError(f"--set expects key=value, got {text!r}")
    key, raw = text.split("=", 1)
    value = read_yaml(raw, f"--set {text!r}")
    for part in reversed(key.strip().split(".")):
        value = {part: value}
    return value
