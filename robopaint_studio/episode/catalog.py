"""The episode browser's folder listing: one cheap summary per DF-2 / DF-2R file, cached, and path safety.

:func:`scan_folder` opens each ``*.hdf5`` / ``*.h5`` with :func:`open_episode` (layout probe, reference clock,
calibration: no video decoding, no per-frame data) and summarises it as an :class:`EpisodeEntry`. A file that
cannot be opened is listed with its ``error``; one bad file never fails the listing. Entries are cached by
(relative path, size, mtime) in a JSON file in the user cache, so re-listing an unchanged folder opens nothing.

:func:`resolve_inside` is the one way the GUI turns a relative path into a file to open: it refuses anything
that leaves the folder.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path, PurePath
from typing import Any, TypeVar

from ..atomic import atomic_write_text
from ..paths import cache_dir
from .inspect import blocks_export, episode_anomalies
from .reader import Episode, open_episode

#: Bump when :class:`EpisodeEntry` or the way it is computed changes: older cache files are then ignored.
CATALOG_VERSION = 3
EPISODE_SUFFIXES = (".hdf5", ".h5")

Progress = Callable[[int, int], None]

_In = TypeVar("_In")
_Out = TypeVar("_Out")
#: how a listing or a plan runs its per-file work: ``map_files(fn, items)`` gives ``[fn(i) for i in items]``, in
#: order (``fn`` module-level and the items picklable, so that it may run them elsewhere: a batch's Ray tasks)
FileMap = Callable[[Callable[[_In], _Out], Sequence[_In]], list[_Out]]


def serial_map(fn: Callable[[_In], _Out], items: Sequence[_In]) -> list[_Out]:
    """The per-file work run here, one file after the other (the default :data:`FileMap`)."""
    return [fn(item) for item in items]


@dataclass(frozen=True)
class EpisodeEntry:
    """One file of the listing.

    ``path``: relative to the scanned folder, POSIX style. ``size``: bytes; ``mtime_ns``: modification time
    (ns since the epoch). ``kind``: ``"DF-2"`` (glove) or ``"DF-2R"`` (robot hand). ``duration_s`` (seconds) and
    ``frames`` are of the reference clock. ``task``: the spoken instruction (``audio`` ``txt``), else the meta
    ``task_name``. ``cameras``: camera groups (``RGB_Camera{i}``, ``RGBD_{i}``); ``streams``: their video
    streams. ``anomalies``: how many :func:`~robopaint_studio.episode.inspect.episode_anomalies` finds (what
    ``inspect`` lists, less the video payload checks); ``blocking``: those that keep it out of an export
    (:func:`~robopaint_studio.episode.inspect.blocks_export`), as text.
    ``params_hash``: a DF-2R file's retargeting parameter hash. ``error``: why the file could not be opened
    (every other field then keeps its default).
    """

    path: str
    size: int
    mtime_ns: int
    kind: str = "DF-2"
    frames: int = 0
    duration_s: float = 0.0
    task: str = ""
    task_name: str = ""
    objects: tuple[str, ...] = ()
    hands: tuple[str, ...] = ()
    cameras: int = 0
    streams: int = 0
    anomalies: int = 0
    blocking: tuple[str, ...] = ()
    params_hash: str | None = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> EpisodeEntry:
        data = dict(data)
        data["objects"] = tuple(data.get("objects", ()))
        data["hands"] = tuple(data.get("hands", ()))
        data["blocking"] = tuple(data.get("blocking", ()))
        return cls(**data)


# --------------------------------------------------------------------------------------------------------
# path safety


def resolve_inside(folder: str | Path, relative: str | PurePath) -> Path:
    """The absolute, symlink-resolved path of ``relative`` under ``folder``.

    Raises :class:`PermissionError` for an absolute path, any ``..`` component, or a path that resolves
    (through symlinks) outside ``folder``. The file need not exist.
    """
    root = Path(folder).resolve()
    text = os.fspath(relative)
    if "\x00" in text:
        raise PermissionError(f"{text!r}: refusing a path with a NUL byte (folder {root})")
    rel = PurePath(text)
    if rel.is_absolute() or text.startswith(("/", "\\")):
        raise PermissionError(f"{text}: refusing an absolute path; only paths relative to {root} may be opened")
    if ".." in rel.parts:
        raise PermissionError(f"{text}: refusing a path with '..'; only files under {root} may be opened")
    resolved = (root / rel).resolve()
    if not resolved.is_relative_to(root):
        raise PermissionError(f"{text}: resolves to {resolved}, outside {root} (a symlink pointing out?)")
    return resolved


# --------------------------------------------------------------------------------------------------------
# one file


def _kind(episode: Episode) -> str:
    """``DF-2R`` when the file says so (``format`` root attribute, as our writer sets it) or its hands are robot
    hands (``dexh13_hand_*`` descriptions, as vendor DF-2R files carry); ``DF-2`` otherwise."""
    fmt = episode.attrs.get("format", "").strip().upper()
    if fmt in ("DF-2", "DF-2R"):
        return fmt
    descriptions = [h.description.lower() for h in episode.hands.values()]
    if any(d.startswith("dexh") for d in descriptions):
        return "DF-2R"
    return "DF-2"


def _describe(item: tuple[Path, str, int, int]) -> EpisodeEntry:
    folder, relative, size, mtime_ns = item
    return describe_file(folder, relative, size=size, mtime_ns=mtime_ns)


def describe_file(folder: Path, relative: str, *, size: int, mtime_ns: int) -> EpisodeEntry:
    """Open one episode (cheaply) and summarise it; any failure becomes the entry's ``error``."""
    base = EpisodeEntry(path=relative, size=size, mtime_ns=mtime_ns)
    try:
        path = resolve_inside(folder, relative)
        # A fixed convention skips the extrinsics probe (it reads poses and adds no anomalies).
        with open_episode(path, extrinsics="T_world_cam") as ep:
            anomalies = episode_anomalies(ep)
            objects = tuple(dict.fromkeys(o.name for o in ep.objects))
            if not objects and ep.meta.get("objects"):
                objects = tuple(s.strip() for s in ep.meta["objects"].replace("，", ",").split(",") if s.strip())
            params_hash = ep.attrs.get("retarget_params_hash")
            return EpisodeEntry(
                path=relative,
                size=size,
                mtime_ns=mtime_ns,
                kind=_kind(ep),
                frames=ep.n_frames,
                duration_s=ep.duration_s,
                task=ep.instruction or ep.meta.get("task_name", ""),
                task_name=ep.meta.get("task_name", ""),
                objects=objects,
                hands=tuple(sorted(ep.hands)),
                cameras=len(ep.layout.cameras),
                streams=len(ep.cameras),
                anomalies=len(anomalies),
                blocking=tuple(str(a) for a in anomalies if blocks_export(a)),
                params_hash=params_hash or None,
            )
    except Exception as exc:  # one bad file must not fail the listing: its error is reported instead
        message = str(exc) or type(exc).__name__
        if relative not in message and str(folder) not in message:
            message = f"{relative}: {message}"
        return EpisodeEntry(path=base.path, size=size, mtime_ns=mtime_ns, error=message)


