"""Per-object retargeting parameter sets (TOML): bundled presets plus a user folder that shadows them.

Bundled: ``robopaint_studio/retarget/presets/*.toml``. User: ``config_dir("presets")`` (``$ROBOPAINT_CONFIG``
or ``$XDG_CONFIG_HOME/robopaint_studio``, see :func:`robopaint_studio.paths.config_dir`). A user preset of the
same name wins. File layout::

    description = "what this preset is for"     # optional
    [retarget]
    tactile_weight = 2.0                          # any RetargetParams field; missing fields keep defaults
    [physics]
    object_mass_kg = 0.35                         # any PhysicsParams field (robopaint_studio.physics.params)

Only ``description``, ``[retarget]`` and ``[physics]`` are allowed; unknown keys are errors naming the file.
The ``[physics]`` table is read by :func:`load_preset_physics` and checked by the physics package; it is not part
of the retargeting parameters (nor of their hash): it says how the object is simulated, not how hands are solved.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robopaint_studio.atomic import atomic_write_text
from robopaint_studio.paths import config_dir
from robopaint_studio.retarget.params import RetargetParams

__all__ = [
    "BUNDLED_DIR",
    "DEFAULT_PRESET",
    "PresetInfo",
    "list_presets",
    "load_preset",
    "load_preset_file",
    "load_preset_physics",
    "preset_for_object",
    "save_preset",
    "user_preset_dir",
]

BUNDLED_DIR = Path(__file__).resolve().parent / "presets"
DEFAULT_PRESET = "default"
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


@dataclass(frozen=True)
class PresetInfo:
    """One available preset. ``source``: "bundled" or "user"; ``shadows_bundled``: a user preset hiding a
    bundled one of the same name; ``error``: why the file does not load ("" when it does)."""

    name: str
    path: Path
    source: str
    description: str = ""
    shadows_bundled: bool = False
    error: str = ""


def user_preset_dir() -> Path:
    """The user's preset folder (created on use)."""
    return config_dir("presets")


def _check_name(name: str) -> str:
    if not isinstance(name, str) or not _NAME.match(name) or name.endswith(".toml"):
        raise ValueError(
            f"invalid preset name {name!r}: use 1-64 letters, digits, '_', '-' or '.', starting with a letter or "
            "digit, without the .toml suffix"
        )
    return name


def _scan(folder: Path) -> dict[str, Path]:
    if not folder.is_dir():
        return {}
    return {p.stem: p for p in sorted(folder.glob("*.toml")) if _NAME.match(p.stem)}


def _read(path: Path) -> tuple[RetargetParams, str]:
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: not a readable TOML file: {exc}") from exc
    extra = sorted(set(doc) - {"description", "retarget", "physics"})
    if extra:
        raise ValueError(
            f"{path}: unknown key(s) {', '.join(extra)}; a preset has 'description', [retarget] and [physics]"
        )
    if not isinstance(doc.get("physics", {}), dict):
        raise ValueError(f"{path}: 'physics' must be a table ([physics])")
    table = doc.get("retarget", {})
    if not isinstance(table, dict):
        raise ValueError(f"{path}: 'retarget' must be a table ([retarget])")
    description = doc.get("description", table.get("description", ""))
    table = {k: v for k, v in table.items() if k != "description"}
    if not isinstance(description, str):
        raise ValueError(f"{path}: description must be a string")
    try:
        params = RetargetParams.from_dict(table)
    except ValueError as exc:
        raise ValueError(f"{path}: [retarget] {exc}") from None
    return params, description


def load_preset_file(path: str | Path) -> tuple[RetargetParams, str]:
    """``(params, description)`` of one preset file; ``ValueError`` naming the file (and key) when bad."""
    return _read(Path(path))


