"""Quality flags: damage injected into copies of the sample episode is flagged at the frames it was put in, and
the untouched sample gets none of those kinds (but its known stuck pad and invalid object frames)."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest

from robopaint_studio.episode import open_episode
from robopaint_studio.episode.inspect import episode_anomalies
from robopaint_studio.episode.pad_faults import SATURATED_RUN_S, STUCK_RUN_S
from robopaint_studio.review import CheckFlag
from robopaint_studio.triage import quality_flags
from robopaint_studio.triage.quality import (
    CLOCK_GAP_FACTOR,
    PENETRATION_SPIKE_MM,
    WRIST_JUMP_SPEED_M_S,
    mask_flags,
)

OBS = "dataset/observation"


def _damaged(sample: Path, tmp_path: Path, edit: Callable[[h5py.File], None]) -> Path:
    path = tmp_path / sample.name
    shutil.copy(sample, path)
    with h5py.File(path, "r+") as f:
        edit(f)
    return path


def _flags(path: Path, **physics: object) -> list[CheckFlag]:
    with open_episode(path) as episode:
        return quality_flags(episode, anomalies=episode_anomalies(episode), **physics)  # type: ignore[arg-type]


def _of(flags: list[CheckFlag], kind: str) -> list[CheckFlag]:
    return [f for f in flags if f.kind == kind]


def test_the_sample_has_only_its_known_flags(sample: Path) -> None:
    flags = _flags(sample)
    assert {f.kind for f in flags} == {"stuck_pad", "invalid_object"}
    stuck = _of(flags, "stuck_pad")
    assert len(stuck) == 1 and (stuck[0].frame, stuck[0].end_frame) == (0, 149) and "X22L" in stuck[0].detail
    (invalid,) = _of(flags, "invalid_object")
    assert (invalid.frame, invalid.end_frame) == (62, 67)


def test_a_wrist_pose_jump_is_flagged_at_its_frame(sample: Path, tmp_path: Path) -> None:
    def jump(f: h5py.File) -> None:
        pose = f[f"{OBS}/righthand/handpose/data"]
        rows = pose[...]
        rows[40, 0] += 0.25  # 25 cm in one frame and back: 7.5 m/s at 30 Hz
        pose[...] = rows

    flags = _of(_flags(_damaged(sample, tmp_path, jump)), "wrist_jump")
    assert [(f.frame, f.end_frame) for f in flags] == [(40, 41)], flags
    assert flags[0].detail.startswith("right wrist: up to ")
    assert 240 < float(flags[0].detail.split()[4]) < 290  # mm: the 250 mm step plus the hand's own motion
    assert WRIST_JUMP_SPEED_M_S < 0.25 * 30  # the injected jump is over the threshold, the sample's motion is not


def test_a_pad_stuck_over_a_run_is_flagged_there(sample: Path, tmp_path: Path) -> None:
    with open_episode(sample) as episode:
        pad = episode.hands["right"].tactile_layout.pad("M6L")
    first, last = 60, 99
    assert last - first + 1 >= STUCK_RUN_S * 30

    def stick(f: h5py.File) -> None:
        data = f[f"{OBS}/righthand/tactile/data"]
        rows = data[...]
        rows[first : last + 1, pad.offset : pad.offset + pad.width] = rows[first, pad.offset : pad.offset + pad.width]
        data[...] = rows

    flags = [f for f in _of(_flags(_damaged(sample, tmp_path, stick)), "stuck_pad") if "M6L" in f.detail]
    assert [(f.frame, f.end_frame) for f in flags] == [(first, last)], flags


def test_a_saturated_taxel_is_flagged_where_it_clips(sample: Path, tmp_path: Path) -> None:
    with open_episode(sample) as episode:
        pad = episode.hands["left"].tactile_layout.pads[2]
    column = pad.offset + 30 + 3 * 4 + 2  # taxel 4's normal force, past the 30-value header
    assert SATURATED_RUN_S * 30 <= 10

    def clip(f: h5py.File) -> None:
        data = f[f"{OBS}/lefthand/tactile/data"]
        rows = data[...]
        rows[30:40, column] = rows[:, column].max() + 2.0  # pinned at a new full scale for 10 frames
        data[...] = rows

    flags = _of(_flags(_damaged(sample, tmp_path, clip)), "saturated_pad")
    assert [(f.frame, f.end_frame) for f in flags] == [(30, 39)] and f"left pad {pad.name}" in flags[0].detail


def test_an_object_jump_and_a_clock_gap_are_flagged(sample: Path, tmp_path: Path) -> None:
    def damage(f: h5py.File) -> None:
        obj = f[f"{OBS}/obj0/data"]
        rows = obj[...]
        rows[20, 3] += 0.4  # x translation of the row-major 4x4, one frame
        obj[...] = rows
        clock = f[f"{OBS}/aligned_timestamp"]
        t = clock[...]
        t[100:] += 100_000  # 100 ms more before frame 100: three frames lost
        clock[...] = t

    flags = _flags(_damaged(sample, tmp_path, damage))
    assert [(f.frame, f.end_frame) for f in _of(flags, "object_jump")] == [(20, 21)]
    (gap,) = _of(flags, "clock_gap")
    assert gap.frame == 100 and "133" in gap.detail and CLOCK_GAP_FACTOR < 133 / 33.3


def test_arm_reach_penetration_and_drop_become_flags(sample: Path) -> None:
    reachable = np.ones(150, bool)
    reachable[[10, 11, 12, 90]] = False
    depth = np.zeros(150)
    depth[70:73] = PENETRATION_SPIKE_MM + 2.0
    flags = _flags(sample, arm_reachable=reachable, arm_pos_err_m=np.where(reachable, 0.001, 0.05),
                   penetration_mm=depth, drop_frame=120, drop_reason="fell")  # fmt: skip
    assert [(f.frame, f.end_frame) for f in _of(flags, "unreachable")] == [(10, 12), (90, 90)]
    assert "50.0 mm" in _of(flags, "unreachable")[0].detail
    assert [(f.frame, f.end_frame) for f in _of(flags, "penetration")] == [(70, 72)]
    assert _of(flags, "drop") == [CheckFlag(120, "drop", "fell", 120)]
    assert flags == sorted(flags, key=lambda f: (f.frame, f.end_frame, f.kind))


@pytest.mark.parametrize(("mask", "runs"), [([0, 1, 1, 0, 1], [(1, 2), (4, 4)]), ([1, 1, 1], [(0, 2)]), ([0, 0], [])])
def test_runs_of_frames_are_one_flag_each(mask: list[int], runs: list[tuple[int, int]]) -> None:
    assert [(f.frame, f.end_frame) for f in mask_flags(np.asarray(mask, bool), "k", "d")] == runs
