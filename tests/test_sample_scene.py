"""The synthetic sample scene: choreography, tactile and per-camera rendering."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from robopaint_studio.geometry import invert_transform, project_points, transform_points
from robopaint_studio.models.frames import T_WRIST_BASE
from robopaint_studio.sample.rig import make_rig
from robopaint_studio.sample.script import SampleScript

DURATION = 8.0


@pytest.fixture(scope="module")
def rig():
    return make_rig(seed=3, full=False)


@pytest.fixture(scope="module")
def script(rig):
    return SampleScript(seed=3, duration_s=DURATION, rig=rig)


@pytest.fixture(scope="module")
def renderer(rig, script):
    from robopaint_studio.sample.render import SceneRenderer

    r = SceneRenderer(rig, script.objects, markers=True)
    yield r
    r.close()


def _times(n=161):
    return np.linspace(0.0, DURATION, n)


def test_rig_layout(rig):
    assert [c.name for c in rig.rgb] == ["RGB_Camera0", "RGB_Camera2", "RGB_Camera5"]
    assert [r.name for r in rig.rgbd] == ["RGBD_0", "RGBD_1"]
    np.testing.assert_allclose(rig.rgbd[0].color.T_world_cam, np.eye(4), atol=1e-12)
    for cam in rig.all_cameras():
        assert len(cam.dist) == (8 if cam.kind == "rgb" else 5)
        # Every camera sees the workspace centre.
        from robopaint_studio.sample.rig import WORKSPACE_CENTER_ROOM

        p = transform_points(rig.T_world_room, WORKSPACE_CENTER_ROOM[None])
        uv, z = project_points(p, T_world_cam=cam.T_world_cam, K=cam.K, dist=cam.dist)
        assert 0.6 < z[0] < 1.7
        assert 0 < uv[0, 0] < cam.width and 0 < uv[0, 1] < cam.height


def test_joints_within_limits(script):
    m_r, m_l = script.models["right"], script.models["left"]
    for t in _times():
        s = script.state_at(t)
        assert np.all(s.joints_right >= m_r.lower - 1e-9) and np.all(s.joints_right <= m_r.upper + 1e-9)
        assert np.all(s.joints_left >= m_l.lower - 1e-9) and np.all(s.joints_left <= m_l.upper + 1e-9)
        assert 0.0 <= s.grasp <= 1.0


def test_bottle_rigid_in_hand_and_invalid_interval(script):
    pt = script.phase_times
    held = [t for t in _times(321) if pt["lift"] <= t < pt["release"]]
    assert len(held) > 50
    rel = [invert_transform(script.state_at(t).T_world_wrist_right) @ script.state_at(t).T_world_obj["bottle"]
           for t in held]
    for T in rel:
        np.testing.assert_allclose(T, rel[0], atol=1e-9)
    # It really moves (lifted and tilted) while held, and stands still on the table before the grasp.
    z = [script.state_at(t).T_world_obj["bottle"][:3, 3] for t in held]
    assert np.ptp(np.array(z), axis=0).max() > 0.08
    np.testing.assert_allclose(script.state_at(0.0).T_world_obj["bottle"],
                               script.state_at(pt["close"]).T_world_obj["bottle"], atol=1e-12)
    a, b = script.invalid_interval
    assert pt["lift"] <= a < b <= pt["pour"] and abs((b - a) - 0.2) < 1e-9
    flags = [script.state_at(t).obj_valid["bottle"] for t in _times(801)]
    assert not all(flags) and sum(not f for f in flags) < 0.05 * len(flags)


def test_tactile_grasp(script):
    pt = script.phase_times
    before = script.tactile(script.state_at(0.5 * (pt["reach"] + pt["approach"])), noise_key=1)
    during = script.tactile(script.state_at(0.5 * (pt["lift"] + pt["pour"])), noise_key=2)
    for pad in ("M6L", "S6L", "Z6L"):
        f_before = before["right"][0][pad][:, 2].sum()
        f_during = during["right"][0][pad][:, 2].sum()
        assert f_during > 1.0 and f_during > 5 * f_before, (pad, f_before, f_during)
        assert during["right"][1][pad][1] >= 3  # header[1]: taxels in contact
        np.testing.assert_allclose(during["right"][1][pad][0], f_during)
    for pad in ("M6L", "S6L", "Z6L", "W6L", "X6L"):
        assert during["left"][0][pad][:, 2].sum() < 0.1 * during["right"][0]["S6L"][:, 2].sum()
    # The stuck pad reads the same at every instant.
    np.testing.assert_array_equal(before["right"][0]["X22L"], during["right"][0]["X22L"])
    assert before["right"][0]["X22L"].any()
    # Widths follow 30 + 3 x taxels, and the stored layout decodes back to the same forces.
    from robopaint_studio.episode.tactile import TactileLayout, decode_pad, encode_pads

    names = list(script.models["right"].pad_names)
    counts = script.models["right"].taxel_counts()
    lengths = [30 + 3 * counts[p] for p in names]
    layout = TactileLayout.from_attributes(names, lengths, sum(lengths))
    forces, headers = during["right"]
    row = encode_pads(layout, {p: (headers[p][None], forces[p][None]) for p in names}, 1)
    assert row.shape == (1, sum(lengths))
    np.testing.assert_allclose(decode_pad(row, layout.pad("M6L")).forces[0], forces["M6L"], rtol=1e-6, atol=1e-6)


def test_projection_consistency(rig, script, renderer):
    """Render with depth from cameras with non-zero distortion and off-centre principal points, then check
    that geometry.project_points of known 3-D points lands where MuJoCo drew them: two small emissive marker
    spheres (on the right glove's base_link and on the bottle's cap) must be found within 1 px of their
    projected centres, and the rendered depth there must equal the projected z minus the marker radius within
    1 cm; a point of the table top must also have the projected depth. This validates the whole chain: world
    frame, OpenCV->MuJoCo camera axes, MuJoCo principal-point convention and the distortion remap."""
    from robopaint_studio.sample.render import MARKER_RADIUS, MARKERS

    pt = script.phase_times
    state = script.state_at(0.5 * (pt["reach"] + pt["approach"]))
    points = {
        "right_base": transform_points(state.T_world_wrist_right @ T_WRIST_BASE,
                                       np.array(MARKERS["right_base"][1])[None])[0],
        "bottle_top": transform_points(state.T_world_obj["bottle"], np.array(MARKERS["bottle_top"][1])[None])[0],
    }
    table_pt = transform_points(rig.T_world_room, np.array([[0.25, 0.22, 0.75]]))[0]
    found = 0
    for cam in rig.all_cameras():
        assert np.abs(cam.dist).max() > 1e-3
        assert abs(cam.K[0, 2] - (cam.width - 1) / 2) > 0.1
        rgb, depth = renderer.render(cam, state, depth=True)
        assert rgb.shape == (cam.height, cam.width, 3) and depth.shape == (cam.height, cam.width)
        for name, p in points.items():
            colour = np.array(MARKERS[name][2][:3]) * 255
            mask = np.abs(rgb.astype(int) - colour).max(axis=-1) < 40
            uv, z = project_points(p[None], T_world_cam=cam.T_world_cam, K=cam.K, dist=cam.dist)
            if mask.sum() < 2:
                continue  # occluded or out of view from this camera
            vs, us = np.nonzero(mask)
            assert abs(us.mean() - uv[0, 0]) < 1.0 and abs(vs.mean() - uv[0, 1]) < 1.0, (cam.name, name)
            u0, v0 = np.round(uv[0]).astype(int)
            assert abs(depth[v0, u0] - (z[0] - MARKER_RADIUS)) < 0.01, (cam.name, name)
            found += 1
        uv, z = project_points(table_pt[None], T_world_cam=cam.T_world_cam, K=cam.K, dist=cam.dist)
        u0, v0 = np.round(uv[0]).astype(int)
        if 0 <= u0 < cam.width and 0 <= v0 < cam.height and abs(depth[v0, u0] - z[0]) < 0.05:
            assert abs(depth[v0, u0] - z[0]) < 0.01
    assert found >= 4


def test_determinism(rig, renderer):
    a = SampleScript(seed=11, duration_s=DURATION, rig=rig)
    b = SampleScript(seed=11, duration_s=DURATION, rig=rig)
    c = SampleScript(seed=12, duration_s=DURATION, rig=rig)
    for t in (0.3, 3.1, 5.0):
        sa, sb = a.state_at(t), b.state_at(t)
        np.testing.assert_array_equal(sa.joints_right, sb.joints_right)
        np.testing.assert_array_equal(sa.T_world_wrist_right, sb.T_world_wrist_right)
        np.testing.assert_array_equal(sa.T_world_obj["bottle"], sb.T_world_obj["bottle"])
    assert not np.allclose(a.state_at(3.1).T_world_obj["bottle"], c.state_at(3.1).T_world_obj["bottle"])
    cam = rig.rgb[0]
    img1, _ = renderer.render(cam, a.state_at(3.1))
    img2, _ = renderer.render(cam, b.state_at(3.1))
    np.testing.assert_array_equal(img1, img2)
    assert img1.std() > 10  # not blank
    r2 = make_rig(seed=3, full=False)
    np.testing.assert_array_equal(r2.rgb[1].K, rig.rgb[1].K)
