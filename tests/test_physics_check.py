"""The physics check on the real sample episode: a retargeting that opens the hand fails, the contact error
falls when the DexH13 is on the glove's contact points, the result is deterministic, and it says why."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robopaint_studio.physics import (
    SUMMARY_FIELDS,
    PhysicsCancelled,
    PhysicsParams,
    check_physics,
    manipulated_hand,
)
from robopaint_studio.retarget import resolve_params, retarget_episode


@pytest.fixture(scope="module")
def preset_result(episode):
    params, preset = resolve_params([o.name for o in episode.objects])
    return retarget_episode(episode, params=params, preset=preset)


@pytest.fixture(scope="module")
def preset_check(episode, preset_result):
    return check_physics(episode, preset_result)


def _opened(result):
    """The same retargeting with every DexH13 joint at 0 (the hand held open along the same wrist path)."""
    hands = {s: dataclasses.replace(h, q=np.zeros_like(h.q)) for s, h in result.hands.items()}
    return dataclasses.replace(result, hands=hands)


def test_the_manipulated_hand_and_object_are_the_right_hand_and_the_bottle(preset_result, preset_check):
    assert manipulated_hand(preset_result) == "right"
    assert preset_check.side == "right" and preset_check.object_name == "bottle"
    n = preset_check.n_frames
    for name, a in preset_check.frame_arrays().items():
        assert a.shape == (n,), name
    assert preset_check.T_world_obj_sim.shape == (n, 4, 4)
    summary = preset_check.summary()
    assert set(SUMMARY_FIELDS) <= set(summary)
    assert summary["glove_contact_frames"] > 30  # the sample grasps the bottle for about half its 5 s


def test_before_any_contact_the_simulated_bottle_stays_where_it_was_recorded(episode, preset_check):
    bottle = next(o for o in episode.objects if o.name == "bottle")
    _, valid = bottle.pose_and_valid()
    first_touch = int(np.flatnonzero(preset_check.sim_contact)[0])
    assert first_touch > 20
    before = preset_check.object_pos_dev_mm[:first_touch][valid[:first_touch]]
    assert np.nanmax(before) < 2.0  # resting on the estimated table: no drop, no drift


def test_an_opened_hand_fails_and_leaves_the_bottle_behind(episode, preset_result, preset_check):
    opened = check_physics(episode, _opened(preset_result))
    assert not opened.success
    assert "deviates" in opened.reason
    # the recording lifts the bottle ~15 cm; an open hand cannot: the simulated bottle stays on the table
    assert np.nanmax(opened.object_pos_dev_mm) > 100.0
    assert np.nanmean(opened.object_pos_dev_mm) > np.nanmean(preset_check.object_pos_dev_mm) + 20.0
    assert opened.summary()["pad_contact_agreement"] < preset_check.summary()["pad_contact_agreement"]


def test_zero_tactile_and_tip_weights_fail_the_check(episode):
    params, _ = resolve_params(["bottle"], overrides=["tactile_weight=0", "lambda_pos=0", "lambda_dir=0"])
    check = check_physics(episode, retarget_episode(episode, params=params, preset="bottle"))
    assert not check.success


def test_the_contact_error_falls_when_the_hand_is_on_the_glove_contact_points(episode, preset_check):
    """Without the tactile term the DexH13 is placed by its fingertips alone, further from the glove's
    contact points: the simulated contacts are further from the NN_Dex taxels."""
    params, _ = resolve_params(["bottle"], overrides=["tactile_weight=0"])
    no_tactile = check_physics(episode, retarget_episode(episode, params=params, preset="bottle"))
    with_tactile = preset_check.summary()["sim_contact_error_mean_mm"]
    assert with_tactile < no_tactile.summary()["sim_contact_error_mean_mm"]


def test_the_result_is_deterministic(episode, preset_result, preset_check):
    again = check_physics(episode, preset_result)
    for name, a in preset_check.frame_arrays().items():
        np.testing.assert_array_equal(a, again.frame_arrays()[name], err_msg=name)
    assert again.success == preset_check.success and again.reason == preset_check.reason


def test_physics_parameters_change_the_outcome(episode, preset_result, preset_check):
    heavy = check_physics(episode, preset_result, params=PhysicsParams(object_mass_kg=5.0, friction=0.2))
    assert not heavy.success
    assert np.nanmean(heavy.object_pos_dev_mm) > np.nanmean(preset_check.object_pos_dev_mm)
    assert heavy.params_hash != preset_check.params_hash


def test_cancel_stops_the_replay(episode, preset_result):
    calls = []
    with pytest.raises(PhysicsCancelled):
        check_physics(episode, preset_result, cancel=lambda: True, progress=lambda d, t: calls.append((d, t)))
    assert not calls  # cancelled at the first poll, before reporting progress
