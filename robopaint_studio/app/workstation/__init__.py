"""The review workstation on a viser server: the panels, the 3D scene and the camera grid, wired to a
:class:`~robopaint_studio.app.studio.Studio` (:class:`Workstation`, laid out in :mod:`.page`).

What the panels' controls do is split by concept, one module each, all parts of :class:`Workstation`:
:mod:`.core` (shared state, error reporting), :mod:`.timeline` (the frame shown, play / pause),
:mod:`.frames` (the frame worker: 3D scene, camera views, painted preview), :mod:`.cameras`, :mod:`.robot`,
:mod:`.tuning` (parameters, presets, the episode solve), :mod:`.physics` (the physics check), :mod:`.episodes`
(opening, the folder listing, Rerun), :mod:`.review` (decisions, tags, notes, flags) and :mod:`.export`.
"""

from __future__ import annotations

from .core import WorkstationCore
from .export import plan_markdown
from .page import KEY_HTML, Workstation, read_only_banner

__all__ = ["KEY_HTML", "Workstation", "WorkstationCore", "plan_markdown", "read_only_banner"]
