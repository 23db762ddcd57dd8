"""The robot scene: UR5 + DexH13 from URDFs, mount and base transforms, objects, table, segmentation."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from robopaint_studio.geometry import make_transform
from robopaint_studio.models.dexh13 import DEXH13_JOINT_NAMES, T_WRIST_PALM, DexH13Model
from robopaint_studio.paths import ASSETS_DIR
from robopaint_studio.render.arms import ARMS, example_robot_data_dir, resolve_arm
from robopaint_studio.render.robot import GEOM_GROUPS, WRIST_SITE, RobotScene

T_BW = make_transform(Rotation.from_euler("zyx", [0.4, 0.1, -0.2]).as_matrix(), [0.3, -0.5, -0.75])
T_FW = make_transform(Rotation.from_euler("xyz", [0.0, 0.0, 0.7]).as_matrix(), [0.0, 0.0, 0.02])
OBJECTS = {"cup": ASSETS_DIR / "objects" / "cup.obj", "bottle": ASSETS_DIR / "objects" / "bottle.obj"}
TABLE = (make_transform(translation=[0.0, 0.0, 0.75]), (1.2, 0.8, 0.05))


@pytest.fixture(scope="module")
def scene() -> RobotScene:
    return RobotScene.build(T_robotbase_world=T_BW, T_flange_wrist=T_FW, objects=OBJECTS, table=TABLE)


def test_default_ur5_builds() -> None:
    s = RobotScene.build()
    assert s.arm.urdf == example_robot_data_dir() / ARMS["ur5"][0] and s.arm.flange == "tool0"
    assert s.n_arm == 6 and s.arm_joint_names[0] == "arm/shoulder_pan_joint"
    assert s.hand_joint_names == tuple("hand/" + n for n in DEXH13_JOINT_NAMES("right"))
    assert s.model.njnt == 6 + 16 and s.ik_model.njnt == 6
    assert set(s.arm_velocity_limits) == set(s.arm_joint_names)
    assert np.allclose(s.T_flange_wrist, np.eye(4)) and np.allclose(s.T_robotbase_world, np.eye(4))
    assert s.segment_ids["object"] == set() and s.segment_ids["table"] == set()
    # the mesh geoms came from the STL collision meshes (the .dae visuals are dropped)
    assert sum(s.model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH for g in s.segment_ids["robot"]) == 7


def test_hand_joints_move_tips(scene: RobotScene) -> None:
    scene.set_state(q_arm=scene.home(), q_hand=np.zeros(16))
    before = [scene.T_world_site(t)[:3, 3] for t in scene.tip_site_names]
    scene.set_state(q_hand=np.full(16, 0.3))
    after = [scene.T_world_site(t)[:3, 3] for t in scene.tip_site_names]
    assert all(np.linalg.norm(a - b) > 5e-3 for a, b in zip(after, before, strict=True))


def _pin_flange(urdf: str, flange: str, q: np.ndarray) -> np.ndarray:
    """T_robotbase_flange by pinocchio, independent of MuJoCo."""
    model = pin.buildModelFromUrdf(urdf)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(flange)].homogeneous


@pytest.mark.parametrize("side", ["right", "left"])
def test_tips_match_dexh13_fk(side: str) -> None:
    s = RobotScene.build(hand_side=side, T_robotbase_world=T_BW, T_flange_wrist=T_FW)
    hand = DexH13Model.load(side=side)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q_arm = s.home() + rng.uniform(-0.5, 0.5, s.n_arm)
        q_hand = rng.uniform(hand.lower, hand.upper)
        s.set_state(q_arm=q_arm, q_hand=q_hand)
        T_world_flange = s.T_world_robotbase @ _pin_flange(str(s.arm.urdf), s.arm.flange, q_arm)
        T_world_wrist = T_world_flange @ T_FW
        assert np.allclose(s.T_world_site(WRIST_SITE), T_world_wrist, atol=1e-6)
        T_world_palm = T_world_wrist @ T_WRIST_PALM
        assert np.allclose(s.T_world_body(f"hand/{side}_palm_link"), T_world_palm, atol=1e-6)
        for site, T_palm_tip in zip(s.tip_site_names, hand.tip_poses(q_hand), strict=True):
            T = T_world_palm @ T_palm_tip
            assert np.allclose(s.T_world_site(site)[:3, 3], T[:3, 3], atol=1e-6), site
            assert np.allclose(s.T_world_site(site)[:3, :3], T[:3, :3], atol=1e-6), site


def test_objects_move(scene: RobotScene) -> None:
    assert scene.object_names == ("cup", "bottle")
    poses = [
        make_transform(Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix(), [0.1, 0.2, 0.8]),
        make_transform(Rotation.from_rotvec([-0.5, 0.0, 1.0]).as_matrix(), [-0.3, 0.1, 0.9]),
    ]
    local = []
    for T in poses:
        scene.set_state(T_world_objects={"cup": T})
        assert np.allclose(scene.T_world_body("object/cup"), T, atol=1e-9)
        (g,) = scene.object_geom_ids["cup"]
        p = np.linalg.inv(T) @ np.r_[scene.data.geom_xpos[g], 1.0]
        local.append(p[:3])
    assert np.allclose(local[0], local[1], atol=1e-9)  # the mesh rides on the object frame
    # the mesh sits in the object frame as authored: its vertices' bounding box matches the OBJ file's
    (g,) = scene.object_geom_ids["cup"]
    m, d, mid = scene.model, scene.data, scene.model.geom_dataid[g]
    v = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
    v_world = v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
    v_obj = (v_world - poses[-1][:3, 3]) @ poses[-1][:3, :3]
    bounds = trimesh.load(OBJECTS["cup"], force="mesh").bounds
    assert np.allclose([v_obj.min(0), v_obj.max(0)], bounds, atol=1e-6)


def test_segmentation(scene: RobotScene) -> None:
    m = scene.model
    seg = scene.segment_ids
    assert set(seg) == {"robot", "object", "table"}
    classes = list(seg.values())
    assert all(a.isdisjoint(b) for i, a in enumerate(classes) for b in classes[i + 1 :])
    assert set().union(*classes) == set(range(m.ngeom))
    robot = {g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name.startswith(("arm/", "hand/"))}
    assert seg["robot"] == robot and len(robot) > 20
    assert len(seg["table"]) == 1 and seg["object"] == set().union(*scene.object_geom_ids.values())
    for cls, ids in seg.items():
        assert all(m.geom_group[g] == GEOM_GROUPS[cls] for g in ids)
    # the table's top face is at T_world_table
    (g,) = seg["table"]
    scene.set_state()
    assert scene.data.geom_xpos[g][2] + m.geom_size[g][2] == pytest.approx(0.75)


def test_panda_by_path() -> None:
    path = example_robot_data_dir() / "panda_description" / "urdf" / "panda.urdf"
    s = RobotScene.build(arm=path, flange="panda_link8")
    assert s.n_arm == 7 and not any("finger" in n for n in s.arm_joint_names)  # the gripper is pruned
    s.set_state(q_arm=s.home(), q_hand=np.zeros(16))
    T_world_flange = _pin_flange(str(path), "panda_link8", np.r_[s.home(), 0.0, 0.0])
    assert np.allclose(s.T_world_site(WRIST_SITE), T_world_flange, atol=1e-6)
    assert RobotScene.build(arm="panda").n_arm == 7


def test_resolve_arm_errors() -> None:
    with pytest.raises(ValueError):
        resolve_arm("not_an_arm")
    with pytest.raises(ValueError, match="flange"):
        resolve_arm(example_robot_data_dir() / "panda_description" / "urdf" / "panda.urdf")  # several leaves
    with pytest.raises(ValueError):
        RobotScene.build(flange="no_such_link")


def _box(visual) -> trimesh.Trimesh:
    """A 4 x 4 x 10 cm box standing on z = 0 dressed by ``visual`` (box -> a trimesh visual)."""
    box = trimesh.creation.box(extents=[0.04, 0.04, 0.1])
    box.apply_translation([0.0, 0.0, 0.05])
    # unshared vertices per face: per-face UVs / colours without seams
    box = trimesh.Trimesh(box.vertices[box.faces].reshape(-1, 3), np.arange(3 * len(box.faces)).reshape(-1, 3))
    box.visual = visual(box)
    return box


def _side_view_colours(scene: RobotScene, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Median rendered colour (RGB uint8) of the upper and the lower half of object ``name`` (at the origin),
    seen from the side."""
    from robopaint_studio.camera import Camera
    from robopaint_studio.geometry import look_at
    from robopaint_studio.render.camera import CameraRenderer

    away = make_transform(translation=[0.0, 0.0, -5.0])  # the other objects out of sight
    scene.set_state(T_world_objects={n: np.eye(4) if n == name else away for n in scene.object_names})
    view = Camera(name="side", kind="virtual", T_world_cam=look_at([0.4, 0.1, 0.05], [0.0, 0.0, 0.05]),
                  K=np.array([[400.0, 0, 80], [0, 400, 80], [0, 0, 1]]), dist=np.zeros(5), width=160, height=160)
    with CameraRenderer(scene.model) as r:
        out = r.render(scene.data, view, rgb=True, segmentation=True, groups=(GEOM_GROUPS["object"],))
    mask = np.isin(out.segmentation, sorted(scene.object_geom_ids[name]))
    rows = np.nonzero(mask.any(axis=1))[0]
    mid = (rows[0] + rows[-1]) // 2
    top, bottom = mask.copy(), mask.copy()
    top[mid - 3 :], bottom[: mid + 4] = False, False
    return np.median(out.rgb[top], axis=0), np.median(out.rgb[bottom], axis=0)


