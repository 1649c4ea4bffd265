"""The code's shape (small modules, functions that read as named steps): no function over
MAX_FUNCTION_LINES and no module over MAX_FILE_LINES in the packages users import (drake_grasp/ and
training/; benchmarks and studies are scripts and are not held to it)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("drake_grasp", "training")
MAX_FUNCTION_LINES = 60  # a function longer than a screen no longer reads as one step
MAX_FILE_LINES = 420


def _sources():
    return [path for package in PACKAGES for path in sorted((ROOT / package).rglob("*.py"))]


def long_functions(source: str, limit: int = MAX_FUNCTION_LINES) -> list:
    """(name, first line, length) of every function or method longer than `limit` lines, counting
    its decorators' lines out and its docstring in."""
    return [(node.name, node.lineno, node.end_lineno - node.lineno + 1)
            for node in ast.walk(ast.parse(source))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno + 1 > limit]


def test_no_function_is_longer_than_a_screen():
    found = [f"{path.relative_to(ROOT)}:{line} {name} ({length} lines)"
             for path in _sources() for name, line, length in long_functions(path.read_text())]
    assert not found, f"functions over {MAX_FUNCTION_LINES} lines; split them into named steps:\n" + "\n".join(found)


def test_no_module_is_longer_than_its_limit():
    found = [f"{path.relative_to(ROOT)} ({n} lines)" for path in _sources()
             if (n := len(path.read_text().splitlines())) > MAX_FILE_LINES]
    assert not found, f"modules over {MAX_FILE_LINES} lines; split them by what they do:\n" + "\n".join(found)


def test_the_length_check_counts_what_it_should():
    body = "\n".join(f"        x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    source = f"def short():\n    return 1\n\n\nclass A:\n    def long(self):\n{body}\n"
    assert long_functions(source) == [("long", 6, MAX_FUNCTION_LINES + 1)]
    assert long_functions(source, limit=MAX_FUNCTION_LINES + 1) == []
