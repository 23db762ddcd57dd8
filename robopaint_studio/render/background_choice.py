"""Which background a view is painted over: the one place that decides it, for ``render``, the export and the
workstation's painted preview alike.

* ``clean_plate``: a calibrated camera's own footage less the demonstrator (:func:`~.background.clean_plate`);
* ``rgbd``: the static scene of an RGB-D camera re-projected into the view (:func:`~.background.rgbd_background`;
  MuJoCo draws the table);
* ``splat``: the room's aligned 3D Gaussian Splatting scene rendered for the view's exact camera
  (:mod:`.splat_plate`; the splat has the real table, so MuJoCo does not draw one);
* ``auto``: virtual views over the splat when the episode has a splat scene, else over the RGB-D static scene;
  calibrated cameras over their clean plate.
"""

from __future__ import annotations

from typing import Literal, get_args

from ..camera import Camera
from ..errors import RobopaintError

__all__ = ["BACKGROUNDS", "BackgroundChoice", "BackgroundError", "BackgroundKind", "check_background",
           "view_background"]  # fmt: skip

#: what a person (or a command line) asks for
BackgroundChoice = Literal["auto", "clean_plate", "rgbd", "splat"]
#: what a view is actually painted over
BackgroundKind = Literal["clean_plate", "rgbd", "splat"]
BACKGROUNDS: tuple[BackgroundChoice, ...] = get_args(BackgroundChoice)


class BackgroundError(RobopaintError, ValueError):
    """A background that cannot back a view (a virtual view has no clean plate; no splat scene)."""


def check_background(value: str) -> BackgroundChoice:
    """``value`` when it is one of :data:`BACKGROUNDS`; else :class:`BackgroundError` naming them."""
    for choice in BACKGROUNDS:
        if value == choice:
            return choice
    raise BackgroundError(f"background must be one of {', '.join(BACKGROUNDS)}, not {value!r}")


def view_background(choice: BackgroundChoice, *, view: Camera, has_splat_scene: bool) -> BackgroundKind:
    """What ``view`` is painted over when ``choice`` is asked for and the episode has (``has_splat_scene``) or
    has not a splat scene. :class:`BackgroundError` for a choice the view cannot have."""
    check_background(choice)
    if choice == "auto":
        if not view.is_virtual:
            return "clean_plate"
        return "splat" if has_splat_scene else "rgbd"
    if choice == "clean_plate" and view.is_virtual:
        raise BackgroundError(f"view {view.name}: a virtual view has no clean plate (nothing was filmed from it); "
                              f"expected background auto, rgbd or splat")  # fmt: skip
    if choice == "splat" and not has_splat_scene:
        raise BackgroundError(f"view {view.name}: background splat asked for, but the episode has no splat scene "
                              f"(a splat_scene.json in its folder or one above it)")  # fmt: skip
    return choice
