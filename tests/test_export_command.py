"""``robopaint-studio export``: a folder's approved episodes (the sample) to DF-2R and LeRobot v3.0; the
review record lands in the DF-2R file; a re-run skips what is done; unreviewed episodes are left out."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import av
import h5py
import pyarrow.parquet as pq


def test_export_approved_episodes(sample: Path, tmp_path: Path, capsys) -> None:
    from robopaint_studio.cli import main
    from robopaint_studio.review.store import ReviewStore

    folder = tmp_path / "episodes"
    folder.mkdir()
    shutil.copy(sample, folder / sample.name)
    shutil.copy(sample, folder / "episode_000009_000000_R3_S01_glove.hdf5")  # left unreviewed
    out = tmp_path / "out"
    assert main(["export", str(folder), "-o", str(out), "--format", "both", "--size", "96"]) == 0
    assert "no episodes" in capsys.readouterr().out  # nothing approved yet
    with ReviewStore.open(folder) as store:
        store.set_status(sample.name, "approved", user="alice", params_hash="p")
        store.add_tag(sample.name, "good", user="alice")
    assert main(["export", str(folder), "-o", str(out), "--format", "both", "--size", "96"]) == 0
    printed = capsys.readouterr().out
    assert f"exported  {sample.name}" in printed and "episode_000009" not in printed

    df2r = out / "df2r" / sample.name.replace("_glove.hdf5", "_dh13.hdf5")
    with h5py.File(df2r) as f:
        root = f.get("dataset", f)
        record = json.loads(root.attrs["review_record"])
        assert record["status"] == "approved" and record["tags"] == ["good"] and record["updated_by"] == "alice"
        assert root.attrs["retarget_params_hash"] and root.attrs["retarget_tool_version"]

    info = json.loads((out / "lerobot" / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["total_episodes"] == 1
    n = info["total_frames"]
    table = pq.read_table(next((out / "lerobot" / "data").rglob("*.parquet")))
    assert table.num_rows == n and len(table["action"][0]) == 22
    video = next((out / "lerobot" / "videos").rglob("*.mp4"))
    with av.open(str(video)) as c:
        frames = sum(1 for _ in c.decode(video=0))
        assert frames == n and c.streams.video[0].width == 96
    manifest = json.loads((out / "lerobot" / "manifest.json").read_text())
    assert json.dumps(manifest).count(sample.name) >= 1

    def contents() -> dict[Path, bytes]:
        return {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}

    before = contents()
    assert main(["export", str(folder), "-o", str(out), "--format", "both", "--size", "96"]) == 0
    assert f"skipped  {sample.name}" in capsys.readouterr().out
    assert contents() == before  # the same files, byte for byte (the dataset's meta is rebuilt identically)


def test_nominal_fps_rounds_a_measured_rate() -> None:
    from robopaint_studio.export.episode import nominal_fps

    assert nominal_fps(30.000164850739004) == 30.0 and nominal_fps(29.998119580960495) == 30.0
    assert nominal_fps(12.5) == 12.5 and nominal_fps(29.0) == 29.0
