"""The review workstation on a viser server: the panels, the 3D scene and the camera grid, wired to a
:class:`~robopaint_studio.app.studio.Studio`.

GUI handles live on the server (not per client), so every browser tab shows the same state. Callbacks only
call methods of :class:`Workstation`, which call the studio and then refresh the handles; heavy work (opening
an episode, rendering a frame) runs off viser's event loop: opening in a thread with a loading notification,
frames in a latest-wins worker so that scrubbing never queues up, the folder listing in the background.
Buttons and tabs carry no icons: viser reads each icon from its zip archive anew (~0.1 s each), which
cost more than a second of start-up.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import viser

from ..overlay.compose import OverlayLayers
from ..overlay.frame_geometry import frame_geometry, with_solution
from ..render.preview import Painter
from ..retarget.params import RetargetParams
from ..review.state import ReadOnlyError
from .offered import Choice
from .panels.cameras import AUTO, CameraHandles, build_cameras, fill_pose_fields, fill_shown, show_pose
from .panels.episodes import EpisodeHandles, build_episodes, fill_episodes
from .panels.review import ReviewHandles, anomaly_key, build_review, fill_anomalies, fill_review
from .panels.robot import RobotHandles, build_robot, fill_occlusion, fill_reach
from .panels.timeline import Player, TimelineHandles, build_timeline, fill_marks
from .panels.tuning import TuningHandles, build_tuning, fill_fields, fill_plots, params_from_fields
from .renderer import LatestWorker
from .robot_view import RobotView
from .scene import EpisodeScene
from .studio import FrameView, LoadedEpisode, Studio
from .text import md_code, md_text

__all__ = ["Workstation"]

NONE = "(none)"
#: the 3D scene's colours (scene.py): what is measured (the glove) and what is computed (the DexH13)
KEY_HTML = """<div style="font-size: 0.85em; line-height: 1.6">
<b>In the 3D view</b> (each hand is labelled at its wrist)<br>
<b>glove</b>: the human hand as measured: opaque boxes, gold skeleton<br>
<b>DexH13</b>: the retargeted robot hand: see-through boxes, pink skeleton<br>
<span style="color:#3cc86e">&#9632;</span> objects at their tracked pose;
<span style="color:#96704b">&#9632;</span> table<br>
<span style="color:#282828">&#9632;</span> colour camera; <span style="color:#285aa0">&#9632;</span> RGB-D camera;
<span style="color:#e67814">&#9632;</span> virtual view (labelled; "(edited)": its pose was changed here)<br>
taxels coloured by force; red arrows: per-pad force; white lines: glove-to-DexH13 taxel pairs
</div>"""


def _plan_markdown(plan: Any) -> str:
    """An export plan (``export.run.ExportPlan``) for the Episodes tab, every name from a file escaped."""
    if not plan.episodes:
        return f"Nothing to export: no episode with status {md_text(plan.status)}."
    lines = [f"**Will export {len(plan.episodes) - len(plan.refused)} of {len(plan.episodes)} approved episodes:**"]
    for e in plan.episodes:
        if e.refused is not None:
            lines.append(f"- **refused** {md_text(e.path)}: {md_text(e.refused)}")
            continue
        views = ", ".join(md_text(v) for v in e.views) or "-"
        lines.append(f"- {md_text(e.path)}: params {md_code(e.params_hash)} ({md_text(e.preset)}), views {views}"
                     + (f"; warning: {md_text(e.warning)}" if e.warning else ""))  # fmt: skip
    return "\n".join(lines)


def read_only_banner(reason: str) -> str:
    """The banner of a folder served read-only: why, what works, and how to review it."""
    return (
        f"**Read-only folder: nothing can be saved here.** {md_text(reason)}. The episodes can be browsed and"
        " played, but review decisions, tags, notes, flags, camera and robot edits and recordings cannot be saved."
        " To review this folder, serve it with `--state-dir DIR`: a writable folder elsewhere that keeps the review"
        " store, the sidecars and the GUI's outputs (the data folder is then only read)."
    )


#: plots are redrawn at most this often while scrubbing or playing (seconds)
PLOT_PERIOD_S = 0.25
#: the camera images are redrawn and the episode re-solved once parameter edits have paused this long (s)
SOLVE_DELAY_S = 0.4
#: the episode solve's progress bar moves at most this often (seconds)
PROGRESS_PERIOD_S = 0.5


class Workstation:
    """The GUI of one :class:`Studio` on ``server``. ``initial``: an episode (path under the folder) to open
    at start (in the background). Public attributes hold the panels' handles (viser style)."""

    def __init__(self, server: viser.ViserServer, studio: Studio, *, initial: str | None = None) -> None:
        self.server = server
        self.studio = studio
        self.scene: EpisodeScene | None = None
        self.player = Player(self)
        self.last_view: FrameView | None = None
        self.errors: list[str] = []
        #: seconds from the last parameter edit to the updated hand in the 3D scene
        self.edit_latency = 0.0
        #: the last Rerun recording written from the GUI
        self.last_rerun: Path | None = None
        #: the last export's report (``export.run.ExportReport``) and plan (``export.run.ExportPlan``)
        self.last_export: Any = None
        self.last_plan: Any = None
        self._editing_fields = False
        self._solve_timer: threading.Timer | None = None
        self._progress_at = 0.0
        self._plot_at = 0.0
        self._gizmo: viser.TransformControlsHandle | None = None
        self._base_gizmo: viser.TransformControlsHandle | None = None
        self._painter: Painter | None = None
        #: the last painted preview (h, w, 3) uint8
        self.last_paint: np.ndarray | None = None
        self.robot_view: RobotView | None = None
        self._opening = threading.Lock()
        self._image_handles: dict[str, viser.GuiImageHandle] = {}
        #: cameras whose pose was edited here (their views and frustums say so)
        self._edited: set[str] = set()
        self.renderer = LatestWorker(self._render, name="frame-render", on_error=self._report)

        gui = server.gui
        gui.configure_theme(control_width="large", show_share_button=False)
        server.scene.configure_environment_map(hdri=None)  # software WebGL: no environment-map compile
        # no shadow-map pass: with software WebGL (SwiftShader) it was a large share of each 3D frame
        server.scene.configure_default_lights(enabled=True, cast_shadow=False)
        # a folder served read-only (no --state-dir), said before anything else: nothing can be decided here
        reason = studio.read_only_reason
        self.read_only_banner = gui.add_markdown(read_only_banner(reason) if reason else "", visible=bool(reason))
        # warnings about the open episode a reviewer must not miss (an unclear camera convention), on top
        self.banner = gui.add_markdown("", visible=False)
        self.banner_choice = Choice(gui.add_button_group("Its extrinsics are", ("T_world_cam", "T_cam_world"),
                                                         visible=False), on_refused=self.report_refused)  # fmt: skip
        self.banner_choice.on_click(lambda _: self.set_convention(self.banner_choice.value))
        tabs = gui.add_tab_group()
        with tabs.add_tab("Episodes"):
            self.episodes: EpisodeHandles = build_episodes(gui, self)
        with tabs.add_tab("Review"):
            self.review: ReviewHandles = build_review(gui, self)
        with tabs.add_tab("Tuning"):
            self.tuning: TuningHandles = build_tuning(gui, self)
        with tabs.add_tab("Cameras"):
            self.cameras: CameraHandles = build_cameras(gui, self)
        with tabs.add_tab("Robot"):
            self.robot: RobotHandles = build_robot(gui, self)
        self.views_panel = gui.add_panel()
        with self.views_panel.add_tab("Timeline"):
            self.timeline: TimelineHandles = build_timeline(gui, self)
            with gui.add_folder("Painted preview"):
                self.preview_on = gui.add_checkbox("Show painted preview", initial_value=True)
                self.preview_camera = Choice(gui.add_dropdown("Preview camera", ("(none)",), initial_value="(none)"),
                                             on_refused=self.report_refused)
                self.preview_image = gui.add_image(np.zeros((2, 2, 3), np.uint8), label="painted", format="jpeg")
                self.preview_status = gui.add_markdown("The robot is painted once the arm is solved.")
            self.views_folder = gui.add_folder("Camera views")
            with self.views_folder:
                self.enlarge = Choice(gui.add_dropdown("Enlarge", (NONE,), initial_value=NONE),
                                      on_refused=self.report_refused)
        with self.views_panel.add_tab("3D key"):
            self.key = gui.add_html(KEY_HTML)
        self.enlarge.on_update(lambda _: self.show_enlarged(self.enlarge.value))
        #: the floating panel showing one camera large (None: none)
        self._enlarged: tuple[str, viser.PanelHandle, viser.GuiImageHandle] | None = None
        self.preview_on.on_update(lambda _: self.renderer.submit(self.studio.frame))
        self.preview_camera.on_update(lambda _: self.renderer.submit(self.studio.frame))
        self.views_panel.dock_left()
        # one review session per server: every tab follows the same timeline and panels (documented follow mode)
        server.on_client_connect(lambda _: self._count_tabs())
        server.on_client_disconnect(lambda _: self._count_tabs())

        guard = self._guarded
        studio.on("episode", guard(self._on_episode))
        studio.on("solve_progress", guard(self._on_progress))
        studio.on("solved", guard(self._on_solved))
        studio.on("series", guard(lambda series: fill_plots(self.tuning, series, studio.frame)))
        studio.on("review", guard(lambda review: self._refresh_review()))
        studio.on("cameras", guard(lambda _: self._on_cameras()))
        studio.on("robot", guard(self._on_robot))
        studio.on("occlusion", guard(self._on_occlusion))
        studio.on("catalog", guard(lambda _: fill_episodes(self.episodes, self)))
        #: set once the folder listing is in the episode browser (it is scanned in the background)
        self.catalog_ready = threading.Event()
        threading.Thread(target=self._scan_catalog, name="catalog", daemon=True).start()
        if initial is not None:
            self.open_episode_async(initial)

    # -- episodes -------------------------------------------------------------------------------------
    def open_episode_async(self, relative: str, *, client: viser.ClientHandle | None = None) -> threading.Thread:
        """Open an episode in a worker thread with a loading notification on every client."""
        notes = [c.add_notification("Opening episode", relative, loading=True, with_close_button=False)
                 for c in ([client] if client is not None else self.server.get_clients().values())]  # fmt: skip

        def work() -> None:
            with self._opening:
                try:
                    self.studio.open(relative)
                except Exception as exc:  # noqa: BLE001 - shown to the user, the server keeps running
                    self._report(exc)
                    for n in notes:
                        n.title, n.body, n.loading, n.with_close_button = "Could not open", str(exc), False, True
                        n.color = "red"
                    return
                for n in notes:
                    n.remove()

        t = threading.Thread(target=work, name="open-episode", daemon=True)
        t.start()
        return t

    def write_rerun_async(self, *, client: viser.ClientHandle | None = None) -> threading.Thread:
        """Write the open episode's Rerun recording in a worker thread, with a progress notification."""
        targets = [client] if client is not None else list(self.server.get_clients().values())
        notes = [c.add_notification("Writing Rerun recording", "", loading=True, with_close_button=False)
                 for c in targets]  # fmt: skip

        def work() -> None:
            try:
                path = self.studio.write_rerun()
            except Exception as exc:  # noqa: BLE001 - shown to the user, the server keeps running
                self._report(exc)
                for n in notes:
                    n.remove()
                return
            self.last_rerun = path
            for n in notes:
                n.title, n.body, n.loading, n.with_close_button = "Rerun recording written", str(path), False, True

        t = threading.Thread(target=work, name="rerun-log", daemon=True)
        t.start()
        return t

    def _export_request(self) -> tuple[Path, str, list[str]] | None:
        """(output folder: a subfolder of the served folder, or of ``--state-dir``'s ``outputs/``; format, views)
        from the Episodes tab; None when invalid."""
        h = self.episodes
        name = h.export_dir.value.strip()
        where = "the served folder" if self.studio.state.root is None else md_code(self.studio.state.outputs)
        if not name or "/" in name or name.startswith("."):
            h.export_status.content = f"The export folder must be a plain folder name inside {where}."
            return None
        views = self.studio.cameras_shown[:2] if self.studio.current is not None else []
        return self.studio.state.outputs / name, h.export_format.value, views

    def show_export_plan_async(self) -> threading.Thread | None:
        """Say what an export would write (episodes, parameters and their preset, views), writing nothing."""
        request = self._export_request()
        if request is None:
            return None
        _, _, views = request

        def work() -> None:
            from ..export.run import plan_export

            try:
                self.last_plan = plan_export(self.studio.folder, views=views, state=self.studio.state)
            except Exception as exc:  # noqa: BLE001 - reported, the server keeps running
                self._report(exc)
                return
            self.episodes.export_status.content = _plan_markdown(self.last_plan)

        t = threading.Thread(target=work, name="export-plan", daemon=True)
        t.start()
        return t

    def export_async(self) -> threading.Thread | None:
        """Export the folder's approved episodes (format and folder from the Episodes tab) in a worker
        thread, with a progress bar; the plan (what will be written) is shown before it starts."""
        request = self._export_request()
        if request is None:
            return None
        out, fmt, views = request
        h = self.episodes
        if self.studio.read_only_reason is not None:  # the export goes into the served folder, which refuses it
            h.export_status.content = (f"Cannot export here: {md_text(self.studio.read_only_reason)}; serve it with"
                                       " `--state-dir DIR` to export into `DIR/outputs/`, or run `robopaint-studio"
                                       " export FOLDER -o OUT`.")  # fmt: skip
            return None

        episodes = [0, 1]  # done, total
        # where each stage of one episode starts and ends on its share of the bar (painting is most of it)
        spans = {
            "precompute": (0.0, 0.05),
            "solve right": (0.05, 0.15),
            "solve left": (0.15, 0.25),
            "tactile + metrics right": (0.25, 0.3),
            "tactile + metrics left": (0.3, 0.35),
            "arm IK": (0.35, 1.0),
        }
        plan_text = [""]

        def progress(stage: str, done: int, total: int) -> None:
            if stage == "episodes":
                episodes[:] = [done, max(total, 1)]
                within = 0.0
            else:
                lo, hi = next((v for k, v in spans.items() if stage.startswith(k)), (0.0, 0.0))
                within = lo + (hi - lo) * done / max(total, 1)
                h.export_status.content = (
                    f"Episode {min(episodes[0] + 1, episodes[1])} of {episodes[1]}: {md_text(stage)}  \n{plan_text[0]}"
                )
            h.export_progress.value = round(100.0 * min(1.0, (episodes[0] + within) / episodes[1]), 1)

        def work() -> None:
            from ..export.run import export_episodes, plan_export

            try:
                plan = plan_export(self.studio.folder, views=views, state=self.studio.state)
                self.last_plan = plan
                plan_text[0] = _plan_markdown(plan)
                h.export_status.content = f"Exporting to {md_code(out)} ...  \n{plan_text[0]}"
                report = export_episodes(self.studio.folder, out, format=fmt, plan=plan,  # type: ignore[arg-type]
                                         progress=progress)  # fmt: skip
            except Exception as exc:  # noqa: BLE001 - reported, the server keeps running
                self._report(exc)
                h.export_status.content = f"Export failed: {md_text(exc)}"
                return
            done = sum(1 for v in report.episodes.values() if v == "exported")
            skipped = sum(1 for v in report.episodes.values() if v == "skipped")
            failed = report.failed
            h.export_progress.value = 100.0
            h.export_status.content = (
                f"{done} exported, {skipped} already there, {len(failed)} failed into {md_code(out)}"
                + (f"  \nfailed: {', '.join(md_text(f) + ': ' + md_text(report.episodes[f]) for f in failed)}"
                   if failed else "")
                + f"  \n{plan_text[0]}"
            )  # fmt: skip
            self.last_export = report

        t = threading.Thread(target=work, name="export", daemon=True)
        t.start()
        return t

    def _scan_catalog(self) -> None:
        try:
            self.studio.refresh_catalog()
        except Exception as exc:  # noqa: BLE001 - an unreadable folder is reported, the server keeps running
            self._report(exc)
        finally:
            self.catalog_ready.set()

    def rescan(self) -> None:
        self.studio.refresh_catalog()

    def refresh_episode_list(self) -> None:
        fill_episodes(self.episodes, self)

    def open_next_unreviewed(self, *, client: viser.ClientHandle | None = None) -> threading.Thread | None:
        """Open the next unreviewed episode of the folder (a reviewer goes through it with the keyboard)."""
        nxt = self.studio.next_unreviewed()
        if nxt is None:
            for c in [client] if client is not None else self.server.get_clients().values():
                c.add_notification("Review", "No unreviewed episode left in this folder.", auto_close_seconds=5.0)
            return None
        return self.open_episode_async(nxt, client=client)

    def _on_episode(self, ep: LoadedEpisode) -> None:
        self.player.stop()
        with self.server.atomic():
            if self.scene is not None:
                self.scene.remove()
            if self.robot_view is not None:
                self.robot_view.remove()
                self.robot_view = None
            self.robot.reach.content = "The arm is solved once the episode is retargeted."
            self.timeline.frame.marks = None
            self.scene = EpisodeScene(self.server, episode=ep.episode, models=ep.models)
            self._aim_viewports(self.scene.T_world_table)
            t = self.timeline
            t.frame.max = max(1, ep.n_frames - 1)
            t.frame.value = 0
            self._editing_fields = True
            try:
                fill_fields(self.tuning, self.studio.params)
            finally:
                self._editing_fields = False
            if ep.preset in self.tuning.preset.options:
                self.tuning.preset.value = ep.preset
            self._fill_camera_panel()
            fill_episodes(self.episodes, self)
            fill_anomalies(self.review, ep.anomalies)
            self._refresh_banner()
            fill_occlusion(self.robot, None, threshold=self.studio.occlusion_threshold)
            self._refresh_review()
        self._on_cameras()
        self.renderer.submit(0)

    def _count_tabs(self) -> None:
        n = len(self.server.get_clients())
        self.timeline.shared.content = (
            f"{n} browser tabs are open on this studio: they share one timeline and review session (each"
            " keeps its own 3D viewpoint)." if n > 1 else ""
        )

    def _aim_viewports(self, T_world_table: np.ndarray) -> None:
        """Look at the table from above one of its corners (new and connected clients)."""
        centre, x_axis, up = T_world_table[:3, 3], T_world_table[:3, 0], T_world_table[:3, 2]
        position = centre + 0.75 * up - 0.75 * x_axis
        cam = self.server.initial_camera
        cam.position, cam.look_at, cam.up = position, centre, up
        for client in self.server.get_clients().values():
            client.camera.position, client.camera.look_at, client.camera.up_direction = position, centre, up

    # -- frames ---------------------------------------------------------------------------------------
    def set_frame(self, frame: int, *, from_slider: bool = False) -> None:
        if self.studio.current is None:
            return
        i = self.studio.set_frame(frame)
        if not from_slider and self.timeline.frame.value != i:
            self.timeline.frame.value = i  # fires the slider callback, which lands here again (no-op)
        if int(self.review.flag_frame.value) != i:
            self.review.flag_frame.value = i
        self.renderer.submit(i)

    def go_to_frame(self, frame: int) -> None:
        """A frame typed in a field: shown, unless it is the one shown already."""
        if self.studio.current is not None and int(frame) != self.studio.frame:
            self.set_frame(int(frame))

    def step(self, delta: int) -> None:
        self.set_frame(self.studio.frame + delta)

    def jump_mark(self, direction: int) -> None:
        """To the previous (``direction`` < 0) or next marked frame of any kind (see :mod:`.marks`)."""
        if self.studio.current is None:
            return
        target = self.studio.timeline_marks().step(self.studio.frame, direction)
        if target is not None:
            self.set_frame(target)

    def goto_anomaly(self, key: str) -> None:
        """To the first frame of the anomaly chosen in the Review tab (matched against the server's options)."""
        ep = self.studio.current
        if ep is None:
            return
        for i, anomaly in enumerate(ep.anomalies):
            if anomaly_key(i, anomaly) == key and anomaly.frames:
                self.set_frame(anomaly.frames[0])
                return

    def _refresh_marks(self) -> None:
        if self.studio.current is not None:
            fill_marks(self.timeline, self.studio.timeline_marks())

    def jump_next_flag(self) -> None:
        if self.studio.current is None:
            return
        nxt = self.studio.next_flagged()
        if nxt is not None:
            self.set_frame(nxt)

    def toggle_play(self) -> None:
        if self.player.playing:
            self.player.stop()
            self.on_player_stopped()
        else:
            self.timeline.play.label = "Pause"
            self.player.start()

    def on_player_stopped(self) -> None:
        self.timeline.play.label = "Play"

    def set_speed(self, speed: float) -> None:
        self.player.speed = speed

    def flush(self, timeout: float = 30.0) -> bool:
        """Wait until the requested frame is rendered, a pending post-edit refresh included (tests, benchmarks)."""
        timer = self._solve_timer
        if timer is not None and timer.is_alive():
            timer.join(timeout)
        return self.renderer.flush(timeout)

    def _render(self, frame: int | None) -> None:
        if frame is None:  # shutting down
            if self._painter is not None:
                self._painter.close()
                self._painter = None
            return
        if self.studio.current is None or self.scene is None:
            return
        # the 3D scene and the time label first (cheap), the camera images after (decoding and drawing them
        # takes longer): while scrubbing, a newer frame that waits by then gets the images instead
        view = self.studio.frame_view(frame, cameras=[])
        ep = self.studio.current
        playback, robot_view = self.studio.robot, self.robot_view
        with self.server.atomic():
            self.scene.update(view.geometry)
            if playback is not None and robot_view is not None and robot_view.scene is playback.scene:
                playback.set_frame(frame)
                robot_view.update()
            t = (ep.episode.timestamps_us[frame] - ep.episode.timestamps_us[0]) * 1e-6
            self.timeline.time_label.content = f"t = {t:.2f} s / {ep.episode.duration_s:.2f} s, frame {frame}"
        if self.renderer.has_pending:
            self.last_view = view
            return
        images = self.studio.camera_images(frame, view.geometry)
        view = replace(view, images=images)
        # scrubbing: a newer frame waits, so the frustum textures, the painted preview and the plots' marker
        # (seen once the timeline rests) are left for it
        settled = not self.renderer.has_pending
        with self.server.atomic():
            self._show_images(images)
            if settled and self.scene.layers.camera_images:
                self.scene.set_camera_images(images)
        self.last_view = view
        if not settled:
            return
        self._paint(frame)
        now = time.perf_counter()
        if now - self._plot_at > PLOT_PERIOD_S:
            self._plot_at = now
            fill_plots(self.tuning, self.studio.series, frame)

    def _paint(self, frame: int) -> None:
        """The painted preview of ``frame`` (render thread: the painter's GL contexts live here)."""
        playback, name = self.studio.robot, self.preview_camera.value
        if not self.preview_on.value or playback is None or name == "(none)" or self.studio.current is None:
            return
        if self._painter is not None and self._painter.playback.scene is playback.scene:
            self._painter.playback = playback  # a re-solve on the same robot scene: keep its GL contexts and plates
        else:
            if self._painter is not None:
                self._painter.close()
            self._painter = Painter(self.studio.current.episode, playback, max_width=self.studio.max_width)
        try:
            cam = self.studio.camera(name)
        except KeyError:
            self.preview_status.content = f"{md_text(name)}: no such camera in this episode (frame {frame} not painted)"
            return
        t0 = time.perf_counter()
        image = self._painter.frame(frame, cam)
        self.preview_image.image = image
        self.last_paint = image
        ms = (time.perf_counter() - t0) * 1000
        self.preview_status.content = f"{md_text(name)}, frame {frame}: painted in {ms:.0f} ms"

    def _show_images(self, images: dict[str, np.ndarray]) -> None:
        stale = set(self._image_handles) - set(images)
        for name in stale:
            self._image_handles.pop(name).remove()
        for name, img in images.items():
            label = name + (" (edited)" if name in self._edited else "")
            h = self._image_handles.get(name)
            if h is None:
                with self.views_folder:
                    self._image_handles[name] = self.server.gui.add_image(img, label=label, format="jpeg",
                                                                          jpeg_quality=80)  # fmt: skip
            else:
                h.image = img
                if h.label != label:
                    h.label = label
        if self._enlarged is not None and self._enlarged[0] in images:
            self._enlarged[2].image = images[self._enlarged[0]]
        options = (NONE, *images)
        if tuple(self.enlarge.options) != options:
            self.enlarge.options = options

    def show_enlarged(self, name: str) -> None:
        """One camera view large, in a floating panel that follows the timeline (``(none)``: closed)."""
        if self._enlarged is not None:
            self._enlarged[1].remove()
            self._enlarged = None
        last = self.last_view
        if name == NONE or last is None or name not in last.images:
            return
        panel = self.server.gui.add_panel()
        with panel.add_tab(name):
            image = self.server.gui.add_image(last.images[name], label=None, format="jpeg", jpeg_quality=85)
        panel.float(width=720)
        self._enlarged = (name, panel, image)

    # -- overlays and cameras -------------------------------------------------------------------------
    def set_layers(self, layers: OverlayLayers) -> None:
        self.studio.layers = layers
        self.renderer.submit(self.studio.frame)

    def set_cameras_shown(self, names: list[str]) -> None:
        self.studio.set_cameras_shown(names)
        self.renderer.submit(self.studio.frame)

    def _fill_camera_panel(self) -> None:
        names = tuple(c.name for c in self.studio.cameras()) or ("(none)",)
        h = self.cameras
        h.camera.options = names
        if h.camera.value not in names:
            h.camera.value = names[0]
        self.preview_camera.options = names
        if self.preview_camera.value not in names:
            shown = self.studio.cameras_shown
            self.preview_camera.value = shown[0] if shown else names[0]
        fill_shown(self.server.gui, h, self)
        self.select_camera(h.camera.value)

    def select_camera(self, name: str) -> None:
        if self.studio.current is None or name == "(none)":
            return
        try:
            cam = self.studio.camera(name)
        except KeyError:
            return
        fill_pose_fields(self.cameras, cam.T_world_cam)
        self.cameras.remove_view.visible = cam.is_virtual  # only a virtual view can be removed
        K = cam.K
        self.cameras.info.content = (
            f"**{md_text(cam.name)}** ({cam.kind}{', edited' if cam.edited else ''})"
            f" {cam.width}x{cam.height}, fx {K[0, 0]:.1f} fy {K[1, 1]:.1f}"
        )
        if self._gizmo is not None:
            self.show_gizmo(True)

    def set_camera_pose(self, name: str, T_world_cam: np.ndarray) -> None:
        self.act(lambda s: s.set_camera_pose(name, T_world_cam))

    def reset_camera(self, name: str) -> None:
        self.act(lambda s: s.reset_camera(name))
        self.select_camera(name)

    def set_convention(self, convention: str | None) -> None:
        """Read the episode's extrinsics one way (None: the probe's choice); saved in its sidecar."""
        self.act(lambda s: s.set_extrinsics_convention(convention))
        self.select_camera(self.cameras.camera.value)
        self._refresh_banner()

    def _refresh_banner(self) -> None:
        """The camera convention in use and how it was chosen; a warning banner with a one-click choice when
        the probe could not tell (the overlays are then likely far off)."""
        if self.studio.current is None:
            self.banner.visible = self.banner_choice.visible = False
            return
        state = self.studio.extrinsics_state()
        self.cameras.convention_info.content = f"In use: **{state.convention}** ({md_text(state.detail)})"
        shown = AUTO if state.source == "probe" else state.convention
        if self.cameras.convention.value != shown:
            self._editing_fields = True  # showing the state is not a choice
            try:
                self.cameras.convention.value = shown
            finally:
                self._editing_fields = False
        self.banner.content = (
            "**Check the camera convention.** The probe could not tell how this episode stores its camera"
            f" extrinsics and guessed **{state.convention}**; if the overlays are off, choose the other one below"
            f" (saved in its sidecar). Probe: {md_text(state.detail)}"
        )
        self.banner.visible = self.banner_choice.visible = state.doubtful

    def on_convention_field(self, convention: str | None) -> None:
        if not self._editing_fields:
            self.set_convention(convention)

    def show_gizmo(self, on: bool) -> None:
        """A transform gizmo at the selected camera; dragging it moves (and saves) that camera's pose."""
        if self._gizmo is not None:
            self._gizmo.remove()
            self._gizmo = None
        name = self.cameras.camera.value
        if not on or self.studio.current is None or name == "(none)":
            return
        from ..geometry import matrix_to_pose7_wxyz

        pose = matrix_to_pose7_wxyz(self.studio.camera(name).T_world_cam[None])[0]
        gizmo = self.server.scene.add_transform_controls(
            "/camera_gizmo", scale=0.15, position=tuple(pose[:3]), wxyz=tuple(pose[3:])
        )

        @gizmo.on_drag_end
        def _(_: Any) -> None:
            from ..geometry import pose7_wxyz_to_matrix

            T = pose7_wxyz_to_matrix(np.concatenate([gizmo.position, gizmo.wxyz])[None])[0]
            self.set_camera_pose(name, T)
            fill_pose_fields(self.cameras, T)

        self._gizmo = gizmo

    def new_view_from_viewport(self, name: str, client: viser.ClientHandle | None) -> None:
        """A virtual camera at the browser's current viewpoint (pose, vertical fov, the canvas aspect). The
        browser's camera then steps back along its view, so the new frustum is seen rather than covering the
        3D view, and the name field offers the next free name."""
        if client is None or not name or self.studio.current is None:
            return
        from ..geometry import pose7_wxyz_to_matrix

        if name in {c.name for c in self.studio.cameras()}:
            self._report(ValueError(f"a camera or view named {name!r} exists already; choose another name"))
            self.cameras.view_name.value = self._free_view_name()
            return
        cam = client.camera
        T = pose7_wxyz_to_matrix(np.concatenate([cam.position, cam.wxyz])[None])[0]  # viser: OpenCV axes
        width = 640
        height = max(2, round(width / max(cam.aspect, 1e-3)))
        f = 0.5 * height / np.tan(0.5 * cam.fov)
        K = np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])
        if self.act(lambda s: s.add_view(name, T_world_cam=T, K=K, width=width, height=height)) is None:
            return
        if name in self.cameras.camera.options:
            self.cameras.camera.value = name
        self.cameras.view_name.value = self._free_view_name()
        client.camera.position = np.asarray(cam.position) - 0.35 * T[:3, 2]  # OpenCV axes: +z looks ahead

    def _free_view_name(self) -> str:
        taken = {c.name for c in self.studio.cameras()} if self.studio.current is not None else set()
        return next(f"view_{k}" for k in range(1, len(taken) + 2) if f"view_{k}" not in taken)

    def remove_view(self, name: str) -> None:
        self.act(lambda s: s.remove_view(name))

    def _on_cameras(self) -> None:
        if self.scene is None or self.studio.current is None:
            return
        cameras = self.studio.cameras()
        if tuple(c.name for c in cameras) != tuple(self.cameras.camera.options):
            self._fill_camera_panel()  # a view was added or removed
        self.scene.set_camera_poses({c.name: c for c in cameras}, edited={c.name for c in cameras if c.edited})
        self._edited = {c.name for c in cameras if c.edited}
        self.renderer.submit(self.studio.frame)

    # -- the robot ------------------------------------------------------------------------------------
    def _on_robot(self, playback: Any) -> None:
        """A new arm solution: (re)build the robot's meshes when its model changed, show the reach."""
        with self.server.atomic():
            if self.robot_view is None or self.robot_view.scene is not playback.scene:
                if self.robot_view is not None:
                    self.robot_view.remove()
                self.robot_view = RobotView(self.server, playback.scene)
                self.robot_view.visible = bool(self.robot.show.value)
            fill_reach(self.robot, playback)
            self._refresh_marks()
            show_pose(self.robot.position, self.robot.rpy_deg, playback.scene.T_world_robotbase)
            if self.scene is not None:
                self.scene.set_robot_base(playback.scene.T_world_robotbase)
        if self._base_gizmo is not None:
            self.show_base_gizmo(True)
        self.renderer.submit(self.studio.frame)

    def _on_occlusion(self, report: Any) -> None:
        fill_occlusion(self.robot, report, threshold=self.studio.occlusion_threshold)
        self._refresh_marks()

    def show_robot(self, on: bool) -> None:
        if self.robot_view is not None:
            self.robot_view.visible = on

    def set_arm(self, arm: str) -> None:
        threading.Thread(target=lambda: self.act(lambda s: s.set_arm(arm)), name="arm-ik", daemon=True).start()

    def set_robot_base(self, T_world_robotbase: np.ndarray | None) -> threading.Thread:
        """Move the robot base (None: default placement); the arm IK is re-solved in a worker thread."""
        t = threading.Thread(
            target=lambda: self.act(lambda s: s.set_robot_base(T_world_robotbase)), name="arm-ik", daemon=True
        )
        t.start()
        return t

    def show_base_gizmo(self, on: bool) -> None:
        """A transform gizmo on the robot base; releasing it places the robot there (and re-solves the arm)."""
        if self._base_gizmo is not None:
            self._base_gizmo.remove()
            self._base_gizmo = None
        playback = self.studio.robot
        if not on or playback is None:
            return
        from ..geometry import matrix_to_pose7_wxyz, pose7_wxyz_to_matrix

        pose = matrix_to_pose7_wxyz(playback.scene.T_world_robotbase[None])[0]
        gizmo = self.server.scene.add_transform_controls(
            "/robot_base_gizmo", scale=0.3, position=tuple(pose[:3]), wxyz=tuple(pose[3:])
        )

        @gizmo.on_drag_end
        def _(_: Any) -> None:
            self.set_robot_base(pose7_wxyz_to_matrix(np.concatenate([gizmo.position, gizmo.wxyz])[None])[0])

        self._base_gizmo = gizmo

    def jump_next_unreachable(self) -> None:
        playback = self.studio.robot
        if playback is None:
            return
        bad = np.flatnonzero(~playback.arm.reachable)
        if len(bad):
            later = bad[bad > self.studio.frame]
            self.set_frame(int(later[0] if len(later) else bad[0]))

    # -- retargeting ----------------------------------------------------------------------------------
    def on_param_edit(self, name: str) -> None:
        """A field changed: re-solve this frame now and the episode in the background."""
        if self._editing_fields or self.studio.current is None:
            return
        try:
            params = params_from_fields(self.tuning, self.studio.params)
        except (TypeError, ValueError) as exc:
            self._report(exc)
            return
        self.apply_params(params, fill=False)

    def apply_params(self, params: RetargetParams, *, fill: bool = True, preset: str | None = None) -> None:
        """Use ``params`` (``preset``: the preset they are): the hand at this frame is updated at once (3D),
        the images and the episode solve follow in the background."""
        if self.studio.current is None:
            return
        if fill:
            self._editing_fields = True
            try:
                fill_fields(self.tuning, params)
            finally:
                self._editing_fields = False
        t0 = time.perf_counter()
        solution = self.studio.set_params(params, solve_episode=False, preset=preset)
        ep = self.studio.current
        if self.scene is not None:
            last = self.last_view
            if last is not None and last.frame == self.studio.frame:
                geometry = with_solution(last.geometry, models=ep.models, solution=solution)
            else:
                geometry = frame_geometry(ep.episode, self.studio.frame, models=ep.models, solution=solution)
            self.scene.update(geometry, robot_only=True)
        self.edit_latency = time.perf_counter() - t0
        # the camera images (their DexH13 overlay) and the whole-episode re-solve wait until the edits pause:
        # sent at once, they and the solver's worker (and the arm IK after it) took the CPU and the browser's
        # next 3D frames from the new hand, which is what the person tuning looks at
        if self._solve_timer is not None:
            self._solve_timer.cancel()
        self._solve_timer = threading.Timer(SOLVE_DELAY_S, self._guarded(self._after_edits), args=(None,))
        self._solve_timer.daemon = True
        self._solve_timer.start()

    def _after_edits(self, _: Any) -> None:
        self.renderer.submit(self.studio.frame)
        self.studio.start_episode_solve()

    def load_preset(self, name: str) -> None:
        from ..retarget.presets import load_preset

        self.apply_params(load_preset(name), preset=name)

    def save_preset(self, name: str) -> None:
        if not name:
            return
        try:
            path = self.studio.save_preset(name)
        except (ValueError, OSError) as exc:
            self._report(exc)
            return
        from ..retarget.presets import list_presets

        names = tuple(p.name for p in list_presets())
        self.tuning.preset.options = names
        self.tuning.preset.value = name
        self.tuning.status.content = f"Saved preset **{md_text(name)}** to {md_code(path)}"

    def _on_progress(self, progress: tuple[int, int]) -> None:
        done, total = progress
        now = time.perf_counter()
        # every change of the page costs a repaint; with software WebGL ten a second took the CPU the 3D view needs
        if done < total and now - self._progress_at < PROGRESS_PERIOD_S:
            return
        self._progress_at = now
        self.tuning.progress.value = 100.0 * done / max(total, 1)

    def _on_solved(self, handle: Any) -> None:
        if handle.error is not None:
            self.tuning.status.content = f"Episode solve failed: {md_text(handle.error)}"
        elif handle.cancelled:
            return
        else:
            self.tuning.progress.value = 100.0
            self.tuning.status.content = f"Episode solved in {handle.seconds:.2f} s (params `{handle.params_hash}`)"

    # -- review ---------------------------------------------------------------------------------------
    def set_status(self, status: str) -> None:
        self.act(lambda s: s.set_status(status))

    def flag_current(self) -> None:
        """Flag the frame shown (the Review tab's frame field, which follows the timeline)."""
        label = self.review.flag_label.value.strip() or "flag"
        frame = int(self.review.flag_frame.value)
        self.act(lambda s: s.flag_frame(frame, label=label))

    def _refresh_review(self) -> None:
        ep = self.studio.current
        if ep is None:
            fill_review(self.review, None)
        else:
            fill_review(self.review, self.studio.review(), title=ep.relative, task=ep.episode.instruction)
            self._refresh_marks()
        fill_episodes(self.episodes, self)

    # -- plumbing -------------------------------------------------------------------------------------
    def act(self, fn: Callable[[Studio], Any]) -> Any:
        """Run a studio action from a callback: errors are reported to the user, never raised into viser."""
        if self.studio.current is None:
            return None
        try:
            return fn(self.studio)
        except Exception as exc:  # noqa: BLE001 - the server keeps running
            self._report(exc)
            return None

    def _guarded(self, fn: Callable[[Any], Any]) -> Callable[[Any], Any]:
        """``fn`` for a studio event: an exception is reported to the user instead of lost in a worker."""

        def run(payload: Any) -> Any:
            try:
                return fn(payload)
            except Exception as exc:  # noqa: BLE001 - the server keeps running
                self._report(exc)
                return None

        return run

    def report_refused(self, message: str) -> None:
        """A client sent a value the server never offered (a crafted client: the page cannot): refused."""
        self.errors.append(message)
        print(f"refused: {message}", flush=True)
        for client in self.server.get_clients().values():
            client.add_notification("Refused", message, color="red", auto_close_seconds=10.0)

    def _report(self, exc: BaseException) -> None:
        if isinstance(exc, ReadOnlyError):  # an expected refusal (read-only folder), not a fault: no traceback
            self.errors.append(str(exc))
            print(f"refused: {exc}", flush=True)
            for client in self.server.get_clients().values():
                client.add_notification("Read-only folder", str(exc), color="yellow", auto_close_seconds=10.0)
            return
        text = f"{type(exc).__name__}: {exc}"
        self.errors.append(text)
        traceback.print_exception(exc)
        for client in self.server.get_clients().values():
            client.add_notification("Error", text, color="red", auto_close_seconds=10.0)

    def close(self) -> None:
        if self._solve_timer is not None:
            self._solve_timer.cancel()
        self.player.stop()
        self.renderer.submit(None)  # the painter's GL contexts are closed on the thread that made them
        self.renderer.flush(10.0)
        self.renderer.stop()
        self.studio.close()
