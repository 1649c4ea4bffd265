"""Where the project's files live: the model package and the per-user cache."""

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
MODELS_DIR = REPO_ROOT / "models"
PACKAGE_XML = MODELS_DIR / "package.xml"
PACKAGE_NAME = "drake_grasp"


def cache_dir() -> Path:
    """Generated files (object meshes, SDFs); never committed.

    Override with the DRAKE_GRASP_CACHE environment variable (tests point it at a temporary
    directory so they never touch the user's cache).
    """
    root = os.environ.get("DRAKE_GRASP_CACHE")
    path = Path(root) if root else Path.home() / ".cache" / "drake_grasp"
    path.mkdir(parents=True, exist_ok=True)
    return path
