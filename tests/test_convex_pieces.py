"""Convex pieces of object meshes: one for a convex mesh, several for a cup, cached by content."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from robopaint_studio.models import ObjectMeshError, convex_pieces, decomposition_key
from robopaint_studio.paths import ASSETS_DIR, cache_dir


def test_the_bundled_meshes_ship_an_up_to_date_decomposition():
    for name, expect_many in (("bottle", False), ("cup", True)):
        mesh = ASSETS_DIR / "objects" / f"{name}.obj"
        shipped = mesh.with_name(f"{name}.convex.npz")
        with np.load(shipped) as z:
            assert str(z["key"]) == decomposition_key(mesh), f"{shipped} is stale: regenerate it"
        pieces = convex_pieces(mesh)
        assert (len(pieces) > 1) == expect_many
        bounds = trimesh.load(mesh, force="mesh").bounds
        allv = np.concatenate([p.vertices for p in pieces])
        np.testing.assert_allclose(allv.min(axis=0), bounds[0], atol=3e-3)
        np.testing.assert_allclose(allv.max(axis=0), bounds[1], atol=3e-3)


def test_a_user_mesh_is_decomposed_once_and_cached(tmp_path):
    box = trimesh.creation.box(extents=[0.05, 0.05, 0.1])
    path = tmp_path / "block.obj"
    box.export(path)
    pieces = convex_pieces(path)
    assert len(pieces) == 1
    cached = cache_dir("convex") / f"{decomposition_key(path)}.npz"
    assert cached.is_file()
    np.testing.assert_allclose(convex_pieces(path)[0].vertices, pieces[0].vertices)
    box2 = trimesh.creation.box(extents=[0.05, 0.05, 0.2])
    box2.export(path)  # new content, new key: not the cached pieces
    assert convex_pieces(path)[0].vertices[:, 2].max() == pytest.approx(0.1, abs=1e-6)


def test_a_bad_mesh_names_the_file(tmp_path):
    with pytest.raises(ObjectMeshError, match="nothing.obj"):
        convex_pieces(tmp_path / "nothing.obj")
    bad = tmp_path / "garbage.obj"
    bad.write_text("this is not a mesh\n")
    with pytest.raises(ObjectMeshError, match="garbage.obj"):
        convex_pieces(bad)
