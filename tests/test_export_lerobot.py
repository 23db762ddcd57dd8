"""LeRobot export (v3.0 and v2.1): read back with pyarrow + PyAV only; skip, kill-and-resume identity."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import av
import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy.spatial.transform import Rotation

from robopaint_studio.export import EpisodeData, HandArrays, LeRobotWriter
from robopaint_studio.export.stats import QUANTILES

FPS = 30.0
H, W = 32, 48
LENGTHS = (20, 15)
TASKS = ("pour the cup", "open the drawer")
ARM = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
PADS = tuple(f"right_pad_{i}" for i in range(11))
REPO = Path(__file__).resolve().parents[1]


def _T_base() -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    T[:3, 3] = [0.5, -0.2, 0.7]
    return T


def _frames(ep: int, n: int, view: int, fail_at: int | None = None, kill_at: int | None = None) -> Iterator[np.ndarray]:
    yy, xx = np.mgrid[0:H, 0:W]
    for i in range(n):
        if fail_at is not None and i == fail_at:
            raise RuntimeError("simulated failure")
        if kill_at is not None and i == kill_at:
            os.kill(os.getpid(), signal.SIGKILL)
        f = np.zeros((H, W, 3), np.uint8)
        f[..., 0] = (xx * 5 + i * 7 + ep * 40) % 256
        f[..., 1] = (yy * 7 + view * 90) % 256
        f[..., 2] = (i * 11 + ep * 13) % 256
        yield f


def make_episode(ep: int, fail_at: int | None = None, kill_at: int | None = None) -> EpisodeData:
    """Two hands, a 6-joint arm, 11 tactile pads, two views; deterministic from ``ep``."""
    n = LENGTHS[ep]
    rng = np.random.default_rng(ep)
    hands = {}
    for side in ("left", "right"):  # deliberately left first: the layout must still put right first
        T = np.tile(np.eye(4), (n, 1, 1))
        T[:, :3, :3] = Rotation.from_rotvec(rng.normal(0, 0.8, (n, 3))).as_matrix()
        T[:, :3, 3] = rng.normal(0, 0.3, (n, 3))
        hands[side] = HandArrays(T_world_wrist=T, q=rng.uniform(-1, 1, (n, 16)))
    return EpisodeData(
        task=TASKS[ep],
        fps=FPS,
        hands=hands,
        images={
            "front": _frames(ep, n, 0, fail_at=fail_at, kill_at=kill_at),
            "wrist": _frames(ep, n, 1),
        },
        T_world_robotbase=_T_base(),
        arm_q=rng.uniform(-3, 3, (n, len(ARM))),
        arm_joint_names=ARM,
        tactile=rng.uniform(0, 5, (n, len(PADS))),
        tactile_names=PADS,
    )


def export(root: Path, version: str, fail_ep: int | None = None, kill_ep: int | None = None) -> LeRobotWriter:
    w = LeRobotWriter(root, fps=FPS, codebase_version=version)  # type: ignore[arg-type]
    for ep in range(len(LENGTHS)):
        data = make_episode(ep, fail_at=5 if ep == fail_ep else None, kill_at=5 if ep == kill_ep else None)
        w.add_episode(data, source=f"/episodes/ep{ep}.h5", params_hash="p1")
    return w


def _killed_export(root: str, version: str) -> None:
    """Run in a subprocess: SIGKILLs itself 5 frames into episode 1."""
    export(Path(root), version, kill_ep=1)


def _tree(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _video_frames(path: Path) -> list[np.ndarray]:
    with av.open(str(path)) as c:
        return [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]


def _expected_state(ep: int) -> np.ndarray:
    d = make_episode(ep)
    Tb_inv = np.linalg.inv(_T_base())
    blocks = []
    for side in ("right", "left"):
        T = Tb_inv @ d.hands[side].T_world_wrist
        blocks.append(np.concatenate([T[:, :3, 3], Rotation.from_matrix(T[:, :3, :3]).as_rotvec(), d.hands[side].q], 1))
    return np.concatenate([*blocks, d.arm_q], 1)


def _read_rows(root: Path, rel: str) -> dict[str, np.ndarray]:
    t = pq.read_table(root / rel)
    return {c: np.array(t.column(c).to_pylist()) for c in t.column_names}


def _data_files(version: str) -> list[str]:
    if version == "v3.0":
        return [f"data/chunk-000/file-{e:03d}.parquet" for e in range(len(LENGTHS))]
    return [f"data/chunk-000/episode_{e:06d}.parquet" for e in range(len(LENGTHS))]


def _video_file(version: str, ep: int, key: str) -> str:
    if version == "v3.0":
        return f"videos/{key}/chunk-000/file-{ep:03d}.mp4"
    return f"videos/chunk-000/{key}/episode_{ep:06d}.mp4"


@pytest.fixture(scope="module", params=["v3.0", "v2.1"])
def dataset(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    root = tmp_path_factory.mktemp(f"ds-{request.param}")
    export(root, request.param)
    return root, request.param


def test_info_and_features(dataset: tuple[Path, str]) -> None:
    root, version = dataset
    info = json.loads((root / "meta/info.json").read_text())
    assert info["codebase_version"] == version
    assert info["total_episodes"] == 2 and info["total_frames"] == sum(LENGTHS) and info["total_tasks"] == 2
    assert info["fps"] == 30 and info["splits"] == {"train": "0:2"} and info["chunks_size"] == 1000
    if version == "v3.0":
        assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
        assert info["video_path"] == "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
        assert {"data_files_size_in_mb", "video_files_size_in_mb"} <= set(info)
    else:
        assert info["data_path"] == "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
        assert info["video_path"] == "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"
        assert info["total_videos"] == 4 and info["total_chunks"] == 1
    f = info["features"]
    assert f["observation.state"]["shape"] == [44 + 6] and f["action"]["shape"] == [44]
    names = f["observation.state"]["names"]
    assert names[:6] == [f"right_wrist_{a}" for a in "xyz"] + [f"right_wrist_rotvec_{a}" for a in "xyz"]
    assert names[22:25] == ["left_wrist_x", "left_wrist_y", "left_wrist_z"] and names[44] == "arm_shoulder_pan"
    assert f["action"]["names"] == names[:44]
    assert "axis-angle rotation vector" in f["action"]["info"]["rotation"]
    assert f["observation.tactile"]["names"] == list(PADS)
    for view in ("front", "wrist"):
        v = f[f"observation.images.{view}"]
        assert v["dtype"] == "video" and v["shape"] == [H, W, 3] and v["names"] == ["height", "width", "channels"]
        assert v["info"]["video.codec"] == "h264" and v["info"]["video.pix_fmt"] == "yuv420p"
        assert v["info"]["video.fps"] == 30 and (v["info"]["video.height"], v["info"]["video.width"]) == (H, W)
    for k in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        assert f[k]["shape"] == [1]
    assert f["timestamp"]["dtype"] == "float32" and f["index"]["dtype"] == "int64"


def test_frames_state_action(dataset: tuple[Path, str]) -> None:
    root, version = dataset
    start = 0
    for ep, rel in enumerate(_data_files(version)):
        t = pq.read_table(root / rel)
        assert t.schema.field("timestamp").type == "float" and t.schema.field("index").type == "int64"
        r = _read_rows(root, rel)
        n = LENGTHS[ep]
        assert len(r["frame_index"]) == n
        np.testing.assert_array_equal(r["frame_index"], np.arange(n))
        np.testing.assert_array_equal(r["timestamp"], (np.arange(n) / FPS).astype(np.float32))
        np.testing.assert_array_equal(r["episode_index"], ep)
        np.testing.assert_array_equal(r["index"], start + np.arange(n))
        np.testing.assert_array_equal(r["task_index"], ep)
        state, action = r["observation.state"], r["action"]
        assert state.shape == (n, 50) and action.shape == (n, 44) and r["observation.tactile"].shape == (n, 11)
        np.testing.assert_allclose(state, _expected_state(ep), atol=1e-5)
        np.testing.assert_array_equal(action[:-1], state[1:, :44])
        np.testing.assert_array_equal(action[-1], state[-1, :44])
        start += n


def test_videos(dataset: tuple[Path, str]) -> None:
    root, version = dataset
    for ep, n in enumerate(LENGTHS):
        for view in (0, 1):
            key = f"observation.images.{('front', 'wrist')[view]}"
            frames = _video_frames(root / _video_file(version, ep, key))
            assert len(frames) == n and frames[0].shape == (H, W, 3)
            want = list(_frames(ep, n, view))
            assert np.abs(frames[3].astype(int) - want[3]).mean() < 12  # lossy, but the same picture
            with av.open(str(root / _video_file(version, ep, key))) as c:
                s = c.streams.video[0]
                assert s.codec_context.name == "h264" and s.codec_context.pix_fmt == "yuv420p"
                assert float(s.average_rate) == FPS


def _episode_stats(root: Path, version: str) -> list[dict]:
    if version == "v2.1":
        lines = (root / "meta/episodes_stats.jsonl").read_text().splitlines()
        return [json.loads(x)["stats"] for x in lines]
    t = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    out = []
    for row in t:
        s: dict = {}
        for k, v in row.items():
            if k.startswith("stats/"):
                _, feat, stat = k.rsplit("/", 2) if k.count("/") == 2 else (None, *k[6:].rsplit("/", 1))
                s.setdefault(feat, {})[stat] = v
        out.append(s)
    return out


def test_stats(dataset: tuple[Path, str]) -> None:
    root, version = dataset
    per_ep = _episode_stats(root, version)
    agg = json.loads((root / "meta/stats.json").read_text())
    rows = [_read_rows(root, rel) for rel in _data_files(version)]
    for feat in ("observation.state", "action", "observation.tactile", "timestamp", "index"):
        for ep, r in enumerate(rows):
            v = r[feat].reshape(LENGTHS[ep], -1).astype(np.float64)
            s = per_ep[ep][feat]
            for k, q in QUANTILES.items():
                np.testing.assert_allclose(s[k], np.quantile(v, q, axis=0), rtol=1e-6, atol=1e-9)
            np.testing.assert_allclose(s["mean"], v.mean(0), rtol=1e-6, atol=1e-9)
            np.testing.assert_allclose(s["std"], v.std(0), rtol=1e-6, atol=1e-9)
            assert s["count"] == [LENGTHS[ep]]
        allv = np.concatenate([r[feat].reshape(len(r[feat]), -1) for r in rows]).astype(np.float64)
        a = agg[feat]
        assert {"min", "max", "mean", "std", "count", "q01", "q99"} <= set(a)
        np.testing.assert_allclose(a["min"], allv.min(0), rtol=1e-6)
        np.testing.assert_allclose(a["max"], allv.max(0), rtol=1e-6)
        np.testing.assert_allclose(a["mean"], allv.mean(0), rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(a["std"], allv.std(0), rtol=1e-6, atol=1e-9)
        w = np.array(LENGTHS, float)[:, None]
        wq = sum(w[e] * np.asarray(per_ep[e][feat]["q99"]) for e in range(2)) / w.sum()
        np.testing.assert_allclose(a["q99"], wq, rtol=1e-9)  # LeRobot's aggregate: count-weighted quantiles
    img = agg["observation.images.front"]
    assert np.asarray(img["mean"]).shape == (3, 1, 1) and np.asarray(img["q01"]).shape == (3, 1, 1)
    assert np.min(img["min"]) >= 0.0 and np.max(img["max"]) <= 1.0
    frames = np.stack(list(_frames(0, LENGTHS[0], 0))).reshape(-1, 3) / 255.0  # n < 100: every frame sampled
    np.testing.assert_allclose(np.ravel(per_ep[0]["observation.images.front"]["mean"]), frames.mean(0), rtol=1e-9)
    np.testing.assert_allclose(
        np.ravel(per_ep[0]["observation.images.front"]["q99"]), np.quantile(frames, 0.99, 0), rtol=1e-9
    )


def test_tasks_episodes_manifest(dataset: tuple[Path, str]) -> None:
    root, version = dataset
    if version == "v3.0":
        tasks = pq.read_table(root / "meta/tasks.parquet")
        assert tasks.column("task").to_pylist() == list(TASKS) and tasks.column("task_index").to_pylist() == [0, 1]
        assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]
        eps = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
        assert [e["episode_index"] for e in eps] == [0, 1] and [e["length"] for e in eps] == list(LENGTHS)
        assert [e["tasks"] for e in eps] == [[TASKS[0]], [TASKS[1]]]
        assert [(e["dataset_from_index"], e["dataset_to_index"]) for e in eps] == [(0, 20), (20, 35)]
        assert [(e["data/chunk_index"], e["data/file_index"]) for e in eps] == [(0, 0), (0, 1)]
        k = "videos/observation.images.front"
        assert [e[f"{k}/file_index"] for e in eps] == [0, 1]
        assert [e[f"{k}/from_timestamp"] for e in eps] == [0.0, 0.0]
        assert [e[f"{k}/to_timestamp"] for e in eps] == [20 / FPS, 15 / FPS]
    else:
        tasks = [json.loads(x) for x in (root / "meta/tasks.jsonl").read_text().splitlines()]
        assert tasks == [{"task_index": 0, "task": TASKS[0]}, {"task_index": 1, "task": TASKS[1]}]
        eps = [json.loads(x) for x in (root / "meta/episodes.jsonl").read_text().splitlines()]
        assert eps == [{"episode_index": e, "tasks": [TASKS[e]], "length": LENGTHS[e]} for e in range(2)]
    m = json.loads((root / "manifest.json").read_text())
    assert [e["source"] for e in m["episodes"]] == ["/episodes/ep0.h5", "/episodes/ep1.h5"]
    assert [e["n_frames"] for e in m["episodes"]] == list(LENGTHS)
    assert all(len(e["content_hash"]) == 64 and e["params_hash"] == "p1" for e in m["episodes"])
    assert all(len(e["files"]) == 3 for e in m["episodes"])


def test_rerun_skips(tmp_path: Path) -> None:
    export(tmp_path, "v3.0")
    before = _tree(tmp_path)
    w = LeRobotWriter(tmp_path, fps=FPS)
    assert not w.needs_export("/episodes/ep0.h5", "p1") and w.needs_export("/episodes/ep0.h5", "p2")
    res = w.add_episode(make_episode(0), source="/episodes/ep0.h5", params_hash="p1")
    assert res.skipped and res.episode_index == 0
    assert _tree(tmp_path) == before


def _assert_only_first_episode(root: Path, version: str) -> None:
    files = set(_tree(root))
    assert _data_files(version)[0] in files and _data_files(version)[1] not in files
    assert not any(_video_file(version, 1, f"observation.images.{v}") in files for v in ("front", "wrist"))
    assert not any(".tmp-" in f or "staging" in f for f in files), files
    info = json.loads((root / "meta/info.json").read_text())
    assert info["total_episodes"] == 1 and info["total_frames"] == LENGTHS[0]


@pytest.mark.parametrize("version", ["v3.0", "v2.1"])
def test_failure_then_resume_is_identical(tmp_path: Path, version: str) -> None:
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    export(ref, version)
    with pytest.raises(RuntimeError, match="simulated"):
        export(cut, version, fail_ep=1)
    _assert_only_first_episode(cut, version)
    export(cut, version)
    assert _tree(cut) == _tree(ref)


@pytest.mark.parametrize("version", ["v3.0", "v2.1"])
def test_sigkill_then_resume_is_identical(tmp_path: Path, version: str) -> None:
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    export(ref, version)
    code = f"from tests.test_export_lerobot import _killed_export; _killed_export({str(cut)!r}, {version!r})"
    p = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True)
    assert p.returncode == -signal.SIGKILL, p.stderr.decode()
    assert any(".tmp-" in f or "staging" in f for f in _tree(cut))  # the killed run left its half-episode behind
    LeRobotWriter(cut, fps=FPS, codebase_version=version)  # type: ignore[arg-type]  # opening cleans up
    _assert_only_first_episode(cut, version)
    export(cut, version)
    assert _tree(cut) == _tree(ref)


@pytest.mark.slow
def test_real_sample_episode(sample: Path, tmp_path: Path) -> None:
    """The sample episode retargeted, replayed on a UR5 and painted at 224x224 from one camera, exported (v3.0)."""
    from robopaint_studio.episode import open_episode
    from robopaint_studio.export.episode import episode_data_from_playback
    from robopaint_studio.render.episode_video import replay_on_robot
    from robopaint_studio.render.views import episode_views, has_video
    from robopaint_studio.review.sidecar import EpisodeSidecar

    sidecar = EpisodeSidecar.load(sample)
    with open_episode(sample) as episode:
        solution, playback = replay_on_robot(episode, sidecar)
        view = next(v for v in episode_views(episode, sidecar) if has_video(episode, v))
        data = episode_data_from_playback(episode, playback, [view], side=next(iter(solution)))
        w = LeRobotWriter(tmp_path, fps=data.fps)
        res = w.add_episode(data, source=str(sample), params_hash=next(iter(solution.values())).params_hash)
        n = episode.n_frames
    assert res.n_frames == n and not res.skipped
    info = json.loads((tmp_path / "meta/info.json").read_text())
    assert info["total_frames"] == n and info["features"]["observation.state"]["shape"][0] == 22 + 6
    r = _read_rows(tmp_path, "data/chunk-000/file-000.parquet")
    assert r["observation.state"].shape == (n, 28) and np.isfinite(r["observation.state"]).all()
    np.testing.assert_array_equal(r["action"][:-1], r["observation.state"][1:, :22])
    key = f"observation.images.{view.name.replace('/', '_')}"
    frames = _video_frames(tmp_path / f"videos/{key}/chunk-000/file-000.mp4")
    assert len(frames) == n and frames[0].shape == (224, 224, 3)


def test_changed_params_reexports_in_place(tmp_path: Path) -> None:
    export(tmp_path, "v3.0")
    first = _tree(tmp_path)
    w = LeRobotWriter(tmp_path, fps=FPS)
    res = w.add_episode(make_episode(1), source="/episodes/ep1.h5", params_hash="p2")
    assert not res.skipped and res.episode_index == 1
    m = json.loads((tmp_path / "manifest.json").read_text())
    assert [e["params_hash"] for e in m["episodes"]] == ["p1", "p2"]
    after = _tree(tmp_path)
    assert after["data/chunk-000/file-001.parquet"] == first["data/chunk-000/file-001.parquet"]  # same content
    assert json.loads(after["meta/info.json"])["total_episodes"] == 2


def test_mismatched_features_rejected(tmp_path: Path) -> None:
    export(tmp_path, "v2.1")
    data = make_episode(0)
    data.images = {"front": iter([np.zeros((16, 16, 3), np.uint8)] * LENGTHS[0])}
    w = LeRobotWriter(tmp_path, fps=FPS, codebase_version="v2.1")
    with pytest.raises(ValueError, match="features differ"):
        w.add_episode(data, source="/episodes/other.h5", params_hash="p1")
    assert not (tmp_path / "data/chunk-000/episode_000002.parquet").exists()
    assert not (tmp_path / ".export/staging").exists()
    with pytest.raises(ValueError, match="v2.1 export"):
        LeRobotWriter(tmp_path, fps=FPS, codebase_version="v3.0")


def test_non_finite_values_are_refused_not_written_into_the_stats(tmp_path: Path) -> None:
    """NaN tactile in 3 frames: the writer refuses the episode naming the source, the feature and the frames (it
    used to write it, and the dataset's tactile mean, std, q01 and q99 became NaN: invalid strict JSON); nothing of
    it is left; the statistics themselves refuse non-finite values."""
    from robopaint_studio.export.stats import feature_stats

    writer = LeRobotWriter(tmp_path, fps=FPS)
    writer.add_episode(make_episode(0), source="ep0", params_hash="p")
    before = _tree(tmp_path)
    bad = make_episode(1)
    assert bad.tactile is not None
    bad.tactile[[3, 4, 5], 2] = np.nan
    refused = r"ep1: observation.tactile is not finite in 3 frame\(s\) \(frames \[3, 4, 5\]"
    with pytest.raises(ValueError, match=refused):
        writer.add_episode(bad, source="ep1", params_hash="p")
    assert _tree(tmp_path) == before
    stats = json.loads((tmp_path / "meta/stats.json").read_text(), parse_constant=lambda c: pytest.fail(c))
    assert np.isfinite(stats["observation.tactile"]["mean"]).all()
    with pytest.raises(ValueError, match="non-finite values in 1 frame"):
        feature_stats(np.array([[0.0, 1.0], [np.inf, 2.0], [1.0, 1.0]]))
