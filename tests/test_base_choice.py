"""The robot base chosen from the views being rendered: on the sample, the default base behind the
demonstration puts the UR5 between RGB_Camera0 and the table (it hides much of the hand and the bottle);
the chosen one reaches the demonstration and hides almost nothing there."""

from __future__ import annotations

import numpy as np
import pytest

from robopaint_studio.episode import estimate_table_pose
from robopaint_studio.render.base_choice import candidate_bases, choose_robot_base, rank_robot_bases
from robopaint_studio.render.occlusion import flag_frames, measure_occlusion
from robopaint_studio.render.placement import episode_robot_base

VIEW = "RGB_Camera0"


@pytest.fixture(scope="module")
def setup(sample, episode, models):
    from robopaint_studio.render.episode_video import replay_on_robot
    from robopaint_studio.render.views import episode_views, find_view
    from robopaint_studio.review.sidecar import EpisodeSidecar

    sidecar = EpisodeSidecar.load(sample)
    assert sidecar.T_world_robotbase is None
    views = [find_view(episode_views(episode, sidecar), VIEW)]
    solution, old = replay_on_robot(episode, sidecar)  # as the export retargets (preset by object)
    return sidecar, views, solution, old


@pytest.fixture(scope="module")
def chosen(setup, episode, models):
    from robopaint_studio.render.episode_video import replay_hand

    sidecar, views, solution, _ = setup
    return replay_hand(episode, sidecar, solution, models=models, views=views)


def test_default_base_hides_the_hand_and_the_bottle(setup, episode) -> None:
    _, views, _, old = setup
    np.testing.assert_allclose(
        old.scene.T_world_robotbase, episode_robot_base(episode, "right", estimate_table_pose(episode)), atol=1e-9
    )
    report = measure_occlusion(old, views, stride=2)
    hand, obj = report.view(VIEW)
    assert np.nanmean(hand) > 0.15  # measured 0.32
    assert np.nanmean(hand > 0.1) > 0.5
    assert np.nanmax(obj) > 0.4  # the bottle, half hidden at times (measured 0.49)
    assert len(flag_frames(report, 0.3)) > 0.3 * len(report.frames)


def test_chosen_base_hides_little_and_reaches(setup, chosen, episode) -> None:
    _, views, _, old = setup
    assert np.linalg.norm(chosen.scene.T_world_robotbase[:3, 3] - old.scene.T_world_robotbase[:3, 3]) > 0.2
    assert chosen.arm.reachable.mean() > 0.85  # the default base reaches 0.91 (joint-speed limits)
    report = measure_occlusion(chosen, views, stride=2)
    hand, obj = report.view(VIEW)
    assert np.mean(hand < 0.05) > 0.9 and np.nanmean(hand) < 0.03
    assert np.mean(np.nan_to_num(obj) < 0.05) > 0.9
    assert len(flag_frames(report, 0.3)) == 0
    # the base stands on the table plane, upright
    T_table = estimate_table_pose(episode)
    T_base = chosen.scene.T_world_robotbase
    assert abs(np.dot(T_base[:3, 3] - T_table[:3, 3], T_table[:3, 2])) < 1e-9
    np.testing.assert_allclose(T_base[:3, 2], T_table[:3, 2], atol=1e-9)


def test_ranking_and_choice(setup, chosen, episode, models) -> None:
    _, views, solution, _ = setup
    T_table = estimate_table_pose(episode)
    ranked = rank_robot_bases(episode, "right", T_table, views, hand=solution["right"], models=models)
    assert ranked[0].verified and ranked[0].playback is not None
    assert [c.cost for c in ranked if c.verified] == sorted(c.cost for c in ranked if c.verified)
    np.testing.assert_allclose(ranked[0].T_world_robotbase, chosen.scene.T_world_robotbase, atol=1e-9)
    assert ranked[0].report is not None and ranked[0].report.view_names == (VIEW,)
    T = choose_robot_base(episode, "right", T_table, views, hand=solution["right"], models=models)
    np.testing.assert_allclose(T, ranked[0].T_world_robotbase, atol=1e-12)
    # no views: the default placement
    np.testing.assert_array_equal(
        choose_robot_base(episode, "right", T_table), episode_robot_base(episode, "right", T_table)
    )


def test_candidates_stand_on_the_table_facing_the_wrists() -> None:
    T_table = np.eye(4)
    T_table[:3, 3] = (0.1, 0.2, 0.7)
    wrists = np.array([[0.3, 0.2, 0.9], [0.5, 0.2, 1.1], [np.nan, 0, 0]])
    poses, dirs = candidate_bases(T_table, wrists, radii_m=(0.5, 0.6), n_angles=8)
    assert poses.shape == (16, 4, 4) and dirs.shape == (16, 3)
    centre = np.array([0.4, 0.2, 0.7])
    np.testing.assert_allclose(poses[:, 2, 3], 0.7)
    np.testing.assert_allclose(np.linalg.norm(poses[:, :3, 3] - centre, axis=1), [0.5] * 8 + [0.6] * 8)
    np.testing.assert_allclose(dirs[0], [-1, 0, 0], atol=1e-12)  # the default placement's side first
    to_centre = centre - poses[:, :3, 3]
    np.testing.assert_allclose(
        poses[:, :3, 0], to_centre / np.linalg.norm(to_centre, axis=1, keepdims=True), atol=1e-12
    )
    for R in poses[:, :3, :3]:
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
