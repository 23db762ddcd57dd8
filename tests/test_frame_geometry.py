"""One frame's world geometry on the sample episode: FK agreement, forces from the file, DexH13 poses,
correspondence lines, and that only the requested frame is read."""

from __future__ import annotations

import numpy as np
import pytest

from robopaint_studio.episode import Episode
from robopaint_studio.geometry import transform_points
from robopaint_studio.models.dexh13 import T_WRIST_PALM
from robopaint_studio.models.frames import T_WRIST_BASE
from robopaint_studio.models.glove import GLOVE_JOINT_NAMES
from robopaint_studio.overlay.frame_geometry import DexPose, FrameGeometry, frame_geometry
from robopaint_studio.overlay.overlay_models import OverlayModels


def _contact_frame(episode: Episode) -> int:
    """The frame where the right glove presses hardest (a test may read everything)."""
    rows = episode.hands["right"].tactile()
    return int(np.argmax(sum(p.total for p in rows.values())))


def _dex_pose(models: OverlayModels, episode: Episode, frame: int, seed: int = 0) -> DexPose:
    dex = models.dexh13["right"]
    q = np.random.default_rng(seed).uniform(dex.lower, dex.upper)
    T = episode.hands["right"].T_world_wrist(frame)[0].copy()
    T[:3, 3] += [0.01, -0.02, 0.005]  # the robot wrist need not sit on the glove's
    return DexPose(q, T)


def test_shapes(episode: Episode, models: OverlayModels) -> None:
    i = episode.n_frames // 2
    g = frame_geometry(episode, i, models=models, solution={"right": _dex_pose(models, episode, i)})
    assert isinstance(g, FrameGeometry) and g.frame == i and g.time_us == int(episode.timestamps_us[i])
    assert set(g.gloves) == {"right", "left"} and set(g.dexh13) == {"right"}
    for side, hand in g.gloves.items():
        glove = models.gloves[side]
        n = sum(glove.taxel_counts().values())
        assert hand.taxels.shape == (n, 3) and hand.taxel_forces.shape == (n,)
        assert hand.T_world_links.shape == (len(glove.link_names), 4, 4)
        assert hand.edges.shape == (len(glove.link_names) - 1, 2)
        assert hand.skeleton_segments().shape == (len(glove.link_names) - 1, 2, 3)
        p = len(glove.pad_names)
        assert hand.pad_force.shape == (p,) and hand.pad_center.shape == (p, 3) and hand.pad_normal.shape == (p, 3)
        np.testing.assert_allclose(np.linalg.norm(hand.pad_normal, axis=1), 1.0, atol=1e-9)
        verts, faces = hand.box_mesh()
        assert verts.shape == (8 * len(hand.layout.box_size), 3) and faces.max() < len(verts)
    dex = g.dexh13["right"]
    assert dex.taxels.shape == (1140, 3) and dex.q.shape == (16,)
    assert [o.name for o in g.objects] == [o.name for o in episode.objects]
    for obj in g.objects:
        assert obj.mesh is not None and obj.T_world_obj.shape == (4, 4)
        if obj.valid:
            assert obj.vertices_world().shape == obj.mesh.vertices.shape


def test_glove_matches_model_fk(episode: Episode, models: OverlayModels) -> None:
    i = 37
    g = frame_geometry(episode, i, models=models)
    for side, hand_geom in g.gloves.items():
        glove, hand = models.gloves[side], episode.hands[side]
        q = hand.joints_by_name(list(GLOVE_JOINT_NAMES), i)[0]
        T_world_wrist = hand.T_world_wrist(i)[0]
        T_world_base = T_world_wrist @ T_WRIST_BASE
        np.testing.assert_allclose(hand_geom.q, q)
        np.testing.assert_allclose(hand_geom.T_world_wrist, T_world_wrist)
        np.testing.assert_allclose(
            hand_geom.taxels, transform_points(T_world_base, glove.taxel_positions(q)), atol=1e-9
        )
        links = glove.link_poses(q)
        for name in ("base_link", "S6L", "M6L", "palm_sensor1"):
            np.testing.assert_allclose(hand_geom.link_pose(name), T_world_base @ links[name], atol=1e-9)


def test_forces_match_episode_tactile(episode: Episode, models: OverlayModels) -> None:
    i = _contact_frame(episode)
    g = frame_geometry(episode, i, models=models)
    hand = g.gloves["right"]
    stored = episode.hands["right"].tactile(i)
    assert hand.taxel_forces.max() > 0.1  # a frame with contact
    for pad in hand.pad_names:
        got = hand.taxel_forces[hand.layout.pad_slice(pad)]
        k = hand.pad_names.index(pad)
        if pad in stored:
            np.testing.assert_allclose(got, stored[pad].forces[0, :, 2])
            assert hand.pad_force[k] == pytest.approx(float(stored[pad].forces[0, :, 2].sum()))
        else:  # M42L: the file has no such pad
            assert not got.any() and hand.pad_force[k] == 0.0


