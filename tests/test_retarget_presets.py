"""Retargeting parameters (types, overrides, hash) and the TOML presets (bundled + user folder)."""

from __future__ import annotations

import subprocess
import sys
import tomllib

import numpy as np
import pytest

from robopaint_studio.paths import config_dir
from robopaint_studio.retarget import presets as presets_mod
from robopaint_studio.retarget.params import RetargetParams, describe
from robopaint_studio.retarget.presets import (
    BUNDLED_DIR,
    list_presets,
    load_preset,
    load_preset_file,
    preset_for_object,
    save_preset,
)


@pytest.fixture(autouse=True)
def user_config(tmp_path, monkeypatch):
    """Every test gets its own empty user config folder (never the real one)."""
    monkeypatch.setenv("ROBOPAINT_CONFIG", str(tmp_path / "config"))
    return tmp_path / "config"


# -- params ----------------------------------------------------------------------------------------------


def test_params_defaults_and_docs():
    p = RetargetParams()
    assert (p.lambda_pos, p.lambda_dir, p.force_k, p.force_f0) == (1.0, 0.01, 20.0, 0.5)
    assert p.hand_scale == 1.0 and p.coupling_mode == "off" and not p.coupling_active
    # tuned on the sample with the model-only glove-wrist -> robot-wrist offset (see params.py)
    assert (p.tactile_weight, p.wrist_prior_pos, p.wrist_prior_rot) == (10.0, 0.01, 0.01)
    assert (p.wrist_offset_x, p.wrist_offset_y, p.wrist_offset_z) == (0.0408, 0.0226, 0.0032)
    assert (p.wrist_offset_roll, p.wrist_offset_pitch, p.wrist_offset_yaw) == (0.0, 0.0, 0.0)
    info = {i.name: i for i in describe()}
    assert set(info) == set(RetargetParams.field_names())
    assert info["alpha"].unit == "1/mm" and info["beta"].unit == "mm"
    assert all(i.doc for i in info.values())


def test_params_dict_round_trip_and_errors():
    p = RetargetParams(alpha=3, iterations=7, coupling_mode="soft", coupling=0.5)
    assert isinstance(p.alpha, float) and p.coupling_active
    assert RetargetParams.from_dict(p.to_dict()) == p
    assert RetargetParams.from_dict({"beta": 8}) == RetargetParams(beta=8.0)
    with pytest.raises(ValueError, match=r"bogus.*valid: lambda_pos"):
        RetargetParams.from_dict({"bogus": 1})
    with pytest.raises(ValueError, match="alpha"):
        RetargetParams.from_dict({"alpha": "fast"})
    with pytest.raises(ValueError, match="iterations"):
        RetargetParams.from_dict({"iterations": 2.5})
    with pytest.raises(ValueError, match="iterations"):
        RetargetParams.from_dict({"iterations": True})
    with pytest.raises(ValueError, match="coupling_mode"):
        RetargetParams(coupling_mode="sometimes")
    with pytest.raises(ValueError, match="force_f0"):
        RetargetParams(force_f0=1.5)
    with pytest.raises(ValueError, match="bogus"):
        p.replace(bogus=1)


def test_with_overrides():
    p = RetargetParams().with_overrides(["alpha=3.5", "iterations = 12", "coupling_mode=hard", "beta=1e1"])
    assert (p.alpha, p.iterations, p.coupling_mode, p.beta) == (3.5, 12, "hard", 10.0)
    assert RetargetParams().with_overrides(['coupling_mode="soft"']).coupling_mode == "soft"
    for bad, match in [("alpha", "key=value"), ("nope=1", "nope"), ("alpha=x", "alpha"), ("iterations=1.5", "iter")]:
        with pytest.raises(ValueError, match=match):
            RetargetParams().with_overrides([bad])


def test_hash_stable_across_processes():
    p = RetargetParams(tactile_weight=2.0)
    assert p.hash() == RetargetParams.from_dict(p.to_dict()).hash()
    assert p.hash() != RetargetParams().hash()
    assert len(p.hash()) == 16 and int(p.hash(), 16) >= 0
    code = "from robopaint_studio.retarget.params import RetargetParams as P; print(P(tactile_weight=2.0).hash())"
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert other == p.hash()


# -- presets ---------------------------------------------------------------------------------------------


def test_bundled_presets(user_config):
    names = {i.name: i for i in list_presets()}
    assert {"default", "bottle", "cup"} <= set(names)
    assert all(i.source == "bundled" and not i.error and i.description for i in names.values())
    assert load_preset("default") == RetargetParams()  # default.toml lists the dataclass defaults
    assert set(tomllib.loads((BUNDLED_DIR / "default.toml").read_text())["retarget"]) == set(
        RetargetParams.field_names()
    )
    bottle, cup = load_preset("bottle"), load_preset("cup")
    assert bottle.tactile_weight > RetargetParams().tactile_weight
    assert bottle != cup != RetargetParams()
    assert config_dir() == user_config


def test_save_load_round_trip_and_shadowing(user_config):
    p = RetargetParams(alpha=1.25, beta=7.5, tolerance=1e-7, coupling_mode="soft", coupling=0.3, iterations=9)
    path = save_preset("mine", p, description='my "own" preset, ü')
    assert path.parent == user_config / "presets" and path.exists()
    assert not [f for f in path.parent.iterdir() if f.suffix == ".tmp"]
    assert load_preset("mine") == p
    assert load_preset_file(path) == (p, 'my "own" preset, ü')
    # a user preset shadows the bundled one of the same name
    save_preset("bottle", p)
    assert load_preset("bottle") == p
    info = {i.name: i for i in list_presets()}["bottle"]
    assert info.source == "user" and info.shadows_bundled and info.path == path.parent / "bottle.toml"
    for bad in ("", "../evil", "a/b", "x.toml", ".hidden"):
        with pytest.raises(ValueError):
            save_preset(bad, p)


