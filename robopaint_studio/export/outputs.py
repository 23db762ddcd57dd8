"""Where an export (or the ``retarget`` command) writes: checked before the work starts, guarded while it writes.

Before: :func:`check_folder` (a folder, creatable and writable: a read-only disk or folder is found here, not
after minutes of retargeting), :func:`check_file_target` (nothing but a file of ours in the way),
:func:`check_space` against :func:`estimate_df2r_bytes` (the DF-2R file's size is known before it is written:
the source's payloads plus the robot hands). While: :func:`writing` turns a write failure (disk full, quota,
file too large, read-only) into an :class:`OutputError` naming the output, and :func:`write_df2r_isolated`
writes a DF-2R file in a child process, because HDF5 cannot be closed cleanly once a write has failed: h5py
then reports the failures from its objects' destructors (ignored, so the writer goes on), and the library
crashed the process (SIGSEGV) at exit. The child stops at the first failure, removes its temporary file and
exits; the parent raises one :class:`OutputError`.
"""

from __future__ import annotations

import contextlib
import errno
import multiprocessing
import os
import shutil
import signal
import sys
import tempfile
from collections.abc import Callable, Iterator, Mapping
from multiprocessing.connection import Connection
from pathlib import Path
from typing import TYPE_CHECKING, Any

import h5py

from ..atomic import remove_stale_temporaries, temporary_writer
from ..errors import RobopaintError

if TYPE_CHECKING:
    from ..episode import Episode, ExtrinsicsConvention
    from ..retarget.pipeline import RetargetResult

__all__ = [
    "WRITE_ERRNOS",
    "OutputError",
    "check_file_target",
    "check_folder",
    "check_space",
    "df2r_is_ours",
    "estimate_df2r_bytes",
    "write_df2r_isolated",
    "write_failure",
    "writing",
]

#: errors of a write that no retry of the next episode can fix: the export stops at the first
WRITE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS})
#: HDF5 reports the operating system's error in its message, not always in ``errno``
_H5_ERRNO_TEXT = {f"errno = {e}": e for e in WRITE_ERRNOS}
#: bytes per frame and hand of a DF-2R file beside the source's payloads: DexH13 observation (16 joints, 7 pose,
#: 3750 tactile) and action (16 + 7) float32, and ~40 float64 metric series
_DF2R_HAND_FRAME_BYTES = (16 + 7 + 3750 + 16 + 7) * 4 + 40 * 8


class OutputError(RobopaintError):
    """An output that cannot be written (one line: the path, and what is wrong); nothing partial is left."""


def write_failure(exc: BaseException) -> OSError | None:
    """The write failure (errno in :data:`WRITE_ERRNOS`) that ``exc`` is or was caused by, else None."""
    seen: set[int] = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        if isinstance(e, OSError) and e.errno in WRITE_ERRNOS:
            return e
        if isinstance(e, (OSError, RuntimeError)):
            text = str(e)
            for key, number in _H5_ERRNO_TEXT.items():
                if key in text:
                    return OSError(number, os.strerror(number))
        e = e.__cause__ or e.__context__
    return None


def _reason(e: OSError) -> str:
    return (os.strerror(e.errno) if e.errno else str(e)).lower()


@contextlib.contextmanager
def writing(path: str | Path, what: str) -> Iterator[None]:
    """Turn a write failure inside the block into an :class:`OutputError` ``"<path>: <reason> while writing
    <what>"``; other errors pass as they are."""
    try:
        yield
    except OutputError:
        raise
    except Exception as exc:
        failure = write_failure(exc)
        if failure is None:
            raise
        raise OutputError(f"{path}: {_reason(failure)} while writing {what}") from exc


def check_folder(folder: str | Path, what: str) -> Path:
    """``folder`` created if needed and writable (a file is made and removed there); OutputError if not."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{folder}: not a folder (expected a folder for the {what})")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        # an unnamed file where the OS allows it: a probe killed half-way leaves nothing behind
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise OutputError(f"{folder}: cannot write the {what} there ({_reason(exc)})") from None
    return folder


def df2r_is_ours(path: str | Path) -> bool:
    """Whether ``path`` is a DF-2R file this program wrote (its ``retarget_tool`` attribute, at the root or on a
    top-level group)."""
    from ..retarget.pipeline import TOOL_NAME

    try:
        with h5py.File(path, "r") as f:
            holders = [f, *(v for v in f.values() if isinstance(v, h5py.Group))]
            return any(str(h.attrs.get("retarget_tool", "")) == TOOL_NAME for h in holders)
    except (OSError, ValueError):
        return False


def check_file_target(path: str | Path, what: str, *, overwrite: bool = False) -> None:
    """Nothing in the way of writing ``path``: no folder there, and an existing file is one of ours (or
    ``overwrite``); OutputError naming it otherwise."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: a folder is in the way (expected the {what}, a file, or nothing)")
    if path.exists() and not overwrite and not df2r_is_ours(path):
        raise OutputError(f"{path}: exists and was not written by robopaint_studio (not replaced; --overwrite"
                          " replaces it)")  # fmt: skip


def _existing_ancestor(path: Path) -> Path:
    path = path.absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def check_space(path: str | Path, need: int, what: str) -> None:
    """At least ``need`` bytes free on the disk ``path`` is (to be) written on; OutputError saying both if not."""
    path = Path(path)
    free = shutil.disk_usage(_existing_ancestor(path)).free
    if free < need:
        raise OutputError(f"{path}: not enough space for the {what}: it needs about {_mb(need)}, {_mb(free)} free")


def _mb(n: int) -> str:
    return f"{n / 1e6:.1f} MB"