def test_dexh13_follows_q(episode: Episode, models: OverlayModels) -> None:
    i = 20
    pose = _dex_pose(models, episode, i, seed=3)
    dex = models.dexh13["right"]
    g = frame_geometry(episode, i, models=models, solution={"right": pose})
    d = g.dexh13["right"]
    T_world_palm = pose.T_world_wrist @ T_WRIST_PALM
    links = dex.link_poses(pose.q)
    for name in (dex.palm_link, "right_index_link_3", "right_thumb_tip"):
        np.testing.assert_allclose(d.link_pose(name), T_world_palm @ links[name], atol=1e-9)
    np.testing.assert_allclose(d.taxels, transform_points(T_world_palm, dex.taxel_positions(pose.q)), atol=1e-9)
    g2 = frame_geometry(episode, i, models=models, solution={"right": DexPose(pose.q * 0.5, pose.T_world_wrist)})
    assert np.abs(g2.dexh13["right"].link_pose("right_index_tip") - d.link_pose("right_index_tip")).max() > 1e-3


def test_correspondence_lines(episode: Episode, models: OverlayModels) -> None:
    i = _contact_frame(episode)
    sol = {"right": _dex_pose(models, episode, i)}
    corr = models.correspondences["right"]
    full = frame_geometry(episode, i, models=models, solution=sol, correspondence="all")
    glove, dex, lines = full.gloves["right"], full.dexh13["right"], full.correspondences["right"]
    assert len(lines) == len(corr)
    np.testing.assert_allclose(lines.starts, glove.taxels[corr.glove_flat])
    np.testing.assert_allclose(lines.ends, dex.taxels[corr.dex_flat])
    assert lines.segments().shape == (len(corr), 2, 3)
    contact = frame_geometry(episode, i, models=models, solution=sol, correspondence="contact")
    c = contact.correspondences["right"]
    assert 0 < len(c) < len(corr)
    assert (c.force > 0.05).all()
    np.testing.assert_allclose(c.starts, glove.taxels[corr.glove_flat[c.pair_index]])
    np.testing.assert_allclose(c.ends, dex.taxels[corr.dex_flat[c.pair_index]])
    # the DexH13 taxels carry the glove force of their pairs (the strongest pair wins)
    k = int(np.argmax(c.force))
    assert dex.taxel_forces[corr.dex_flat[c.pair_index[k]]] == pytest.approx(c.force[k])
    assert frame_geometry(episode, i, models=models, solution=sol, correspondence="none").correspondences == {}


def test_reads_only_one_frame(episode: Episode, models: OverlayModels) -> None:
    with episode.record_reads() as reads:
        frame_geometry(episode, 42, models=models, solution={"right": _dex_pose(models, episode, 42)})
    assert reads, "frame_geometry read nothing"
    for path, sel in reads:
        assert isinstance(sel, slice) and (sel.start, sel.stop) == (42, 43), (path, sel)
    read_paths = {p for p, _ in reads}
    assert episode.hands["right"].paths.tactile in read_paths
    assert all(o.path in read_paths for o in episode.objects)


def test_missing_wrist_and_bad_frame(episode: Episode, models: OverlayModels, monkeypatch: pytest.MonkeyPatch) -> None:
    left = episode.hands["left"]
    monkeypatch.setattr(left, "T_world_wrist", lambda frames=None: np.full((1, 4, 4), np.nan))
    g = frame_geometry(episode, 5, models=models)
    assert set(g.gloves) == {"right"}
    with pytest.raises(IndexError):
        frame_geometry(episode, episode.n_frames, models=models)
    with pytest.raises(KeyError):
        frame_geometry(episode, 5, models=models, solution={"middle": DexPose(np.zeros(16), np.eye(4))})


def test_object_validity_and_mesh_cache(episode: Episode, models: OverlayModels) -> None:
    bottle = next(o for o in episode.objects if o.name == "bottle")
    valid = bottle.valid()
    for i in (int(np.argmin(valid)), int(np.argmax(valid))):
        obj = next(o for o in frame_geometry(episode, i, models=models).objects if o.name == "bottle")
        assert obj.valid == bool(valid[i])
        assert (obj.vertices_world() is None) == (not valid[i])
    again = OverlayModels.for_episode(episode)
    assert again.object_meshes["bottle"] is models.object_meshes["bottle"]  # loaded once
