"""A folder replaced as a whole: its new content is built in a temporary sibling (same file system), then
swapped in by renames, the old folder removed only after.

Names: ``.<name>.build-robopaint-<pid>`` (the new content) and ``.<name>.old-robopaint-<pid>`` (the previous
folder while the new one is renamed in). A run killed while building leaves the previous folder untouched and a
build folder that the next run removes; one killed between the two renames leaves the previous folder under its
``old`` name, which the next run renames back before anything else. A sibling of a process that still runs is
left alone.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
from collections.abc import Iterator
from pathlib import Path

from robopaint_studio.atomic import process_alive

__all__ = ["clean_stale_siblings", "replaced_folder"]

_TAG = "robopaint"


def _sibling(target: Path, kind: str) -> Path:
    return target.with_name(f".{target.name}.{kind}-{_TAG}-{os.getpid()}")


def clean_stale_siblings(target: Path) -> None:
    """Undo what killed runs left beside ``target``: restore a previous folder left under its ``old`` name
    when ``target`` is missing, remove the rest (see the module docstring)."""
    pattern = re.compile(rf"^\.{re.escape(target.name)}\.(build|old)-{_TAG}-(\d+)$")
    if not target.parent.is_dir():
        return
    stale = []
    for entry in sorted(os.scandir(target.parent), key=lambda e: e.name):
        m = pattern.match(entry.name)
        if m is not None and not process_alive(int(m.group(2))):
            stale.append((m.group(1), Path(entry.path)))
    for kind, path in stale:
        if kind == "old" and not target.exists():
            os.replace(path, target)
        else:
            shutil.rmtree(path, ignore_errors=True)


@contextlib.contextmanager
def replaced_folder(target: Path) -> Iterator[Path]:
    """An empty folder beside ``target`` to build its new content in; when the block succeeds it becomes
    ``target`` (the previous ``target``, if any, removed after), when it raises it is removed and ``target``
    stays as it was."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    clean_stale_siblings(target)
    build = _sibling(target, "build")
    shutil.rmtree(build, ignore_errors=True)
    build.mkdir()
    try:
        yield build
    except BaseException:
        shutil.rmtree(build, ignore_errors=True)
        raise
    old = _sibling(target, "old")
    had_old = target.exists()
    if had_old:
        os.replace(target, old)
    os.replace(build, target)
    with contextlib.suppress(OSError):  # make the renames durable where the platform allows
        fd = os.open(target.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    if had_old:
        shutil.rmtree(old, ignore_errors=True)
