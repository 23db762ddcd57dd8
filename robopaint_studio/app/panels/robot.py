"""The robot: which arm, where its base stands (numeric fields or a gizmo; saved in the episode's sidecar),
and the frames the arm cannot reach."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, SupportsFloat

import numpy as np
import viser

from ...render.arms import ARMS
from ..offered import Choice
from ..text import md_text
from .cameras import pose_fields_matrix

if TYPE_CHECKING:
    from ...render.occlusion import OcclusionReport
    from ...render.playback import RobotPlayback

__all__ = ["RobotActions", "RobotHandles", "build_robot", "fill_occlusion", "fill_reach", "unreachable_ranges"]


class RobotActions(Protocol):
    """What the Robot tab's controls do (the workstation provides it)."""

    def report_refused(self, message: str) -> None: ...
    def show_robot(self, on: bool) -> None: ...
    def set_arm(self, arm: str) -> None: ...
    def set_robot_base(self, T_world_robotbase: np.ndarray | None) -> threading.Thread: ...
    def show_base_gizmo(self, on: bool) -> None: ...
    def jump_next_unreachable(self) -> None: ...


@dataclass
class RobotHandles:
    show: viser.GuiCheckboxHandle
    arm: Choice
    position: viser.GuiVector3Handle
    rpy_deg: viser.GuiVector3Handle
    apply: viser.GuiButtonHandle
    gizmo: viser.GuiCheckboxHandle
    default: viser.GuiButtonHandle
    reach: viser.GuiMarkdownHandle
    next_unreachable: viser.GuiButtonHandle
    occlusion: viser.GuiMarkdownHandle


def build_robot(gui: viser.GuiApi, ws: RobotActions) -> RobotHandles:
    show = gui.add_checkbox("Show robot", initial_value=True)
    arm = Choice(gui.add_dropdown("Arm", tuple(ARMS), initial_value="ur5"), on_refused=ws.report_refused)
    position = gui.add_vector3("Base position (m)", initial_value=(0.0, 0.0, 0.0), step=0.001)
    rpy = gui.add_vector3("Base roll/pitch/yaw (deg)", initial_value=(0.0, 0.0, 0.0), step=0.1)
    apply = gui.add_button("Apply base")
    gizmo = gui.add_checkbox("Gizmo on robot base", initial_value=False)
    default = gui.add_button("Default placement")
    reach = gui.add_markdown("The arm is solved once the episode is retargeted.")
    next_unreachable = gui.add_button("Next out-of-reach frame")
    occlusion = gui.add_markdown("")
    h = RobotHandles(show, arm, position, rpy, apply, gizmo, default, reach, next_unreachable, occlusion)
    show.on_update(lambda _: ws.show_robot(show.value))
    arm.on_update(lambda _: ws.set_arm(arm.value))

    @apply.on_click  # a plain def: viser wants None back, not the thread the action starts
    def _(_: viser.GuiEvent[viser.GuiButtonHandle]) -> None:
        ws.set_robot_base(pose_fields_matrix(position.value, rpy.value))

    gizmo.on_update(lambda _: ws.show_base_gizmo(gizmo.value))

    @default.on_click
    def _(_: viser.GuiEvent[viser.GuiButtonHandle]) -> None:
        ws.set_robot_base(None)

    next_unreachable.on_click(lambda _: ws.jump_next_unreachable())
    return h


def unreachable_ranges(reachable: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) frame of every run of ``False`` in ``reachable`` (n,) bool."""
    bad = np.flatnonzero(~np.asarray(reachable, dtype=bool))
    if not len(bad):
        return []
    breaks = np.flatnonzero(np.diff(bad) > 1)
    starts = np.concatenate([[bad[0]], bad[breaks + 1]])
    ends = np.concatenate([bad[breaks], [bad[-1]]])
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def fill_reach(h: RobotHandles, playback: RobotPlayback) -> None:
    arm = playback.arm
    n = len(arm.reachable)
    ranges = unreachable_ranges(arm.reachable)
    ok = arm.reachable
    err = f"median wrist error {np.median(arm.pos_err_m[ok]) * 1000:.2f} mm" if ok.any() else "no frame reached"
    text = f"**{int((~ok).sum())} of {n} frames out of reach** ({err})"
    if ranges:
        shown = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in ranges[:12])
        text += f"  \nout of reach: {shown}{' ...' if len(ranges) > 12 else ''}"
    h.reach.content = text


def fill_occlusion(h: RobotHandles, report: OcclusionReport | None, *, threshold: float) -> None:
    """Per view: how much of the hand and of the objects the arm hides (mean / worst over the frames measured)
    and which frames are over ``threshold`` (marked "O" on the timeline)."""
    if report is None:
        h.occlusion.content = "How much the arm hides the hand and objects is measured once the arm is solved."
        return
    lines = [f"**The arm hides** (segmentation, {len(report.frames)} frames measured; those over {threshold:.0%}"
             " are marked O on the timeline):", "", "| view | hand mean / max | objects max | frames over |",
             "|---|---|---|---|"]  # fmt: skip
    for name in report.view_names:
        hand, objects = report.view(name)
        over = int(np.sum((np.nan_to_num(hand) > threshold) | (np.nan_to_num(objects) > threshold)))
        lines.append(f"| {md_text(name)} | {_pct(hand, np.mean)} / {_pct(hand, np.max)} | {_pct(objects, np.max)} |"
                     f" {over} |")  # fmt: skip
    h.occlusion.content = "\n".join(lines)


def _pct(values: np.ndarray, reduce: Callable[[np.ndarray], SupportsFloat]) -> str:
    """``reduce`` of the fractions in view (NaN: not in view), as a percentage."""
    seen = values[np.isfinite(values)]
    return f"{100 * float(reduce(seen)):.0f} %" if seen.size else "not in view"
