"""``robopaint_studio.export.outputs``: where an export writes. The outputs are checked before any work (a file
where the folder goes, a folder where a file goes, a file or dataset that is not ours, a read-only disk); a full
disk stops the export with one line naming the output, a normal exit code (no crash), no temporary file left and
the outputs already there intact.

A full disk is real where the tests run as root (a small tmpfs is mounted); a write failing inside HDF5 is made
with ``RLIMIT_FSIZE`` (the kernel fails writes past the limit with EFBIG), which needs no privileges."""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import h5py
import pytest

from robopaint_studio.export.episode_shards import shards_dir

REPO = Path(__file__).resolve().parents[1]
#: a finished stage as the CLI's progress bar writes it when stderr is not a terminal (cli/progress.py)
_PROGRESS = re.compile(r"^[^:]+: \d+/\d+ \(\d+%\) in [\d.]+ s$")


def _approve(folder: Path, name: str) -> None:
    from robopaint_studio.retarget.presets import load_preset, preset_for_object
    from robopaint_studio.review.store import ReviewStore

    preset = load_preset(preset_for_object("bottle"))
    with ReviewStore.open(folder) as store:
        store.set_status(name, "approved", user="alice", params_hash=preset.hash(), params=preset.to_dict())


def _dh13(name: str) -> str:
    return name.replace("_glove.hdf5", "_dh13.hdf5")


def _export(folder: Path, out: Path, *args: str, preexec: Callable[[], None] | None = None,
            timeout: int = 600) -> subprocess.CompletedProcess[str]:  # fmt: skip
    cmd = [sys.executable, "-m", "robopaint_studio", "export", str(folder), "-o", str(out), "--size", "96", *args]
    return subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=timeout, preexec_fn=preexec)


def _error_lines(stderr: str) -> list[str]:
    """What stderr says besides the progress bars."""
    lines = (s.strip() for s in re.split(r"[\r\n]", stderr))
    return [s for s in lines if s and not _PROGRESS.search(s)]


def _assert_stopped(run: subprocess.CompletedProcess[str], output: Path, what: str) -> None:
    """A normal non-zero exit (not a signal), one line on stderr naming ``output`` and saying ``what``."""
    assert run.returncode > 0, (run.returncode, run.stderr[-3000:])
    assert "Traceback" not in run.stderr and "Exception ignored" not in run.stderr, run.stderr[-3000:]
    lines = _error_lines(run.stderr)
    assert len(lines) == 1, lines
    assert lines[0].startswith("error: ") and str(output) in lines[0] and what in lines[0], lines


def _temporaries(root: Path) -> list[Path]:
    return [p for p in root.rglob("*") if ".tmp-" in p.name or p.name == "staging"]


def _digest(root: Path) -> dict[str, str]:
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}  # fmt: skip


@contextlib.contextmanager
def _small_disk(path: Path, size: str, *, read_only: bool = False) -> Iterator[Path]:
    """A real small file system (tmpfs) at ``path``: needs root (skips the test otherwise)."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a small tmpfs needs root")
    path.mkdir()
    options = f"size={size}" + (",ro" if read_only else "")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


def _fill(disk: Path, leave: int) -> None:
    """Take all of ``disk``'s free space but ``leave`` bytes."""
    with open(disk / f"filler-{len(list(disk.glob('filler-*')))}", "wb") as f:
        os.posix_fallocate(f.fileno(), 0, max(0, shutil.disk_usage(disk).free - leave))


@pytest.mark.slow
def test_a_full_disk_stops_the_export_with_one_line(sample: Path, tmp_path: Path) -> None:
    """A real full disk (tmpfs). The DF-2R file's size is known before it is written: refused then, nothing
    written. The LeRobot dataset's is not: its write fails (ENOSPC) and the export stops there. Both times: one
    line naming the output, exit 1, no temporary or staged file, the episode exported before intact."""
    folder = tmp_path / "episodes"
    folder.mkdir()
    first, second = sample.name, "episode_000005_000000_R3_S01_glove.hdf5"
    shutil.copy(sample, folder / first)
    _approve(folder, first)
    with _small_disk(tmp_path / "disk", "16m") as disk:
        out = disk / "out"
        done = _export(folder, out, "--format", "both")
        assert done.returncode == 0, done.stdout + done.stderr
        before = _digest(out)
        shutil.copy(sample, folder / second)
        _approve(folder, second)

        _fill(disk, leave=1_000_000)
        full = _export(folder, out, "--format", "both")
        _assert_stopped(full, out / "df2r" / _dh13(second), "not enough space for the DF-2R file")
        assert f"skipped  {first}" in full.stdout and f"FAILED  {second}" in full.stdout
        assert not _temporaries(out) and _digest(out) == before

        _fill(disk, leave=32_000)
        full = _export(folder, out, "--format", "lerobot")
        # the episode is written into its shard (then packed into OUT/lerobot): the shard's write is what fails
        _assert_stopped(full, shards_dir(out), "no space left on device while writing the LeRobot dataset")
        assert not _temporaries(out) and _digest(out) == before


