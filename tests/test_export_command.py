"""``robopaint-studio export``: a folder's approved episodes (the sample) to DF-2R and LeRobot v3.0; the
review record lands in the DF-2R file; a re-run skips what is done; unreviewed episodes are left out; an export
killed half-way and run again ends identical to an uninterrupted one. The export and the killed export run on the
1.5 s sample (what they check does not depend on the length, and it halves them); the occlusion tests measure the
5 s one, and the half-written kill keeps it (its writer's window; the short one saved no time there)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import av
import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest

REPO = Path(__file__).resolve().parents[1]


def test_export_approved_episodes(short_sample: Path, tmp_path: Path, capsys) -> None:
    from robopaint_studio.cli import main
    from robopaint_studio.retarget.presets import load_preset, preset_for_object
    from robopaint_studio.review.store import ReviewStore

    folder = tmp_path / "episodes"
    folder.mkdir()
    shutil.copy(short_sample, folder / short_sample.name)
    shutil.copy(short_sample, folder / "episode_000009_000000_R3_S01_glove.hdf5")  # left unreviewed
    out = tmp_path / "out"
    assert main(["export", str(folder), "-o", str(out), "--format", "both", "--size", "96"]) == 0
    assert "no episodes" in capsys.readouterr().out  # nothing approved yet
    preset = load_preset(preset_for_object("bottle"))
    with ReviewStore.open(folder) as store:
        store.set_status(short_sample.name, "approved", user="alice", params_hash=preset.hash(),
                         params=preset.to_dict())
        store.add_tag(short_sample.name, "good", user="alice")
    assert main(["export", str(folder), "-o", str(out), "--format", "both", "--size", "96"]) == 0
    printed = capsys.readouterr().out
    assert f"exported  {short_sample.name}" in printed and "episode_000009" not in printed

    df2r = out / "df2r" / short_sample.name.replace("_glove.hdf5", "_dh13.hdf5")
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
    # the synthesised DexH13 tactile, per pad (right hand: the one on the robot), touches something
    pads = info["features"]["observation.tactile"]["names"]
    assert len(pads) == 11 and all(p.startswith("right_") and "tactile_link" in p for p in pads)
    tactile = np.array(table["observation.tactile"].to_pylist(), dtype=np.float32)
    assert tactile.shape == (n, 11) and (tactile >= 0).all() and tactile.max() > 0
    video = next((out / "lerobot" / "videos").rglob("*.mp4"))
    with av.open(str(video)) as c:
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
        assert len(frames) == n and c.streams.video[0].width == 96 and c.streams.video[0].height == 96
    # --fit pad (default): the whole 16:10 view, black bars above and below, the picture between them
    rows = np.stack(frames).astype(int).mean(axis=(0, 2, 3))
    assert rows[:10].max() < 12 and rows[-10:].max() < 12 and rows[30:66].min() > 30, rows
    manifest = json.loads((out / "lerobot" / "manifest.json").read_text())
    assert json.dumps(manifest).count(short_sample.name) >= 1
    # the physics check's summary with the episode, as valid JSON (no NaN), and in the DF-2R metrics
    physics = manifest["episodes"][0]["physics"]
    assert physics["physics_object"] == "bottle" and isinstance(physics["physics_success"], bool)
    assert physics["object_pos_dev_max_mm"] > 0 and physics["physics_params_hash"]
    json.loads(json.dumps(manifest), parse_constant=lambda c: pytest.fail(f"{c} in the manifest"))
    with h5py.File(df2r) as f:
        assert f["dataset/retarget_metrics/righthand"].attrs["physics_success"] == physics["physics_success"]

    def contents() -> dict[Path, bytes]:
        return {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}

    before = contents()
    assert main(["export", str(folder), "-o", str(out), "--format", "both", "--size", "96"]) == 0
    assert f"skipped  {short_sample.name}" in capsys.readouterr().out
    assert contents() == before  # the same files, byte for byte (the dataset's meta is rebuilt identically)


def test_export_uses_the_approved_parameters(sample: Path, tmp_path: Path, capsys) -> None:
    """An episode approved with tuned parameters is exported with them, not its object's preset; the plan says
    so before anything is written; an approval whose parameters are unknown is refused, not silently swapped."""
    from robopaint_studio.cli import main
    from robopaint_studio.retarget.presets import load_preset, preset_for_object
    from robopaint_studio.review.store import ReviewStore

    folder = tmp_path / "episodes"
    folder.mkdir()
    tuned_name, unknown_name = sample.name, "episode_000002_000000_R3_S01_glove.hdf5"
    shutil.copy(sample, folder / tuned_name)
    shutil.copy(sample, folder / unknown_name)
    preset_name = preset_for_object("bottle")
    tuned = load_preset(preset_name).replace(tactile_weight=0.123, lambda_pos=3.21)
    with ReviewStore.open(folder) as store:
        store.set_status(tuned_name, "approved", user="ana", params_hash=tuned.hash(), params=tuned.to_dict(),
                         preset=f"{preset_name} (edited)")  # fmt: skip
        time.sleep(0.01)  # the stored times have millisecond resolution
        store.add_tag(tuned_name, "later edit", user="bob")
        store.set_status(unknown_name, "approved", user="ana", params_hash="9722f749deadbeef")
    out = tmp_path / "out"
    assert main(["export", str(folder), "-o", str(out), "--format", "df2r", "--dry-run"]) == 1
    plan = capsys.readouterr().out
    assert f"{tuned_name}  params {tuned.hash()} ({preset_name} (edited); approved)" in plan
    assert f"REFUSED  {unknown_name}: approved with parameters 9722f749deadbeef" in plan and "--params preset" in plan
    assert not out.exists()  # a dry run writes nothing

    assert main(["export", str(folder), "-o", str(out), "--format", "df2r"]) == 1  # the refusal fails the run
    printed = capsys.readouterr().out
    assert printed.index(f"params {tuned.hash()}") < printed.index(f"exported  {tuned_name}")  # plan first
    assert f"FAILED  {unknown_name}: refused" in printed
    with h5py.File(out / "df2r" / tuned_name.replace("_glove.hdf5", "_dh13.hdf5")) as f:
        root = f.get("dataset", f)
        assert root.attrs["retarget_params_hash"] == tuned.hash() != load_preset(preset_name).hash()
        record = json.loads(root.attrs["review_record"])
        assert record["params_hash"] == tuned.hash() and record["decided_by"] == "ana"
        assert record["updated_by"] == "bob" and record["decided_at"] < record["updated_at"]
    assert not (out / "df2r" / unknown_name.replace("_glove.hdf5", "_dh13.hdf5")).exists()

    # asked for plainly: the object's preset, with a warning that it is not what was decided
    assert main(["export", str(folder), "-o", str(out), "--format", "df2r", "--params", "preset"]) == 0
    printed = capsys.readouterr().out
    assert "warning: decided with parameters 9722f749deadbeef" in printed and f"exported  {unknown_name}" in printed


def test_nominal_fps_rounds_a_measured_rate() -> None:
    from robopaint_studio.export.episode import nominal_fps

    assert nominal_fps(30.000164850739004) == 30.0 and nominal_fps(29.998119580960495) == 30.0
    assert nominal_fps(12.5) == 12.5 and nominal_fps(29.0) == 29.0


def _dataset_files(root: Path) -> dict[str, bytes]:
    """Every file's bytes; the pack record's shard folders by name (they are under each export's own OUT)."""
    files = {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}
    if ".export/pack.json" in files:
        record = json.loads(files[".export/pack.json"])
        for shard in record["shards"]:
            shard["root"] = Path(shard["root"]).name
        files[".export/pack.json"] = json.dumps(record, sort_keys=True).encode()
    return files


@pytest.mark.slow
def test_a_killed_export_resumes_to_the_same_dataset(short_sample: Path, tmp_path: Path) -> None:
    """Two approved episodes; the command is killed (SIGKILL) while it works on the second, once the first one's
    shard is committed: no dataset is visible (the pack is the last step and replaces ``OUT/lerobot`` as a whole),
    the run again keeps the first shard as it was and ends with a dataset byte-identical to an uninterrupted
    export."""
    from robopaint_studio.review.store import ReviewStore

    folder = tmp_path / "episodes"
    folder.mkdir()
    names = [short_sample.name, "episode_000002_000000_R3_S01_glove.hdf5"]
    for name in names:
        shutil.copy(short_sample, folder / name)
    with ReviewStore.open(folder) as store:
        for name in names:
            store.set_status(name, "approved", user="alice")  # no parameters recorded: the preset, with a warning
    # two views: painted in two worker processes, which the kill takes down too
    cmd = [sys.executable, "-m", "robopaint_studio", "export", str(folder), "--format", "lerobot", "--size", "64",
           "--view", "RGB_Camera0", "--view", "RGB_Camera2"]  # fmt: skip
    env = dict(os.environ)

    ref = tmp_path / "ref"
    done = subprocess.run([*cmd, "-o", str(ref)], cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr

    cut = tmp_path / "cut"
    proc = subprocess.Popen([*cmd, "-o", str(cut)], cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and proc.poll() is None:
            if _committed_shards(cut):
                break
            time.sleep(0.05)
        time.sleep(1.0)  # into the second episode: retargeting, painting or encoding it
        assert proc.poll() is None, "the export ended before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)  # the exporter and its view workers
    finally:
        proc.wait(30)
    committed = _committed_shards(cut)
    assert [p.name.rsplit("-", 1)[0] for p in committed] == [names[0].removesuffix(".hdf5")]
    assert not (cut / "lerobot" / "manifest.json").exists()  # no partial dataset
    first = _dataset_files(committed[0])

    again = subprocess.run([*cmd, "-o", str(cut)], cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stdout + again.stderr
    assert f"skipped  {names[0]}" in again.stdout and f"exported  {names[1]}" in again.stdout
    assert _dataset_files(committed[0]) == first  # the first episode kept as it was
    assert _dataset_files(cut / "lerobot") == _dataset_files(ref / "lerobot")


def _committed_shards(out: Path) -> list[Path]:
    from robopaint_studio.export.episode_shards import shards_dir

    base = shards_dir(out)
    return sorted(p for p in base.glob("*") if not p.name.startswith(".")) if base.is_dir() else []


def _approve(folder: Path, name: str) -> None:
    from robopaint_studio.retarget.presets import load_preset, preset_for_object
    from robopaint_studio.review.store import ReviewStore

    preset = load_preset(preset_for_object("bottle"))
    with ReviewStore.open(folder) as store:
        store.set_status(name, "approved", user="alice", params_hash=preset.hash(), params=preset.to_dict())


def test_export_chooses_a_base_the_arm_does_not_hide_the_scene_from(sample: Path, tmp_path: Path, capsys) -> None:
    """No base in the sidecar: the exported view gets a base where the arm hides (almost) nothing, and the
    manifest records the occlusion measured in that view (every 3rd frame), with no frame flagged."""
    from robopaint_studio.cli import main
    from robopaint_studio.export import OCCLUSION_STRIDE

    folder = tmp_path / "episodes"
    folder.mkdir()
    shutil.copy(sample, folder / sample.name)
    _approve(folder, sample.name)
    out = tmp_path / "out"
    args = ["export", str(folder), "-o", str(out), "--size", "64", "--view", "RGB_Camera0"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert f"exported  {sample.name}" in printed and "warning" not in printed
    entry = json.loads((out / "lerobot" / "manifest.json").read_text())["episodes"][0]
    record = entry["occlusion"]["RGB_Camera0"]
    assert record["stride"] == OCCLUSION_STRIDE and record["threshold"] == 0.3
    assert record["measured_frames"] == len(range(0, entry["n_frames"], OCCLUSION_STRIDE))
    assert record["flagged_frames"] == [] and record["hand_hidden_mean"] < 0.03 and record["hand_hidden_max"] < 0.3
    assert record["object_hidden_max"] is not None and record["object_hidden_max"] < 0.3


def test_a_base_that_hides_the_hand_is_flagged_or_refused(sample: Path, tmp_path: Path, capsys) -> None:
    """The sidecar puts the robot at the old default base, where the UR5 stands between RGB_Camera0 and the
    hand: the export warns which frames the arm hides the hand or the bottle in (manifest and output, also when
    a re-run skips it), and ``--refuse-occluded`` fails the episode, naming the view and frames, writing none
    of it."""
    from robopaint_studio.cli import main
    from robopaint_studio.episode import estimate_table_pose, open_episode
    from robopaint_studio.render.placement import episode_robot_base
    from robopaint_studio.review.sidecar import EpisodeSidecar

    folder = tmp_path / "episodes"
    folder.mkdir()
    file = folder / sample.name
    shutil.copy(sample, file)
    _approve(folder, sample.name)
    with open_episode(file) as episode:
        T_old = episode_robot_base(episode, "right", estimate_table_pose(episode))
    sidecar = EpisodeSidecar.load(file)
    sidecar.set_robot_base(T_old)
    sidecar.save()
    out = tmp_path / "out"
    args = ["export", str(folder), "-o", str(out), "--size", "64", "--view", "RGB_Camera0"]

    assert main([*args, "--refuse-occluded"]) == 1
    printed = capsys.readouterr().out
    failed = next(line for line in printed.splitlines() if "FAILED" in line)
    assert f"{sample.name}: occluded: RGB_Camera0: the arm hides > 30 % of the hand or an object in" in failed
    assert "frames measured (every 3rd): " in failed and failed.rstrip()[-1].isdigit()  # the frames, as runs
    assert not [p for p in out.rglob("*") if p.is_file()]  # nothing of it written

    assert main(args) == 0  # without --refuse-occluded: written, with the warning
    printed = capsys.readouterr().out
    assert f"exported  {sample.name}" in printed
    warning = next(line for line in printed.splitlines() if "warning: RGB_Camera0: the arm hides > 30 %" in line)
    entry = json.loads((out / "lerobot" / "manifest.json").read_text())["episodes"][0]
    record = entry["occlusion"]["RGB_Camera0"]
    assert len(record["flagged_frames"]) > 0.3 * record["measured_frames"]  # measured: 35 of 50
    # (measured 0.25 and 0.50, with the table on the objects' rest poses)
    assert record["hand_hidden_mean"] > 0.15 and record["object_hidden_max"] > 0.4
    assert f"in {len(record['flagged_frames'])} of {record['measured_frames']} frames" in warning
    assert main(args) == 0  # a re-run skips it and still says so
    printed = capsys.readouterr().out
    assert f"skipped  {sample.name}" in printed and warning in printed.splitlines()


def test_occlusion_record_and_warnings() -> None:
    """Per view: rounded fractions (None: never in view) and the frames over the threshold, told as runs of
    the measured frames; a manifest entry without the record (an older export) loads and is written as before."""
    from robopaint_studio.export import occlusion_record, occlusion_warnings
    from robopaint_studio.export.manifest import ManifestEntry
    from robopaint_studio.render.occlusion import OcclusionReport

    nan = float("nan")
    frames = np.arange(0, 24, 3)
    hand = np.array([[0.0, 0.1, 0.4, 0.5, 0.2, 0.0, 0.35, 0.1], [nan] * 8])
    obj = np.array([[nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    zeros = np.zeros((2, 8), dtype=np.int64)
    report = OcclusionReport(("A", "B"), frames, hand, obj, zeros, zeros, 160)
    record = occlusion_record(report, 0.3, stride=3)
    a = record["A"]
    assert a["hand_hidden_mean"] == pytest.approx(0.2062, abs=1e-4) and a["hand_hidden_max"] == 0.5
    assert a["object_hidden_max"] == 0.0 and a["flagged_frames"] == [6, 9, 18]
    assert (a["measured_frames"], a["threshold"], a["stride"]) == (8, 0.3, 3)
    assert record["B"]["hand_hidden_mean"] is None and record["B"]["flagged_frames"] == []
    assert occlusion_warnings(record) == [
        "A: the arm hides > 30 % of the hand or an object in 3 of 8 frames measured (every 3rd): 6-9, 18"
    ]
    old = {"episode_index": 0, "source": "x", "task": "t", "n_frames": 3, "params_hash": "p", "export_hash": "e",
           "content_hash": "c", "files": ["a"]}  # fmt: skip
    entry = ManifestEntry.from_json(old)
    assert entry.occlusion is None and "occlusion" not in entry.to_json()
    again = ManifestEntry.from_json({**old, "occlusion": record})
    assert again.occlusion == record and again.to_json()["occlusion"] == record


def test_log_robot_chooses_the_base_for_the_painted_cameras(sample: Path, tmp_path: Path, monkeypatch) -> None:
    """``log --robot --paint CAMERA`` replays the hand with the base chosen for the cameras it paints."""
    from robopaint_studio.cli import main
    from robopaint_studio.render import episode_video

    seen: list[Any] = []

    class Stop(Exception):
        pass

    def replay(episode: Any, sidecar: Any, **kw: Any) -> None:
        seen.append(kw.get("views"))
        raise Stop  # what follows (retargeting, logging) is not this test's

    monkeypatch.setattr(episode_video, "replay_on_robot", replay)
    with pytest.raises(Stop):
        main(["log", str(sample), "-o", str(tmp_path / "x.rrd"), "--robot", "--paint", "RGB_Camera0"])
    assert [v.name for v in seen[0]] == ["RGB_Camera0"]
    assert main(["log", str(sample), "-o", str(tmp_path / "x.rrd"), "--robot", "--paint", "NoSuchCamera"]) == 2


def test_every_input_is_accounted_for(sample: Path, tmp_path: Path, capsys) -> None:
    """An unreadable file is a failure with its error (exit 1), not left out: alone, it used to say "no episodes
    with review status 'any'" and exit 0. Files of another review status are counted as skipped."""
    from robopaint_studio.cli import main
    from robopaint_studio.review.store import ReviewStore

    folder = tmp_path / "episodes"
    folder.mkdir()
    broken = folder / "episode_000007_000000_R3_S01_glove.hdf5"
    broken.write_bytes(b"not an HDF5 file at all")
    out = tmp_path / "out"
    assert main(["export", str(folder), "-o", str(out), "--format", "df2r", "--status", "any"]) == 1
    printed = capsys.readouterr().out
    assert f"FAILED  {broken.name}: unreadable: {broken}: /: expected a readable HDF5 file" in printed
    assert "no episodes" not in printed
    assert "1 file(s): 0 exported, 0 skipped, 1 failed" in printed

    shutil.copy(sample, folder / sample.name)  # left unreviewed
    with ReviewStore.open(folder) as store:
        store.set_status(broken.name, "approved", user="alice")
    assert main(["export", str(folder), "-o", str(out), "--format", "df2r", "--dry-run"]) == 1
    plan = capsys.readouterr().out
    assert f"REFUSED  {broken.name}: unreadable" in plan
    assert "skipped  1 file(s) of another review status (unreviewed 1)" in plan


def _strict_json(text: str) -> Any:
    def refuse(constant: str) -> None:
        raise AssertionError(f"{constant} in strict JSON")

    return json.loads(text, parse_constant=refuse)


@pytest.mark.slow
def test_non_finite_tactile_is_refused_or_its_frames_dropped(sample: Path, tmp_path: Path, capsys) -> None:
    """NaN tactile in 3 frames: the episode is refused, naming the file, the HDF5 path and the frames (before, the
    dataset's tactile statistics became NaN); ``--skip-bad-frames`` exports it without those frames, says so, and
    the dataset's statistics are finite, strict JSON."""
    from robopaint_studio.cli import main

    folder = tmp_path / "episodes"
    folder.mkdir()
    episode = folder / sample.name
    shutil.copy(sample, episode)
    tactile = "/dataset/observation/righthand/tactile/data"
    with h5py.File(episode, "r+") as f:
        rows = f[tactile][...]
        rows[40:43] = np.nan
        f[tactile][...] = rows
        n = len(rows)
    _approve(folder, sample.name)
    out = tmp_path / "out"
    args = ["export", str(folder), "-o", str(out), "--format", "both", "--size", "64"]
    assert main(args) == 1
    printed = capsys.readouterr().out
    assert f"FAILED  {sample.name}: {episode}: non-finite values in 3 frames (40-42): {tactile}" in printed
    assert "--skip-bad-frames" in printed
    assert not (out / "df2r" / sample.name.replace("_glove.hdf5", "_dh13.hdf5")).exists()
    assert not (out / "lerobot" / "manifest.json").exists()

    assert main([*args, "--skip-bad-frames"]) == 0
    printed = capsys.readouterr().out
    assert f"exported  {sample.name}" in printed and "3 frames with non-finite values left out" in printed
    root = out / "lerobot"
    stats = _strict_json((root / "meta" / "stats.json").read_text())
    assert np.isfinite(stats["observation.tactile"]["mean"]).all() and np.isfinite(stats["action"]["q99"]).all()
    assert _strict_json((root / "meta" / "info.json").read_text())["total_frames"] == n - 3
    assert json.loads((root / "manifest.json").read_text())["episodes"][0]["dropped_frames"] == [40, 41, 42]
    table = pq.read_table(next((root / "data").rglob("*.parquet")))
    assert np.isfinite(np.array(table["observation.tactile"].to_pylist())).all()
    with h5py.File(out / "df2r" / sample.name.replace("_glove.hdf5", "_dh13.hdf5")) as f:
        assert json.loads(f["dataset"].attrs["bad_frames"])["sources"] == {tactile: [40, 41, 42]}


def _h5_content(path: Path) -> dict[str, Any]:
    """Every object's attributes and data (hashed), less the write time: a DF-2R file's content."""
    import hashlib

    def value(v: Any) -> bytes:
        v = np.asarray(v)
        return repr(v.tolist()).encode() if v.dtype.kind == "O" else v.tobytes()  # objects: not their addresses

    out: dict[str, Any] = {}
    with h5py.File(path, "r") as f:
        def add(name: str, item: Any) -> None:
            attrs = {k: value(v) for k, v in item.attrs.items() if k != "retarget_time"}
            data = hashlib.sha256(value(item[()])).hexdigest() if isinstance(item, h5py.Dataset) else None
            out[name] = (attrs, data)

        add("/", f)
        f.visititems(add)
    return out


@pytest.mark.slow
def test_a_kill_while_a_file_is_half_written_is_cleaned_by_the_resume(sample: Path, tmp_path: Path) -> None:
    """SIGKILL the export while its DF-2R file is half-written (its hidden temporary is there): the re-run removes
    the dead writer's temporary and ends with the same outputs as an uninterrupted export (LeRobot byte for byte;
    the DF-2R file but for its write time)."""
    folder = tmp_path / "episodes"
    folder.mkdir()
    shutil.copy(sample, folder / sample.name)
    _approve(folder, sample.name)
    cmd = [sys.executable, "-m", "robopaint_studio", "export", str(folder), "--format", "both", "--size", "64"]
    ref = tmp_path / "ref"
    done = subprocess.run([*cmd, "-o", str(ref)], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr

    cut = tmp_path / "cut"
    proc = subprocess.Popen([*cmd, "-o", str(cut)], cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and proc.poll() is None:
            if any(".tmp-" in p.name for p in (cut / "df2r").glob(".*")):
                break
            time.sleep(0.005)
        assert proc.poll() is None, "the export ended before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)  # the exporter and its writer and view processes
    finally:
        proc.wait(30)
    left = [p for p in cut.rglob("*") if ".tmp-" in p.name]
    assert left, "the kill did not land while a file was half-written"

    again = subprocess.run([*cmd, "-o", str(cut)], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stdout + again.stderr
    assert not [p for p in cut.rglob("*") if ".tmp-" in p.name]
    assert _dataset_files(cut / "lerobot") == _dataset_files(ref / "lerobot")
    name = sample.name.replace("_glove.hdf5", "_dh13.hdf5")
    assert sorted(p.name for p in (cut / "df2r").iterdir()) == [name]
    assert _h5_content(cut / "df2r" / name) == _h5_content(ref / "df2r" / name)