def test_objects_wear_their_mesh_files_appearance(tmp_path) -> None:
    """A textured OBJ (MTL + PNG) is drawn with its texture, the right way up; a PLY with face colours in its
    colour; a mesh without either (the sample's bottle) in the neutral grey, listed as still to colour."""
    from PIL import Image

    from robopaint_studio.render.robot import UNSEEN_OBJECT_RGBA

    image = np.zeros((64, 64, 3), np.uint8)
    image[:32] = (220, 30, 30)  # top rows (v > 0.5): red
    image[32:] = (30, 30, 220)  # bottom rows: blue

    def textured(box: trimesh.Trimesh) -> trimesh.visual.TextureVisuals:
        v = box.vertices[:, 2] / 0.1  # v runs up the box
        u = (np.arctan2(box.vertices[:, 1], box.vertices[:, 0]) / (2 * np.pi)) % 1.0
        return trimesh.visual.TextureVisuals(uv=np.stack([u, v], axis=1), image=Image.fromarray(image))

    def coloured(box: trimesh.Trimesh) -> trimesh.visual.ColorVisuals:
        return trimesh.visual.ColorVisuals(box, face_colors=np.tile([40, 160, 60, 255], (len(box.faces), 1)))

    _box(textured).export(tmp_path / "label.obj")
    assert list(tmp_path.glob("*.mtl")) and list(tmp_path.glob("*.png"))  # the texture beside its MTL
    _box(coloured).export(tmp_path / "green.ply")
    objects = {"label": tmp_path / "label.obj", "green": tmp_path / "green.ply", "bottle": OBJECTS["bottle"]}
    s = RobotScene.build(objects=objects)
    assert s.objects_without_appearance == ("bottle",)
    (g_label,) = s.object_geom_ids["label"]
    assert s.model.geom_matid[g_label] >= 0 and s.model.ntex >= 1
    top, bottom = _side_view_colours(s, "label")
    assert top[0] > 2 * top[2] and bottom[2] > 2 * bottom[0], (top, bottom)  # red above blue, as the image says
    (g_green,) = s.object_geom_ids["green"]
    np.testing.assert_allclose(s.model.geom_rgba[g_green], [40 / 255, 160 / 255, 60 / 255, 1.0], atol=1e-3)
    (g_bottle,) = s.object_geom_ids["bottle"]
    np.testing.assert_allclose(s.model.geom_rgba[g_bottle], UNSEEN_OBJECT_RGBA, atol=1e-6)
    assert s.model.geom_matid[g_bottle] == -1
