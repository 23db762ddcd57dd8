"""Objects as the penetration term sees them: hull planes, the signed distance of the union of pieces (exact
inside, against the bottle's analytic solid), the table half-space, and which objects are near a hand."""

from __future__ import annotations

import numpy as np
import trimesh

from robopaint_studio.geometry import invert_transform, make_transform
from robopaint_studio.models import bottle_shape
from robopaint_studio.paths import ASSETS_DIR
from robopaint_studio.retarget.object_hulls import TABLE, TABLE_RADIUS, hull_planes, object_hulls, objects_within

OBJECTS = ASSETS_DIR / "objects"


def test_a_cube_has_six_outward_unit_planes():
    planes = hull_planes(trimesh.creation.box(extents=[0.1, 0.2, 0.3]).vertices)
    assert planes.shape == (6, 4)  # 12 triangles, merged
    np.testing.assert_allclose(np.linalg.norm(planes[:, :3], axis=1), 1.0)
    np.testing.assert_allclose(np.sort(-planes[:, 3]), [0.05, 0.05, 0.1, 0.1, 0.15, 0.15], atol=1e-12)


def test_inside_the_bottle_the_distance_is_the_solids():
    """Deep inside its body (below the shoulder: the neck's hull is the one piece MuJoCo collides too), the
    pieces' distance equals the analytic solid's within the mesh's facet error; outside it is positive."""
    hulls, notes = object_hulls({"bottle": OBJECTS / "bottle.obj"})
    assert hulls is not None and not notes and hulls.names == ("bottle",)
    rng = np.random.default_rng(0)
    shape = bottle_shape()
    pts = rng.uniform([-0.04, -0.04, -0.01], [0.04, 0.04, 0.14], size=(4000, 3))
    exact = shape.sdf(pts)
    ours = hulls.signed_distance(0, pts)
    inside = exact < -0.002
    assert inside.sum() > 500
    np.testing.assert_allclose(ours[inside], exact[inside], atol=1.5e-3)
    assert (ours[exact > 0.002] > 0).all()


def test_the_cup_is_its_pieces_and_its_hollow_is_outside():
    hulls, _ = object_hulls({"cup": OBJECTS / "cup.obj"})
    assert hulls is not None and hulls.object_pieces[1] > 1
    inside_wall = [0.0352, 0.0, 0.05]  # the wall at half height: 33.2 to 37.3 mm from the axis
    hollow = [0.0, 0.0, 0.06]
    d = hulls.signed_distance(0, np.array([inside_wall, hollow]))
    assert d[0] < 0 < d[1]


def test_the_table_is_the_half_space_under_its_top():
    hulls, _ = object_hulls({}, table=True)
    assert hulls is not None and hulls.names == (TABLE,)
    d = hulls.signed_distance(0, np.array([[0.1, 0.2, 0.03], [0.3, -0.1, -0.02]]))
    np.testing.assert_allclose(d, [0.03, -0.02])
    assert hulls.object_spheres[0, 3] == TABLE_RADIUS


def test_objects_near_the_wrist_and_with_a_pose():
    hulls, _ = object_hulls({"bottle": OBJECTS / "bottle.obj", "cup": OBJECTS / "cup.obj"})
    assert hulls is not None
    T_world = np.stack([make_transform(np.eye(3), [0.5, 0.0, 0.0]), make_transform(np.eye(3), [3.0, 0.0, 0.0])])
    T_ow = invert_transform(T_world)
    assert objects_within(hulls, T_ow, np.zeros(3), 0.5).tolist() == [True, False]
    T_ow[0] = np.nan  # the bottle's pose is not valid in this frame
    assert objects_within(hulls, T_ow, np.zeros(3), 5.0).tolist() == [False, True]


def test_an_unreadable_mesh_is_left_out_with_a_note(tmp_path):
    bad = tmp_path / "broken.obj"
    bad.write_text("not a mesh\n")
    hulls, notes = object_hulls({"broken": bad, "bottle": OBJECTS / "bottle.obj"})
    assert hulls is not None and hulls.names == ("bottle",)
    assert len(notes) == 1 and "broken" in notes[0] and str(bad) in notes[0]
    none, notes = object_hulls({"broken": bad})
    assert none is None and notes
