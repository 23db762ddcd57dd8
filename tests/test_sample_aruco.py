"""The sample's table markers: true corners a 100 mm square flat on the table, in the seed's world; the texture is
the marker it says it is."""

from __future__ import annotations

import cv2
import numpy as np

from robopaint_studio.sample.aruco import (
    ARUCO_SIDE,
    aruco_corners_room,
    aruco_corners_world,
    ensure_aruco_texture,
)
from robopaint_studio.sample.rig import TABLE_SIZE, TABLE_TOP_Z, make_rig
from robopaint_studio.splat import detect_markers


def test_corners_are_squares_flat_on_the_table_in_the_seeds_world() -> None:
    room = aruco_corners_room()
    assert sorted(room) == [0, 1, 2, 3]
    for corners in room.values():
        sides = np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1)
        assert np.allclose(sides, ARUCO_SIDE) and np.allclose(corners[:, 2], TABLE_TOP_Z, atol=0.002)
        assert (np.abs(corners[:, 0]) < TABLE_SIZE[0] / 2).all() and (np.abs(corners[:, 1]) < TABLE_SIZE[1] / 2).all()
    for seed in (0, 3):
        T = make_rig(seed=seed).T_world_room
        world = aruco_corners_world(seed=seed)
        assert np.allclose(world[2], room[2] @ T[:3, :3].T + T[:3, 3])
    assert not np.allclose(aruco_corners_world(seed=0)[0], aruco_corners_world(seed=3)[0])


def test_each_texture_is_its_marker() -> None:
    for marker_id in range(4):
        card = cv2.imread(str(ensure_aruco_texture(marker_id)), cv2.IMREAD_GRAYSCALE)
        assert [d.marker_id for d in detect_markers(card, upsample=1)] == [marker_id]
