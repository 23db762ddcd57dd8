"""pack_datasets: real LeRobotWriter shards merged into one dataset, v3.0 packed by size (data files and
concatenated MP4s), v2.1 renumbered; atomic, deterministic, refusing shards that do not match."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from robopaint_studio.export.lerobot import LeRobotWriter, PackOutputError, ShardError, pack_datasets
from robopaint_studio.export.lerobot.file_packing import MIB
from robopaint_studio.export.lerobot.pack_data import parquet_size_mb
from robopaint_studio.export.manifest import Manifest
from robopaint_studio.export.stats import aggregate_stats, from_json
from tests.lerobot_shards import FPS, TASKS, VIEWS, EpisodeSpec, decode, episode, source, tree, write_shard

REPO = Path(__file__).resolve().parents[1]
KEYS = [f"observation.images.{v}" for v in VIEWS]
#: shard -> episodes; episode 3 is much bigger than the limits below (a file of its own)
SHARDS = ([EpisodeSpec(0, 30), EpisodeSpec(1, 40)], [EpisodeSpec(2, 35)], [EpisodeSpec(3, 300)], [EpisodeSpec(4, 30)])
SPECS = [s for shard in SHARDS for s in shard]
CHUNKS = 2  # files per chunk: the 5 files below roll over into chunk-001 and chunk-002


def _shard_file(root: Path, ep: int, key: str | None = None) -> Path:
    c, f = divmod(ep, CHUNKS)
    if key is None:
        return root / f"data/chunk-{c:03d}/file-{f:03d}.parquet"
    return root / f"videos/{key}/chunk-{c:03d}/file-{f:03d}.mp4"


def _shard_episodes(shards: list[Path]) -> list[tuple[Path, int]]:
    return [(root, i) for root, specs in zip(shards, SHARDS, strict=True) for i in range(len(specs))]


def _limits(shards: list[Path]) -> tuple[float, float]:
    """Limits under which episodes 0 and 1 share a file and episode 2 starts the next (LeRobot's rule)."""
    (r0, i0), (r1, i1), (r2, i2) = _shard_episodes(shards)[:3]
    d = [parquet_size_mb(pq.read_metadata(_shard_file(r, i))) for r, i in ((r0, i0), (r1, i1), (r2, i2))]
    v = [max(_shard_file(r, i, k).stat().st_size for k in KEYS) / MIB for r, i in ((r0, i0), (r1, i1), (r2, i2))]
    return d[0] + d[1] + 0.5 * d[2], v[0] + v[1] + 0.5 * v[2]


@pytest.fixture(scope="module")
def shards(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    base = tmp_path_factory.mktemp("shards")
    return [write_shard(base / f"shard{i}", specs, chunks_size=CHUNKS) for i, specs in enumerate(SHARDS)]


@pytest.fixture(scope="module")
def packed(shards: list[Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("packed") / "lerobot"
    data_mb, video_mb = _limits(shards)
    report = pack_datasets(shards=shards, out=out, data_files_size_in_mb=data_mb, video_files_size_in_mb=video_mb)
    assert (report.episodes, report.frames) == (len(SPECS), sum(s.n for s in SPECS))
    assert report.data_files == 4 and report.video_files == {k: 4 for k in KEYS}
    return out


def _episodes(root: Path) -> dict[str, list]:
    return pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pydict()


def test_packing_boundaries_follow_lerobots_size_rule(packed: Path, shards: list[Path]) -> None:
    eps = _episodes(packed)
    where = list(zip(eps["data/chunk_index"], eps["data/file_index"], strict=True))
    # 0 and 1 share file-000; 2 starts the next; 3 (over the limit) and 4 each get one; 2 files per chunk
    assert where == [(0, 0), (0, 0), (0, 1), (1, 0), (1, 1)]
    for k in KEYS:
        assert list(zip(eps[f"videos/{k}/chunk_index"], eps[f"videos/{k}/file_index"], strict=True)) == where
    info = json.loads((packed / "meta/info.json").read_text())
    data_mb, video_mb = _limits(shards)
    assert (info["data_files_size_in_mb"], info["video_files_size_in_mb"]) == (data_mb, video_mb)
    assert info["chunks_size"] == CHUNKS
    # the rule itself, on the written files: a file's episodes plus the next one's source reach the limit
    src = [parquet_size_mb(pq.read_metadata(_shard_file(r, i))) for r, i in _shard_episodes(shards)]
    files = sorted((packed / "data").rglob("*.parquet"))
    assert [f.relative_to(packed).as_posix() for f in files] == [
        "data/chunk-000/file-000.parquet", "data/chunk-000/file-001.parquet",
        "data/chunk-001/file-000.parquet", "data/chunk-001/file-001.parquet"]  # fmt: skip
    first_of_next = [2, 3, 4]
    for f, nxt in zip(files, first_of_next, strict=False):
        assert parquet_size_mb(pq.read_metadata(f)) + src[nxt] >= data_mb
    assert parquet_size_mb(pq.read_metadata(_shard_file(shards[0], 0))) + src[1] < data_mb
    assert src[3] > data_mb  # the big episode really is over the limit, alone in its file
    assert pq.read_metadata(files[0]).num_row_groups == 2  # one row group per episode


def test_indices_tasks_and_frames(packed: Path, shards: list[Path]) -> None:
    eps = _episodes(packed)
    n = [s.n for s in SPECS]
    starts = np.concatenate([[0], np.cumsum(n)[:-1]]).tolist()
    assert eps["episode_index"] == list(range(len(SPECS)))
    assert eps["dataset_from_index"] == starts
    assert eps["dataset_to_index"] == [a + b for a, b in zip(starts, n, strict=True)]
    assert eps["length"] == n
    tasks = pq.read_table(packed / "meta/tasks.parquet").to_pydict()
    assert tasks["task"] == [episode(s).task for s in SPECS][:3] and tasks["task_index"] == [0, 1, 2]
    rows = pq.read_table(sorted((packed / "data").rglob("*.parquet"))).to_pydict()
    assert rows["index"] == list(range(sum(n)))
    assert rows["episode_index"] == [e for e, k in enumerate(n) for _ in range(k)]
    assert rows["frame_index"] == [i for k in n for i in range(k)]
    np.testing.assert_array_equal(np.array(rows["timestamp"], np.float32),
                                  np.array([i / FPS for k in n for i in range(k)], np.float32))  # fmt: skip
    assert [tasks["task"][t] for t in rows["task_index"]] == [TASKS[s.seed % 3] for s in SPECS for _ in range(s.n)]
    # the state columns are the shards' own, in order
    shard_state = [r for root, i in _shard_episodes(shards)
                   for r in pq.read_table(_shard_file(root, i)).column("observation.state").to_pylist()]  # fmt: skip
    assert rows["observation.state"] == shard_state


def test_videos_hold_each_episode_between_its_timestamps(packed: Path, shards: list[Path]) -> None:
    eps = _episodes(packed)
    for k in KEYS:
        for e, (root, i) in enumerate(_shard_episodes(shards)):
            c, f = eps[f"videos/{k}/chunk_index"][e], eps[f"videos/{k}/file_index"][e]
            t0, t1 = eps[f"videos/{k}/from_timestamp"][e], eps[f"videos/{k}/to_timestamp"][e]
            assert t1 - t0 == pytest.approx(SPECS[e].n / FPS)
            packed_frames = [px for t, px in decode(packed / f"videos/{k}/chunk-{c:03d}/file-{f:03d}.mp4")
                             if t0 - 1e-4 <= t < t1 - 1e-4]  # fmt: skip
            own = decode(_shard_file(root, i, k))
            assert len(packed_frames) == len(own) == SPECS[e].n
            for a, (_, b) in zip(packed_frames, own, strict=True):
                np.testing.assert_array_equal(a, b)


def test_meta_equals_one_export_of_the_same_episodes(packed: Path, shards: list[Path], tmp_path: Path) -> None:
    direct = tmp_path / "direct"
    w = LeRobotWriter(direct, fps=FPS, chunks_size=CHUNKS)
    for spec in SPECS:
        w.add_episode(episode(spec), source=source(spec.seed), params_hash="p1")
    for rel in ("meta/stats.json", "meta/tasks.parquet"):
        assert (packed / rel).read_bytes() == (direct / rel).read_bytes(), rel
    # with LeRobot's default limits everything fits one file per kind, and info.json is the export's own
    one = pack_datasets(shards=shards, out=tmp_path / "defaults")
    assert (one.data_files, one.video_files) == (1, {k: 1 for k in KEYS})
    assert (tmp_path / "defaults/meta/info.json").read_bytes() == (direct / "meta/info.json").read_bytes()
    for e in range(len(SPECS)):
        rec = f".export/episodes/episode_{e:06d}.json"
        assert json.loads((packed / rec).read_text()) == json.loads((direct / rec).read_text())
    stats = json.loads((packed / "meta/stats.json").read_text())
    records = [json.loads((packed / f".export/episodes/episode_{e:06d}.json").read_text())["stats"]
               for e in range(len(SPECS))]  # fmt: skip
    agg = aggregate_stats([from_json(r) for r in records])
    assert stats["index"]["max"] == [float(agg["index"]["max"][0])] == [sum(s.n for s in SPECS) - 1.0]


def test_manifest_and_pack_record(packed: Path, shards: list[Path]) -> None:
    m = Manifest.load(packed, "v3.0")
    assert [e.source for e in m.entries] == [source(s.seed) for s in SPECS]
    assert [e.episode_index for e in m.entries] == list(range(len(SPECS)))
    assert m.entries[1].files == tuple(sorted(["data/chunk-000/file-000.parquet",
                                               *(f"videos/{k}/chunk-000/file-000.mp4" for k in KEYS)]))  # fmt: skip
    record = json.loads((packed / ".export/pack.json").read_text())
    assert [s["root"] for s in record["shards"]] == [str(s) for s in shards]
    assert [e["source"] for s in record["shards"] for e in s["episodes"]] == [source(s.seed) for s in SPECS]
    with pytest.raises(ValueError, match="packed dataset"):
        LeRobotWriter(packed, fps=FPS, chunks_size=CHUNKS)


def test_deterministic_whatever_the_shard_folders(packed: Path, shards: list[Path], tmp_path: Path) -> None:
    copies = []
    for i, s in enumerate(shards):
        copies.append(shutil.copytree(s, tmp_path / f"elsewhere_{9 - i}" / "x"))
    again = tmp_path / "again"
    data_mb, video_mb = _limits(shards)
    pack_datasets(shards=copies, out=again, data_files_size_in_mb=data_mb, video_files_size_in_mb=video_mb)
    assert tree(again, ["data", "meta"]) == tree(packed, ["data", "meta"])
    for p in sorted((packed / "videos").rglob("*.mp4")):
        a, b = decode(p), decode(again / p.relative_to(packed))
        assert len(a) == len(b) and all(np.array_equal(x[1], y[1]) and x[0] == y[0] for x, y in zip(a, b, strict=True))


def test_failed_pack_leaves_previous_out(packed: Path, shards: list[Path], tmp_path: Path) -> None:
    out = shutil.copytree(packed, tmp_path / "out")
    before = tree(out, ["."])
    broken = shutil.copytree(shards[1], tmp_path / "broken")
    _shard_file(broken, 0).write_bytes(b"not a parquet file")
    with pytest.raises(ShardError, match=f"shard {broken}: episode 0"):
        pack_datasets(shards=[shards[0], broken], out=out)
    assert tree(out, ["."]) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken", "out"]  # no build folder left behind


def pack_in_child(shards: list[str], out: str) -> None:
    """Run in a subprocess: packs until it blocks on the FIFO the test gave it for a video."""
    pack_datasets(shards=[Path(s) for s in shards], out=Path(out))


def test_killed_pack_leaves_previous_out_and_is_cleaned_up(packed: Path, shards: list[Path], tmp_path: Path) -> None:
    out = shutil.copytree(packed, tmp_path / "out")
    before = tree(out, ["."])
    stuck = shutil.copytree(shards[1], tmp_path / "stuck")
    _shard_file(stuck, 0, KEYS[0]).unlink()
    os.mkfifo(_shard_file(stuck, 0, KEYS[0]))  # opening it blocks: the pack stops there, mid-build
    args = [str(shards[0]), str(stuck)], str(out)
    code = f"from tests.test_lerobot_pack import pack_in_child; pack_in_child(*{args!r})"
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)})
    try:
        build = tmp_path / f".out.build-robopaint-{proc.pid}"
        deadline = time.monotonic() + 60
        while not (build / "data/chunk-000/file-000.parquet").exists():
            assert proc.poll() is None and time.monotonic() < deadline, "the pack did not reach the FIFO"
            time.sleep(0.05)
    finally:
        proc.kill()
        proc.wait()
    assert build.is_dir() and tree(out, ["."]) == before  # half a dataset, but not where out is
    pack_datasets(shards=shards[:2], out=out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "stuck"]
    assert Manifest.load(out, "v3.0").entries[-1].source == source(2)


def test_out_that_is_not_ours_is_refused(shards: list[Path], tmp_path: Path) -> None:
    (tmp_path / "home").mkdir()
    (tmp_path / "home" / "thesis.tex").write_text("years of work")
    with pytest.raises(PackOutputError, match="holds files not written by this exporter"):
        pack_datasets(shards=shards[:1], out=tmp_path / "home")
    assert (tmp_path / "home" / "thesis.tex").read_text() == "years of work"
    with pytest.raises(PackOutputError, match="one of the shards"):
        pack_datasets(shards=shards[:1], out=shards[0])


def test_mismatched_shards_refused(shards: list[Path], tmp_path: Path) -> None:
    other = write_shard(tmp_path / "crf30", [EpisodeSpec(7, 30)], chunks_size=CHUNKS, crf=30)
    with pytest.raises(ShardError, match=r"crf30 cannot be merged .*export settings/crf \(23 vs 30\)"):
        pack_datasets(shards=[shards[0], other], out=tmp_path / "out")
    v21 = write_shard(tmp_path / "v21", [EpisodeSpec(8, 30)], "v2.1", chunks_size=CHUNKS)
    with pytest.raises(ShardError, match=r"differs in codebase_version \('v3.0' vs 'v2.1'\)"):
        pack_datasets(shards=[shards[0], v21], out=tmp_path / "out")
    with pytest.raises(ShardError, match="also in shard"):
        pack_datasets(shards=[shards[0], shards[0]], out=tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_v21_merge_equals_one_export(tmp_path: Path) -> None:
    a = write_shard(tmp_path / "a", [EpisodeSpec(0, 30), EpisodeSpec(1, 40)], "v2.1")
    b = write_shard(tmp_path / "b", [EpisodeSpec(2, 35)], "v2.1")
    report = pack_datasets(shards=[a, b], out=tmp_path / "merged")
    assert (report.episodes, report.data_files, report.video_files) == (3, 3, {k: 3 for k in KEYS})
    direct = write_shard(tmp_path / "direct", [EpisodeSpec(0, 30), EpisodeSpec(1, 40), EpisodeSpec(2, 35)], "v2.1")
    assert tree(tmp_path / "merged", ["data", "meta", "videos"]) == tree(direct, ["data", "meta", "videos"])
    merged = Manifest.load(tmp_path / "merged", "v2.1")
    assert [e.content_hash for e in merged.entries] == [e.content_hash for e in Manifest.load(direct, "v2.1").entries]


@pytest.mark.skipif(not Path("/tmp/lerobotvenv/bin/python").exists(), reason="no lerobot venv (README)")
def test_real_lerobot_loads_the_packed_dataset(packed: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    run = subprocess.run(["/tmp/lerobotvenv/bin/python", str(REPO / "scripts/check_lerobot.py"), str(packed),
                          "--episodes", str(len(SPECS)), "--samples", "40"],
                         capture_output=True, text=True, timeout=600, env=env)  # fmt: skip
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
