"""Read-only data (issue 11 item 9): a data folder that cannot be written (a read-only mount) is served read-only
with a banner, exported from, and with ``--state-dir DIR`` reviewed normally with all its state in DIR; nothing
is ever written into it.

How a folder is made read-only here: without root, ``chmod -R a-w``; as root (who ignores permissions),
``chattr -R +i`` (immutable: even root's writes fail with EPERM, and ``os.access`` says so), which a real
``serve`` process sees as a read-only mount's folder without anything patched in it. Where neither is possible
the tests are skipped.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import stat
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tests.browser import free_port, poll_until
from tests.studio_process import serve_process
from tests.viser_wire import ViserWireClient

BANNER = "Read-only folder: nothing can be saved here."


@contextlib.contextmanager
def read_only(folder: Path) -> Iterator[None]:
    """``folder`` and everything under it cannot be written for the block (skips the test where that cannot be
    arranged)."""
    if os.geteuid() == 0:
        done = subprocess.run(["chattr", "-R", "+i", str(folder)], capture_output=True, text=True)
        if done.returncode != 0:
            pytest.skip(f"as root, a read-only folder needs chattr +i: {done.stderr.strip()}")
        try:
            yield
        finally:
            subprocess.run(["chattr", "-R", "-i", str(folder)], check=True)
        return
    modes = {p: p.stat().st_mode for p in [folder, *folder.rglob("*")]}
    for p, mode in modes.items():
        p.chmod(mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
    try:
        yield
    finally:
        for p, mode in modes.items():
            p.chmod(mode)


def listing(folder: Path) -> dict[str, tuple[int, int]]:
    """Every path under ``folder`` (hidden ones too) with its size and mtime: unchanged means nothing written."""
    out = {".": (0, folder.stat().st_mtime_ns)}
    for p in sorted(folder.rglob("*")):
        st = p.lstat()
        out[p.relative_to(folder).as_posix()] = (st.st_size if p.is_file() else 0, st.st_mtime_ns)
    return out


def _folder(sample: Path, tmp_path: Path, *, sub: str = "") -> tuple[Path, Path]:
    """A data folder holding a copy of the sample (in ``sub`` when given): (folder, episode)."""
    folder = tmp_path / "data"
    (folder / sub).mkdir(parents=True)
    episode = folder / sub / sample.name
    shutil.copy(sample, episode)
    return folder, episode


def _approve(state_or_folder, episode: str) -> None:
    from robopaint_studio.review.store import ReviewStore

    with ReviewStore.open(state_or_folder) as store:
        store.set_status(episode, "approved", user="alice")


def _stop(proc) -> None:
    os.killpg(proc.pid, signal.SIGTERM)
    proc.wait(30)


def _all_text(client: ViserWireClient) -> str:
    return repr(client.messages)


# -- where the state lives --------------------------------------------------------------------------------------
def test_state_dir_places_store_sidecars_and_outputs(tmp_path: Path) -> None:
    from robopaint_studio.review.state import StateDir

    data, root = tmp_path / "data", tmp_path / "state"
    (data / "sub").mkdir(parents=True)
    (data / "sub" / "a_glove.hdf5").touch()
    beside = StateDir(data.resolve())
    assert beside.store_path == data.resolve() / ".robopaint" / "review.sqlite"
    assert beside.sidecar_path(data / "sub" / "a_glove.hdf5") == data.resolve() / "sub" / "a_glove.robopaint.json"
    state = StateDir.locate(data, root)
    state.prepare()
    assert state.store_path == root.resolve() / "review.sqlite"
    assert state.sidecar_path("sub/a_glove.hdf5") == root.resolve() / "sidecars" / "sub" / "a_glove.robopaint.json"
    assert state.outputs == root.resolve() / "outputs" and state.rerun_dir == root.resolve() / "rerun"
    # an episode of the folder (render / log EPISODE --state-dir) finds the same state, keys and sidecars
    one = StateDir.locate(data / "sub" / "a_glove.hdf5", root)
    assert one.data == data.resolve() and one.relative(data / "sub" / "a_glove.hdf5") == "sub/a_glove.hdf5"
    # a state folder serves one data folder
    other = tmp_path / "other"
    other.mkdir()
    from robopaint_studio.review.state import StateDirError

    with pytest.raises(StateDirError, match="holds the review state of"):
        StateDir.locate(other, root).prepare()


# -- the review store, read-only ------------------------------------------------------------------------------
def test_read_only_store_reads_decisions_and_refuses_changes(tmp_path: Path) -> None:
    from robopaint_studio.review.state import ReadOnlyError, StateDir
    from robopaint_studio.review.store import open_store

    folder = tmp_path / "data"
    folder.mkdir()
    _approve(folder, "a_glove.hdf5")  # closed: no -wal / -shm left, which the read-only folder cannot hold
    empty = tmp_path / "empty"
    empty.mkdir()
    before = listing(folder), listing(empty)
    with read_only(folder), read_only(empty):
        with open_store(StateDir(folder.resolve())) as store:
            assert store.read_only and "read-only" in (store.read_only_reason or "")
            assert store.get("a_glove.hdf5").status == "approved"
            with pytest.raises(ReadOnlyError, match="--state-dir"):
                store.set_status("a_glove.hdf5", "rejected", user="bob")
        with open_store(StateDir(empty.resolve())) as store:  # no store at all: an empty one, nothing created
            assert store.read_only and store.all() == {}
        assert (listing(folder), listing(empty)) == before


def test_a_write_refused_despite_os_access_falls_back_to_read_only(tmp_path: Path, monkeypatch) -> None:
    """``os.access`` may say yes where the write is still refused (some mounts, ACLs): the refused write itself
    (EROFS / EACCES / EPERM, or SQLite unable to create its files) makes the store read-only, not an error."""
    from robopaint_studio.review import state as state_module
    from robopaint_studio.review.state import StateDir
    from robopaint_studio.review.store import open_store

    folder = tmp_path / "data"
    folder.mkdir()
    _approve(folder, "a_glove.hdf5")
    bare = tmp_path / "bare"
    bare.mkdir()
    monkeypatch.setattr(state_module.os, "access", lambda *a, **k: True)
    with read_only(folder), read_only(bare):
        for where in (folder, bare):
            with open_store(StateDir(where.resolve())) as store:
                assert store.read_only, where
        with open_store(StateDir(folder.resolve())) as store:
            assert store.get("a_glove.hdf5").status == "approved"


# -- the studio, in process -------------------------------------------------------------------------------------
def test_sidecar_edits_and_decisions_land_in_the_state_dir(sample: Path, tmp_path: Path) -> None:
    from robopaint_studio.app.studio import Studio
    from robopaint_studio.review.state import StateDir
    from robopaint_studio.review.store import ReviewStore

    folder, episode = _folder(sample, tmp_path, sub="day1")
    root = tmp_path / "state"
    before = listing(folder)
    with read_only(folder):
        state = StateDir(folder.resolve(), root.resolve())
        state.prepare()
        studio = Studio(folder, state=state, proxy=False)
        try:
            assert studio.read_only_reason is None
            studio.refresh_catalog()
            studio.open("day1/" + sample.name)
            cam = studio.cameras()[0]
            T = np.array(cam.T_world_cam, dtype=np.float64)
            T[:3, 3] += (0.01, 0.0, 0.0)
            studio.set_camera_pose(cam.name, T)
            studio.set_status("approved")
        finally:
            studio.close()
        saved = root / "sidecars" / "day1" / sample.name.replace("_glove.hdf5", "_glove.robopaint.json")
        assert saved.is_file(), sorted(p.relative_to(root).as_posix() for p in root.rglob("*"))
        from robopaint_studio.review.sidecar import EpisodeSidecar

        again = EpisodeSidecar.load(episode, state=state)
        assert np.allclose(again.camera_pose(cam.name), T)
        with ReviewStore.open(state) as store:
            assert store.get("day1/" + sample.name).status == "approved"
        assert listing(folder) == before


def test_read_only_studio_browses_and_refuses_every_change(sample: Path, tmp_path: Path) -> None:
    from robopaint_studio.app.studio import Studio
    from robopaint_studio.review.state import ReadOnlyError

    folder, _ = _folder(sample, tmp_path)
    _approve(folder, sample.name)
    before = listing(folder)
    with read_only(folder):
        studio = Studio(folder, proxy=False)
        try:
            assert studio.read_only_reason is not None
            studio.refresh_catalog()
            assert [r.status for _, r in studio.episodes()] == ["approved"]
            studio.open(sample.name)
            assert studio.frame_view(3).images  # plays
            name = studio.cameras()[0].name
            T = np.array(studio.cameras()[0].T_world_cam)
            for change in (lambda: studio.set_status("rejected"), lambda: studio.flag_frame(2),
                           lambda: studio.set_camera_pose(name, T), lambda: studio.set_extrinsics_convention(None),
                           lambda: studio.set_robot_base(None), studio.write_rerun):  # fmt: skip
                with pytest.raises(ReadOnlyError, match="--state-dir"):
                    change()
            assert studio.review().status == "approved"
        finally:
            studio.close()
        assert listing(folder) == before


# -- serve, as a real process -----------------------------------------------------------------------------------
@pytest.mark.slow
def test_serve_read_only_folder_shows_a_banner_and_writes_nothing(sample: Path, tmp_path: Path) -> None:
    folder, episode = _folder(sample, tmp_path)
    _approve(folder, sample.name)
    before = listing(folder)
    with read_only(folder):
        proc = serve_process(episode, free_port())
        try:
            url = next(line.split()[2] for line in proc.output if line.startswith("robopaint studio: http"))
            with ViserWireClient(url) as client:
                poll_until(lambda: client.read(0.5) is not None and BANNER in _all_text(client), timeout_s=60,
                           what="the read-only banner")  # fmt: skip
                assert "--state-dir DIR" in _all_text(client)
                client.click(client.gui("Approve (A)")["uuid"])
                poll_until(lambda: any("refused:" in line and "--state-dir" in line for line in proc.output),
                           timeout_s=30, what="the refused approval")  # fmt: skip
                client.read(1.0)
                assert "Read-only folder" in _all_text(client)  # the notification says why
        finally:
            _stop(proc)
        output = "".join(proc.output)
        assert "Traceback" not in output, output[-3000:]
        assert listing(folder) == before


@pytest.mark.slow
def test_serve_with_state_dir_reviews_a_read_only_folder(sample: Path, tmp_path: Path) -> None:
    from robopaint_studio.review.state import StateDir
    from robopaint_studio.review.store import ReviewStore

    folder, episode = _folder(sample, tmp_path)
    root = tmp_path / "state"
    before = listing(folder)
    with read_only(folder):
        proc = serve_process(episode, free_port(), "--state-dir", str(root))
        try:
            url = next(line.split()[2] for line in proc.output if line.startswith("robopaint studio: http"))
            with ViserWireClient(url) as client:
                client.read(3.0)
                assert BANNER not in _all_text(client)
                client.click(client.gui("Approve (A)")["uuid"])

                def approved() -> bool:
                    client.read(0.3)
                    with ReviewStore.open(StateDir(folder.resolve(), root.resolve())) as store:
                        return store.get(sample.name).status == "approved"

                poll_until(approved, timeout_s=30, what="the approval in the state dir")
        finally:
            _stop(proc)
        assert "Traceback" not in "".join(proc.output)
        assert listing(folder) == before


# -- export -----------------------------------------------------------------------------------------------------
def _export(*args: str) -> tuple[int, str, str]:
    done = subprocess.run([sys.executable, "-m", "robopaint_studio", "export", *args], capture_output=True, text=True,
                          cwd=Path(__file__).resolve().parents[1], env={**os.environ}, timeout=600)  # fmt: skip
    return done.returncode, done.stdout, done.stderr


@pytest.mark.slow
def test_export_from_read_only_folder_reads_its_store(sample: Path, tmp_path: Path) -> None:
    folder, _ = _folder(sample, tmp_path)
    _approve(folder, sample.name)
    out = tmp_path / "out"
    before = listing(folder)
    with read_only(folder):
        rc, stdout, stderr = _export(str(folder), "-o", str(out), "--format", "df2r")
        assert rc == 0, stdout + stderr
        assert list((out / "df2r").glob("*_dh13.hdf5")), stdout
        assert "Traceback" not in stderr
        assert listing(folder) == before


@pytest.mark.slow
def test_export_with_state_dir_and_a_read_only_output(sample: Path, tmp_path: Path) -> None:
    from robopaint_studio.review.state import StateDir

    folder, _ = _folder(sample, tmp_path)
    root = tmp_path / "state"
    state = StateDir(folder.resolve(), root.resolve())
    state.prepare()
    _approve(state, sample.name)  # decided in the state dir only: the folder has no store
    out, blocked = tmp_path / "out", tmp_path / "blocked"
    blocked.mkdir()
    before = listing(folder)
    with read_only(folder):
        with read_only(blocked):
            rc, stdout, stderr = _export(str(folder), "-o", str(blocked), "--format", "df2r", "--state-dir", str(root))
            lines = stderr.strip().splitlines()
            assert rc == 2 and len(lines) == 1 and str(blocked) in lines[0], stdout + stderr
        rc, stdout, stderr = _export(str(folder), "-o", str(out), "--format", "df2r", "--state-dir", str(root))
        assert rc == 0 and "1 exported" in stdout, stdout + stderr
        assert list((out / "df2r").glob("*_dh13.hdf5")), stdout
        assert listing(folder) == before
