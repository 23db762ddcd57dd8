"""A room's aligned splat saved beside its data: the scene file round-trips (the splat named relative to it), the
nearest one up from an episode applies to it, a bad one is refused naming the file and what was expected."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robopaint_studio.splat import SCENE_FILE, Similarity, SplatError, SplatScene, find_splat_scene


def similarity() -> Similarity:
    R = Rotation.from_euler("xyz", [10, -20, 35], degrees=True).as_matrix()
    return Similarity(scale=0.8, rotation=R, translation=np.array([0.1, -0.2, 1.0]), residual_rms_mm=0.4,
                      residual_max_mm=0.9)  # fmt: skip


def test_a_scene_round_trips_with_its_splat_named_relative_to_it(tmp_path: Path) -> None:
    (tmp_path / "room").mkdir()
    splat = tmp_path / "room" / "room.ply"
    splat.write_bytes(b"ply")
    saved = SplatScene(splat=splat, S_world_splat=similarity(), points=8, source="ArUco ids 0").save(tmp_path / "room")
    assert saved.path == tmp_path / "room" / SCENE_FILE and saved.created
    assert json.loads(saved.path.read_text())["splat"] == "room.ply"
    back = SplatScene.load(saved.path)
    assert back.splat == splat.resolve() and back.points == 8 and back.source == "ArUco ids 0"
    np.testing.assert_allclose(back.S_world_splat.matrix, similarity().matrix, atol=1e-12)
    assert back.S_world_splat.residual_rms_mm == 0.4 and back.S_world_splat.residual_max_mm == 0.9
    assert not list((tmp_path / "room").glob("*.tmp*"))  # written under a temporary name, then renamed


def test_the_nearest_scene_up_from_an_episode_applies(tmp_path: Path) -> None:
    day = tmp_path / "room3" / "day1"
    day.mkdir(parents=True)
    episode = day / "episode_000000_000000_R3_S01_glove.hdf5"
    episode.write_bytes(b"")
    assert find_splat_scene(episode, root=tmp_path) is None
    SplatScene(splat=tmp_path / "room3" / "a.ply", S_world_splat=similarity()).save(tmp_path / "room3")
    assert find_splat_scene(episode, root=tmp_path).splat.name == "a.ply"
    SplatScene(splat=day / "b.ply", S_world_splat=similarity()).save(day)
    assert find_splat_scene(episode, root=tmp_path).splat.name == "b.ply"
    assert find_splat_scene(episode, root=day).splat.name == "b.ply"


@pytest.mark.parametrize(
    ("content", "says"),
    [
        ("{", "expected JSON"),
        ('{"version": 2}', "version 2, expected 1"),
        ('{"version": 1, "splat": "a.ply"}', "S_world_splat"),
        ('{"version": 1, "splat": "a.ply", "S_world_splat": {"scale": -1, "rotation": [[1,0,0],[0,1,0],[0,0,1]],'
         ' "translation": [0,0,0]}}', "positive scale"),
        ('{"version": 1, "splat": "a.ply", "S_world_splat": {"scale": 1, "rotation": [[1,0,0],[0,1,0],[0,0,-1]],'
         ' "translation": [0,0,0]}}', "proper rotation"),
    ],
)
def test_a_bad_scene_file_is_refused_naming_it(tmp_path: Path, content: str, says: str) -> None:
    (tmp_path / SCENE_FILE).write_text(content)
    with pytest.raises(SplatError, match=says) as err:
        find_splat_scene(tmp_path / "episode_glove.hdf5")
    assert str(tmp_path / SCENE_FILE) in str(err.value)
