"""The viser scene on a real server (no browser): built once, handles moved (not re-created) by update(),
poses equal to our FK, layer toggles on ``.visible``."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np
import pytest
import viser

from robopaint_studio.app.scene import EpisodeScene, SceneLayers, frustum_fov_aspect
from robopaint_studio.episode import Episode, estimate_table_pose
from robopaint_studio.geometry import matrix_to_pose7_wxyz
from robopaint_studio.models.frames import T_WRIST_BASE
from robopaint_studio.models.glove import GLOVE_JOINT_NAMES
from robopaint_studio.overlay.draw import force_colors
from robopaint_studio.overlay.frame_geometry import DexPose, frame_geometry
from robopaint_studio.overlay.overlay_models import OverlayModels


@pytest.fixture(scope="module")
def server() -> Iterator[viser.ViserServer]:
    srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield srv
    srv.stop()


@pytest.fixture()
def scene(server: viser.ViserServer, episode: Episode, models: OverlayModels) -> Iterator[EpisodeScene]:
    T_base = np.eye(4)
    T_base[:3, 3] = [0.1, 0.2, 0.9]
    sc = EpisodeScene(server, episode=episode, models=models, T_world_robotbase=T_base)
    yield sc
    sc.remove()


def _same_rotation(wxyz: np.ndarray, T: np.ndarray) -> None:
    q = matrix_to_pose7_wxyz(T)[3:]
    assert min(np.abs(wxyz - q).max(), np.abs(wxyz + q).max()) < 1e-5


def _sol(episode: Episode, frame: int, q: float) -> dict[str, DexPose]:
    return {"right": DexPose(np.full(16, q), episode.hands["right"].T_world_wrist(frame)[0])}


def test_builds_static_nodes(scene: EpisodeScene, episode: Episode) -> None:
    assert set(scene.frustums) == {c.name for c in episode.cameras}
    for cam in episode.cameras:
        f = scene.frustums[cam.name]
        fov, aspect = frustum_fov_aspect(cam.K, cam.width, cam.height)
        assert f.fov == pytest.approx(fov) and f.aspect == pytest.approx(cam.width / cam.height) == aspect
        np.testing.assert_allclose(f.position, cam.camera().T_world_cam[:3, 3], atol=1e-9)
        _same_rotation(f.wxyz, cam.camera().T_world_cam)
    np.testing.assert_allclose(scene.robot_base_frame.position, [0.1, 0.2, 0.9])
    T_table = estimate_table_pose(episode)
    assert abs(np.linalg.det(T_table[:3, :3]) - 1.0) < 1e-9
    # the objects rest on the estimated table: their origins lie in its plane
    T_obj = episode.objects[1].T_world_obj(0)[0]
    assert abs(np.dot(T_obj[:3, 3] - T_table[:3, 3], T_table[:3, 2])) < 0.02
    assert set(scene.objects) == {o.name for o in episode.objects}


@contextmanager
def scene_node_changes(server: viser.ViserServer, monkeypatch: pytest.MonkeyPatch) -> Iterator[list[str]]:
    """Every scene node added (``add <name>``: any ``server.scene.add_*``) or removed (``remove <name>``)
    while the block runs, through viser's public API (a node re-created under its old name counts too)."""
    changes: list[str] = []
    for name in dir(server.scene):
        if name.startswith("add_"):
            add = getattr(server.scene, name)

            def spy(*args: object, _add: Callable[..., object] = add, **kwargs: object) -> object:
                changes.append(f"add {args[0] if args else kwargs.get('name')}")
                return _add(*args, **kwargs)

            monkeypatch.setattr(server.scene, name, spy)
    remove = viser.SceneNodeHandle.remove

    def spy_remove(handle: viser.SceneNodeHandle) -> None:
        changes.append(f"remove {handle.name}")
        remove(handle)

    monkeypatch.setattr(viser.SceneNodeHandle, "remove", spy_remove)
    try:
        yield changes
    finally:
        monkeypatch.undo()


