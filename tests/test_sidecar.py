"""Per-episode sidecars: camera pose overrides and virtual views in ``<stem>.robopaint.json``; the HDF5 untouched."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robopaint_studio.geometry import look_at
from robopaint_studio.review.sidecar import SIDECAR_VERSION, EpisodeSidecar, SidecarError, sidecar_path_for
from tests.df2_factory import K_SMALL, rgb_camera_pose, write_tiny_episode

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_tiny_episode(tmp_path_factory.mktemp("sidecar") / "episode_000001_glove.hdf5")


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _filled(episode: Path) -> EpisodeSidecar:
    sc = EpisodeSidecar.load(episode)
    sc.set_extrinsics_convention("T_cam_world")
    sc.set_camera_pose("RGB_Camera3", rgb_camera_pose())
    sc.add_view(
        "overhead",
        T_world_cam=look_at(eye=[0.1, -0.9, 0.8], target=[0.0, 0.0, 0.8], up=[0, 0, 1]),
        K=K_SMALL,
        width=64,
        height=48,
        dist=np.array([0.1, -0.05, 0.001, 0.002, 0.0]),
        created_by="ana",
    )
    sc.add_view("side", T_world_cam=np.eye(4), K=K_SMALL * [[2], [2], [1]], width=128, height=96, created_by="bo")
    return sc


def test_paths_and_missing_file(tmp_path: Path) -> None:
    assert sidecar_path_for(tmp_path / "ep_glove.hdf5") == tmp_path / "ep_glove.robopaint.json"
    assert sidecar_path_for(tmp_path / "ep.h5") == tmp_path / "ep.robopaint.json"
    sc = EpisodeSidecar.load(tmp_path / "ep_glove.hdf5")
    assert sc.is_empty and sc.views == [] and sc.camera_poses == {} and sc.extrinsics_convention is None
    assert not sc.path.exists()


def test_round_trip_and_source_untouched(tmp_path: Path, tiny: Path) -> None:
    episode = tmp_path / tiny.name
    episode.write_bytes(tiny.read_bytes())
    digest = _digest(episode)
    sc = _filled(episode)
    sc.save()
    assert sc.path == tmp_path / "episode_000001_glove.robopaint.json"
    back = EpisodeSidecar.load(episode)
    assert back.extrinsics_convention == "T_cam_world"
    assert np.array_equal(back.camera_poses["RGB_Camera3"], rgb_camera_pose())  # exact: floats round-trip in JSON
    assert [v.name for v in back.views] == ["overhead", "side"]
    for a, b in zip(sc.views, back.views, strict=True):
        assert a.to_json() == b.to_json()
    assert not back.views[1].camera.has_distortion and back.views[1].to_json()["dist"] is None  # null on disk
    assert back.views[0].to_json()["dist"] == [0.1, -0.05, 0.001, 0.002, 0.0]
    assert all(v.camera.kind == "virtual" and not v.camera.edited for v in back.views)
    assert back.to_json() == sc.to_json()
    data = json.loads(sc.path.read_text())
    assert data["schema_version"] == SIDECAR_VERSION and len(data["virtual_views"][0]["T_world_cam"]) == 4
    assert _digest(episode) == digest
    assert sorted(p.name for p in tmp_path.iterdir()) == [episode.name, sc.path.name]  # no temporary files left

    assert back.reset_camera("RGB_Camera3") and not back.reset_camera("RGB_Camera3")
    assert back.remove_view("side").name == "side"
    with pytest.raises(KeyError, match="overhead"):
        back.remove_view("side")
    back.set_extrinsics_convention(None)
    back.save()
    again = EpisodeSidecar.load(episode)
    assert again.camera_poses == {} and [v.name for v in again.views] == ["overhead"]
    assert again.extrinsics_convention is None


def _rotated(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def test_edits_are_checked(tmp_path: Path) -> None:
    sc = EpisodeSidecar.load(tmp_path / "ep.hdf5")
    nearly = _rotated(0.3)
    nearly[0, 0] += 1e-8
    sc.set_camera_pose("RGB_Camera0", nearly)  # within 1e-6
    scaled = _rotated(0.3)
    scaled[:3, :3] *= 1.001
    reflected = np.diag([1.0, 1.0, -1.0, 1.0])
    projective = np.eye(4)
    projective[3, 0] = 0.5
    for T, match in ((scaled, "orthonormal"), (reflected, "det"), (projective, "last row"), (np.eye(3), "4x4")):
        with pytest.raises(SidecarError, match=match):
            sc.set_camera_pose("RGB_Camera0", T)
    with pytest.raises(SidecarError, match="finite"):
        sc.set_camera_pose("RGB_Camera0", np.full((4, 4), np.nan))
    good = dict(T_world_cam=np.eye(4), K=K_SMALL, width=64, height=48, created_by="ana")
    sc.add_view("a", **good)
    lower = K_SMALL.copy()
    lower[1, 0] = 3.0
    negative = K_SMALL.copy()
    negative[1, 1] = -60.0
    bad_cases = [
        (dict(good, K=lower), "upper-triangular"),
        (dict(good, K=negative), "positive focal"),
        (dict(good, width=0), "width: expected a positive integer"),
        (dict(good, height=4.5), "height"),
        (dict(good, dist=[0.1, 0.2, 0.3]), "dist"),
        (dict(good, T_world_cam=scaled), "T_world_cam"),
        (dict(good, created_by=""), "created_by"),
    ]
    for kwargs, match in bad_cases:
        with pytest.raises(SidecarError, match=match):
            sc.add_view("b", **kwargs)
    with pytest.raises(SidecarError, match="no other view"):
        sc.add_view("a", **good)
    with pytest.raises(SidecarError, match="T_world_cam, T_cam_world"):
        sc.set_extrinsics_convention("cam_to_world")
    assert isinstance(SidecarError("f", "k", "x"), ValueError)
    assert [v.name for v in sc.views] == ["a"]
    with pytest.raises(ValueError, match="read-only"):
        sc.views[0].camera.K[0, 0] = 1.0


def _write(episode: Path, content: str | dict) -> Path:
    path = sidecar_path_for(episode)
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    return path


def test_bad_files_name_file_and_key(tmp_path: Path) -> None:
    episode = tmp_path / "ep_glove.hdf5"
    path = _write(episode, "{not json")
    with pytest.raises(SidecarError, match="valid JSON") as info:
        EpisodeSidecar.load(episode)
    assert str(path) in str(info.value)

    good = _filled(tmp_path / "other.hdf5").to_json()
    cases = [
        ([], r"\(root\): expected a JSON object"),
        ({**good, "schema_version": 99}, "schema_version: expected at most 1"),
        ({**good, "schema_version": "1"}, "schema_version"),
        ({**good, "extrinsics_convention": "world"}, "extrinsics_convention"),
        ({**good, "camera_poses": {"RGB_Camera3": {"T_world_cam": [[1, 0], [0, 1]]}}},
         r"camera_poses\.RGB_Camera3\.T_world_cam: expected a 4x4 matrix, found shape \(2, 2\)"),
        ({**good, "camera_poses": {"RGB_Camera3": [1, 2]}}, r"camera_poses\.RGB_Camera3: expected an object"),
        ({**good, "virtual_views": {"a": 1}}, "virtual_views: expected a list"),
    ]  # fmt: skip
    view = good["virtual_views"][1]
    for key, value, match in (
        ("K", [[1, 0, 0], [0, 1, 0]], r"virtual_views\[1\]\.K: expected a 3x3 matrix, found shape \(2, 3\)"),
        ("K", "K", r"virtual_views\[1\]\.K: expected a 3x3 matrix of numbers"),
        ("width", -3, r"virtual_views\[1\]\.width: expected a positive integer"),
        ("dist", [1, 2], r"virtual_views\[1\]\.dist"),
        ("created_at", "yesterday", r"virtual_views\[1\]\.created_at: expected an ISO 8601 time"),
        ("name", "overhead", r"virtual_views\[1\]\.name: expected a name no other view has"),
    ):
        views = [good["virtual_views"][0], {**view, key: value}]
        cases.append(({**good, "virtual_views": views}, match))
    missing = {k: v for k, v in view.items() if k != "height"}
    cases.append(({**good, "virtual_views": [missing]}, r"virtual_views\[0\]\.height: expected a value"))
    for content, match in cases:
        _write(episode, content)
        with pytest.raises(SidecarError, match=match) as info:
            EpisodeSidecar.load(episode)
        assert str(info.value).startswith(str(path) + ": ")


def test_failed_save_keeps_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    episode = tmp_path / "ep_glove.hdf5"
    sc = _filled(episode)
    sc.save()
    before = sc.path.read_bytes()

    broken = EpisodeSidecar.load(episode)
    broken.camera_poses["RGB_Camera3"] = np.full((4, 4), np.nan)  # bypassing the setter: caught on save
    with pytest.raises(SidecarError, match="finite"):
        broken.save()
    unserialisable = EpisodeSidecar.load(episode)
    unserialisable.views[0] = dataclasses.replace(unserialisable.views[0], created_by=object())
    with pytest.raises(SidecarError, match="created_by"):
        unserialisable.save()

    def crash(src: str, dst: str) -> None:
        raise OSError("disk unplugged")

    monkeypatch.setattr(os, "replace", crash)
    changed = EpisodeSidecar.load(episode)
    changed.remove_view("side")
    with pytest.raises(OSError, match="unplugged"):
        changed.save()
    monkeypatch.undo()
    assert sc.path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [sc.path.name]  # the temporary file was removed


KILLED_SAVE = """
import os, signal, sys
from robopaint_studio.review.sidecar import EpisodeSidecar
sc = EpisodeSidecar.load(sys.argv[1])
sc.remove_view("side")
os.replace = lambda src, dst: os.kill(os.getpid(), signal.SIGKILL)  # the process dies just before the rename
sc.save()
"""


def test_killed_during_save_keeps_old_file(tmp_path: Path) -> None:
    episode = tmp_path / "ep_glove.hdf5"
    sc = _filled(episode)
    sc.save()
    before = sc.path.read_bytes()
    proc = subprocess.run([sys.executable, "-c", KILLED_SAVE, str(episode)], cwd=REPO, capture_output=True, timeout=60)
    assert proc.returncode == -9, proc.stderr
    assert sc.path.read_bytes() == before
    assert [v.name for v in EpisodeSidecar.load(episode).views] == ["overhead", "side"]


def test_robot_base_round_trips_and_is_checked(tmp_path):
    import numpy as np
    import pytest

    from robopaint_studio.review.sidecar import EpisodeSidecar, SidecarError

    episode = tmp_path / "ep_glove.hdf5"
    episode.write_bytes(b"")
    sidecar = EpisodeSidecar.load(episode)
    T = np.eye(4)
    T[:3, 3] = [0.1, -0.2, 0.9]
    sidecar.set_robot_base(T)
    sidecar.save()
    again = EpisodeSidecar.load(episode)
    np.testing.assert_allclose(again.T_world_robotbase, T)
    assert not again.is_empty
    with pytest.raises(SidecarError, match="T_world_robotbase"):
        again.set_robot_base(np.full((4, 4), 2.0))
    again.set_robot_base(None)
    again.save()
    assert EpisodeSidecar.load(episode).T_world_robotbase is None


LEGACY = {  # a version-1 file as written before the views held a Camera: it loads and saves back unchanged
    "schema_version": 1,
    "extrinsics_convention": "T_world_cam",
    "camera_poses": {"RGB_Camera0": {"T_world_cam": [[1.0, 0.0, 0.0, 0.1], [0.0, 1.0, 0.0, 0.0],
                                                     [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]}},
    "virtual_views": [
        {"name": "top", "T_world_cam": np.eye(4).tolist(), "K": [[60.0, 0.0, 31.5], [0.0, 60.0, 23.5], [0.0, 0.0, 1.0]],
         "width": 64, "height": 48, "dist": None, "created_at": "2026-01-02T03:04:05+00:00", "created_by": "ana"},
        {"name": "low", "T_world_cam": np.eye(4).tolist(), "K": [[60.0, 0.0, 31.5], [0.0, 60.0, 23.5], [0.0, 0.0, 1.0]],
         "width": 64, "height": 48, "dist": [0.1, -0.05, 0.0, 0.0, 0.01], "created_at": "2026-01-02T03:04:05+00:00",
         "created_by": "bo"},
    ],
    "T_world_robotbase": None,
}  # fmt: skip


def test_existing_files_load_and_save_back_unchanged(tmp_path: Path) -> None:
    episode = tmp_path / "ep_glove.hdf5"
    _write(episode, LEGACY)
    sc = EpisodeSidecar.load(episode)
    top, low = sc.views
    assert (top.name, top.camera.kind, top.camera.width, top.created_by) == ("top", "virtual", 64, "ana")
    np.testing.assert_array_equal(top.camera.dist, np.zeros(5))
    np.testing.assert_array_equal(low.camera.dist, LEGACY["virtual_views"][1]["dist"])
    assert sc.to_json() == LEGACY
    sc.save()
    assert json.loads(sc.path.read_text()) == LEGACY
