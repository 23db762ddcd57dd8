"""The GUI panels on their own: each is built against a recorder of its ``*Actions`` protocol (no studio, no
workstation), its controls are driven by setting viser handle values from Python (viser runs the callbacks
synchronously), and each control calls exactly the action it names. The workstation provides every
protocol's actions with compatible signatures."""

from __future__ import annotations

import ast
import inspect
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import viser

from robopaint_studio.app import Workstation
from robopaint_studio.app.panels import (
    CamerasActions,
    EpisodesActions,
    PhysicsActions,
    ReviewActions,
    RobotActions,
    TimelineActions,
    TuningActions,
    build_cameras,
    build_episodes,
    build_physics,
    build_review,
    build_robot,
    build_timeline,
    build_tuning,
)
from robopaint_studio.app.panels.cameras import fill_shown
from robopaint_studio.retarget.params import RetargetParams

PROTOCOLS = (CamerasActions, EpisodesActions, PhysicsActions, ReviewActions, RobotActions, TimelineActions,
             TuningActions)  # fmt: skip


class Recorder:
    """Any action: records ``(name, args, kwargs)`` and returns None."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple[Any, ...], dict[str, Any]]] = []

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)

        def action(*args: Any, **kwargs: Any) -> None:
            self.calls.append((name, args, kwargs))

        return action

    def names(self) -> list[str]:
        return [c[0] for c in self.calls]

    def take(self) -> list[tuple[str, tuple[Any, ...], dict[str, Any]]]:
        calls, self.calls = self.calls, []
        return calls


@pytest.fixture(scope="module")
def server() -> Iterator[viser.ViserServer]:
    srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield srv
    srv.stop()


def protocol_members(protocol: type) -> list[str]:
    return [n for n, v in vars(protocol).items() if inspect.isfunction(v) and not n.startswith("_")]


@pytest.mark.parametrize("protocol", PROTOCOLS, ids=lambda p: p.__name__)
def test_the_workstation_provides_every_panel_action(protocol: type) -> None:
    members = protocol_members(protocol)
    assert members
    for name in members:
        wanted = inspect.signature(getattr(protocol, name))
        got = inspect.signature(getattr(Workstation, name))
        # every parameter the panel passes is accepted under the same name and kind
        for p in wanted.parameters.values():
            assert p.name in got.parameters, f"Workstation.{name} lacks {p.name}"
            assert got.parameters[p.name].kind == p.kind, f"Workstation.{name}({p.name}) is another kind"
        # and the workstation asks for nothing more without a default
        extra = [q for n, q in got.parameters.items() if n not in wanted.parameters and q.default is q.empty]
        assert not extra, f"Workstation.{name} needs {extra}"


def test_no_panel_imports_the_workstation_nor_reaches_into_the_studio() -> None:
    import robopaint_studio.app.panels as panels

    for path in sorted(Path(panels.__file__).parent.glob("*.py")):
        tree = ast.parse(path.read_text())
        runtime_imports = [
            (node.module or "") + ":" + ",".join(a.name for a in node.names)
            for node in tree.body  # module level: the TYPE_CHECKING block is an If, not an ImportFrom
            if isinstance(node, ast.ImportFrom)
        ]
        for imp in runtime_imports:
            assert "workstation" not in imp and not imp.startswith("studio"), (path.name, imp)
        text = path.read_text().replace(":class:`~robopaint_studio.app.workstation.Workstation`", "")
        assert "Workstation" not in text and "ws.studio" not in text and "ws.act(" not in text, path.name


def test_the_review_panel_calls_only_its_actions(server: viser.ViserServer) -> None:
    actions = Recorder()
    h = build_review(server.gui, actions)
    assert actions.take() == []  # building calls nothing
    h.approve.value = True
    h.reject.value = True
    h.needs_work.value = True
    assert actions.take() == [("set_status", ("approved",), {}), ("set_status", ("rejected",), {}),
                              ("set_status", ("needs_work",), {})]  # fmt: skip
    h.tag.value = "  grasp  "
    h.add_tag.value = True
    h.remove_tag.value = True
    h.notes.value = "check frame 12"
    h.save_notes.value = True
    h.flag.value = True
    h.unflag.value = True
    assert actions.take() == [("add_tag", ("grasp",), {}), ("remove_tag", ("grasp",), {}),
                              ("set_notes", ("check frame 12",), {}), ("flag_current", (), {}),
                              ("clear_flag", (), {})]  # fmt: skip
    h.flag_frame.value = 7
    assert actions.take() == [("go_to_frame", (7,), {})]
    h.goto_anomaly.value = True
    assert actions.take() == [("goto_anomaly", (h.anomaly.value,), {})]


def test_the_timeline_calls_only_its_actions(server: viser.ViserServer) -> None:
    actions = Recorder()
    h = build_timeline(server.gui, actions)
    assert actions.take() == []
    h.frame.max = 100
    h.frame.value = 42
    h.play.value = True
    h.speed.value = "2x"
    h.back.value = True
    h.forward.value = True
    h.next_flag.value = True
    h.previous_mark.value = True
    h.next_mark.value = True
    assert actions.take() == [
        ("set_frame", (42,), {"from_slider": True}),
        ("toggle_play", (), {}),
        ("set_speed", (2.0,), {}),
        ("step", (-1,), {}),
        ("step", (1,), {}),
        ("jump_next_flag", (), {}),
        ("jump_mark", (-1,), {}),
        ("jump_mark", (1,), {}),
    ]
    with pytest.raises(ValueError, match="not one of the options offered"):
        h.speed.value = "9x"  # never offered: the server itself cannot set it either
    assert actions.take() == []


def test_the_robot_panel_calls_only_its_actions(server: viser.ViserServer) -> None:
    actions = Recorder()
    h = build_robot(server.gui, actions)
    assert actions.take() == []
    h.show.value = False
    h.position.value = (0.1, 0.2, 0.3)
    h.rpy_deg.value = (0.0, 0.0, 90.0)
    h.apply.value = True
    h.gizmo.value = True
    h.default.value = True
    h.next_unreachable.value = True
    calls = actions.take()
    assert [c[0] for c in calls] == ["show_robot", "set_robot_base", "show_base_gizmo", "set_robot_base",
                                     "jump_next_unreachable"]  # fmt: skip
    assert calls[0][1] == (False,) and calls[2][1] == (True,) and calls[3][1] == (None,)
    T = calls[1][1][0]
    np.testing.assert_allclose(T[:3, 3], [0.1, 0.2, 0.3])
    np.testing.assert_allclose(T[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)


def test_the_camera_panel_calls_only_its_actions(server: viser.ViserServer) -> None:
    actions = Recorder()
    h = build_cameras(server.gui, actions)
    assert actions.take() == []
    fill_shown(server.gui, h, actions, names=["cam_a", "cam_b"], shown=["cam_b"])
    assert list(h.shown) == ["cam_a", "cam_b"] and [b.value for b in h.shown.values()] == [False, True]
    h.shown["cam_a"].value = True
    assert actions.take() == [("set_cameras_shown", (["cam_a", "cam_b"],), {})]
    h.layers["glove_skeleton"].value = False
    (name, (layers,), _), = actions.take()
    assert name == "set_layers" and not layers.glove_skeleton
    h.camera.options = ("cam_a", "cam_b")
    actions.take()
    h.camera.value = "cam_b"
    h.reset.value = True
    h.remove_view.value = True
    h.gizmo.value = True
    h.convention.value = "T_cam_world"
    h.convention.value = "auto (probe)"
    assert actions.take() == [("select_camera", ("cam_b",), {}), ("reset_camera", ("cam_b",), {}),
                              ("remove_view", ("cam_b",), {}), ("show_gizmo", (True,), {}),
                              ("on_convention_field", ("T_cam_world",), {}),
                              ("on_convention_field", (None,), {})]  # fmt: skip
    h.position.value = (1.0, 2.0, 3.0)
    h.apply.value = True
    (name, (camera, T), _), = actions.take()
    assert (name, camera) == ("set_camera_pose", "cam_b") and np.allclose(T[:3, 3], [1, 2, 3])


def test_the_episode_browser_and_tuning_call_only_their_actions(server: viser.ViserServer) -> None:
    actions = Recorder()
    e = build_episodes(server.gui, actions)
    t = build_tuning(server.gui, actions)
    assert actions.take() == []
    e.export_plan.value = True
    e.export.value = True
    e.refresh.value = True
    e.status_filter.value = "approved"
    e.sort.value = "contact error, worst first"
    assert actions.names() == ["show_export_plan_async", "export_async", "rescan", "refresh_episode_list",
                               "refresh_episode_list"]  # fmt: skip
    with pytest.raises(ValueError, match="not one of the options offered"):
        e.sort.value = "by mood"
    actions.take()
    t.fields["lambda_pos"].value = 1.5
    t.reset.value = True
    t.preset_name.value = " mine "
    t.save_preset.value = True
    t.load_preset.value = True
    calls = actions.take()
    assert calls[0] == ("on_param_edit", ("lambda_pos",), {})
    assert calls[1][0] == "apply_params" and calls[1][1] == (RetargetParams(),)
    assert calls[2] == ("save_preset", ("mine",), {})
    assert calls[3] == ("load_preset", (t.preset.value,), {})


def test_the_physics_panel_calls_only_its_actions(server: viser.ViserServer) -> None:
    actions = Recorder()
    h = build_physics(server.gui, actions)
    assert actions.take() == []
    assert h.cancel.disabled and not h.auto.value and h.ghost.value  # nothing to cancel; re-check off; ghost on
    h.run.value = True
    h.cancel.value = True
    h.auto.value = True
    h.ghost.value = False
    h.previous_failure.value = True
    h.next_failure.value = True
    assert actions.take() == [("run_physics_check", (), {}), ("cancel_physics_check", (), {}),
                              ("set_physics_auto", (True,), {}), ("show_physics_ghost", (False,), {}),
                              ("jump_physics_mark", (-1,), {}), ("jump_physics_mark", (1,), {})]  # fmt: skip
