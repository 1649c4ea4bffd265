"""Checks of loaded configuration values that name the field at fault.

pydrake's yaml_load_typed names unknown keys and most type mismatches, but a word where a number
goes ("could not convert string to float: 'fast'"), a number where a list goes ("'int' object
is not iterable") or a scalar where a mapping goes (an AssertionError) reach the user without
the field's name. `check_yaml_kinds` walks the YAML against the defaults first and names it;
`first_non_finite` finds a NaN or infinity anywhere in a loaded scenario. `check_run_plan` checks
what a collection's and an evaluation's plans share, naming the command-line option at fault.

Both walk the defaults by duck typing: dataclasses, pydrake's serialisable structs (their
`__fields__`), dicts of named entries (cameras, gelsights), lists and arrays.
"""

import dataclasses as dc
import math

import yaml


def _field_names(value) -> list | None:
    if dc.is_dataclass(value) and not isinstance(value, type):
        return [f.name for f in dc.fields(value)]
    fields = getattr(type(value), "__fields__", None)
    return [f.name for f in fields] if isinstance(fields, tuple) else None


def first_non_finite(value, path: str = "") -> str:
    """The path of the first NaN or infinite number in `value`, or "" when there is none."""
    if isinstance(value, float):
        return "" if math.isfinite(value) else path or "value"
    names = _field_names(value)
    if names is not None:
        prefix = f"{path}." if path else ""
        return next((p for name in names if (p := first_non_finite(getattr(value, name), prefix + name))), "")
    if isinstance(value, dict):
        return next((p for key, item in value.items() if (p := first_non_finite(item, f"{path}.{key}"))), "")
    if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
        items = value.tolist() if hasattr(value, "tolist") else value
        items = items if isinstance(items, list) else [items]
        return next((p for k, item in enumerate(items) if (p := first_non_finite(item, f"{path}[{k}]"))), "")
    return ""


class _Tagged:
    """A YAML node with a tag (!FovDegrees, !Rpy): the variant it selects is pydrake's to check."""


class _Loader(yaml.SafeLoader):
    pass


_Loader.add_multi_constructor("!", lambda loader, suffix, node: _Tagged())


def parse_yaml(text: str, where: str):
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 (a SafeLoader that ignores Drake's tags)
    except yaml.YAMLError as error:
        raise ValueError(f"{where}: not valid YAML ({str(error).splitlines()[0]})") from None


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _kind_error(where: str, path: str, expected: str, value) -> ValueError:
    return ValueError(f"{where}: {path} must be {expected}, got {value!r}")


def check_yaml_kinds(node, default, where: str, path: str = "", entry_default=None) -> None:
    """Raises ValueError naming the first value in `node` (parsed YAML) whose kind differs from
    its default's: a mapping for a struct, a number for a number, a list for a list. Unknown
    keys and tagged variants are left to pydrake, which names them. `entry_default`: for a dict
    of named entries, a default entry (an entry the defaults do not have is checked against it)."""
    if isinstance(node, _Tagged) or default is None:
        return
    names = _field_names(default)
    if names is not None or isinstance(default, dict):
        if not isinstance(node, dict):
            raise _kind_error(where, path or "the file", "a mapping", node)
        for key, value in node.items():
            child = f"{path}.{key}" if path else str(key)
            if isinstance(default, dict):
                entry = default.get(key, entry_default)
                check_yaml_kinds(value, entry, where, child)
            elif key in names:
                check_yaml_kinds(value, getattr(default, key), where, child, _entry_default(default, key))
        return
    if isinstance(default, bool):
        if not isinstance(node, bool):
            raise _kind_error(where, path, "true or false", node)
    elif isinstance(default, int):
        if not isinstance(node, int) or isinstance(node, bool):
            raise _kind_error(where, path, "an integer", node)
    elif isinstance(default, float):
        if not _is_number(node):
            raise _kind_error(where, path, "a number", node)
    elif isinstance(default, str):
        if not isinstance(node, str):
            raise _kind_error(where, path, "a string", node)
    elif isinstance(default, list) or hasattr(default, "tolist"):
        items = default.tolist() if hasattr(default, "tolist") else default
        if not isinstance(node, list):
            raise _kind_error(where, path, "a list", node)
        if items and all(_is_number(v) for v in items) and not all(_is_number(v) for v in node):
            raise _kind_error(where, path, "a list of numbers", node)


def _entry_default(struct, key):
    """A default entry for the dict field `key` of `struct` (its first entry), if it is one."""
    value = getattr(struct, key)
    if isinstance(value, dict) and value:
        return next(iter(value.values()))
    return None


def check_run_plan(counts: dict, seed: int, object_ids, what: str) -> None:
    """A run's plan: every count ({option name: value}) positive, the seed non-negative, and at
    least one object to `what` on."""
    for option, value in counts.items():
        if value <= 0:
            raise ValueError(f"--{option} must be positive, got {value}")
    if seed < 0:
        raise ValueError(f"--seed must be non-negative, got {seed}")
    if not object_ids:
        raise ValueError(f"no objects to {what} on")