def test_update_moves_handles_to_fk(
    scene: EpisodeScene,
    server: viser.ViserServer,
    episode: Episode,
    models: OverlayModels,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    g0 = frame_geometry(episode, 10, models=models, solution=_sol(episode, 10, 0.1))
    scene.update(g0)
    boxes = scene.hand_boxes[("glove", "right")]
    before = boxes.batched_positions.copy()
    i = 90
    g = frame_geometry(episode, i, models=models, solution=_sol(episode, i, 0.6))
    with scene_node_changes(server, monkeypatch) as changes:
        scene.update(g)
        assert changes == []  # moved, not re-created (nor removed)
        # the spy sees what update() would have done: a node added and removed under the scene's root
        server.scene.add_frame(f"{scene.root_name}/spy_check").remove()
        assert changes == [f"add {scene.root_name}/spy_check", f"remove {scene.root_name}/spy_check"]
    assert scene.hand_boxes[("glove", "right")] is boxes

    # every link box sits where our own FK puts its link (independent of FrameGeometry)
    glove, hand = models.gloves["right"], episode.hands["right"]
    q = hand.joints_by_name(list(GLOVE_JOINT_NAMES), i)[0]
    T_world_base = hand.T_world_wrist(i)[0] @ T_WRIST_BASE
    links = glove.link_poses(q)
    lay = models.layout("glove", "right")
    for b in range(len(lay.box_link)):
        T_box = T_world_base @ links[lay.link_names[lay.box_link[b]]] @ lay.T_link_box[b]
        np.testing.assert_allclose(boxes.batched_positions[b], T_box[:3, 3], atol=1e-5)
        _same_rotation(boxes.batched_wxyzs[b], T_box)
    assert np.abs(boxes.batched_positions - before).max() > 1e-3 and boxes.visible

    dex = scene.hand_boxes[("dexh13", "right")]
    np.testing.assert_allclose(dex.batched_positions, g.dexh13["right"].box_poses()[:, :3, 3], atol=1e-5)
    assert dex.visible and not scene.hand_boxes[("dexh13", "left")].visible  # no left solution
    wrist = scene.wrist_frames[("glove", "right")]
    np.testing.assert_allclose(wrist.position, hand.T_world_wrist(i)[0][:3, 3], atol=1e-9)
    cloud = scene.taxel_clouds[("glove", "right")]
    np.testing.assert_allclose(cloud.points, g.gloves["right"].taxels, atol=1e-6)
    np.testing.assert_array_equal(cloud.colors, force_colors(g.gloves["right"].taxel_forces, vmax=1.0))
    np.testing.assert_allclose(scene.skeletons[("glove", "right")].points, g.gloves["right"].skeleton_segments(),
                               atol=1e-6)  # fmt: skip
    for obj in g.objects:
        handle = scene.objects[obj.name]
        assert handle.visible == obj.valid
        if obj.valid:
            np.testing.assert_allclose(handle.position, obj.T_world_obj[:3, 3], atol=1e-9)


def test_correspondence_arrows_and_images(scene: EpisodeScene, episode: Episode, models: OverlayModels) -> None:
    rows = episode.hands["right"].tactile()
    i = int(np.argmax(sum(p.total for p in rows.values())))
    g = frame_geometry(episode, i, models=models, solution=_sol(episode, i, 0.3))
    name = episode.cameras[0].name
    scene.update(g, camera_images={name: np.full((300, 480, 3), 128, np.uint8), "nope": np.zeros((4, 4, 3))})
    lines = scene.correspondence_lines["right"]
    assert lines.visible and len(lines.points) == len(g.correspondences["right"]) > 0
    np.testing.assert_allclose(lines.points, g.correspondences["right"].segments(), atol=1e-6)
    arrows = scene.pad_arrows["right"]
    assert arrows.visible
    np.testing.assert_allclose(arrows.points[:, 0], g.gloves["right"].pad_center[g.gloves["right"].pad_force > 1e-3],
                               atol=1e-6)  # fmt: skip
    img = scene.frustums[name].image
    assert img is not None and img.shape[1] == scene.frustum_image_width


def test_toggles_set_visible(scene: EpisodeScene) -> None:
    assert scene.groups["glove"].visible and not scene.groups["glove_skeleton"].visible
    scene.set_layer("glove", False)
    assert not scene.groups["glove"].visible and not scene.layers.glove
    scene.set_layers(SceneLayers(cameras=False, table=False, dex_taxels=False))
    assert scene.groups["glove"].visible
    assert not scene.groups["cameras"].visible and not scene.groups["table"].visible
    assert not scene.groups["dex_taxels"].visible and scene.groups["glove_taxels"].visible
    with pytest.raises(ValueError):
        scene.set_layer("nonsense", True)


def test_vendor_dexh13_meshes_follow_the_links(server: viser.ViserServer, episode: Episode) -> None:
    """Given the vendor's DexH13 URDF by path, the scene draws its STL meshes, each posed by our FK of its link."""
    from robopaint_studio.models.dexh13 import DexH13Model
    from tests.vendor_data import vendor_path

    urdf = vendor_path("urdfs", "dexh13_hand_right_description", "urdf", "dexh13_hand_right_description.urdf")
    vendor = DexH13Model.load(side="right", urdf_path=urdf)
    models = OverlayModels.for_episode(episode, dexh13={"right": vendor})
    scene = EpisodeScene(server, episode=episode, models=models, root="/vendor")
    try:
        meshes = scene.link_meshes[("dexh13", "right")]
        assert len(meshes) >= 16  # palm, 4 x 4 phalanges, tactile links
        g = frame_geometry(episode, 20, models=models, solution=_sol(episode, 20, 0.3))
        scene.update(g)
        hand = g.dexh13["right"]
        for lm, handle in meshes:
            T = hand.T_world_links[lm.link] @ lm.T_link_mesh
            np.testing.assert_allclose(handle.position, T[:3, 3], atol=1e-6)
            _same_rotation(np.asarray(handle.wxyz), T)
            assert handle.visible
        # our own model has boxes, no mesh visuals
        from robopaint_studio.app.scene import link_meshes

        ours = DexH13Model.load(side="right")
        assert link_meshes(ours, OverlayModels.for_episode(episode).layout("dexh13", "right")) == []
    finally:
        scene.remove()
