"""Where the project's own assets live and where per-user caches go."""

from __future__ import annotations

import os
from pathlib import Path

#: The repository's ``assets/`` folder (the package is installed editable, so it sits beside the package).
ASSETS_DIR = Path(os.environ.get("ROBOPAINT_ASSETS", Path(__file__).resolve().parents[1] / "assets"))


def _user_dir(env: str, xdg_env: str, xdg_default: str, parts: tuple[str, ...]) -> Path:
    chosen = os.environ.get(env)
    xdg_root = Path(os.environ.get(xdg_env, Path.home() / xdg_default)) / "robopaint_studio"
    root = Path(chosen) if chosen is not None else xdg_root
    path = root.joinpath(*parts)
    path.mkdir(parents=True, exist_ok=True)
    return path


def cache_dir(*parts: str) -> Path:
    """A per-user cache folder (``$ROBOPAINT_CACHE`` or ``$XDG_CACHE_HOME/robopaint_studio``), created on use."""
    return _user_dir("ROBOPAINT_CACHE", "XDG_CACHE_HOME", ".cache", parts)


def config_dir(*parts: str) -> Path:
    """A per-user config folder (``$ROBOPAINT_CONFIG`` or ``$XDG_CONFIG_HOME/robopaint_studio``, default
    ``~/.config/robopaint_studio``), created on use."""
    return _user_dir("ROBOPAINT_CONFIG", "XDG_CONFIG_HOME", ".config", parts)