# --------------------------------------------------------------------------------------------------------
# the folder


def _candidates(root: Path, recursive: bool) -> list[tuple[str, Path]]:
    """(relative POSIX path, absolute path) of every ``*.hdf5`` / ``*.h5`` under ``root``, sorted.

    Hidden files and folders (``.robopaint/``, temporary ``.name.tmp-*`` files) are skipped; symlinked folders
    are not followed; symlinked files are listed (those pointing outside get an error on describing).
    """
    out: list[tuple[str, Path]] = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith(".")) if recursive else []
        here = Path(dirpath)
        for name in filenames:
            if name.startswith(".") or not name.lower().endswith(EPISODE_SUFFIXES):
                continue
            path = here / name
            out.append((path.relative_to(root).as_posix(), path))
    return sorted(out)


def catalog_cache_path(folder: str | Path) -> Path:
    """The cache file of ``folder`` (one per resolved folder path) in the user cache."""
    key = hashlib.sha1(str(Path(folder).resolve()).encode("utf-8")).hexdigest()[:16]
    return cache_dir("catalog") / f"{key}.json"


def _load_cache(path: Path, root: Path) -> dict[str, EpisodeEntry]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if data.get("version") != CATALOG_VERSION or data.get("folder") != str(root):
            return {}
        return {e["path"]: EpisodeEntry.from_json(e) for e in data["entries"]}
    except (OSError, ValueError, KeyError, TypeError):
        return {}  # a missing or damaged cache is only a slower listing


def scan_folder(
    folder: str | Path,
    *,
    recursive: bool = True,
    use_cache: bool = True,
    progress: Progress | None = None,
    map_files: FileMap = serial_map,
) -> list[EpisodeEntry]:
    """Every DF-2 / DF-2R file under ``folder`` (sorted by relative path), described by :func:`describe_file`.

    Files whose (path, size, mtime) match the cache are not opened; the others are described by ``map_files``
    (here, one after the other; a batch's: Ray tasks). ``progress(done, total)`` is called as files are
    described (with a ``map_files`` of another's, once they all are). Raises ``NotADirectoryError`` when
    ``folder`` is not a folder.
    """
    root = Path(folder).resolve()
    if not root.is_dir():
        raise NotADirectoryError(f"{folder}: not a folder")
    cache_path = catalog_cache_path(root)
    cached = _load_cache(cache_path, root) if use_cache else {}
    files = _candidates(root, recursive)
    found: dict[str, EpisodeEntry] = {}
    todo: list[tuple[Path, str, int, int]] = []
    for relative, path in files:
        try:
            st = path.stat()
        except OSError as exc:  # a dangling symlink, or the file went away while listing
            found[relative] = EpisodeEntry(path=relative, size=0, mtime_ns=0, error=f"{relative}: {exc}")
            continue
        hit = cached.get(relative)
        if hit is not None and hit.size == st.st_size and hit.mtime_ns == st.st_mtime_ns:
            found[relative] = hit
        else:
            todo.append((root, relative, st.st_size, st.st_mtime_ns))
    changed = bool(todo) or len(found) < len(files)
    if map_files is serial_map:
        for i, item in enumerate(todo):
            found[item[1]] = _describe(item)
            if progress is not None:
                progress(len(files) - len(todo) + i + 1, len(files))
    else:
        found.update((e.path, e) for e in map_files(_describe, todo))
    if progress is not None and (not todo or map_files is not serial_map):
        progress(len(files), len(files))
    entries = [found[relative] for relative, _ in files]
    if use_cache and (changed or set(cached) != {e.path for e in entries}):
        payload = {"version": CATALOG_VERSION, "folder": str(root), "entries": [e.to_json() for e in entries]}
        with contextlib.suppress(OSError):  # an unwritable cache only costs speed
            atomic_write_text(cache_path, json.dumps(payload, ensure_ascii=False))
    return entries
