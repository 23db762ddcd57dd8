"""Where the project's own assets live and where per-user caches go."""

from __future__ import annotations

import os
from pathlib import Path

#: The repository's ``assets/`` folder (the package is installed editable, so it sits beside the package).
ASSETS_DIR = Path(os.environ.get("ROBOPAINT_ASSETS", Path(__file__).resolve().parents[1] / "assets"))


def cache_dir(*parts: str) -> Path:
    """A per-user cache folder (``$ROBOPAINT_CACHE`` or ``$XDG_CACHE_HOME/robopaint_studio``), created on use."""
    root = os.environ.get("ROBOPAINT_CACHE")
    if root is None:
        root = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "robopaint_studio"
    path = Path(root).joinpath(*parts)
    path.mkdir(parents=True, exist_ok=True)
    return path


def config_dir(*parts: str) -> Path:
    """A per-user config folder (``$ROBOPAINT_CONFIG`` or ``$XDG_CONFIG_HOME/robopaint_studio``, default
    ``~/.config/robopaint_studio``), created on use."""
    root = os.environ.get("ROBOPAINT_CONFIG")
    if root is None:
        root = Path(os.environ.get("XDG_CONFIG_HOME", Path.home() / ".config")) / "robopaint_studio"
    path = Path(root).joinpath(*parts)
    path.mkdir(parents=True, exist_ok=True)
    return path
