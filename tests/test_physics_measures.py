"""The physics measures and the success rule, on arrays whose answers are known."""

from __future__ import annotations

import numpy as np

from robopaint_studio.geometry import make_transform
from robopaint_studio.physics import (
    FrameContacts,
    PhysicsParams,
    contact_error,
    judge,
    object_deviation,
    pad_agreement,
    penetration_depth,
)


def _rz(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])


def test_object_deviation_in_mm_and_degrees():
    rec = np.stack([np.eye(4)] * 3)
    sim = np.stack([make_transform(np.eye(3), [0.01, 0, 0]), make_transform(_rz(30), [0, 0, 0]), np.eye(4)])
    pos, rot = object_deviation(sim, rec, np.array([True, True, False]))
    np.testing.assert_allclose(pos[:2], [10.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(rot[:2], [0.0, 30.0], atol=1e-6)
    assert np.isnan(pos[2]) and np.isnan(rot[2])


def _contacts(points: list[list[float]], pads: list[int]) -> FrameContacts:
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return FrameContacts(p, np.full(len(p), 0.001), np.asarray(pads, dtype=np.int64))


def test_contact_error_is_zero_when_the_taxels_are_on_the_contact_points_and_grows_with_distance():
    pad_rot = np.tile(np.eye(3), (2, 1, 1, 1))  # (n=2, P=1, 3, 3)
    local = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]])  # two taxels of pad 0
    in_contact = np.array([[True, True], [True, True]])
    contacts = [_contacts([[0.0, 0, 0], [0.01, 0, 0]], [0, 0]), _contacts([[0.0, 0, 0], [0.01, 0, 0]], [0, 0])]
    on = np.zeros((2, 1, 3))
    off = np.array([[[0, 0, 0.0]], [[0, 0, 0.004]]])  # frame 1: the pad 4 mm off the contacts
    kw = dict(pad_rot=pad_rot, pair_in_contact=in_contact, pair_pad=np.array([0, 0]), pair_local=local)
    np.testing.assert_allclose(contact_error(contacts, pad_pos=on, **kw), [0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(contact_error(contacts, pad_pos=off, **kw), [0.0, 4.0], atol=1e-9)


def test_contact_error_has_no_value_without_glove_contact_or_without_simulated_contact():
    kw = dict(pad_pos=np.zeros((2, 1, 3)), pad_rot=np.tile(np.eye(3), (2, 1, 1, 1)), pair_pad=np.array([0]),
              pair_local=np.zeros((1, 3)))  # fmt: skip
    err = contact_error([_contacts([], []), _contacts([[0, 0, 0]], [0])],
                        pair_in_contact=np.array([[True], [False]]), **kw)  # fmt: skip
    assert np.isnan(err).all()


def test_pad_agreement_and_penetration():
    contacts = [_contacts([[0, 0, 0]], [1]), _contacts([], []), _contacts([[0, 0, 0], [1, 0, 0]], [0, 1])]
    in_contact = np.array([[True, True], [False, False], [True, True]])
    agree = pad_agreement(contacts, pair_in_contact=in_contact, pair_pad=np.array([0, 1]))
    np.testing.assert_allclose(agree[[0, 2]], [0.5, 1.0])
    assert np.isnan(agree[1])
    np.testing.assert_allclose(penetration_depth(contacts), [1.0, 0.0, 1.0])


def _judge(dev: np.ndarray, moved: np.ndarray, contact: np.ndarray, **params: float):
    return judge(pos_dev_mm=dev, rot_dev_deg=np.zeros_like(dev), recorded_moved_mm=moved, sim_contact=contact,
                 params=PhysicsParams(**params))  # fmt: skip


def test_success_when_the_object_follows_the_recording():
    moved = np.r_[np.zeros(10), np.full(20, 150.0), np.zeros(10)]
    v = _judge(np.full(40, 5.0), moved, np.r_[np.zeros(10), np.ones(20), np.zeros(10)].astype(bool))
    assert v.success and v.reason == "" and v.drop_frame is None
    assert v.manipulation.sum() == 20


def test_a_drop_names_its_frame_and_fails():
    moved = np.r_[np.zeros(10), np.full(20, 150.0), np.zeros(10)]
    dev = np.r_[np.zeros(15), np.full(25, 120.0)]
    contact = np.r_[np.zeros(10), np.ones(5), np.zeros(25)].astype(bool)
    v = _judge(dev, moved, contact)
    assert not v.success and v.drop_frame == 15
    assert "dropped at frame 15" in v.reason and "ends 120 mm" in v.reason


def test_an_untouched_object_must_stay_put_and_a_knocked_one_fails():
    still = np.zeros(30)
    assert _judge(np.full(30, 3.0), still, np.zeros(30, bool)).success
    knocked = _judge(np.r_[np.zeros(10), np.full(20, 45.0)], still, np.r_[np.zeros(10), np.ones(20)].astype(bool))
    assert not knocked.success and "ends 45 mm" in knocked.reason


def test_tolerances_come_from_the_parameters():
    moved = np.full(20, 100.0)
    dev = np.full(20, 40.0)
    contact = np.ones(20, bool)
    assert not _judge(dev, moved, contact).success
    assert _judge(dev, moved, contact, follow_pos_mm=50.0, final_pos_mm=50.0).success
