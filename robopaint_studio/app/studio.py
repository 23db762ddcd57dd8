"""The review workstation's state and actions, with no GUI in it: what the browser panels call.

One :class:`Studio` per served folder holds all mutable state (the open episode, the current frame, the
retargeting parameters, the overlay layers, the cameras shown) behind one lock, and exposes actions
(open an episode, render a frame, edit parameters, review, edit cameras). Listeners (the GUI) subscribe to
events with :meth:`Studio.on`; events are emitted from whatever thread did the work (a background solve
emits from its worker), so a listener must be thread-safe (viser handle updates are).

Data flows one way: episode -> models -> retarget -> overlays; this module calls into those packages and
nothing calls back into it except through events.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np

from ..camera import Camera
from ..episode import open_episode
from ..episode.catalog import EpisodeEntry, resolve_inside, scan_folder
from ..episode.errors import Anomaly
from ..episode.inspect import episode_anomalies
from ..episode.reader import Episode
from ..overlay.compose import (
    OverlayLayers,
    compose_camera_view,
    placeholder_image,
    render_camera_thumbnail,
)
from ..overlay.frame_geometry import FrameGeometry, frame_geometry
from ..overlay.overlay_models import OverlayModels
from ..render.arm_ik import ArmIKCancelled
from ..render.arms import ARMS
from ..render.base_choice import choose_robot_base
from ..render.occlusion import OcclusionReport, flag_frames, measure_occlusion
from ..render.placement import estimate_table_pose
from ..render.playback import RobotPlayback, build_robot_scene
from ..render.robot import RobotScene
from ..render.views import episode_views, find_view, has_video
from ..retarget import (
    FrameSolution,
    RetargetParams,
    RetargetSession,
    SolveHandle,
    frame_errors,
    load_preset,
    preset_for_object,
    save_preset,
)
from ..review.sidecar import EpisodeSidecar, SidecarView
from ..review.state import StateDir
from ..review.store import STATUSES, EpisodeReview, ReadOnlyStoreError, open_store
from .marks import TimelineMarks

__all__ = ["ExtrinsicsState", "FrameView", "LoadedEpisode", "PlotSeries", "Studio", "StudioEvent"]


StudioEvent = Literal[
    "catalog",  # the folder listing changed: payload None
    "episode",  # an episode was opened: payload LoadedEpisode
    "solve_progress",  # background episode solve: payload (done, total)
    "solved",  # background episode solve finished: payload SolveHandle
    "series",  # per-frame plot series ready: payload PlotSeries
    "review",  # the open episode's review changed: payload EpisodeReview
    "cameras",  # camera poses or the view set changed: payload None
    "robot",  # the robot replay (arm IK over the episode) is ready: payload RobotPlayback
    "occlusion",  # how much the arm hides the hand and objects in the shown views: payload OcclusionReport
]


@dataclass
class LoadedEpisode:
    """Everything opened for one episode: the reader, the retargeting session, the overlay models, the
    sidecar of camera edits; ``relative`` is its path in the served folder (the review store's key)."""

    relative: str
    path: Path
    episode: Episode
    session: RetargetSession
    models: OverlayModels
    sidecar: EpisodeSidecar
    objects: tuple[str, ...]
    preset: str
    seconds: float
    #: the episode's anomalies (:func:`~robopaint_studio.episode.inspect.episode_anomalies`: inspect's list)
    anomalies: tuple[Anomaly, ...] = ()
    #: ``T_world_table`` estimated from the objects, on first use
    table: np.ndarray | None = None
    #: the default robot base, chosen once (for the views shown then) so tuning never moves the robot
    default_base: np.ndarray | None = None

    @property
    def n_frames(self) -> int:
        return self.episode.n_frames

    def close(self) -> None:
        self.episode.close()


@dataclass
class FrameView:
    """One rendered frame: the world geometry, the solution shown, the camera images (name -> (h, w, 3)
    uint8) and a timing breakdown in seconds (``geometry``, ``solve``, ``images``)."""

    frame: int
    geometry: FrameGeometry
    solution: dict[str, FrameSolution]
    images: dict[str, np.ndarray]
    seconds: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class PlotSeries:
    """Per-frame series of a solved episode for the plots: ``time_s`` (n,), per side ``tip_error_mm`` (n,)
    mean fingertip position error, ``contact_error_mm`` (n,) (NaN without contact), and the glove's per-pad
    total force ``pad_force`` {pad: (n,)} in the tactile unit of the file (N for the sample)."""

    params_hash: str
    time_s: np.ndarray
    tip_error_mm: dict[str, np.ndarray]
    contact_error_mm: dict[str, np.ndarray]
    pad_force: dict[str, dict[str, np.ndarray]]


class ExtrinsicsState(NamedTuple):
    """How an episode's camera extrinsics are read: ``convention``; ``source`` "sidecar" (chosen by a person),
    "probe" (the reader's probe) or "fixed"; ``detail`` for people (the probe's verdict); ``doubtful``: the
    probe could not tell, so the overlays may be far off until a person chooses."""

    convention: str
    source: Literal["sidecar", "probe", "fixed"]
    detail: str
    doubtful: bool = False


class Studio:
    """State and actions of the workstation serving ``folder`` (only files under it can be opened).

    ``user``: recorded with every review change. ``hand_urdf`` / ``glove_urdf``: DexH13 / glove URDFs to
    use instead of ours (see :class:`~robopaint_studio.retarget.jobs.RetargetSession`). ``max_width``: camera
    thumbnails are decoded at most this wide (px). ``proxy``: decode through the MJPEG proxies (fast random
    access for scrubbing; built once per stream in the background). ``state``: where the folder's review state
    lives (default: in the folder; ``--state-dir``: elsewhere, prepared by the caller). A folder whose state
    cannot be written is served read-only (:attr:`read_only_reason`): it browses and plays, and every change
    (review, sidecar edits, recordings) raises :class:`~..review.store.ReadOnlyStoreError` saying why.
    """

    def __init__(
        self,
        folder: str | Path,
        *,
        user: str = "reviewer",
        hand_urdf: Any = None,
        glove_urdf: Any = None,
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

    # -- the folder -----------------------------------------------------------------------------------
    def refresh_catalog(self) -> list[EpisodeEntry]:
        """Rescan the folder (cached per file by size and mtime)."""
        entries = scan_folder(self.folder)
        with self._lock:
            self.entries = entries
        self._emit("catalog")
        return entries

    def episodes(self, *, status: str | None = None) -> list[tuple[EpisodeEntry, EpisodeReview]]:
        """The folder's episodes with their review, optionally only those with ``status``."""
        if status is not None and status not in STATUSES:
            raise ValueError(f"status must be one of {', '.join(STATUSES)}, not {status!r}")
        reviews = self.store.all()
        out = []
        for entry in self.entries:
            review = reviews.get(entry.path) or self.store.get(entry.path)
            if status is None or review.status == status:
                out.append((entry, review))
        return out

    # -- opening --------------------------------------------------------------------------------------
    def open(self, relative: str) -> LoadedEpisode:
        """Open ``relative`` (a path under the folder): reader, sidecar (its extrinsics convention applied),
        retargeting session, overlay models, the preset chosen by the object's name. Blocking (the GUI calls
        it off its event loop); the previous episode is closed once the new one is ready."""
        t0 = time.perf_counter()
        path = resolve_inside(self.folder, relative)
        rel = path.relative_to(self.folder).as_posix()
        sidecar = EpisodeSidecar.load(path, state=self.state)
        episode = open_episode(path)  # the probe runs, so that "auto" stays available
        try:
            if sidecar.extrinsics_convention is not None:
                episode.set_extrinsics_convention(sidecar.extrinsics_convention)
            session = RetargetSession(episode, hand_urdf=self.hand_urdf, glove_urdf=self.glove_urdf)
            models = OverlayModels.for_session(episode, session)
        except BaseException:
            episode.close()
            raise
        objects = tuple(o.name for o in episode.objects)
        preset = preset_for_object(objects)
        loaded = LoadedEpisode(rel, path, episode, session, models, sidecar, objects, preset, time.perf_counter() - t0,
                               anomalies=tuple(episode_anomalies(episode)))  # fmt: skip
        preset_params = load_preset(preset)
        params, label = self._decided_params(rel, preset, preset_params)
        with self._lock:
            previous, self.current = self.current, loaded
            self._cancel_job()
            self.frame = 0
            self.params = params
            self.preset, self._preset_hash = label, preset_params.hash()
            self.series = None
            self.robot = None
            self.occlusion = None
            shown = [c.name for c in self.cameras() if has_video(loaded.episode, c)]
            self.cameras_shown = shown[:4]
        if previous is not None:
            previous.close()
        self._emit("episode", loaded)
        self.start_episode_solve()
        return loaded

    def _decided_params(
        self, relative: str, preset: str, preset_params: RetargetParams
    ) -> tuple[RetargetParams, str]:
        """The parameters an episode opens with: those its last decision was made under, when the store holds
        them (so a reviewer sees, and an export writes, what was approved), else its object's preset."""
        review = self.store.get(relative)
        if review.status_params is not None:
            try:
                return RetargetParams.from_dict(review.status_params), review.status_preset or preset
            except (TypeError, ValueError):
                pass  # from an older or newer parameter set: the preset, and the decision shows its hash
        return preset_params, preset

    def preset_label(self) -> str:
        """The current parameters' preset name, "<name> (edited)" once they differ from it."""
        if self.preset.endswith(" (edited)") or self.params.hash() == self._preset_hash:
            return self.preset
        return f"{self.preset} (edited)"

    def _require(self) -> LoadedEpisode:
        if self.current is None:
            raise RuntimeError("no episode is open")
        return self.current

    # -- cameras --------------------------------------------------------------------------------------
    def cameras(self) -> list[Camera]:
        """The open episode's colour cameras (sidecar pose overrides applied), then its virtual views."""
        ep = self._require()
        return episode_views(ep.episode, ep.sidecar)

    def camera(self, name: str) -> Camera:
        ep = self._require()
        return find_view(self.cameras(), name, label=ep.relative)

    def set_cameras_shown(self, names: list[str]) -> None:
        known = {c.name for c in self.cameras()}
        unknown = [n for n in names if n not in known]
        if unknown:
            raise KeyError(f"unknown cameras {unknown}")
        with self._lock:
            self.cameras_shown = list(names)

    def set_camera_pose(self, name: str, T_world_cam: np.ndarray) -> None:
        """Override a real camera's pose (or move a virtual view) in the sidecar, saved at once."""
        ep = self._require()
        self._writable()
        with self._lock:
            view = ep.sidecar.view(name)
            if view is not None:
                ep.sidecar.remove_view(name)
                ep.sidecar.add_view(
                    name, T_world_cam=T_world_cam, K=view.camera.K, width=view.camera.width,
                    height=view.camera.height, dist=view.camera.dist if view.camera.has_distortion else None,
                    created_by=view.created_by, created_at=view.created_at,
                )  # fmt: skip
            else:
                self.camera(name)  # KeyError for an unknown camera
                ep.sidecar.set_camera_pose(name, T_world_cam)
            ep.sidecar.save()
        self._emit("cameras")

    def reset_camera(self, name: str) -> None:
        """Drop a real camera's pose override (the file's calibration again)."""
        ep = self._require()
        self._writable()
        with self._lock:
            if ep.sidecar.reset_camera(name):
                ep.sidecar.save()
        self._emit("cameras")

    def set_extrinsics_convention(self, convention: str | None) -> None:
        """Read the file's extrinsics as ``T_world_cam`` or ``T_cam_world`` (None: the reader's probe),
        recorded in the sidecar."""
        ep = self._require()
        self._writable()
        with self._lock:
            ep.sidecar.set_extrinsics_convention(convention)
            ep.sidecar.save()
            if convention is None:
                probe = ep.episode.extrinsics_probe
                convention = probe.chosen if probe is not None else "T_world_cam"
            ep.episode.set_extrinsics_convention(convention)  # type: ignore[arg-type]
        self._emit("cameras")

    def add_view(self, name: str, *, T_world_cam: np.ndarray, K: np.ndarray, width: int, height: int) -> SidecarView:
        """A virtual camera in the episode's view set (the sidecar), saved at once."""
        ep = self._require()
        self._writable()
        with self._lock:
            view = ep.sidecar.add_view(name, T_world_cam=T_world_cam, K=K, width=width, height=height,
                                       created_by=self.user)  # fmt: skip
            ep.sidecar.save()
        self._emit("cameras")
        return view

    def remove_view(self, name: str) -> None:
        ep = self._require()
        self._writable()
        with self._lock:
            ep.sidecar.remove_view(name)
            ep.sidecar.save()
            self.cameras_shown = [n for n in self.cameras_shown if n != name]
        self._emit("cameras")

    # -- frames ---------------------------------------------------------------------------------------
    def set_frame(self, frame: int) -> int:
        ep = self._require()
        with self._lock:
            self.frame = int(np.clip(frame, 0, ep.n_frames - 1))
            return self.frame

    def solution_at(self, frame: int) -> dict[str, FrameSolution]:
        """The DexH13 solution shown at ``frame`` for the current parameters: the complete episode
        solution's frame when there is one, else a live solve warm-started from its neighbour."""
        ep = self._require()
        return ep.session.solve_current(frame, self.params)

    def frame_view(self, frame: int | None = None, *, cameras: list[str] | None = None) -> FrameView:
        """Everything shown for ``frame`` (default: the current one): geometry, solution and the images of
        ``cameras`` (default: those shown) with the overlays of :attr:`layers`."""
        ep = self._require()
        i = self.frame if frame is None else int(frame)
        t0 = time.perf_counter()
        solution = self.solution_at(i)
        t1 = time.perf_counter()
        geometry = frame_geometry(ep.episode, i, models=ep.models, solution=solution)
        t2 = time.perf_counter()
        images = self.camera_images(i, geometry, cameras=cameras)
        t3 = time.perf_counter()
        return FrameView(i, geometry, solution, images, {"solve": t1 - t0, "geometry": t2 - t1, "images": t3 - t2})

    def camera_images(
        self, frame: int, geometry: FrameGeometry | None, *, cameras: list[str] | None = None
    ) -> dict[str, np.ndarray]:
        """``{name: image}`` of ``cameras`` (default: those shown) at ``frame`` with the overlays of ``geometry``."""
        names = self.cameras_shown if cameras is None else cameras
        infos = {c.name: c for c in self.cameras()}
        shown = [infos[name] for name in names if name in infos]
        # one thread per camera: JPEG / video decoding and OpenCV drawing release the interpreter
        futures = [self._pool.submit(self.camera_image, cam, frame, geometry) for cam in shown]
        return {cam.name: f.result() for cam, f in zip(shown, futures, strict=True)}

    def camera_image(self, camera: Camera, frame: int, geometry: FrameGeometry | None) -> np.ndarray:
        """One camera's picture at ``frame`` with the overlays (a virtual view: overlays on a dark canvas)."""
        ep = self._require()
        if camera.is_virtual:
            v = camera
            w = min(self.max_width, v.width)
            h = max(2, round(v.height * w / v.width))
            canvas = placeholder_image(w, h, []) if geometry is None else np.full((h, w, 3), 32, np.uint8)
            if geometry is None:
                return canvas
            return compose_camera_view(canvas, v, geometry, layers=self.layers, scale=w / v.width)
        return render_camera_thumbnail(
            ep.episode, camera.name, frame, geometry, max_width=self.max_width, layers=self.layers,
            proxy=self.proxy, view=camera,
        )  # fmt: skip

    # -- retargeting ----------------------------------------------------------------------------------
    def set_params(
        self, params: RetargetParams, *, solve_episode: bool = True, preset: str | None = None
    ) -> dict[str, FrameSolution]:
        """New parameters (``preset``: the name of the preset they are): the current frame is re-solved at once
        (returned); the whole episode is re-solved in the background (cancelling a solve still running) when
        ``solve_episode``."""
        with self._lock:
            self.params = params
            if preset is not None:
                self.preset, self._preset_hash = preset, params.hash()
            # the running episode solve (and the arm IK after it) is for parameters no longer shown: stopped
            # now, it does not take the CPU from this frame's solve and the browser drawing it
            self._cancel_job()
        sol = self.solution_at(self.frame)
        if solve_episode:
            self.start_episode_solve()
        return sol

    def start_episode_solve(self) -> SolveHandle:
        """Solve every frame with the current parameters in a background worker; emits ``solve_progress``,
        then ``solved`` and ``series`` (the plots' data) unless cancelled."""
        ep = self._require()
        params = self.params

        def progress(done: int, total: int) -> None:
            self._emit("solve_progress", (done, total))

        def done(handle: SolveHandle) -> None:
            if handle.error is not None or handle.cancelled:
                self._emit("solved", handle)
                return
            self._emit("solved", handle)
            if self.current is ep and self.params == params:
                series = self._series(ep, handle)
                with self._lock:
                    if self.current is ep and self.params == params:
                        self.series = series
                self._emit("series", series)
                self.solve_robot(handle.result, should_stop=lambda: handle.cancel_requested)

        with self._lock:
            self._cancel_job()
            self._job = ep.session.start_episode_solve(params, progress, done)
            return self._job

    def _cancel_job(self) -> None:
        if self._job is not None and not self._job.done:
            self._job.cancel()

    @property
    def job(self) -> SolveHandle | None:
        return self._job

    def _series(self, ep: LoadedEpisode, handle: SolveHandle) -> PlotSeries:
        t = (ep.episode.timestamps_us - ep.episode.timestamps_us[0]) * 1e-6
        tips, contact, forces = {}, {}, {}
        for side, sol in handle.result.items():
            errors = frame_errors(ep.session, side, sol, handle.params)
            tips[side] = np.nanmean(errors.tip_pos_mm, axis=1)
            contact[side] = errors.contact_error_mm
            hand = ep.episode.hands[side]
            if hand.tactile_layout is not None:
                forces[side] = {name: pad.total for name, pad in hand.tactile().items()}
        return PlotSeries(handle.params_hash, t, tips, contact, forces)

    # -- the robot ------------------------------------------------------------------------------------
    def robot_side(self) -> str:
        ep = self._require()
        return "right" if "right" in ep.session.sides else ep.session.sides[0]

    def T_world_robotbase(self, hand: Any = None) -> np.ndarray:
        """Where the robot stands: the sidecar's placement, else the default chosen (once per episode) so that
        the arm hides the least of the hand and objects in the cameras shown (``hand``: the replayed hand, for
        that choice)."""
        ep = self._require()
        if ep.sidecar.T_world_robotbase is not None:
            return np.asarray(ep.sidecar.T_world_robotbase)
        if ep.default_base is None:
            views = [c for c in self.cameras() if c.name in self.cameras_shown[:2]]
            hand_urdf = ep.session.hand_urdfs.get(self.robot_side())
            ep.default_base = choose_robot_base(
                ep.episode, self.robot_side(), self.table_pose(), views, hand=hand, models=ep.models, arm=self.arm,
                hand_urdf=None if hand_urdf in (None, "bundled") else hand_urdf,
            )  # fmt: skip
        return ep.default_base

    def table_pose(self) -> np.ndarray:
        ep = self._require()
        if ep.table is None:
            ep.table = estimate_table_pose(ep.episode)
        return ep.table

    def robot_scene(self, T_world_robotbase: np.ndarray) -> RobotScene:
        """The MuJoCo robot scene (arm + DexH13 + objects + table) for this base placement (cached)."""
        ep = self._require()
        key = (ep.relative, str(self.arm), self.robot_side(), np.round(T_world_robotbase, 9).tobytes())
        scene = self._robot_scenes.get(key)
        if scene is None:
            hand = ep.session.hand_urdfs.get(self.robot_side())
            scene = build_robot_scene(
                ep.models, T_world_robotbase=T_world_robotbase, T_world_table=self.table_pose(), arm=self.arm,
                side=self.robot_side(), hand_urdf=None if hand in (None, "bundled") else hand,
            )  # fmt: skip
            self._robot_scenes = {key: scene}  # one at a time: a model holds its meshes
        return scene

    def solve_robot(
        self, solution: dict[str, Any] | None = None, *, should_stop: Callable[[], bool] | None = None
    ) -> RobotPlayback | None:
        """Arm IK over the episode for the complete solution of the current parameters (default: the cached
        one); emits ``robot``. None when the episode is not solved yet, or ``should_stop`` said so (new
        parameters came)."""
        ep = self._require()
        solution = solution if solution is not None else ep.session.cached(self.params)
        side = self.robot_side()
        if not solution or side not in solution:
            return None
        scene = self.robot_scene(self.T_world_robotbase(solution[side]))
        try:
            playback = RobotPlayback.solve(scene, ep.episode, solution[side], should_stop=should_stop)
        except ArmIKCancelled:
            return None
        if should_stop is not None and should_stop():
            return None
        with self._lock:
            if self.current is not ep:
                return None
            self.robot = playback
        self._emit("robot", playback)
        self.measure_occlusion(playback)
        return playback

    def measure_occlusion(self, playback: RobotPlayback | None = None, *, stride: int = 3) -> OcclusionReport | None:
        """How much the arm hides the hand and objects in the cameras shown, every ``stride``-th frame (its own
        MuJoCo renderer: safe beside the painter); emits ``occlusion``."""
        ep = self._require()
        playback = playback if playback is not None else self.robot
        views = [c for c in self.cameras() if c.name in self.cameras_shown]
        if playback is None or not views:
            return None
        report = measure_occlusion(playback.with_own_data(), views, stride=stride)
        with self._lock:
            if self.current is not ep or self.robot is not playback:
                return None
            self.occlusion = report
        self._emit("occlusion", report)
        return report

    def set_robot_base(self, T_world_robotbase: np.ndarray | None) -> RobotPlayback | None:
        """Place the robot (None: the default placement), saved in the sidecar; the arm is re-solved."""
        ep = self._require()
        self._writable()
        with self._lock:
            ep.sidecar.set_robot_base(T_world_robotbase)
            ep.sidecar.save()
        return self.solve_robot()

    def set_arm(self, arm: str) -> RobotPlayback | None:
        """Use the bundled arm named ``arm`` (a name in :data:`~..render.robot.ARMS`: a page chooses among
        those; a path from a client is never opened)."""
        if arm not in ARMS:
            raise ValueError(f"arm {str(arm)[:80]!r} is not one of the arms offered: {', '.join(ARMS)}")
        with self._lock:
            self.arm = arm
            if self.current is not None:
                self.current.default_base = None  # chosen for the arm's reach: choose again for this one
        return self.solve_robot()

    # -- exports --------------------------------------------------------------------------------------
    def write_rerun(self, *, progress: Callable[[int, int], Any] | None = None) -> Path:
        """The open episode as a Rerun recording ``FOLDER/.robopaint/rerun/<stem>.rrd`` (``--state-dir DIR``:
        ``DIR/rerun/``; written atomically), with the DexH13 of the current parameters, and the robot, when the
        episode has been solved with them."""
        from ..logging import log_episode

        ep = self._require()
        self._writable()
        out = self.state.rerun_dir / f"{ep.path.stem}.rrd"
        out.parent.mkdir(parents=True, exist_ok=True)
        solved = ep.session.cached(self.params)
        robot = self.robot if solved else None
        if robot is not None:  # its own MjData: the frame renderer poses the shared one meanwhile
            robot = robot.with_own_data()
        result = log_episode(ep.path, out, solution=solved, robot=robot, progress=progress)
        assert result is not None
        return result

    # -- presets --------------------------------------------------------------------------------------
    def load_preset(self, name: str) -> dict[str, FrameSolution]:
        return self.set_params(load_preset(name), preset=name)

    def save_preset(self, name: str, *, description: str = "") -> Path:
        path = save_preset(name, self.params, description=description)
        with self._lock:
            self.preset, self._preset_hash = name, self.params.hash()
        return path

    # -- review ---------------------------------------------------------------------------------------
    def review(self) -> EpisodeReview:
        return self.store.get(self._require().relative)

    def _reviewed(self) -> EpisodeReview:
        review = self.review()
        self._emit("review", review)
        return review

    def set_status(self, status: str) -> EpisodeReview:
        """Decide on the open episode; the decision keeps the current parameters (values, hash, preset)."""
        params = self.params
        self.store.set_status(self._require().relative, status, user=self.user, params_hash=params.hash(),
                              params=params.to_dict(), preset=self.preset_label())  # fmt: skip
        return self._reviewed()

    def add_tag(self, tag: str) -> EpisodeReview:
        self.store.add_tag(self._require().relative, tag, user=self.user, params_hash=self.params.hash())
        return self._reviewed()

    def remove_tag(self, tag: str) -> EpisodeReview:
        self.store.remove_tag(self._require().relative, tag, user=self.user, params_hash=self.params.hash())
        return self._reviewed()

    def set_notes(self, notes: str) -> EpisodeReview:
        self.store.set_notes(self._require().relative, notes, user=self.user, params_hash=self.params.hash())
        return self._reviewed()

    def flag_frame(self, frame: int | None = None, *, label: str = "flag", note: str = "") -> EpisodeReview:
        i = self.frame if frame is None else int(frame)
        self.store.set_flag(self._require().relative, i, label=label, note=note, user=self.user,
                            params_hash=self.params.hash())  # fmt: skip
        return self._reviewed()

    def clear_flag(self, frame: int | None = None) -> EpisodeReview:
        i = self.frame if frame is None else int(frame)
        self.store.clear_flag(self._require().relative, i, user=self.user, params_hash=self.params.hash())
        return self._reviewed()

    def timeline_marks(self) -> TimelineMarks:
        """The frames worth a look: flags, anomaly frames, out-of-reach and arm-occluded frames."""
        ep = self._require()
        robot, occlusion = self.robot, self.occlusion
        n = ep.n_frames
        return TimelineMarks.of(
            flag=(f.frame for f in self.review().flags),
            anomaly=(f for a in ep.anomalies for f in a.frames if 0 <= f < n),
            unreachable=() if robot is None else np.flatnonzero(~robot.arm.reachable).tolist(),
            occluded=() if occlusion is None else flag_frames(occlusion, self.occlusion_threshold).tolist(),
        )

    def next_unreviewed(self) -> str | None:
        """The first unreviewed, readable DF-2 episode after the open one in folder order (wrapping)."""
        rows = [e.path for e, r in self.episodes(status="unreviewed") if e.ok and e.kind == "DF-2"]
        current = self.current.relative if self.current is not None else None
        rows = [p for p in rows if p != current]
        if not rows:
            return None
        later = [p for p in rows if current is None or p > current]
        return later[0] if later else rows[0]

    def extrinsics_state(self) -> ExtrinsicsState:
        """How the open episode's camera extrinsics are read, and whether a person should check it: a
        convention set by hand (sidecar) is trusted; the probe's only when it was decisive."""
        ep = self._require()
        probe = ep.episode.extrinsics_probe
        if ep.sidecar.extrinsics_convention is not None:
            return ExtrinsicsState(ep.sidecar.extrinsics_convention, "sidecar", "set by hand, saved in its sidecar")
        if probe is None:
            return ExtrinsicsState(ep.episode.extrinsics_convention, "fixed", "fixed when the episode was opened")
        return ExtrinsicsState(probe.chosen, "probe", probe.describe(), doubtful=not probe.decisive)

    def next_flagged(self, frame: int | None = None) -> int | None:
        """The first flagged frame after ``frame`` (default: the current one), wrapping around; None: none."""
        flags = sorted(f.frame for f in self.review().flags)
        if not flags:
            return None
        i = self.frame if frame is None else int(frame)
        later = [f for f in flags if f > i]
        return later[0] if later else flags[0]

    # -- shutdown -------------------------------------------------------------------------------------
    def close(self) -> None:
        with self._lock:
            self._cancel_job()
            if self._job is not None:
                self._job.wait(5.0)
            if self.current is not None:
                self.current.close()
                self.current = None
        self._pool.shutdown(wait=True)
        self.store.close()
