"""``robopaint-studio align-splat``: the sample's room splat aligned to the sample, the scene file written where
``find_splat_scene`` finds it for the episode; bad arguments are a usage error."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from robopaint_studio.cli import main
from robopaint_studio.sample.room_splat import room_splat_similarity
from robopaint_studio.splat import find_splat_scene


def test_align_splat_writes_the_scene_the_episode_finds(
    room_splat: Path, sample: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    room = tmp_path / "room"
    (room / "day1").mkdir(parents=True)
    episode = room / "day1" / sample.name
    # a hard link: the episode found in this folder (find_splat_scene resolves symbolic links)
    os.link(sample, episode)
    assert main(["align-splat", str(room_splat), "--episode", str(episode), "-o", str(room)]) == 0
    out = capsys.readouterr().out
    assert "RGB_Camera2: markers 0, 1, 2, 3" in out and "residual" in out
    assert f"wrote {room / 'splat_scene.json'}" in out
    scene = find_splat_scene(episode, root=tmp_path)
    assert scene is not None and scene.path == room / "splat_scene.json" and scene.splat == room_splat.resolve()
    assert abs(scene.S_world_splat.scale / room_splat_similarity(seed=0).scale - 1) < 2e-3
    assert np.allclose(scene.S_world_splat.rotation, room_splat_similarity(seed=0).rotation, atol=5e-3)


def test_bad_arguments_are_usage_errors(room_splat: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["align-splat", str(tmp_path / "none.ply"), "--episode", str(tmp_path / "e.hdf5")]) == 2
    assert "none.ply: no such splat file" in capsys.readouterr().err
    assert main(["align-splat", str(room_splat), "--episode", str(room_splat), "--marker-size-mm", "0"]) == 2
    assert "--marker-size-mm must be positive" in capsys.readouterr().err
