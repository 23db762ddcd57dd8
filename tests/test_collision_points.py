"""The hand's collision surface samples: every face of every <collision> box covered at the spacing, corners
and edges included, in the links' frames of our DexH13 URDF."""

from __future__ import annotations

import numpy as np

from robopaint_studio.models import DexH13Model, HandKinematics
from robopaint_studio.models.collision_points import SURFACE_SPACING, box_surface_grid, collision_surface_points


def test_a_box_grid_covers_its_surface_corners_included():
    size = np.array([0.02, 0.045, 0.016])
    pts = box_surface_grid(size, spacing=0.01)
    half = size / 2
    on_a_face = np.isclose(np.abs(pts), half, atol=1e-12).any(axis=1)
    assert on_a_face.all() and (np.abs(pts) <= half + 1e-12).all()
    corners = np.array(np.meshgrid(*[[-h, h] for h in half])).reshape(3, -1).T
    for c in corners:
        assert np.isclose(pts, c).all(axis=1).any()
    assert len(np.unique(pts, axis=0)) == len(pts)
    # no point of a face is farther than the spacing's half-diagonal from a sample
    rng = np.random.default_rng(0)
    probe = rng.uniform(-half, half, size=(500, 3))
    axis = rng.integers(0, 3, 500)
    probe[np.arange(500), axis] = np.sign(rng.uniform(-1, 1, 500)) * half[axis]
    gap = np.linalg.norm(probe[:, None] - pts[None], axis=2).min(axis=1)
    assert gap.max() <= 0.01 * np.sqrt(2) / 2 + 1e-9


def test_every_collision_box_of_our_dexh13_is_sampled():
    dex = DexH13Model.load(side="right")
    surfaces, notes = collision_surface_points(dex.urdf_path)
    assert not notes
    names = {s.link for s in surfaces}
    assert "right_palm_link" in names and "right_thumb_tactile_link_1" in names
    palm = next(s for s in surfaces if s.link == "right_palm_link")
    # the palm's two boxes (URDF origins 0.029 and 0.0979 m along x): their samples span both
    assert palm.points[:, 0].min() < 0.001 and palm.points[:, 0].max() > 0.13
    kin = HandKinematics(dex)
    assert len(kin.collision_points) == sum(len(s.points) for s in surfaces)
    assert SURFACE_SPACING <= 0.01
