"""A room's aligned splat, saved beside the data and reused by every episode recorded there: :class:`SplatScene`.

A scene file ``splat_scene.json`` in a folder applies to every episode in that folder and below it (the nearest
one up from an episode wins, up to the data root): one alignment per room, not per episode. It names the splat
(a path relative to the scene file, or absolute) and holds the similarity ``S_world_splat`` (``p_world = s R
p_splat + t``; DF-2 world metres) with the residual of the fit that made it and where its points came from.

Layout (JSON, UTF-8; written to a temporary name, then renamed)::

    {"version": 1, "splat": "room.ply",
     "S_world_splat": {"scale": s, "rotation": [[...], [...], [...]], "translation": [x, y, z]},
     "residual_rms_mm": r, "residual_max_mm": m, "points": n, "source": "how the points were found",
     "created": "ISO 8601 UTC"}
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import atomic_write_text
from .align import Similarity
from .errors import SplatError

__all__ = ["SCENE_FILE", "SCENE_VERSION", "SplatScene", "find_splat_scene"]

#: the scene file's name; the nearest one up from an episode applies to it
SCENE_FILE = "splat_scene.json"
SCENE_VERSION = 1


@dataclass(frozen=True, eq=False, kw_only=True)
class SplatScene:
    """An aligned splat: ``splat`` the splat file (absolute), ``S_world_splat`` splat -> DF-2 world (metres,
    its fit's residual in mm), ``points`` the correspondences fitted, ``source`` where they came from (e.g.
    "ArUco 4x4_50 ids 0 in RGB_Camera0, RGB_Camera2 of episode_..."), ``created`` (ISO 8601 UTC), ``path`` the
    scene file it was read from or saved to (None: not saved)."""

    splat: Path
    S_world_splat: Similarity
    points: int = 0
    source: str = ""
    created: str = ""
    path: Path | None = None

    def save(self, path: str | Path) -> SplatScene:
        """Write the scene file ``path`` (a folder: its ``splat_scene.json``) atomically; returns the scene as
        saved (the splat named relative to the file where it is below the file's folder)."""
        target = Path(path)
        if target.is_dir():
            target = target / SCENE_FILE
        S = self.S_world_splat
        splat = self.splat.resolve()
        try:
            named = splat.relative_to(target.parent.resolve()).as_posix()
        except ValueError:
            named = str(splat)
        created = self.created or datetime.now(UTC).isoformat(timespec="seconds")
        payload: dict[str, Any] = {
            "version": SCENE_VERSION,
            "splat": named,
            "S_world_splat": {"scale": float(S.scale), "rotation": np.asarray(S.rotation, float).tolist(),
                              "translation": np.asarray(S.translation, float).tolist()},
            "residual_rms_mm": S.residual_rms_mm,
            "residual_max_mm": S.residual_max_mm,
            "points": int(self.points),
            "source": self.source,
            "created": created,
        }  # fmt: skip
        atomic_write_text(target, json.dumps(payload, indent=2) + "\n")
        return SplatScene(splat=splat, S_world_splat=S, points=self.points, source=self.source, created=created,
                          path=target)  # fmt: skip

    @classmethod
    def load(cls, path: str | Path) -> SplatScene:
        """The scene file ``path``; :class:`SplatError` naming the file and what was expected."""
        file = Path(path)
        try:
            data = json.loads(file.read_text(encoding="utf-8"))
        except OSError as exc:
            raise SplatError(f"{file}: cannot read the splat scene file: {exc.strerror or exc}") from None
        except ValueError as exc:
            raise SplatError(f"{file}: not a splat scene file (expected JSON): {exc}") from None
        try:
            if data.get("version") != SCENE_VERSION:
                raise ValueError(f"version {data.get('version')!r}, expected {SCENE_VERSION}")
            S = data["S_world_splat"]
            rotation = np.asarray(S["rotation"], dtype=np.float64).reshape(3, 3)
            translation = np.asarray(S["translation"], dtype=np.float64).reshape(3)
            scale = float(S["scale"])
            if not (np.isfinite(rotation).all() and np.isfinite(translation).all() and np.isfinite(scale)):
                raise ValueError("S_world_splat has non-finite values")
            if scale <= 0 or abs(np.linalg.det(rotation) - 1.0) > 1e-6 or not np.allclose(
                rotation @ rotation.T, np.eye(3), atol=1e-6
            ):
                raise ValueError("S_world_splat must have a positive scale and a proper rotation")
            rms, worst = data.get("residual_rms_mm"), data.get("residual_max_mm")
            similarity = Similarity(scale=scale, rotation=rotation, translation=translation,
                                    residual_rms_mm=None if rms is None else float(rms),
                                    residual_max_mm=None if worst is None else float(worst))  # fmt: skip
            named = Path(str(data["splat"]))
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise SplatError(
                f"{file}: expected a splat scene file (version {SCENE_VERSION}: splat, S_world_splat with scale, "
                f"rotation 3x3, translation 3): {exc}"
            ) from None
        splat = named if named.is_absolute() else (file.parent / named)
        return cls(splat=splat.resolve(), S_world_splat=similarity, points=int(data.get("points", 0)),
                   source=str(data.get("source", "")), created=str(data.get("created", "")), path=file)  # fmt: skip


def find_splat_scene(episode_path: str | Path, *, root: str | Path | None = None) -> SplatScene | None:
    """The scene of the episode file ``episode_path``: the nearest :data:`SCENE_FILE` in its folder or a folder
    above it, up to ``root`` (the data root; default: the filesystem root), None when there is none. A scene
    file that is there but bad raises :class:`SplatError` (a room's background silently gone would be wrong)."""
    folder = Path(episode_path).resolve().parent
    stop = None if root is None else Path(root).resolve()
    while True:
        candidate = folder / SCENE_FILE
        if candidate.is_file():
            return SplatScene.load(candidate)
        if folder == stop or folder.parent == folder:
            return None
        folder = folder.parent
