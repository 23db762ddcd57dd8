"""Which background a view is painted over (render.background_choice): auto gives virtual views the splat where
the episode has a scene and the RGB-D static scene otherwise, cameras their clean plate; a background a view
cannot have is refused, naming the view."""

from __future__ import annotations

import numpy as np
import pytest

from robopaint_studio.camera import Camera
from robopaint_studio.errors import RobopaintError
from robopaint_studio.render.background_choice import BACKGROUNDS, BackgroundError, check_background, view_background


def _camera(kind: str) -> Camera:
    K = np.array([[100.0, 0.0, 32.0], [0.0, 100.0, 24.0], [0.0, 0.0, 1.0]])
    return Camera(name=f"a_{kind}", kind=kind, K=K, dist=np.zeros(5), width=64, height=48,  # type: ignore[arg-type]
                  T_world_cam=np.eye(4))  # fmt: skip


@pytest.mark.parametrize(
    ("choice", "kind", "has_scene", "expected"),
    [
        ("auto", "virtual", True, "splat"),
        ("auto", "virtual", False, "rgbd"),
        ("auto", "rgb", True, "clean_plate"),
        ("auto", "rgb", False, "clean_plate"),
        ("splat", "rgb", True, "splat"),
        ("rgbd", "virtual", True, "rgbd"),
        ("rgbd", "rgb", False, "rgbd"),
        ("clean_plate", "rgb", True, "clean_plate"),
    ],
)
def test_the_view_background(choice, kind, has_scene, expected) -> None:
    assert view_background(choice, view=_camera(kind), has_splat_scene=has_scene) == expected


def test_backgrounds_a_view_cannot_have_are_refused() -> None:
    with pytest.raises(BackgroundError, match="a_virtual: a virtual view has no clean plate"):
        view_background("clean_plate", view=_camera("virtual"), has_splat_scene=True)
    with pytest.raises(BackgroundError, match="a_rgb: background splat .* no splat scene"):
        view_background("splat", view=_camera("rgb"), has_splat_scene=False)
    with pytest.raises(RobopaintError, match="auto, clean_plate, rgbd, splat, not 'room'"):
        check_background("room")
    assert [check_background(b) for b in BACKGROUNDS] == list(BACKGROUNDS)
