"""What every part of the :class:`~robopaint_studio.app.studio.Studio` shares: its state behind one lock, the
events listeners subscribe to, the open episode and its cameras.

The studio is built from one class per concept (cameras, frames, retargeting, the robot, review, the folder),
each deriving from :class:`StudioCore`, so that each concept's module can be read alone."""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from ...camera import Camera
from ...episode.catalog import EpisodeEntry
from ...overlay.compose import (
    OverlayLayers,
)
from ...physics import PhysicsParams
from ...render.occlusion import OcclusionReport
from ...render.playback import RobotPlayback
from ...render.robot import RobotScene
from ...render.views import episode_views, find_view
from ...retarget import (
    RetargetParams,
    RetargetSession,
    SolveHandle,
    UrdfPaths,
)
from ...review.state import StateDir
from ...review.store import ReadOnlyStoreError, open_store
from .physics_run import PhysicsJob, PhysicsRun
from .records import LoadedEpisode, PlotSeries, StudioEvent

__all__ = ["StudioCore"]


class StudioCore:
    """The state every part of the :class:`~robopaint_studio.app.studio.Studio` shares (one lock guards it),
    its events, and the few reads every part needs (the open episode, its cameras, the preset label); the
    constructor's arguments are documented on :class:`~robopaint_studio.app.studio.Studio`."""

    def __init__(
        self,
        folder: str | Path,
        *,
        user: str = "reviewer",
        hand_urdf: UrdfPaths = None,
        glove_urdf: UrdfPaths = None,
        max_width: int = 640,
        proxy: bool = True,
        state: StateDir | None = None,
    ) -> None:
        self.folder = Path(folder).resolve()
        if not self.folder.is_dir():
            raise NotADirectoryError(f"{self.folder}: not a folder")
        self.state = state if state is not None else StateDir(self.folder)
        if self.state.data != self.folder:
            raise ValueError(f"the review state of {self.state.data} cannot serve {self.folder}")
        self.user = user
        self.hand_urdf, self.glove_urdf = hand_urdf, glove_urdf
        self.max_width = int(max_width)
        self.proxy = bool(proxy)
        self.store = open_store(self.state)
        self._lock = threading.RLock()
        self._listeners: dict[str, list[Callable[[Any], Any]]] = {}
        self.entries: list[EpisodeEntry] = []
        self.current: LoadedEpisode | None = None
        self.frame = 0
        self.params = RetargetParams()
        #: the preset the parameters came from, and its hash (an edit since makes them "<preset> (edited)")
        self.preset = "default"
        self._preset_hash = self.params.hash()
        self.layers = OverlayLayers()
        self.cameras_shown: list[str] = []
        self.series: PlotSeries | None = None
        self._job: SolveHandle | None = None
        self._pool = ThreadPoolExecutor(max_workers=4, thread_name_prefix="camera-image")
        #: the arm the hand is mounted on (a name in ``render.robot.ARMS`` or a URDF path)
        self.arm: str = "ur5"
        #: the episode replayed on the robot for the current parameters (None until solved)
        self.robot: RobotPlayback | None = None
        #: how much the arm hides the hand and objects in the shown cameras (None until measured)
        self.occlusion: OcclusionReport | None = None
        #: frames where the arm hides more than this fraction of the hand or an object are marked
        self.occlusion_threshold = 0.3
        self._robot_scenes: dict[tuple, RobotScene] = {}
        #: the physics check shown for the open episode (the last one finished; None: not checked yet)
        self.physics_run: PhysicsRun | None = None
        #: re-check the physics after every complete episode solve (a parameter edit, a preset loaded)
        self.physics_auto = False
        self._physics_job: PhysicsJob | None = None
        #: this session's last check per episode (relative path), for the episode list
        self._physics_results: dict[str, PhysicsRun] = {}
        #: finished runs by (episode, parameters hash, physics parameters hash), oldest first
        self._physics_runs: dict[tuple[str, str, str], PhysicsRun] = {}
        #: the check's own retargeting session of the open episode (made on the first check)
        self._physics_session_of: tuple[LoadedEpisode, RetargetSession] | None = None
        #: each preset's physics parameters and where they came from, as read (once per open episode)
        self._physics_params_of: dict[str, tuple[PhysicsParams, str]] = {}

    @property
    def read_only_reason(self) -> str | None:
        """Why nothing can be saved (the folder is read-only and no ``--state-dir`` was given); None: it can."""
        return self.store.read_only_reason

    def _writable(self) -> None:
        """Refuse a change before anything of it is made when it could not be saved."""
        if self.store.read_only_reason is not None:
            raise ReadOnlyStoreError(self.store.read_only_reason)

    # -- events ---------------------------------------------------------------------------------------
    def on(self, event: StudioEvent, fn: Callable[[Any], Any]) -> Callable[[Any], Any]:
        """Call ``fn(payload)`` on every ``event`` (see :data:`StudioEvent`); returns ``fn``."""
        self._listeners.setdefault(event, []).append(fn)
        return fn

    def _emit(self, event: StudioEvent, payload: Any = None) -> None:
        for fn in list(self._listeners.get(event, ())):
            fn(payload)


    def _require(self) -> LoadedEpisode:
        if self.current is None:
            raise RuntimeError("no episode is open")
        return self.current


    def preset_label(self) -> str:
        """The current parameters' preset name, "<name> (edited)" once they differ from it."""
        if self.preset.endswith(" (edited)") or self.params.hash() == self._preset_hash:
            return self.preset
        return f"{self.preset} (edited)"


    def cameras(self) -> list[Camera]:
        """The open episode's colour cameras (sidecar pose overrides applied), then its virtual views."""
        ep = self._require()
        return episode_views(ep.episode, ep.sidecar)

    def camera(self, name: str) -> Camera:
        ep = self._require()
        return find_view(self.cameras(), name, label=ep.relative)


    def _cancel_job(self) -> None:
        if self._job is not None and not self._job.done:
            self._job.cancel()

    @property
    def job(self) -> SolveHandle | None:
        return self._job
