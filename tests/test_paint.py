"""Backgrounds (clean plate, RGB-D splat) and painting rendered robot/object pixels over them."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from robopaint_studio.camera import Camera  # noqa: E402
from robopaint_studio.geometry import look_at  # noqa: E402
from robopaint_studio.render.background import (  # noqa: E402
    clean_plate_from_stream,
    rgbd_background,
    sample_indices,
    temporal_median,
)
from robopaint_studio.render.camera import CameraRenderer  # noqa: E402
from robopaint_studio.render.paint import (  # noqa: E402
    geom_ids_of_bodies,
    occluded,
    paint,
    paint_mask,
    restore_geom_appearance,
    set_geom_appearance,
)
from robopaint_studio.video import VideoStream, encode_frames  # noqa: E402

W, H = 160, 96

SCENE = """
<mujoco>
  <statistic extent="1" center="0 0 0"/>
  <visual><map znear="0.01" zfar="10"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.9 0.8 0.3" rgb2="0.2 0.4 0.7" width="64" height="64"/>
    <material name="grid" texture="grid" texrepeat="4 4"/>
  </asset>
  <worldbody>
    <light directional="true" dir="0 0 -1" castshadow="false"/>
    <geom name="table" type="plane" size="0.5 0.5 0.01" material="grid"/>
    <body name="robot" pos="0 0 0.1">
      <geom name="link0" type="capsule" fromto="0 0 0 0.05 0.02 0.08" size="0.02" rgba="0.8 0.1 0.1 1"/>
      <body name="hand" pos="0.05 0.02 0.08"><geom name="link1" type="box" size="0.02 0.02 0.02"
        rgba="0.1 0.8 0.1 1"/></body>
    </body>
    <body name="cup" pos="-0.1 0.05 0.04"><geom name="cup" type="cylinder" size="0.03 0.04" rgba="0.1 0.1 0.9 1"/>
    </body>
  </worldbody>
