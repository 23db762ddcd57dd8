"""Damaged episodes through every command: never a traceback, a clear outcome for each.

Each damage below is one a real recording (or a hostile file) can have; each is applied to a copy of a short
sample and the copy is run through ``inspect``, ``retarget``, ``render``, ``log`` and ``export`` as a user
would (``robopaint_studio.cli.main``, in this process: an uncaught exception is the traceback a user would
see). The contract for every pair: the command returns 0 (it worked, and says what it made of the damage where
it matters) or reports an error in one line naming the file; ``inspect`` names the damage; ``export`` never
writes the damaged data silently.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest

from robopaint_studio.cli import main
from robopaint_studio.sample.generate import SampleOptions, generate_sample

pytestmark = pytest.mark.slow

OBS = "dataset/observation"


def _rows(f: h5py.File, path: str, edit: Callable[[np.ndarray], None]) -> None:
    data = f[path][...]
    edit(data)
    f[path][...] = data


def _replace(f: h5py.File, path: str, data: np.ndarray) -> None:
    attrs = dict(f[path].attrs)
    del f[path]
    f.create_dataset(path, data=data)
    f[path].attrs.update(attrs)


def _nan_rows(a: np.ndarray) -> None:
    a[5:8] = np.nan


def _zero_quaternion(a: np.ndarray) -> None:
    a[5:8, 3:7] = 0.0


def _swap_clock(a: np.ndarray) -> None:
    a[[4, 5]] = a[[5, 4]]


def _duplicate_clock(a: np.ndarray) -> None:
    a[6] = a[5]


def _garbage(a: np.ndarray) -> None:
    a[:] = 7


def _zero(a: np.ndarray) -> None:
    a[...] = 0.0


#: name -> (how the file is damaged, the anomaly kind ``inspect`` must report; None: the file does not open)
DAMAGES: dict[str, tuple[Callable[[h5py.File], None], str | None]] = {
    "nan_joints": (lambda f: _rows(f, f"{OBS}/righthand/joints/data", _nan_rows), "nan_joints"),
    "nan_wrist_pose": (lambda f: _rows(f, f"{OBS}/righthand/handpose/data", _nan_rows), "nan_pose"),
    "zero_quaternion": (lambda f: _rows(f, f"{OBS}/righthand/handpose/data", _zero_quaternion), "nan_pose"),
    "nan_tactile": (lambda f: _rows(f, f"{OBS}/righthand/tactile/data", _nan_rows), "nan_tactile"),
    "tactile_width": (lambda f: _replace(f, f"{OBS}/righthand/tactile/data",
                                         f[f"{OBS}/righthand/tactile/data"][:, :-5]), "tactile"),  # fmt: skip
    "right_joints_width": (lambda f: _replace(f, f"{OBS}/righthand/joints/data",
                                              f[f"{OBS}/righthand/joints/data"][:, :20]), "names"),  # fmt: skip
    "object_width": (lambda f: _replace(f, f"{OBS}/obj0/data", f[f"{OBS}/obj0/data"][:, :16]), "shape"),
    "zero_extrinsics": (lambda f: _rows(f, f"{OBS}/image/RGB_Camera2/extrinsics", _zero), "calibration"),
    "clock_backwards": (lambda f: _rows(f, f"{OBS}/aligned_timestamp", _swap_clock), "clock"),
    "clock_duplicated": (lambda f: _rows(f, f"{OBS}/aligned_timestamp", _duplicate_clock), "clock"),
    "corrupt_video": (lambda f: _rows(f, f"{OBS}/image/RGB_Camera2/data", _garbage), "video"),
    "no_observation": (lambda f: f.__delitem__(OBS), None),
}


@pytest.fixture(scope="module")
def short(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return generate_sample(tmp_path_factory.mktemp("hostile") / "episode_000000_000000_R3_S01_glove.hdf5",
                           SampleOptions(seed=0, duration_s=1.1))  # fmt: skip


@pytest.fixture(scope="module")
def damaged(short: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("damaged")
    out = {}
    for name, (damage, _) in DAMAGES.items():
        folder = root / name
        folder.mkdir()
        path = folder / short.name
        shutil.copy(short, path)
        with h5py.File(path, "r+") as f:
            damage(f)
        out[name] = path
    truncated = root / "truncated"
    truncated.mkdir()
    (truncated / short.name).write_bytes(short.read_bytes()[: short.stat().st_size * 2 // 3])
    out["truncated"] = truncated / short.name
    return out


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    rc = main(args)  # an exception escaping here is the traceback a user would have seen
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def _check_outcome(name: str, command: str, rc: int, err: str, path: Path) -> None:
    assert rc in (0, 1, 2), (name, command, rc, err)
    assert "Traceback" not in err, (name, command, err)
    if rc != 0:
        errors = [line for line in err.splitlines() if line.startswith("error:")]
        assert errors, (name, command, "failed without saying why", err)
        assert all(str(path.parent) in line or path.name in line for line in errors[:1]), (name, command, errors)


@pytest.mark.parametrize("name", [*DAMAGES, "truncated"])
def test_inspect_names_the_damage(name: str, damaged: dict[str, Path], capsys) -> None:
    path = damaged[name]
    rc, out, err = _run(["inspect", str(path)], capsys)
    _check_outcome(name, "inspect", rc, err, path)
    kind = DAMAGES.get(name, (None, None))[1]
    if kind is None:
        assert rc == 2, (name, out, err)
    else:
        assert rc == 0 and f"[{kind}]" in out, (name, kind, out)


@pytest.mark.parametrize("name", [*DAMAGES, "truncated"])
def test_retarget_render_log_never_trace_back(name: str, damaged: dict[str, Path], tmp_path: Path, capsys) -> None:
    path = damaged[name]
    runs = {
        "retarget": ["retarget", str(path), "-o", str(tmp_path / "out_dh13.hdf5")],
        "render": ["render", str(path), "--view", "RGB_Camera2", "--frames", "0:2", "-o", str(tmp_path / "r.mp4")],
        "log": ["log", str(path), "-o", str(tmp_path / "l.rrd")],
    }
    for command, args in runs.items():
        rc, out, err = _run(args, capsys)
        _check_outcome(name, command, rc, err, path)
    assert not [p.name for p in tmp_path.iterdir() if ".tmp" in p.name], "a temporary file was left"


#: what the export makes of each damage: "refused" (exit 1, the reason named, nothing of it written), "lerobot
#: refused" (a camera that cannot be decoded: the DF-2R file, which copies the payload as it is, is written)
EXPORT_OUTCOME = {
    "nan_joints": "refused", "nan_wrist_pose": "refused", "zero_quaternion": "refused", "nan_tactile": "refused",
    "tactile_width": "refused", "right_joints_width": "refused", "object_width": "refused",
    "zero_extrinsics": "refused", "clock_backwards": "refused", "clock_duplicated": "refused",
    "corrupt_video": "lerobot refused", "no_observation": "refused", "truncated": "refused",
}  # fmt: skip


@pytest.mark.parametrize("name", [*DAMAGES, "truncated"])
def test_export_never_writes_damaged_data_silently(name: str, damaged: dict[str, Path], tmp_path: Path,
                                                   capsys) -> None:  # fmt: skip
    path = damaged[name]
    out = tmp_path / "out"
    rc, stdout, err = _run(["export", str(path.parent), "-o", str(out), "--format", "both", "--status", "any",
                            "--view", "RGB_Camera2"], capsys)  # fmt: skip
    assert "Traceback" not in err, (name, err)
    said = stdout + err
    assert rc == 1 and ("REFUSED" in said or "FAILED" in said), (name, rc, said)
    assert not (out / "lerobot" / "meta" / "stats.json").exists(), name
    if EXPORT_OUTCOME[name] == "refused":
        assert not list((out / "df2r").glob("*.hdf5")) if (out / "df2r").exists() else True, name
    assert not [p for p in out.rglob("*") if ".tmp" in p.name] if out.exists() else True, "a temporary file was left"


@pytest.mark.parametrize(("name", "flag"),
                         [("tactile_width", "--accept-anomalies"), ("nan_joints", "--skip-bad-frames")])  # fmt: skip
def test_the_documented_flags_export_a_damaged_episode(name: str, flag: str, damaged: dict[str, Path], tmp_path: Path,
                                                       capsys) -> None:  # fmt: skip
    """What the user asked for: an episode refused above is exported with the flag (and says how)."""
    import json

    path = damaged[name]
    out = tmp_path / "out"
    rc, stdout, err = _run(["export", str(path.parent), "-o", str(out), "--format", "lerobot", "--status", "any",
                            "--view", "RGB_Camera2", flag], capsys)  # fmt: skip
    assert rc == 0, (name, stdout, err)
    stats = json.loads((out / "lerobot" / "meta" / "stats.json").read_text())  # strict JSON: no NaN in it
    assert np.isfinite(np.asarray(stats["observation.state"]["mean"], dtype=float)).all()
    said = stdout + err
    assert ("exported with" in said) if flag == "--accept-anomalies" else ("left out of the LeRobot" in said), said


def test_a_corrupt_review_store_is_one_line(short: Path, tmp_path: Path, capsys) -> None:
    """export and serve over a folder whose review store is not a database: one line naming it, exit 2."""
    import subprocess
    import sys

    folder = tmp_path / "episodes"
    folder.mkdir()
    shutil.copy(short, folder / short.name)
    (folder / ".robopaint").mkdir()
    store = folder / ".robopaint" / "review.sqlite"
    store.write_bytes(b"this is not a database\n" * 100)
    before = store.read_bytes()
    rc, out, err = _run(["export", str(folder), "-o", str(tmp_path / "out"), "--status", "any"], capsys)
    assert rc == 2 and "Traceback" not in err and str(store) in err, (rc, out, err)
    serve = subprocess.run([sys.executable, "-m", "robopaint_studio", "serve", str(folder), "--port", "0"],
                           capture_output=True, text=True, timeout=120)  # fmt: skip
    assert serve.returncode == 2 and "Traceback" not in serve.stderr and str(store) in serve.stderr, serve.stderr
    assert store.read_bytes() == before  # never "repaired" or overwritten


def test_check_lists_what_an_export_would_refuse(short: Path, damaged: dict[str, Path], tmp_path: Path,
                                                 capsys) -> None:  # fmt: skip
    folder = tmp_path / "episodes"
    folder.mkdir()
    shutil.copy(short, folder / "good_glove.hdf5")
    shutil.copy(damaged["tactile_width"], folder / "bad_width_glove.hdf5")
    shutil.copy(damaged["nan_joints"], folder / "bad_frames_glove.hdf5")
    rc, out, err = _run(["check", str(folder), "--anomalies-only", "--no-video"], capsys)
    assert rc == 1 and "Traceback" not in err, (rc, out, err)
    lines = {line.split()[1].rstrip(":"): line.split()[0] for line in out.splitlines() if "_glove.hdf5:" in line}
    assert lines == {"bad_frames_glove.hdf5": "REFUSED", "bad_width_glove.hdf5": "REFUSED", "good_glove.hdf5": "ok"}
    assert "BLOCKS [tactile]" in out and "BAD FRAMES [nan_joints]" in out
    assert "3 file(s): 1 can be exported, 2 cannot" in out
    assert _run(["check", str(folder / "good_glove.hdf5"), "--anomalies-only", "--no-video"], capsys)[0] == 0
