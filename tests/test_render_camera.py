"""Headless camera-exact MuJoCo rendering (robopaint_studio.render.camera): pixels, depth and ids land where
the OpenCV camera model says, with an off-centre principal point and real distortion."""

from __future__ import annotations

import os
import subprocess
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from robopaint_studio.camera import Camera  # noqa: E402
from robopaint_studio.geometry import look_at, project_points  # noqa: E402
from robopaint_studio.render.camera import CameraRenderer, check_projection, render_view  # noqa: E402

POINT = np.array([0.12, -0.07, 0.09])  # world (model) frame, metres
RADIUS = 0.008

SCENE = f"""
<mujoco>
  <statistic extent="1" center="0 0 0"/>
  <visual><map znear="0.01" zfar="10"/><global offwidth="64" offheight="64"/></visual>
  <asset><material name="red" rgba="1 0 0 1" emission="1" specular="0"/></asset>
  <worldbody>
    <light directional="true" dir="0 0 -1" castshadow="false"/>
    <geom name="table" type="plane" size="0.4 0.4 0.01" rgba="0.6 0.6 0.6 1"/>
    <geom name="box" type="box" size="0.03 0.03 0.03" pos="-0.08 0.05 0.03" rgba="0 0 1 1"/>
    <body name="finger" pos="{POINT[0]} {POINT[1]} {POINT[2]}">
      <geom name="tip" type="sphere" size="{RADIUS}" material="red"/>
    </body>
  </worldbody>
</mujoco>
"""


def _view(*, dist: bool = True, width: int = 320, height: int = 240) -> Camera:
    K = np.array([[290.0, 0.0, 171.3], [0.0, 287.5, 109.6], [0.0, 0.0, 1.0]])
    d = np.array([-0.32, 0.12, 0.0015, -0.001, -0.03]) if dist else np.zeros(5)
    T = look_at([0.45, -0.55, 0.5], [0.35, 0.22, -0.12])  # the tip sits far off the optical axis
    return Camera(name="test", kind="virtual", T_world_cam=T, K=K, dist=d, width=width, height=height)


@pytest.fixture(scope="module")
def scene():
    model = mujoco.MjModel.from_xml_string(SCENE)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    r = CameraRenderer(model)
    yield model, data, r
    r.close()


def test_fingertip_lands_on_projected_pixel(scene):
    model, data, r = scene
    view = _view()
    assert abs(view.K[0, 2] - (view.width - 1) / 2) > 5 and abs(view.K[1, 2] - (view.height - 1) / 2) > 5
    uv_pinhole, _ = project_points(POINT[None], T_world_cam=view.T_world_cam, K=view.K, dist=None)
    uv_dist, z = project_points(POINT[None], T_world_cam=view.T_world_cam, K=view.K, dist=view.dist)
    assert np.linalg.norm(uv_dist - uv_pinhole) > 2  # distortion matters at this point: the check has teeth
    tip = model.geom("tip").id
    chk = check_projection(r, data, view, tip, POINT)
    assert chk.n_pixels >= 10
    assert chk.pixel_error < 1.0, (chk.uv_render, chk.uv_project)
    # Depth is the camera z of the sphere's front surface (not ray length), within 1 mm.
    assert abs(chk.depth_render - (z[0] - RADIUS)) < 1e-3
    out = render_view(r, data, view, rgb=True, depth=True, segmentation=True)
    assert out.rgb.shape == (240, 320, 3) and out.rgb.dtype == np.uint8
    assert out.depth.shape == (240, 320) and out.depth.dtype == np.float32
    assert out.segmentation.shape == (240, 320) and out.segmentation.dtype == np.int32
    u0, v0 = np.round(chk.uv_project).astype(int)
    assert out.segmentation[v0, u0] == tip
    red = (out.rgb[..., 0] > 200) & (out.rgb[..., 1] < 60) & (out.rgb[..., 2] < 60)
    vs, us = np.nonzero(red)
    assert abs(us.mean() - uv_dist[0, 0]) < 1.0 and abs(vs.mean() - uv_dist[0, 1]) < 1.0
    # Sky above the plane's horizon: no geom there.
    assert (out.segmentation == -1).any() and out.segmentation[0, 0] == -1
    assert set(np.unique(out.segmentation)) <= {-1, *range(model.ngeom)}