def list_presets() -> list[PresetInfo]:
    """Every preset name once (the user's where it shadows a bundled one), sorted by name."""
    bundled, user = _scan(BUNDLED_DIR), _scan(user_preset_dir())
    out = []
    for name in sorted(set(bundled) | set(user)):
        path, source = (user[name], "user") if name in user else (bundled[name], "bundled")
        try:
            _, description = _read(path)
            error = ""
        except ValueError as exc:
            description, error = "", str(exc)
        out.append(PresetInfo(name, path, source, description, source == "user" and name in bundled, error))
    return out


def load_preset(name: str) -> RetargetParams:
    """The parameters of preset ``name`` (user folder first, then bundled).

    ``KeyError`` listing the available names when there is none; ``ValueError`` when its file is bad.
    """
    _check_name(name)
    for folder in (user_preset_dir(), BUNDLED_DIR):
        path = folder / f"{name}.toml"
        if path.is_file():
            return _read(path)[0]
    available = sorted(set(_scan(BUNDLED_DIR)) | set(_scan(user_preset_dir())))
    raise KeyError(f"no preset {name!r}; available: {', '.join(available) or '(none)'}")


def load_preset_physics(name: str) -> tuple[dict[str, Any], Path]:
    """``(the [physics] table of preset name as read, its file)``; ``{}`` when the preset has none.
    ``KeyError`` / ``ValueError`` as :func:`load_preset`."""
    _check_name(name)
    for folder in (user_preset_dir(), BUNDLED_DIR):
        path = folder / f"{name}.toml"
        if path.is_file():
            _read(path)
            return dict(tomllib.loads(path.read_text(encoding="utf-8")).get("physics", {})), path
    load_preset(name)  # raises the KeyError listing what there is
    raise AssertionError("unreachable")


def save_preset(name: str, params: RetargetParams, *, description: str = "") -> Path:
    """Write ``params`` (every field) as user preset ``name``; atomic (temporary file, then rename).

    Returns the file's path. ``ValueError`` for an invalid name.
    """
    _check_name(name)
    folder = user_preset_dir()
    path = folder / f"{name}.toml"
    physics: dict[str, Any] = {}
    if path.is_file():  # keep the file's [physics] table: saving tuned weights must not drop the object's physics
        try:
            physics = dict(tomllib.loads(path.read_text(encoding="utf-8")).get("physics", {}))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            physics = {}
    text = dumps_preset(params, description=description, physics=physics)
    atomic_write_text(path, text)
    return path


def preset_for_object(object_name: str | Iterable[str] | None) -> str:
    """The preset named exactly like the episode's object (the first match where several objects are given),
    else ``"default"``."""
    if object_name is None:
        return DEFAULT_PRESET
    names = [object_name] if isinstance(object_name, str) else list(object_name)
    available = set(_scan(BUNDLED_DIR)) | set(_scan(user_preset_dir()))
    for n in names:
        if isinstance(n, str) and n in available:
            return n
    return DEFAULT_PRESET


# ---------------------------------------------------------------------------------------------------------------
# A small TOML writer (flat tables of numbers, strings and bools)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)  # shortest round-trip form, valid TOML (1.0, 1e-05, 2.5e+16)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string (JSON escapes are a subset of TOML's)
    raise TypeError(f"cannot write {type(v).__name__} {v!r} to TOML")


def dumps_toml(tables: Mapping[str, Mapping[str, Any]], top: Mapping[str, Any] | None = None) -> str:
    """TOML text for top-level keys ``top`` and flat tables ``{table: {key: value}}``."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in (top or {}).items()]
    for name, table in tables.items():
        if lines:
            lines.append("")
        lines.append(f"[{name}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def dumps_preset(
    params: RetargetParams, *, description: str = "", physics: Mapping[str, Any] | None = None
) -> str:
    """The preset file text for ``params`` (all fields), with a ``[physics]`` table when ``physics`` is given."""
    top = {"description": description} if description else {}
    tables: dict[str, Mapping[str, Any]] = {"retarget": params.to_dict()}
    if physics:
        tables["physics"] = physics
    return "# robopaint_studio retargeting preset\n" + dumps_toml(tables, top)