def _file_size_limit(limit: int) -> Callable[[], None]:
    def apply() -> None:
        # past the limit the kernel fails the write with EFBIG, unless SIGXFSZ (default: kill) is not ignored
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


@pytest.mark.slow
def test_a_write_failing_inside_hdf5_is_one_line_not_a_crash(sample: Path, tmp_path: Path) -> None:
    """HDF5 fails half-way through the DF-2R file (EFBIG past RLIMIT_FSIZE: the write fails like on a full
    disk, after the free-space check passed). Before, h5py went on past the failure and the process crashed
    (SIGSEGV); now the writer stops, its temporary is removed, and the export exits 1 with one line."""
    folder = tmp_path / "episodes"
    folder.mkdir()
    shutil.copy(sample, folder / sample.name)
    _approve(folder, sample.name)
    out = tmp_path / "out"
    (out / "df2r").mkdir(parents=True)
    (out / "df2r" / "keep.txt").write_text("an output already there")
    run = _export(folder, out, "--format", "df2r", preexec=_file_size_limit(3_000_000))
    _assert_stopped(run, out / "df2r" / _dh13(sample.name), "file too large while writing the DF-2R file")
    assert not _temporaries(out) and sorted(p.name for p in (out / "df2r").iterdir()) == ["keep.txt"]


def test_outputs_are_checked_before_any_work(sample: Path, tmp_path: Path, capsys) -> None:
    """Each refused in one line (exit 2) before any retargeting, nothing written: the output a file, a folder where
    the DF-2R file goes, a DF-2R file or a dataset folder that this program did not write."""
    from robopaint_studio.cli import main

    folder = tmp_path / "episodes"
    folder.mkdir()
    shutil.copy(sample, folder / sample.name)
    _approve(folder, sample.name)

    def refused(out: Path, *args: str) -> str:
        assert main(["export", str(folder), "-o", str(out), *args]) == 2
        err = capsys.readouterr().err
        lines = _error_lines(err)
        assert len(lines) == 1 and "Traceback" not in err, lines
        return lines[0]

    as_file = tmp_path / "out.txt"
    as_file.write_text("a file")
    assert f"{as_file}: not a folder" in refused(as_file, "--format", "df2r")

    blocked = tmp_path / "blocked"
    (blocked / "df2r" / _dh13(sample.name)).mkdir(parents=True)
    assert "a folder is in the way" in refused(blocked, "--format", "df2r")

    foreign = tmp_path / "foreign"
    target = foreign / "df2r" / _dh13(sample.name)
    target.parent.mkdir(parents=True)
    with h5py.File(target, "w") as f:
        f.attrs["made_by"] = "someone else"
    kept = target.read_bytes()
    line = refused(foreign, "--format", "both")
    assert f"{target}: exists and was not written by robopaint_studio" in line and "--overwrite" in line
    assert target.read_bytes() == kept

    dataset = tmp_path / "dataset"
    (dataset / "lerobot" / "meta").mkdir(parents=True)
    (dataset / "lerobot" / "meta" / "info.json").write_text("{}")
    assert "holds files not written by this exporter" in refused(dataset, "--format", "lerobot")
    assert sorted(p.name for p in (dataset / "lerobot").rglob("*")) == ["info.json", "meta"]


def test_a_read_only_output_is_refused_before_any_work(sample: Path, tmp_path: Path, capsys) -> None:
    from robopaint_studio.cli import main

    folder = tmp_path / "episodes"
    folder.mkdir()
    shutil.copy(sample, folder / sample.name)
    _approve(folder, sample.name)
    with _small_disk(tmp_path / "ro", "1m", read_only=True) as disk:
        assert main(["export", str(folder), "-o", str(disk / "out"), "--format", "both"]) == 2
        lines = _error_lines(capsys.readouterr().err)
        assert len(lines) == 1 and f"{disk / 'out'}" in lines[0] and "read-only file system" in lines[0], lines


@pytest.mark.slow
def test_overwrite_replaces_a_file_that_is_not_ours(sample: Path, tmp_path: Path, capsys) -> None:
    from robopaint_studio.cli import main
    from robopaint_studio.export.outputs import df2r_is_ours

    folder = tmp_path / "episodes"
    folder.mkdir()
    shutil.copy(sample, folder / sample.name)
    _approve(folder, sample.name)
    target = tmp_path / "out" / "df2r" / _dh13(sample.name)
    target.parent.mkdir(parents=True)
    target.write_bytes(b"not an HDF5 file")
    assert main(["export", str(folder), "-o", str(tmp_path / "out"), "--format", "df2r", "--overwrite"]) == 0
    assert f"exported  {sample.name}" in capsys.readouterr().out and df2r_is_ours(target)