def test_plane_depth_is_optical_axis_z(scene):
    model, data, r = scene
    view = _view(dist=False)
    out = r.render(data, view, rgb=False, depth=True, segmentation=True)
    # Intersect pixel rays with the table plane z = 0 and compare camera z.
    table = model.geom("table").id
    vs, us = np.nonzero(out.segmentation == table)
    pick = np.linspace(0, vs.size - 1, 50).astype(int)
    u, v = us[pick].astype(float), vs[pick].astype(float)
    rays_cam = np.stack([(u - view.K[0, 2]) / view.K[0, 0], (v - view.K[1, 2]) / view.K[1, 1], np.ones_like(u)], 1)
    R, t = view.T_world_cam[:3, :3], view.T_world_cam[:3, 3]
    rays_w = rays_cam @ R.T
    s = -t[2] / rays_w[:, 2]  # z of the hit in camera frame equals s (ray has unit camera z)
    np.testing.assert_allclose(out.depth[vs[pick], us[pick]], s, atol=1e-3)


def test_renderer_per_size_is_reused(scene):
    _, data, r = scene
    before = r.canvas_sizes
    for _ in range(3):
        r.render(data, _view(), depth=True)
    assert len(r.canvas_sizes) == max(1, len(before))
    small = r.render(data, _view(width=160, height=120)).rgb
    assert small.shape == (120, 160, 3)


def test_shadow_flags_default_off():
    model = mujoco.MjModel.from_xml_string(SCENE)
    r = CameraRenderer(model)
    rr = r.target((64, 48))
    assert not rr.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW]
    assert not rr.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION]
    r.close()
    r2 = CameraRenderer(model, shadows=True)
    assert r2.target((64, 48)).scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW]
    r2.close()


def test_missing_gl_backend_gives_a_clear_error():
    env = dict(os.environ, MUJOCO_GL="no-such-backend")
    code = "import robopaint_studio.render.camera"
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert "RenderBackendError" in proc.stderr
    assert "MUJOCO_GL='no-such-backend'" in proc.stderr
    assert "libegl" in proc.stderr and "install-system-deps.sh" in proc.stderr


def test_a_robot_fingertip_renders_where_our_camera_model_projects_it(episode) -> None:
    """The issue's check on the real robot scene: the sample's RGB_Camera0 calibration (with its distortion),
    the UR5 posed so that the hand is in view, each DexH13 fingertip marker's rendered centroid within 1 px of
    ``project_points`` of the fingertip site (other geoms hidden so nothing occludes the markers)."""
    from robopaint_studio.geometry import look_at
    from robopaint_studio.render.camera import CameraRenderer, check_projection
    from robopaint_studio.render.robot import RobotScene

    scene = RobotScene.build(tip_markers=True)
    scene.set_state(q_arm=scene.home(), q_hand=np.full(16, 0.3))
    view = episode.camera("RGB_Camera0").camera()
    centre = np.mean([scene.T_world_site(t)[:3, 3] for t in scene.tip_site_names], axis=0)
    # the calibrated intrinsics and distortion, posed 0.7 m from the fingertips
    T_world_cam = look_at(eye=centre + np.array([0.5, -0.4, 0.3]), target=centre, up=np.array([0.0, 0.0, 1.0]))
    view = view.with_pose(T_world_cam, edited=False)
    markers = [scene.model.geom(f"{t}/marker").id for t in scene.tip_site_names]
    scene.model.geom_rgba[[g for g in range(scene.model.ngeom) if g not in markers], 3] = 0.0
    with CameraRenderer(scene.model) as renderer:
        for tip, g in zip(scene.tip_site_names, markers, strict=True):
            check = check_projection(renderer, scene.data, view, g, scene.T_world_site(tip)[:3, 3])
            assert check.n_pixels > 8, tip
            assert abs(check.depth_render - (check.z_project - 0.004)) < 1.5e-3  # the sphere's front, 4 mm
            assert check.pixel_error <= 1.0, (tip, check)
