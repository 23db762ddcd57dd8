"""The review workstation's state and actions, with no GUI in it: what the browser panels call.

One :class:`Studio` per served folder holds all mutable state (the open episode, the current frame, the
retargeting parameters, the overlay layers, the cameras shown) behind one lock, and exposes actions
(open an episode, render a frame, edit parameters, review, edit cameras). Listeners (the GUI) subscribe to
events with :meth:`Studio.on`; events are emitted from whatever thread did the work (a background solve
emits from its worker), so a listener must be thread-safe (viser handle updates are).

Data flows one way: episode -> models -> retarget -> overlays; this package calls into those packages and
nothing calls back into it except through events.

The :class:`Studio` is put together from one part per concept: :mod:`.core` (the shared state and events),
:mod:`.cameras`, :mod:`.frames`, :mod:`.retargeting`, :mod:`.physics` (the physics check), :mod:`.robot`,
:mod:`.review` and :mod:`.folder` (the folder's listing, opening, Rerun, shutdown); :mod:`.records` and
:mod:`.physics_run` hold what it hands out.
"""

from __future__ import annotations

from .core import StudioCore
from .folder import Studio
from .physics_run import (
    PhysicsJob,
    PhysicsRow,
    PhysicsRun,
    stored_physics_rows,
)
from .records import ExtrinsicsState, FrameView, LoadedEpisode, PlotSeries, StudioEvent

__all__ = [
    "ExtrinsicsState",
    "FrameView",
    "LoadedEpisode",
    "PhysicsJob",
    "PhysicsRow",
    "PhysicsRun",
    "PlotSeries",
    "Studio",
    "StudioCore",
    "StudioEvent",
    "stored_physics_rows",
]