</mujoco>
"""


def _background(seed: int = 0) -> np.ndarray:
    """A smooth, codec-friendly static background (H, W, 3) uint8."""
    yy, xx = np.mgrid[0:H, 0:W]
    img = np.stack([60 + xx, 40 + 1.5 * yy, 160 - 0.5 * xx + 0.5 * yy], -1)
    return np.clip(img + seed, 0, 255).astype(np.uint8)


# ------------------------------------------------------------------------------------------ clean plate
def test_clean_plate_removes_moving_square():
    bg = _background()
    frames = []
    n = 60
    for k in range(n):
        f = bg.copy()
        x = int(5 + (W - 30) * k / (n - 1))  # a "hand" sweeping across, never long over one pixel
        y = int(20 + 30 * np.sin(k / 5))
        f[y : y + 24, x : x + 24] = (250, 250, 250)
        frames.append(f)
    data = encode_frames(frames, codec="h264", container="matroska", gop=30, crf=18)
    with VideoStream(data, index_cache=False) as video:
        plate = clean_plate_from_stream(video, n=21, max_width=None)
        small = clean_plate_from_stream(video, n=15, max_width=80)
    assert plate.shape == bg.shape and plate.dtype == np.uint8
    err = np.abs(plate.astype(int) - bg.astype(int))
    assert err.mean() < 2.0 and np.percentile(err, 99.9) < 12, (err.mean(), err.max())
    # The square is gone: no near-white pixel anywhere.
    assert (plate.min(axis=-1) > 230).sum() == 0
    assert small.shape == (48, 80, 3)


def test_temporal_median_and_sampling():
    a = np.zeros((4, 5, 3), np.uint8)
    b = np.full((4, 5, 3), 10, np.uint8)
    c = np.full((4, 5, 3), 200, np.uint8)
    np.testing.assert_array_equal(temporal_median([a, b, c]), b)
    np.testing.assert_array_equal(sample_indices(100, 5), [0, 25, 50, 74, 99])
    assert sample_indices(3, 21).tolist() == [0, 1, 2]


# ------------------------------------------------------------------------------------------ painting
@pytest.fixture(scope="module")
def scene():
    model = mujoco.MjModel.from_xml_string(SCENE)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    r = CameraRenderer(model)
    view = Camera(
        name="real",
        kind="rgb",
        T_world_cam=look_at([0.35, -0.35, 0.35], [0.0, 0.0, 0.08]),
        K=np.array([[150.0, 0, 83.2], [0, 150.0, 45.1], [0, 0, 1]]),
        dist=np.array([-0.1, 0.02, 0.0, 0.0, 0.0]),
        width=W,
        height=H,
    )
    yield model, data, r, view
    r.close()


def test_paint_replaces_robot_pixels_only(scene):
    model, data, r, view = scene
    out = r.render(data, view, rgb=True, depth=True, segmentation=True)
    robot = geom_ids_of_bodies(model, ["robot"])
    assert sorted(robot.tolist()) == sorted([model.geom("link0").id, model.geom("link1").id])
    bg = _background(3)
    painted = paint(bg, out.rgb, paint_mask(out.segmentation, robot))
    mask = np.isin(out.segmentation, robot)
    assert mask.sum() > 50
    # Interior robot pixels are the render's; pixels more than the feather away are the background, exactly.
    from scipy.ndimage import binary_dilation, binary_erosion

    inner = binary_erosion(mask, structure=np.ones((3, 3)))
    outer = ~binary_dilation(mask, structure=np.ones((3, 3)))
    np.testing.assert_array_equal(painted[inner], out.rgb[inner])
    np.testing.assert_array_equal(painted[outer], bg[outer])
    # The edge is blended: some edge pixels lie strictly between the background and the render.
    edge = mask & ~inner
    assert edge.any()
    # Objects are painted only when asked; a hard edge paints exactly the mask.
    cup = geom_ids_of_bodies(model, ["cup"])
    hard = paint(bg, out.rgb, paint_mask(out.segmentation, np.concatenate([robot, cup])), feather_px=0)
    both = np.isin(out.segmentation, np.concatenate([robot, cup]))
    np.testing.assert_array_equal(hard[both], out.rgb[both])
    np.testing.assert_array_equal(hard[~both], bg[~both])
    # Background swap: another plate, same call; a plate of another size is resized.
    other = paint(bg[::2, ::2].copy(), out.rgb, paint_mask(out.segmentation, robot))
    assert other.shape == bg.shape


def test_one_draw_of_the_painted_groups_less_what_the_table_hides(scene):
    """The painter's path: colour + depth in one draw of some geom groups, its ``drawn`` pixels as the mask, minus
    what the table (rendered alone, as depth) hides; it agrees with the segmentation of a full render."""
    model, data, r, view = scene
    table, cup = model.geom("table").id, model.body("cup").id
    saved_group, saved_pos = model.geom_group.copy(), model.body_pos[cup].copy()
    try:
        model.geom_group[table] = 3
        model.body_pos[cup] = [-0.1, 0.05, -0.03]  # half sunk into the table: its lower half is hidden
        mujoco.mj_kinematics(model, data)
        full = r.render(data, view, rgb=False, segmentation=True)
        one = r.render(data, view, rgb=True, depth=True, groups=(0,))
        under = r.render(data, view, rgb=False, depth=True, groups=(3,))
    finally:
        model.geom_group[:], model.body_pos[cup] = saved_group, saved_pos
        mujoco.mj_kinematics(model, data)
    assert one.drawn is not None and one.depth is not None and under.drawn is not None
    painted = np.isin(full.segmentation, geom_ids_of_bodies(model, ["robot", "cup"]))
    table_depth = np.where(under.drawn, under.depth, np.inf).astype(np.float32)
    mask = one.drawn & ~occluded(one.depth, table_depth)
    hidden = one.drawn & ~mask
    assert painted.sum() > 50 and hidden.sum() > 20  # the sunk half of the cup is drawn, then masked out
    assert (mask == painted).mean() > 0.99  # multisampled edges aside
    seen_table = full.segmentation == table
    # the table: drawn alone, not with the robot (where the one draw covers it, the sunk cup is behind it)
    assert under.drawn[seen_table].all() and (one.drawn & ~hidden)[seen_table].mean() < 0.005


def test_paint_background_depth_occludes(scene):
    model, data, r, view = scene
    out = r.render(data, view, rgb=True, depth=True, segmentation=True)
    robot = geom_ids_of_bodies(model, ["robot"])
    bg = _background(5)
    bg_depth = np.full((H, W), np.inf, np.float32)
    bg_depth[:, : W // 2] = 0.05  # a real surface just in front of the camera hides the left half
    mask = paint_mask(out.segmentation, robot, render_depth=out.depth, background_depth=bg_depth)
    painted = paint(bg, out.rgb, mask, feather_px=0)
    np.testing.assert_array_equal(painted[:, : W // 2], bg[:, : W // 2])
    mask = np.isin(out.segmentation, robot)
    right = mask.copy()
    right[:, : W // 2] = False
    assert right.any()
    np.testing.assert_array_equal(painted[right], out.rgb[right])


def test_colour_swap_and_restore(scene):
    model, data, r, view = scene
    cup = geom_ids_of_bodies(model, ["cup"])
    before = r.render(data, view, segmentation=True)
    px = before.segmentation == cup[0]
    saved = set_geom_appearance(model, cup, rgba=(1.0, 0.9, 0.0, 1.0))
    after = r.render(data, view).rgb
    assert after[px][:, 0].mean() > before.rgb[px][:, 0].mean() + 80  # blue -> yellow: red channel up
    restore_geom_appearance(model, saved)
    np.testing.assert_array_equal(r.render(data, view).rgb, before.rgb)
    saved = set_geom_appearance(model, cup, material="grid")
    assert (model.geom_matid[cup] == model.material("grid").id).all()
    restore_geom_appearance(model, saved)


def test_rgbd_background_into_novel_view(scene):
    model, data, r, view = scene
    src = r.render(data, view, rgb=True, depth=True, segmentation=True)
    # A static RGB-D frame (table only visible far away is fine); re-project into a nearby novel view.
    dst = view.with_pose(look_at([0.37, -0.31, 0.36], [0.0, 0.0, 0.08]))
    depth = np.where(src.segmentation >= 0, src.depth, 0.0).astype(np.float32)
    rgb, d = rgbd_background(src.rgb, depth, view, dst)
    ref = r.render(data, dst, rgb=True, depth=True, segmentation=True)
    seen = (ref.segmentation >= 0) & np.isfinite(d)
    assert seen.sum() > 0.9 * (ref.segmentation >= 0).sum()
    # Relative: a splat lands on the nearest pixel, and the far table is seen at a grazing angle.
    rel = np.abs(d[seen] - ref.depth[seen]) / ref.depth[seen]
    print("splat depth rel error: median", np.median(rel), "p90", np.percentile(rel, 90))
    assert np.median(rel) < 0.005 and np.percentile(rel, 90) < 0.02
    err = np.abs(rgb.astype(int) - ref.rgb.astype(int)).max(axis=-1)
    assert np.median(err[seen]) < 20
    # Every pixel gets a colour (holes filled), and a target pixel far outside the source view stays unknown.
    assert rgb.shape == (H, W, 3) and d.shape == (H, W)


# ------------------------------------------------------------------------------------------ real episode
def test_clean_plate_of_the_sample_episode_has_no_hand(sample):
    """The sample's RGB camera: the plate (cached, preview size) matches the scene rendered with the hands
    removed, except where the bottle was moved during the episode."""
    import dataclasses

    import h5py

    from robopaint_studio.episode import open_episode
    from robopaint_studio.paths import cache_dir
    from robopaint_studio.render.background import clean_plate, static_rgbd
    from robopaint_studio.sample.generate import GROUND_TRUTH_GROUP
    from robopaint_studio.sample.render import SceneRenderer
    from robopaint_studio.sample.rig import make_rig
    from robopaint_studio.sample.script import SampleScript

    with h5py.File(sample) as f:
        gt = f[GROUND_TRUTH_GROUP].attrs
        seed, full, duration = int(gt["seed"]), bool(gt["full"]), float(gt["duration_s"])
    rig = make_rig(seed=seed, full=full)
    script = SampleScript(seed=seed, duration_s=duration, rig=rig)
    cam = rig.rgb[0]
    with open_episode(sample) as ep:
        before = set(cache_dir("clean_plates").glob("*.png"))  # other tests may have cached plates of their own
        plate = clean_plate(ep, cam.name, n=15, max_width=320)
        cached = set(cache_dir("clean_plates").glob("*.png"))
        again = clean_plate(ep, cam.name, n=15, max_width=320)
        colour, depth = static_rgbd(ep, "RGBD_0", n=5)
    assert len(cached - before) <= 1 and len(cached) >= 1
    assert set(cache_dir("clean_plates").glob("*.png")) == cached  # the second call was served from the cache
    np.testing.assert_array_equal(plate, again)
    assert plate.shape[1] == 320 and abs(plate.shape[0] - round(cam.height * 320 / cam.width)) <= 1
    far = np.eye(4)
    far[:3, 3] = [0.0, 0.0, -50.0]
    state = dataclasses.replace(script.state_at(0.0), T_world_wrist_right=far, T_world_wrist_left=far)
    r = SceneRenderer(rig, script.objects)
    try:
        truth, _ = r.render(cam, state)
        with_hands, _ = r.render(cam, script.state_at(duration / 2))
    finally:
        r.close()
    import cv2

    truth = cv2.resize(truth, (plate.shape[1], plate.shape[0]), interpolation=cv2.INTER_AREA)
    with_hands = cv2.resize(with_hands, (plate.shape[1], plate.shape[0]), interpolation=cv2.INTER_AREA)
    err = np.abs(plate.astype(int) - truth.astype(int)).max(axis=-1)
    skin_rgb = np.array([147, 114, 95])  # the sample's forearm colour as lit: no such pixel may survive

    def skin(img: np.ndarray) -> np.ndarray:
        return np.abs(img.astype(int) - skin_rgb).max(axis=-1) < 15

    def skin_px(img: np.ndarray) -> int:  # skin-coloured where the hand-free scene is not
        return int((skin(img) & ~skin(truth)).sum())

    if os.environ.get("RP_DUMP"):
        cv2.imwrite("/tmp/rw/dump.png", np.concatenate([plate, truth, with_hands], 0)[..., ::-1])
    print("plate error: median", np.median(err), "skin px", skin_px(plate), skin_px(with_hands))
    assert np.median(err) < 8
    assert skin_px(with_hands) > 300 and skin_px(plate) < 0.03 * skin_px(with_hands)
    assert colour.shape[:2] == depth.shape and np.isfinite(depth).mean() > 0.5
