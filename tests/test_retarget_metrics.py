"""Retargeting metrics on hand-made arrays with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robopaint_studio.models.dexh13 import COUPLING_Q2, COUPLING_Q3, coupled_joint3
from robopaint_studio.models.objects import RevolvedShape
from robopaint_studio.retarget.metrics import (
    EpisodeMetrics,
    coupling_violation,
    fingertip_errors,
    joints_at_limits,
    penetration_depth,
    tactile_contact_error,
    trimesh_sdf,
)


def test_fingertip_errors():
    p_g = np.zeros((2, 3, 3))
    p_d = np.zeros((2, 3, 3))
    p_d[0, 0] = [0.003, 0.004, 0.0]  # 5 mm
    p_d[1, 2] = [0.0, 0.0, -0.01]  # 10 mm
    d_g = np.tile([1.0, 0.0, 0.0], (2, 3, 1))
    d_d = d_g.copy()
    d_d[0, 1] = [1.0, 1.0, 0.0]  # 45 deg (not unit length)
    d_d[1, 0] = [-2.0, 0.0, 0.0]  # 180 deg
    d_d[1, 1] = [0.0, 0.0, 0.0]  # undefined
    pos, ang = fingertip_errors(p_g, p_d, d_g, d_d)
    np.testing.assert_allclose(pos, [[5.0, 0.0, 0.0], [0.0, 0.0, 10.0]], atol=1e-9)
    assert ang[0, 1] == pytest.approx(45.0) and ang[1, 0] == pytest.approx(180.0)
    assert ang[0, 0] == 0.0 and math.isnan(ang[1, 1])
    tiny = np.array([[[1.0, 1e-7, 0.0]]])
    assert fingertip_errors(p_g[:1, :1], p_g[:1, :1], d_g[:1, :1], tiny)[1][0, 0] == pytest.approx(
        np.degrees(1e-7), rel=1e-6
    )


def test_tactile_contact_error():
    g = np.zeros((3, 4, 3))
    d = np.zeros((3, 4, 3))
    d[0, :, 0] = [0.001, 0.002, 0.003, 0.1]
    d[1, :, 1] = 0.004
    c = np.array([[True, True, True, False], [False, True, False, False], [False] * 4])
    e = tactile_contact_error(g, d, c)
    assert e[0] == pytest.approx(2.0) and e[1] == pytest.approx(4.0) and math.isnan(e[2])


def test_joints_at_limits():
    lo, hi = np.array([0.0, -1.0, 0.0]), np.array([1.0, 1.0, 2.0])
    q = np.array([[0.0, 0.0, 2.0], [0.5, -0.9995, 1.0], [0.5, 0.0, 1.0], [1.0, 1.0, 0.0]])
    np.testing.assert_array_equal(joints_at_limits(q, lo, hi), [2, 1, 0, 3])
    np.testing.assert_array_equal(joints_at_limits(q, lo, hi, tol=0.0), [2, 0, 0, 3])


def test_coupling_violation():
    q = np.zeros((3, 16))
    for k in range(4):  # exactly on the linkage table
        q[0, 4 * k + 2], q[0, 4 * k + 3] = COUPLING_Q2[2], COUPLING_Q3[2]
        q[1, 4 * k + 2], q[1, 4 * k + 3] = 1.0, float(coupled_joint3(1.0))
    q[1, 7] += 0.2  # middle finger joint_3 off by 0.2
    q[2, 3] = 0.1  # joint_2 = 0 -> joint_3 should be 0
    v = coupling_violation(q)
    np.testing.assert_allclose(v, [0.0, 0.2, 0.1], atol=1e-9)
    np.testing.assert_allclose(coupling_violation(q, reduce="mean"), [0.0, 0.05, 0.025], atol=1e-9)
    with pytest.raises(ValueError):
        coupling_violation(np.zeros((2, 15)))


def test_penetration_depth_revolved_shape():
    # a cylinder r = 0.03, h = 0.1 (object frame: base centre, z up)
    shape = RevolvedShape(np.array([[0.0, 0.0], [0.03, 0.0], [0.03, 0.1], [0.0, 0.1]]))
    pts = np.array(
        [
            [[0.05, 0.0, 0.05], [0.028, 0.0, 0.05]],  # 2 mm inside
            [[0.1, 0.0, 0.05], [0.0, 0.04, 0.05]],  # outside
            [[0.0, 0.0, 0.05], [np.nan, 0.0, 0.0]],  # 30 mm inside (on the axis) + an invalid point
            [[np.nan, 0.0, 0.0], [np.nan, 0.0, 0.0]],
        ]
    )
    d = penetration_depth(pts, shape.sdf)
    np.testing.assert_allclose(d[:3], [0.002, 0.0, 0.03], atol=1e-9)
    assert math.isnan(d[3])


def test_penetration_depth_trimesh_sign():
    trimesh = pytest.importorskip("trimesh")
    box = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    pts = np.array([[[0.0, 0.0, 0.008], [0.05, 0.0, 0.0]]])  # 2 mm inside the top face
    np.testing.assert_allclose(penetration_depth(pts, trimesh_sdf(box)), [0.002], atol=1e-6)


def test_episode_metrics():
    pos = np.array([[1.0, 3.0], [5.0, np.nan]])
    m = EpisodeMetrics.from_frames(
        tip_pos_mm=pos,
        tip_dir_deg=np.array([[10.0, 20.0], [30.0, 40.0]]),
        contact_error_mm=np.array([2.0, np.nan]),
        joints_at_limits=np.array([0, 2]),
        coupling_violation_rad=np.array([0.0, 0.1]),
    )
    assert m.n_frames == 2
    assert m.tip_pos_mean_mm == pytest.approx(3.0) and m.tip_pos_max_mm == 5.0 and m.tip_pos_p50_mm == 3.0
    assert m.tip_dir_mean_deg == pytest.approx(25.0)
    assert m.contact_frames == 1 and m.contact_error_mean_mm == 2.0
    assert m.joints_at_limits_mean == 1.0 and m.joints_at_limits_max == 2.0
    assert m.coupling_violation_max_rad == pytest.approx(0.1)
    assert math.isnan(m.penetration_max_mm)
    d = m.to_dict()
    assert d["tip_pos_mean_mm"] == pytest.approx(3.0) and set(d) == set(EpisodeMetrics.__dataclass_fields__)
    assert all(isinstance(v, (int, float)) for v in d.values())
    m2 = EpisodeMetrics.from_frames(tip_pos_mm=pos, tip_dir_deg=pos, penetration_m=np.array([0.001, 0.003]))
    assert m2.penetration_max_mm == pytest.approx(3.0) and m2.contact_frames == 0
