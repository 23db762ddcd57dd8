"""One episode checked in this process: the sample's numbers from the retargeting, the arm and the physics, its
flags; an episode without an object mesh is checked without physics (and says why); a broken file is a record
with its whole error, never an exception."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import h5py
import pytest

from robopaint_studio.physics import SUMMARY_FIELDS
from robopaint_studio.review import StateDir
from robopaint_studio.triage import CheckOptions, check_episode

OBS = "dataset/observation"


@pytest.fixture(scope="module")
def sample_check(sample: Path):
    return check_episode(sample, key=sample.name, state=StateDir(sample.parent), status="needs_work")


def test_the_sample_gets_every_number(sample_check, sample: Path) -> None:
    c = sample_check
    assert c.error is None and c.outcome == "checked" and c.status == "needs_work"
    assert c.preset == "bottle" and c.params_hash and c.physics_hash and c.frames == 150
    assert set(SUMMARY_FIELDS) <= set(c.summary) and c.summary["physics_object"] == "bottle"
    assert isinstance(c.success, bool) and c.success is c.summary["physics_success"]
    for key in ("sim_contact_error_mean_mm", "object_pos_dev_max_mm", "retarget_contact_error_mean_mm"):
        assert math.isfinite(float(c.summary[key])) and float(c.summary[key]) >= 0, key  # type: ignore[arg-type]
    assert 0 <= int(c.summary["arm_unreachable_frames"]) <= 150  # type: ignore[call-overload]
    assert c.summary["anomalies"] == len(c.anomalies) == 2 and c.summary["quality_flags"] == len(c.flags)
    assert any(f.kind == "stuck_pad" and "X22L" in f.detail for f in c.flags)
    drop = c.summary["physics_drop_frame"]
    assert [f.frame for f in c.flags if f.kind == "drop"] == ([] if drop == -1 else [drop])
    assert c.file_size == sample.stat().st_size and c.seconds > 0 and (c.worker_peak_rss_mb or 0) > 50
    assert c.objects == ("bottle", "cup") and c.task


def test_the_same_episode_checks_the_same(sample_check, sample: Path) -> None:
    again = check_episode(sample, key=sample.name, state=StateDir(sample.parent), options=CheckOptions())
    for key in ("physics_success", "sim_contact_error_mean_mm", "object_pos_dev_max_mm", "arm_unreachable_frames"):
        assert again.summary[key] == sample_check.summary[key], key
    assert again.flags == sample_check.flags


def test_without_an_object_mesh_it_is_checked_without_physics(sample: Path, tmp_path: Path) -> None:
    path = tmp_path / sample.name
    shutil.copy(sample, path)
    with h5py.File(path, "r+") as f:
        for obj in ("obj0", "obj1"):
            f[f"{OBS}/{obj}/data"].attrs["obj_name"] = f"unknown_{obj}"
            f[f"{OBS}/{obj}/data"].attrs["obj_id"] = f"unknown_{obj}"
    c = check_episode(path, key=path.name, state=StateDir(tmp_path))
    assert c.error is None and c.success is None and c.preset == "default"
    assert any(n.startswith("physics not run:") and "mesh" in n for n in c.notes), c.notes
    assert "physics_success" not in c.summary and "arm_unreachable_frames" in c.summary


def test_a_broken_file_is_a_record_with_its_whole_error(sample: Path, tmp_path: Path) -> None:
    path = tmp_path / "broken_glove.hdf5"
    path.write_bytes(sample.read_bytes()[:40_000])
    c = check_episode(path, key=path.name, state=StateDir(tmp_path))
    assert c.outcome == "failed" and c.error is not None and str(path) in c.error and "truncated" in c.error
    assert c.flags == [] and c.success is None
    gone = check_episode(tmp_path / "gone_glove.hdf5", key="gone_glove.hdf5", state=StateDir(tmp_path))
    assert gone.error is not None and "gone_glove.hdf5" in gone.error and "No such file" in gone.error