def test_unknown_preset_lists_available():
    with pytest.raises(KeyError, match=r"nothere.*bottle.*cup.*default"):
        load_preset("nothere")


def test_bad_files_name_file_and_key(user_config):
    d = user_config / "presets"
    d.mkdir(parents=True)
    (d / "typo.toml").write_text("[retarget]\nalpha = 2.0\ntactil_weight = 1.0\n")
    with pytest.raises(ValueError, match=r"typo\.toml.*tactil_weight"):
        load_preset("typo")
    (d / "wrongtype.toml").write_text('[retarget]\nbeta = "five"\n')
    with pytest.raises(ValueError, match=r"wrongtype\.toml.*beta"):
        load_preset("wrongtype")
    (d / "syntax.toml").write_text("[retarget\nbeta = 1\n")
    with pytest.raises(ValueError, match=r"syntax\.toml"):
        load_preset("syntax")
    (d / "extra.toml").write_text("colour = 1\n[retarget]\n")
    with pytest.raises(ValueError, match=r"extra\.toml.*colour"):
        load_preset("extra")
    errors = {i.name: i.error for i in list_presets()}
    assert "tactil_weight" in errors["typo"] and errors["default"] == ""


def test_preset_for_object(user_config):
    assert preset_for_object("bottle") == "bottle"
    assert preset_for_object("cup") == "cup"
    assert preset_for_object("teapot") == "default"
    assert preset_for_object(None) == "default"
    assert preset_for_object(["teapot", "cup"]) == "cup"
    save_preset("teapot", RetargetParams())
    assert preset_for_object("teapot") == "teapot"


def test_toml_writer_round_trips_values():
    text = presets_mod.dumps_toml({"t": {"a": 1.0, "b": 1e-12, "c": 3, "d": True, "e": 'q"\\\n', "f": 2.5e20}})
    assert tomllib.loads(text)["t"] == {"a": 1.0, "b": 1e-12, "c": 3, "d": True, "e": 'q"\\\n', "f": 2.5e20}


def test_estimate_grasp_wrist_offset_fits_a_grasp():
    """Calibrating the offset to a grasp closure (the sample's designed bottle grasp) gives a rigid transform in
    the parameters' convention, and the left models' estimate mirrors the right one (to 1 cm / 3 deg)."""
    from robopaint_studio.models.dexh13 import DexH13Model
    from robopaint_studio.models.glove import GloveModel
    from robopaint_studio.retarget.keypoints import GRASP_CLOSURE, estimate_grasp_wrist_offset, offset_xyz_rpy
    from robopaint_studio.retarget.params import wrist_offset_matrix
    from robopaint_studio.sample.grasp import design_grasp

    def estimate(side: str) -> np.ndarray:
        q_open, q_grasp, _ = design_grasp(side)
        poses = np.stack([q_open + f * (q_grasp - q_open) for f in GRASP_CLOSURE])
        return estimate_grasp_wrist_offset(GloveModel.load(side=side), DexH13Model.load(side=side), glove_poses=poses)

    right = estimate("right")
    np.testing.assert_allclose(right[:3, :3] @ right[:3, :3].T, np.eye(3), atol=1e-9)
    xyz, rpy = offset_xyz_rpy(right)
    np.testing.assert_allclose(wrist_offset_matrix(xyz, rpy), right, atol=1e-12)  # same convention
    np.testing.assert_allclose(xyz, [-0.0042, -0.0483, 0.0339], atol=2e-3)  # as measured when it was written
    mirror = RetargetParams(**dict(zip(("wrist_offset_x", "wrist_offset_y", "wrist_offset_z"), xyz, strict=True)),
                            **dict(zip(("wrist_offset_roll", "wrist_offset_pitch", "wrist_offset_yaw"), rpy,
                                       strict=True))).T_wrist_offset("left")
    left = estimate("left")
    np.testing.assert_allclose(left[:3, 3], mirror[:3, 3], atol=1e-2)
    R_rel = left[:3, :3].T @ mirror[:3, :3]
    assert np.degrees(np.arccos(np.clip((np.trace(R_rel) - 1) / 2, -1, 1))) < 3.0


def test_estimate_wrist_offset_straight_fingers():
    from robopaint_studio.models.dexh13 import DexH13Model
    from robopaint_studio.models.glove import GloveModel
    from robopaint_studio.retarget.keypoints import estimate_wrist_offset

    # the straight-finger (index/middle/ring) offset: the default, and the grasp estimate's starting point
    right = estimate_wrist_offset(GloveModel.load(side="right"), DexH13Model.load(side="right"))
    p = RetargetParams()
    np.testing.assert_allclose(np.round(right, 4), [p.wrist_offset_x, p.wrist_offset_y, p.wrist_offset_z],
                               atol=1e-12)
    left = estimate_wrist_offset(GloveModel.load(side="left"), DexH13Model.load(side="left"))
    np.testing.assert_allclose(left, [0.0408, -0.0226, 0.0032], atol=5e-3)
