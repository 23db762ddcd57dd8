"""Occlusion by the arm measured by segmentation: the pixel count on id images, a rendered case whose answer
is known by construction, the report's helpers, and the real sample's replay."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from robopaint_studio.camera import Camera  # noqa: E402
from robopaint_studio.render.occlusion import (  # noqa: E402
    OcclusionMeter,
    OcclusionReport,
    flag_frames,
    hidden_fractions,
    measure_occlusion,
    named_views,
)

# A camera at the origin looking along world +z (OpenCV frame = world frame): a 0.2 m "hand" square at 1 m,
# an "arm" slab at 0.5 m covering x >= 0 of it (its image spans x/z in [0, 0.4], y/z in [-0.2, 0.2]) and an
# "object" at y/z in [0.3, 0.4], beside the slab.
SCENE = """
<mujoco>
  <statistic extent="1" center="0 0 1"/>
  <worldbody>
    <body name="hand" pos="0 0 1"><geom name="hand" type="box" size="0.1 0.1 0.01"/></body>
    <body name="arm" pos="0.1 0 0.5"><geom name="arm" type="box" size="0.1 0.1 0.01"/></body>
    <body name="object" pos="0 0.35 1"><geom name="object" type="box" size="0.05 0.05 0.01"/></body>
  </worldbody>
</mujoco>
"""
VIEW = Camera(name="v", kind="virtual", T_world_cam=np.eye(4),
              K=np.array([[200.0, 0, 99.5], [0, 200.0, 99.5], [0, 0, 1]]), dist=np.zeros(5), width=200, height=200)


def test_hidden_fractions_count_hand_and_object_pixels_under_the_arm() -> None:
    arm, hand, obj = 7, 3, 5
    without = np.full((4, 6), -1)
    without[:, :4] = hand  # 16 hand pixels
    without[0, 4:] = obj  # 2 object pixels
    with_arm = without.copy()
    with_arm[:, :1] = arm  # the arm covers 4 hand pixels
    with_arm[3, 5] = arm  # and a background pixel (not counted)
    out = hidden_fractions(with_arm, without, arm_ids={arm}, hand_ids={hand}, object_ids={obj})
    assert out.hand_hidden == pytest.approx(4 / 16) and out.hand_pixels == 16
    assert out.object_hidden == 0.0 and out.object_pixels == 2
    nothing = hidden_fractions(with_arm, np.full((4, 6), -1), arm_ids={arm}, hand_ids={hand}, object_ids={obj})
    assert np.isnan(nothing.hand_hidden) and np.isnan(nothing.object_hidden) and nothing.hand_pixels == 0


def test_meter_renders_the_constructed_case() -> None:
    model = mujoco.MjModel.from_xml_string(SCENE)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    ids = {n: {model.geom(n).id} for n in ("arm", "hand", "object")}
    groups = model.geom_group.copy()
    with OcclusionMeter(model, arm_ids=ids["arm"], hand_ids=ids["hand"], object_ids=ids["object"],
                        max_width=None) as meter:  # fmt: skip
        out = meter.measure(data, VIEW)
        low = OcclusionMeter(model, arm_ids=ids["arm"], hand_ids=ids["hand"], object_ids=ids["object"], max_width=50)
        try:
            coarse = low.measure(data, VIEW)
        finally:
            low.close()
    assert out.hand_pixels == pytest.approx(40 * 40, rel=0.1)
    assert out.hand_hidden == pytest.approx(0.5, abs=0.04)
    assert out.object_hidden == 0.0 and out.object_pixels > 0
    assert coarse.hand_hidden == pytest.approx(0.5, abs=0.1) and coarse.hand_pixels < out.hand_pixels / 10
    np.testing.assert_array_equal(model.geom_group, groups)  # the meter draws a copy of the model


def test_report_helpers() -> None:
    nan = np.nan
    report = OcclusionReport(
        view_names=("a", "b"),
        frames=np.array([0, 10, 20, 30]),
        hand_hidden=np.array([[0.0, 0.5, nan, 0.1], [0.0, 0.0, 0.2, 0.0]]),
        object_hidden=np.array([[0.0, 0.0, nan, nan], [0.4, 0.0, 0.0, nan]]),
        hand_pixels=np.ones((2, 4), dtype=int),
        object_pixels=np.ones((2, 4), dtype=int),
        max_width=160,
    )
    np.testing.assert_array_equal(flag_frames(report, 0.3), [0, 10])
    np.testing.assert_array_equal(flag_frames(report, 0.3, hand=False), [0])
    np.testing.assert_array_equal(flag_frames(report, 0.1), [0, 10, 20])
    np.testing.assert_allclose(report.worst(), [0.4, 0.5, 0.2, 0.1])
    assert report.view("b")[0][2] == 0.2
    # per (view, frame): mean of what is in view; (a, 20) sees nothing and is left out
    assert report.mean_hidden() == pytest.approx(np.mean([0.0, 0.25, 0.1, 0.2, 0.0, 0.1, 0.0]))
    assert named_views({"v": VIEW}) == [("v", VIEW)] == named_views([("v", VIEW)])


@pytest.fixture(scope="module")
def replay(sample, episode):
    from robopaint_studio.render.episode_video import replay_on_robot
    from robopaint_studio.render.views import episode_views
    from robopaint_studio.review.sidecar import EpisodeSidecar

    sidecar = EpisodeSidecar.load(sample)
    _, playback = replay_on_robot(episode, sidecar)  # the default base: no views given
    return playback, [v for v in episode_views(episode, sidecar) if v.name.startswith("RGB_Camera")]


def test_measure_occlusion_on_the_sample(replay) -> None:
    playback, views = replay
    data_before = playback.scene.data.qpos.copy()
    report = measure_occlusion(playback, views, stride=10)
    n = len(range(0, playback.n_frames, 10))
    assert report.view_names == tuple(v.name for v in views) and report.hand_hidden.shape == (len(views), n)
    np.testing.assert_array_equal(report.frames, np.arange(0, playback.n_frames, 10))
    assert (report.hand_pixels > 0).all()  # the hand is in every camera's view throughout the sample
    finite = report.hand_hidden[np.isfinite(report.hand_hidden)]
    assert ((finite >= 0) & (finite <= 1)).all()
    np.testing.assert_array_equal(playback.scene.data.qpos, data_before)  # posed on its own data
    # the low-resolution measure agrees with the camera's own size
    full = measure_occlusion(playback, views[:1], frames=report.frames[3:6], max_width=None)
    np.testing.assert_allclose(full.hand_hidden[0], report.hand_hidden[0, 3:6], atol=0.05)
