"""Physics parameters: defaults, a preset's [physics] table, and errors that name the file."""

from __future__ import annotations

import pytest

from robopaint_studio.physics import PhysicsInputError, PhysicsParams, physics_params_for_preset
from robopaint_studio.retarget import load_preset, save_preset
from robopaint_studio.retarget.presets import user_preset_dir


def test_defaults_and_hash():
    p = PhysicsParams()
    assert p.object_mass_kg > 0 and p.friction > 0
    assert p.hash() == PhysicsParams().hash() != PhysicsParams(object_mass_kg=0.5).hash()
    assert PhysicsParams.from_dict(p.to_dict()) == p


@pytest.mark.parametrize("bad", [{"object_mass_kg": 0}, {"friction": -1}, {"timestep_s": float("nan")},
                                 {"finger_kp": "stiff"}])  # fmt: skip
def test_bad_values_are_refused(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        PhysicsParams.from_dict(bad)


def test_a_preset_physics_table_is_read_and_survives_saving_tuned_weights():
    path = user_preset_dir() / "heavy_jug.toml"
    path.write_text('description = "a jug"\n[retarget]\ntactile_weight = 12.0\n[physics]\nobject_mass_kg = 1.5\n')
    assert physics_params_for_preset("heavy_jug").object_mass_kg == 1.5
    assert physics_params_for_preset("heavy_jug").friction == PhysicsParams().friction
    save_preset("heavy_jug", load_preset("heavy_jug").with_overrides(["tactile_weight=14"]), description="a jug")
    assert physics_params_for_preset("heavy_jug").object_mass_kg == 1.5
    assert load_preset("heavy_jug").tactile_weight == 14.0


def test_a_bad_physics_table_names_the_file_and_the_key():
    path = user_preset_dir() / "bad_physics.toml"
    path.write_text("[physics]\nobject_mas_kg = 1.5\n")
    with pytest.raises(PhysicsInputError, match=r"bad_physics\.toml.*object_mas_kg"):
        physics_params_for_preset("bad_physics")


def test_an_unknown_preset_lists_the_available_ones():
    with pytest.raises(PhysicsInputError, match="available"):
        physics_params_for_preset("no_such_preset")


def test_an_unknown_preset_may_take_the_defaults_but_a_bad_table_never_does():
    assert physics_params_for_preset("custom", unknown_ok=True) == PhysicsParams()
    assert physics_params_for_preset("approved values", unknown_ok=True) == PhysicsParams()  # not a preset name
    path = user_preset_dir() / "bad_physics.toml"
    path.write_text("[physics]\nfriction = -1\n")
    with pytest.raises(PhysicsInputError, match=r"bad_physics\.toml.*friction"):
        physics_params_for_preset("bad_physics", unknown_ok=True)