def _stored_bytes(group: h5py.Group) -> int:
    total = 0

    def add(_name: str, item: object) -> None:
        nonlocal total
        if isinstance(item, h5py.Dataset):
            total += item.id.get_storage_size()

    group.visititems(add)
    return total


def estimate_df2r_bytes(episode: Episode, *, link_cameras: bool = False) -> int:
    """About how many bytes :func:`~robopaint_studio.retarget.pipeline.write_df2r` writes for ``episode``: the
    source file less its glove hands (replaced) and, with ``link_cameras``, its cameras (linked), plus the robot
    hands and metrics. Payloads are copied as stored (same chunks and filters), so this errs on the large side
    by the HDF5 bookkeeping the source has and the copy need not repeat."""
    layout = episode.layout
    size = Path(episode.path).stat().st_size
    with h5py.File(episode.path, "r") as src:
        replaced = [hp.group for hp in (*layout.hands.values(), *layout.action_hands.values())]
        if link_cameras and layout.image_group is not None:
            replaced.append(layout.image_group)
        for name in replaced:
            if isinstance(src.get(name), h5py.Group):
                size -= _stored_bytes(src[name])
    return max(size, 0) + int(episode.n_frames) * max(1, len(layout.hands)) * _DF2R_HAND_FRAME_BYTES


# ------------------------------------------------------------------------------------------------------------
# the DF-2R writer process


def write_df2r_isolated(
    result: RetargetResult,
    episode: Episode,
    target: str | Path,
    *,
    link_cameras: bool = False,
    extra_attrs: Mapping[str, str] | None = None,
    progress: Callable[[str, int, int], object] | None = None,
) -> Path:
    """:func:`~robopaint_studio.retarget.pipeline.write_df2r` of ``result`` for ``episode`` (an open episode: its
    path and extrinsics convention are reopened in the child) to ``target``, run in a spawned child process
    (see the module docstring). Errors of the writer are raised here as it raised them (a write failure as
    :class:`OutputError`); a child that dies otherwise is an OutputError too, and its temporary file is removed."""
    target = Path(target)
    ctx = multiprocessing.get_context("spawn")
    receive, send = ctx.Pipe(duplex=False)
    convention = getattr(episode, "extrinsics_convention", None)
    job = ctx.Process(target=_df2r_child, daemon=True,
                      args=(send, result, str(episode.path), convention, str(target), link_cameras,
                            dict(extra_attrs or {}), progress is not None))  # fmt: skip
    job.start()
    send.close()
    outcome: tuple[Any, ...] | None = None
    try:
        while outcome is None:
            try:
                message = receive.recv()
            except EOFError:  # the child is gone without a word
                break
            if message[0] == "progress":
                if progress is not None:
                    progress(*message[1:])
            else:
                outcome = message
    finally:
        receive.close()
        job.join()
    if outcome is not None and outcome[0] == "done":
        return target
    remove_stale_temporaries(target)  # what a child that died left (its pid is gone now)
    if outcome is None:
        code = job.exitcode
        died = f"signal {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit {code}"
        raise OutputError(f"{target}: the DF-2R writer process ended ({died}) before the file was complete")
    _kind, exc, text = outcome
    if exc is not None:
        with writing(target, "the DF-2R file"):
            raise exc
    raise OutputError(f"{target}: writing the DF-2R file failed: {text}")


def _df2r_child(conn: Connection, result: RetargetResult, episode_path: str,
                convention: ExtrinsicsConvention | None, target: str, link_cameras: bool, extra_attrs: dict[str, str],
                report_progress: bool) -> None:  # fmt: skip
    """The writer process: write, say "done", or at the first failure remove the temporary file, say why and
    exit at once (the HDF5 library is not asked to close a file it failed to write)."""
    _die_with_parent()
    _quiet_stderr()

    def fail(exc: BaseException) -> None:
        _remove_own_temporaries(Path(target))
        with contextlib.suppress(Exception):
            try:
                conn.send(("failed", exc, str(exc)))
            except Exception:  # noqa: BLE001 - an exception that does not pickle: its text then
                conn.send(("failed", None, f"{type(exc).__name__}: {exc}"))
        os._exit(3)

    def unraisable(u: sys.UnraisableHookArgs) -> None:
        # h5py reports write failures of closed-over objects here ("Exception ignored in ... __dealloc__")
        fail(u.exc_value if u.exc_value is not None else RuntimeError("HDF5 write failed"))

    sys.unraisablehook = unraisable
    try:
        from ..episode import open_episode
        from ..retarget.pipeline import write_df2r

        say = (lambda s, i, n: conn.send(("progress", s, i, n))) if report_progress else None
        with open_episode(episode_path, extrinsics=convention or "auto") as episode:
            write_df2r(result, episode, target, link_cameras=link_cameras, progress=say, extra_attrs=extra_attrs)
    except BaseException as exc:  # noqa: BLE001 - everything goes to the parent
        fail(exc)
    conn.send(("done", None, ""))
    conn.close()


def _remove_own_temporaries(target: Path) -> None:
    with contextlib.suppress(OSError):
        for entry in os.scandir(target.parent):
            who = temporary_writer(entry.name)
            if who is not None and who[0] == target.name and who[1] == os.getpid():
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)


def _quiet_stderr() -> None:
    """Everything the child has to say goes through the pipe: h5py prints a traceback for each failed close of
    its objects before the hook sees it, and a full disk makes dozens."""
    with contextlib.suppress(OSError):
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 2)
        os.close(null)


def _die_with_parent() -> None:
    """Linux: the child is killed when the parent dies (a killed export leaves no writer running on)."""
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
