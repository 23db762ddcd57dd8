"""Per-episode camera edits and virtual views, in a JSON sidecar beside the episode (the HDF5 is never modified).

``<stem>.robopaint.json`` beside ``<stem>.hdf5`` (or, with ``--state-dir DIR``, in ``DIR/sidecars/``: see
:class:`~.state.StateDir`) holds:

- ``schema_version`` (int, :data:`SIDECAR_VERSION`);
- ``extrinsics_convention``: ``"T_world_cam"`` / ``"T_cam_world"`` overriding the probe's choice, or ``null``;
- ``camera_poses``: ``{camera name: {"T_world_cam": 4x4}}``, pose overrides (maps camera coordinates to the
  DF-2 world, metres);
- ``virtual_views``: ``[{"name", "T_world_cam": 4x4, "K": 3x3 (pixels), "width", "height" (pixels),
  "dist": OpenCV coefficients or null, "created_at" (UTC ISO 8601), "created_by"}]``.

Matrices are nested row-major lists; unknown keys are ignored (and not written back). Loading checks everything
and raises :class:`SidecarError` naming the file, the JSON key path and what was expected; saving is atomic
(temporary file, fsync, ``os.replace``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import atomic_write_text
from ..camera import Camera
from ..episode.conventions import EXTRINSICS_CONVENTIONS, ExtrinsicsConvention
from ..episode.errors import EpisodeError
from .state import SIDECAR_SUFFIX, StateDir, sidecar_name

SIDECAR_VERSION = 1
__all__ = ["SIDECAR_SUFFIX", "SIDECAR_VERSION", "EpisodeSidecar", "SidecarError", "SidecarView", "check_intrinsics",
           "check_rigid", "sidecar_path_for"]  # fmt: skip
#: Largest |R^T R - I| entry accepted for a rigid transform's rotation.
ORTHONORMAL_TOL = 1e-6
DIST_SIZES = (4, 5, 8, 12, 14)


class SidecarError(EpisodeError, ValueError):
    """A sidecar (or a value for it) is malformed: ``FILE: key.path: expected ..., found ...`` (``key``: the
    JSON key path, where an episode error names an HDF5 path)."""

    def __init__(self, file: str | Path, key: str, expected: str, found: str | None = None) -> None:
        super().__init__(file, key, expected, found)
        self.key = key


def sidecar_path_for(episode_path: str | Path) -> Path:
    """``dir/<stem>.hdf5`` (or ``.h5``) -> ``dir/<stem>.robopaint.json``."""
    p = Path(episode_path)
    return p.with_name(sidecar_name(p))


# --------------------------------------------------------------------------------------------------------
# validation (shared by load and the setters)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _matrix(value: Any, shape: tuple[int, int], file: str, key: str) -> np.ndarray:
    try:
        m = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SidecarError(file, key, f"a {shape[0]}x{shape[1]} matrix of numbers", _short(value)) from None
    if m.shape != shape:
        raise SidecarError(file, key, f"a {shape[0]}x{shape[1]} matrix", f"shape {m.shape}")
    if not np.isfinite(m).all():
        raise SidecarError(file, key, "finite numbers", "NaN or infinity")
    return m


def check_rigid(value: Any, *, file: str = "<value>", key: str = "T_world_cam") -> np.ndarray:
    """A (4, 4) float64 rigid transform (rotation orthonormal within :data:`ORTHONORMAL_TOL`, det +1, last row
    ``[0, 0, 0, 1]``); raises :class:`SidecarError` otherwise."""
    T = _matrix(value, (4, 4), file, key)
    if np.abs(T[3] - [0.0, 0.0, 0.0, 1.0]).max() > ORTHONORMAL_TOL:
        raise SidecarError(file, key, "a rigid transform with last row [0, 0, 0, 1]", f"{T[3].tolist()}")
    R = T[:3, :3]
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > ORTHONORMAL_TOL or np.linalg.det(R) < 0:
        found = f"|R^T R - I| = {err:.2e}" if err > ORTHONORMAL_TOL else "a reflection (det -1)"
        raise SidecarError(file, key, f"an orthonormal rotation (within {ORTHONORMAL_TOL:g}), det +1", found)
    return T


def check_intrinsics(value: Any, *, file: str = "<value>", key: str = "K") -> np.ndarray:
    """A (3, 3) float64 pinhole matrix: upper-triangular, ``K[2, 2] = 1``, positive focal lengths (pixels)."""
    K = _matrix(value, (3, 3), file, key)
    if K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0 or abs(K[2, 2] - 1.0) > 1e-9:
        raise SidecarError(file, key, "an upper-triangular K with last row [0, 0, 1]", f"{K.tolist()}")
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise SidecarError(file, key, "positive focal lengths K[0][0], K[1][1]", f"{K[0, 0]}, {K[1, 1]}")
    return K


def _positive_int(value: Any, file: str, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value <= 0:
        raise SidecarError(file, key, "a positive integer (pixels)", _short(value))
    return int(value)


def _text(value: Any, file: str, key: str, *, empty: bool = False) -> str:
    if not isinstance(value, str) or (not empty and not value.strip()):
        raise SidecarError(file, key, "a non-empty string" if not empty else "a string", _short(value))
    return value


def _dist(value: Any, file: str, key: str) -> np.ndarray:
    """OpenCV distortion coefficients; ``null``: none (zeros)."""
    if value is None:
        return np.zeros(5)
    try:
        d = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SidecarError(file, key, "a list of distortion coefficients or null", _short(value)) from None
    if d.ndim != 1 or d.size not in DIST_SIZES or not np.isfinite(d).all():
        raise SidecarError(
            file, key, f"null or {', '.join(map(str, DIST_SIZES))} finite OpenCV coefficients", _short(value)
        )
    return d


def _convention(value: Any, file: str, key: str) -> ExtrinsicsConvention | None:
    if value is not None and value not in EXTRINSICS_CONVENTIONS:
        raise SidecarError(file, key, f"null or one of {', '.join(EXTRINSICS_CONVENTIONS)}", _short(value))
    return value


def _timestamp(value: Any, file: str, key: str) -> str:
    text = _text(value, file, key)
    try:
        datetime.fromisoformat(text)
    except ValueError:
        raise SidecarError(file, key, "an ISO 8601 time", _short(value)) from None
    return text


# --------------------------------------------------------------------------------------------------------
# the sidecar


@dataclass(frozen=True, eq=False)
class SidecarView:
    """A virtual view of the sidecar: its ``camera`` (kind ``virtual``: pose, pinhole ``K``, size, OpenCV
    ``dist``; see :class:`~robopaint_studio.camera.Camera`) and who made it and when (``created_at`` UTC
    ISO 8601). Compared by identity.

    On disk (``virtual_views[i]``): ``name``, ``T_world_cam``, ``K``, ``width``, ``height``, ``dist`` (``null``
    for a camera without distortion: all coefficients zero), ``created_at``, ``created_by``."""

    camera: Camera
    created_at: str
    created_by: str

    @property
    def name(self) -> str:
        return self.camera.name

    def to_json(self) -> dict[str, Any]:
        cam = self.camera
        return {
            "name": cam.name,
            "T_world_cam": cam.T_world_cam.tolist(),
            "K": cam.K.tolist(),
            "width": int(cam.width),
            "height": int(cam.height),
            "dist": cam.dist.tolist() if cam.has_distortion else None,
            "created_at": self.created_at,
            "created_by": self.created_by,
        }

    @classmethod
    def from_json(cls, data: Any, *, file: str, key: str) -> SidecarView:
        if not isinstance(data, dict):
            raise SidecarError(file, key, "an object with name, T_world_cam, K, width, height", _short(data))
        for required in ("name", "T_world_cam", "K", "width", "height", "created_at", "created_by"):
            if required not in data:
                raise SidecarError(file, f"{key}.{required}", "a value", "nothing (key missing)")
        camera = Camera(
            name=_text(data["name"], file, f"{key}.name"),
            kind="virtual",
            T_world_cam=check_rigid(data["T_world_cam"], file=file, key=f"{key}.T_world_cam"),
            K=check_intrinsics(data["K"], file=file, key=f"{key}.K"),
            width=_positive_int(data["width"], file, f"{key}.width"),
            height=_positive_int(data["height"], file, f"{key}.height"),
            dist=_dist(data.get("dist"), file, f"{key}.dist"),
        )
        return cls(
            camera=camera,
            created_at=_timestamp(data["created_at"], file, f"{key}.created_at"),
            created_by=_text(data["created_by"], file, f"{key}.created_by"),
        )


@dataclass
class EpisodeSidecar:
    """The edits of one episode. ``path``: the sidecar file (may not exist yet); ``camera_poses``: camera name ->
    ``T_world_cam`` 4x4 override; ``views``: virtual views in creation order (unique names).

    Not thread-safe by itself: one instance per editing session, or guard it with a lock.
    """

    path: Path
    extrinsics_convention: ExtrinsicsConvention | None = None
    camera_poses: dict[str, np.ndarray] = field(default_factory=dict)
    views: list[SidecarView] = field(default_factory=list)
    #: where the robot stands: ``T_world_robotbase`` (4x4, robot base -> DF-2 world; the issue's M is its
    #: inverse), None: the default placement
    T_world_robotbase: np.ndarray | None = None

    # -- files -------------------------------------------------------------------------------------------
    @classmethod
    def load(cls, episode_path: str | Path, *, state: StateDir | None = None) -> EpisodeSidecar:
        """The sidecar of ``episode_path`` (an empty one when there is no file); :class:`SidecarError` when the
        file is not valid JSON or does not match the schema. ``state``: where the episode's review state lives
        (default: beside the episode); with a ``--state-dir`` that has no sidecar for it yet, the one beside the
        episode is read, and saving writes to the state folder."""
        if state is None:
            path = source = sidecar_path_for(episode_path)
        else:
            path, source = state.sidecar_path(episode_path), state.sidecar_source(episode_path)
        file = str(source)
        try:
            text = source.read_text(encoding="utf-8")
        except FileNotFoundError:
            return cls(path=path)
        except (OSError, UnicodeDecodeError) as exc:
            raise SidecarError(file, "(file)", "a readable UTF-8 JSON file", f"{exc}") from exc
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise SidecarError(
                file, "(file)", "valid JSON", f"{exc.msg} at line {exc.lineno} column {exc.colno}"
            ) from exc
        sidecar = cls.from_json(data, path=source)
        sidecar.path = path
        return sidecar

    @classmethod
    def from_json(cls, data: Any, *, path: Path) -> EpisodeSidecar:
        file = str(path)
        if not isinstance(data, dict):
            raise SidecarError(file, "(root)", "a JSON object", type(data).__name__)
        version = data.get("schema_version")
        if isinstance(version, bool) or not isinstance(version, int):
            raise SidecarError(file, "schema_version", f"the integer {SIDECAR_VERSION}", _short(version))
        if version > SIDECAR_VERSION:
            raise SidecarError(
                file, "schema_version", f"at most {SIDECAR_VERSION} (written by a newer version)", str(version)
            )
        if version < 1:
            raise SidecarError(file, "schema_version", f"the integer {SIDECAR_VERSION}", str(version))
        sidecar = cls(
            path=path,
            extrinsics_convention=_convention(data.get("extrinsics_convention"), file, "extrinsics_convention"),
        )
        base = data.get("T_world_robotbase")
        if base is not None:
            sidecar.T_world_robotbase = check_rigid(base, file=file, key="T_world_robotbase")
        poses = data.get("camera_poses", {})
        if not isinstance(poses, dict):
            raise SidecarError(file, "camera_poses", "an object {camera name: {T_world_cam: 4x4}}", _short(poses))
        for name, entry in poses.items():
            key = f"camera_poses.{name}"
            if not isinstance(entry, dict) or "T_world_cam" not in entry:
                raise SidecarError(file, key, "an object {T_world_cam: 4x4}", _short(entry))
            sidecar.camera_poses[name] = check_rigid(entry["T_world_cam"], file=file, key=f"{key}.T_world_cam")
        views = data.get("virtual_views", [])
        if not isinstance(views, list):
            raise SidecarError(file, "virtual_views", "a list of views", _short(views))
        for i, item in enumerate(views):
            view = SidecarView.from_json(item, file=file, key=f"virtual_views[{i}]")
            if sidecar.view(view.name) is not None:
                raise SidecarError(file, f"virtual_views[{i}].name", "a name no other view has", repr(view.name))
            sidecar.views.append(view)
        return sidecar

    def to_json(self) -> dict[str, Any]:
        return {
            "schema_version": SIDECAR_VERSION,
            "extrinsics_convention": self.extrinsics_convention,
            "camera_poses": {
                name: {"T_world_cam": np.asarray(T, dtype=np.float64).tolist()}
                for name, T in sorted(self.camera_poses.items())
            },
            "virtual_views": [v.to_json() for v in self.views],
            "T_world_robotbase": None
            if self.T_world_robotbase is None
            else np.asarray(self.T_world_robotbase, dtype=np.float64).tolist(),
        }

    def save(self) -> None:
        """Check everything, then write the file atomically; on any failure the previous file is untouched."""
        data = self.to_json()
        EpisodeSidecar.from_json(data, path=self.path)  # the same checks as loading
        text = json.dumps(data, indent=2, ensure_ascii=False, allow_nan=False) + "\n"
        self.path.parent.mkdir(parents=True, exist_ok=True)  # DIR/sidecars/<subfolder>/ with a --state-dir
        atomic_write_text(self.path, text)

    @property
    def is_empty(self) -> bool:
        return (
            self.extrinsics_convention is None
            and not self.camera_poses
            and not self.views
            and self.T_world_robotbase is None
        )

    def set_robot_base(self, T_world_robotbase: np.ndarray | None) -> None:
        """Place the robot base (rigid 4x4 robot base -> world, metres); None: the default placement."""
        self.T_world_robotbase = (
            None
            if T_world_robotbase is None
            else check_rigid(T_world_robotbase, file=str(self.path), key="T_world_robotbase")
        )

    # -- edits -------------------------------------------------------------------------------------------
    def set_extrinsics_convention(self, convention: str | None) -> None:
        """Override how the episode's stored extrinsics are read (``None``: back to the probe's choice)."""
        self.extrinsics_convention = _convention(convention, str(self.path), "extrinsics_convention")

    def set_camera_pose(self, name: str, T_world_cam: np.ndarray) -> None:
        """Override camera ``name``'s pose with a rigid 4x4 ``T_world_cam`` (camera -> world, metres)."""
        name = _text(name, str(self.path), "camera_poses (name)")
        self.camera_poses[name] = check_rigid(T_world_cam, file=str(self.path), key=f"camera_poses.{name}.T_world_cam")

    def reset_camera(self, name: str) -> bool:
        """Drop camera ``name``'s override (back to the file's calibration); ``False`` when it had none."""
        return self.camera_poses.pop(name, None) is not None

    def camera_pose(self, name: str) -> np.ndarray | None:
        """The override of camera ``name`` (4x4 ``T_world_cam``), or ``None``."""
        T = self.camera_poses.get(name)
        return None if T is None else T.copy()

    def view(self, name: str) -> SidecarView | None:
        return next((v for v in self.views if v.name == name), None)

    def add_view(
        self,
        name: str,
        *,
        T_world_cam: np.ndarray,
        K: np.ndarray,
        width: int,
        height: int,
        created_by: str,
        dist: np.ndarray | None = None,
        created_at: str | None = None,
    ) -> SidecarView:
        """Add a virtual view (checked: unique name, rigid pose, pinhole K, positive size); returns it."""
        file = str(self.path)
        key = f"virtual_views[{len(self.views)}]"
        name = _text(name, file, f"{key}.name")
        if self.view(name) is not None:
            raise SidecarError(file, f"{key}.name", "a name no other view has", repr(name))
        camera = Camera(
            name=name,
            kind="virtual",
            T_world_cam=check_rigid(T_world_cam, file=file, key=f"{key}.T_world_cam"),
            K=check_intrinsics(K, file=file, key=f"{key}.K"),
            width=_positive_int(width, file, f"{key}.width"),
            height=_positive_int(height, file, f"{key}.height"),
            dist=_dist(None if dist is None else np.asarray(dist).tolist(), file, f"{key}.dist"),
        )
        view = SidecarView(
            camera=camera,
            created_at=_timestamp(
                created_at or datetime.now(UTC).isoformat(timespec="seconds"), file, f"{key}.created_at"
            ),
            created_by=_text(created_by, file, f"{key}.created_by"),
        )
        self.views.append(view)
        return view

    def remove_view(self, name: str) -> SidecarView:
        """Remove and return the view ``name``; ``KeyError`` naming the views there are when there is none."""
        view = self.view(name)
        if view is None:
            raise KeyError(f"{self.path}: no virtual view {name!r}; views are {[v.name for v in self.views]}")
        self.views = [v for v in self.views if v is not view]
        return view
