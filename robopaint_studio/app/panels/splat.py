"""The room's splat in the 3D view: whether it is shown, how many of its Gaussians a browser is sent (a cap for
slow browsers), and what the scene file says (or that the episode has none)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import viser

__all__ = ["DEFAULT_SPLAT_CAP", "SplatActions", "SplatHandles", "build_splat"]

#: Gaussians sent to a browser by default: a software-WebGL browser sorts and draws about this many per frame
DEFAULT_SPLAT_CAP = 150_000


class SplatActions(Protocol):
    """What the splat controls do (the workstation provides it)."""

    def show_splat(self, on: bool) -> None: ...
    def set_splat_cap(self, max_gaussians: int) -> None: ...


@dataclass
class SplatHandles:
    """The splat controls: ``show`` the splat, the ``cap`` on the Gaussians sent and a ``status`` line."""

    show: viser.GuiCheckboxHandle
    cap: viser.GuiNumberHandle
    status: viser.GuiMarkdownHandle


def build_splat(gui: viser.GuiApi, ws: SplatActions) -> SplatHandles:
    show = gui.add_checkbox("Show room splat", initial_value=True, disabled=True,
                            hint="the room's aligned 3D Gaussian Splatting scene (splat_scene.json)")  # fmt: skip
    cap = gui.add_number("Gaussians sent at most", initial_value=DEFAULT_SPLAT_CAP, min=1, step=10_000,
                         disabled=True, hint="fewer for a slow browser: the largest, most opaque ones are kept")
    status = gui.add_markdown("No episode open.")
    show.on_update(lambda _: ws.show_splat(bool(show.value)))
    cap.on_update(lambda _: ws.set_splat_cap(int(cap.value)))
    return SplatHandles(show=show, cap=cap, status=status)
