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

import numpy as np
import viser

from ...render.background_choice import BACKGROUNDS
from ..offered import Choice
from ..panels.cameras import build_cameras
from ..panels.episodes import build_episodes
from ..panels.physics import build_physics, build_physics_plot, clear_physics_plot, fill_physics_job
from ..panels.review import build_review, fill_anomalies
from ..panels.robot import build_robot, fill_occlusion
from ..panels.splat import build_splat
from ..panels.timeline import build_timeline, set_slider_marks
from ..panels.tuning import build_tuning, fill_fields, fill_plots
from ..player import Player
from ..renderer import LatestWorker
from ..scene import EpisodeScene, ObjectGhost
from ..studio import LoadedEpisode, Studio
from ..text import md_text
from .cameras import CameraEditing
from .export import ExportRunning
from .frames import NONE, FrameRendering
from .physics import PhysicsChecking
from .robot import RobotPlacement
from .splat import SplatShowing
from .tuning import ParameterTuning

__all__ = ["KEY_HTML", "Workstation", "read_only_banner"]

#: the 3D scene's colours (scene.py): what is measured (the glove) and what is computed (the DexH13)
KEY_HTML = """<div style="font-size: 0.85em; line-height: 1.6">
<b>In the 3D view</b> (each hand is labelled at its wrist)<br>
<b>glove</b>: the human hand as measured: opaque boxes, gold skeleton<br>
<b>DexH13</b>: the retargeted robot hand: see-through boxes, pink skeleton<br>
<span style="color:#3cc86e">&#9632;</span> objects at their tracked pose;
<span style="color:#9a5ae6">&#9632;</span> the object where the physics check simulates it (Physics tab);
<span style="color:#96704b">&#9632;</span> table<br>
<span style="color:#282828">&#9632;</span> colour camera; <span style="color:#285aa0">&#9632;</span> RGB-D camera;
<span style="color:#e67814">&#9632;</span> virtual view (labelled; "(edited)": its pose was changed here)<br>
taxels coloured by force; red arrows: per-pad force; white lines: glove-to-DexH13 taxel pairs
</div>"""


def read_only_banner(reason: str) -> str:
    """The banner of a folder served read-only: why, what works, and how to review it."""
    return (
        f"**Read-only folder: nothing can be saved here.** {md_text(reason)}. The episodes can be browsed and"
        " played, but review decisions, tags, notes, flags, camera and robot edits and recordings cannot be saved."
        " To review this folder, serve it with `--state-dir DIR`: a writable folder elsewhere that keeps the review"
        " store, the sidecars and the GUI's outputs (the data folder is then only read)."
    )


class Workstation(PhysicsChecking, RobotPlacement, CameraEditing, ParameterTuning, FrameRendering, ExportRunning,
                  SplatShowing):
    """The GUI of one :class:`Studio` on ``server``. ``initial``: an episode (path under the folder) to open
    at start (in the background). Public attributes hold the panels' handles (viser style).

    Each panel is given the actions it calls (its ``*Actions`` protocol, which this class satisfies); what
    they do lives in one module per concept: :mod:`.timeline`, :mod:`.frames`, :mod:`.cameras`,
    :mod:`.robot`, :mod:`.tuning`, :mod:`.physics`, :mod:`.episodes`, :mod:`.review`, :mod:`.export`. This module
    lays out the page and routes the studio's events."""

    def __init__(self, server: viser.ViserServer, studio: Studio, *, initial: str | None = None) -> None:
        self.server = server
        self.studio = studio
        self.scene: EpisodeScene | None = None
        self.player = Player(studio, set_frame=self.set_frame, on_stopped=self.on_player_stopped)
        self.last_view = None
        self.errors = []
        self._editing_fields = False
        self._init_tuning()
        self._init_episodes()
        self._init_export()
        self._init_cameras()
        self._init_robot()
        self._init_rendering()
        self._init_physics()
        self._init_splat()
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
            self.episodes = build_episodes(gui, self)
        with tabs.add_tab("Review"):
            self.review = build_review(gui, self)
        with tabs.add_tab("Tuning"):
            self.tuning = build_tuning(gui, self)
        with tabs.add_tab("Physics"):
            self.physics = build_physics(gui, self)
        with tabs.add_tab("Cameras"):
            self.cameras = build_cameras(gui, self)
            with gui.add_folder("Room splat (3DGS)"):
                self.splat_controls = build_splat(gui, self)
        with tabs.add_tab("Robot"):
            self.robot = build_robot(gui, self)
        self.views_panel = gui.add_panel()
        with self.views_panel.add_tab("Timeline"):
            self.timeline = build_timeline(gui, self)
            with gui.add_folder("Physics check"):
                self.physics_plot = build_physics_plot(gui)
            with gui.add_folder("Painted preview"):
                self.preview_on = gui.add_checkbox("Show painted preview", initial_value=True)
                self.preview_camera = Choice(gui.add_dropdown("Preview camera", ("(none)",), initial_value="(none)"),
                                             on_refused=self.report_refused)
                self.preview_background = Choice(gui.add_dropdown("Preview background", BACKGROUNDS,
                                                                  initial_value="auto"),
                                                 on_refused=self.report_refused)  # fmt: skip
                self.preview_image = gui.add_image(np.zeros((2, 2, 3), np.uint8), label="painted", format="jpeg")
                self.preview_status = gui.add_markdown("The robot is painted once the arm is solved.")
            self.views_folder = gui.add_folder("Camera views")
            with self.views_folder:
                self.enlarge = Choice(gui.add_dropdown("Enlarge", (NONE,), initial_value=NONE),
                                      on_refused=self.report_refused)
        with self.views_panel.add_tab("3D key"):
            self.key = gui.add_html(KEY_HTML)
        self.enlarge.on_update(lambda _: self.show_enlarged(self.enlarge.value))
        self.preview_on.on_update(lambda _: self.renderer.submit(self.studio.frame))
        self.preview_camera.on_update(lambda _: self.renderer.submit(self.studio.frame))
        self.preview_background.on_update(lambda _: self.renderer.submit(self.studio.frame))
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
        studio.on("catalog", guard(lambda _: self.refresh_episode_list()))
        studio.on("params", guard(lambda _: self._refresh_physics()))
        studio.on("physics_progress", guard(self._on_physics_progress))
        studio.on("physics", guard(self._on_physics))
        threading.Thread(target=self._scan_catalog, name="catalog", daemon=True).start()
        if initial is not None:
            self.open_episode_async(initial)

    def _on_episode(self, ep: LoadedEpisode) -> None:
        self.player.stop()
        with self.server.atomic():
            if self.scene is not None:
                self.scene.remove()
            if self.robot_view is not None:
                self.robot_view.remove()
                self.robot_view = None
            self.robot.reach.content = "The arm is solved once the episode is retargeted."
            set_slider_marks(self.timeline.frame, None)
            self.scene = EpisodeScene(self.server, episode=ep.episode, models=ep.models)
            self.ghost = ObjectGhost(self.server.scene, root=self.scene.root_name, models=ep.models,
                                     visible=bool(self.physics.ghost.value))  # fmt: skip
            fill_physics_job(self.physics, None)
            self._refresh_physics()
            clear_physics_plot(self.physics_plot)
            self._aim_viewports(self.scene.T_world_table)
            t = self.timeline
            t.frame.max = max(1, ep.n_frames - 1)
            # viser's ``value`` setter is not next to its getter, so mypy takes it as read-only
            t.frame.value = 0  # type: ignore[misc]
            self._editing_fields = True
            try:
                fill_fields(self.tuning, self.studio.params)
            finally:
                self._editing_fields = False
            if ep.preset in self.tuning.preset.options:
                self.tuning.preset.value = ep.preset
            self._fill_camera_panel()
            self.refresh_episode_list()
            fill_anomalies(self.review, ep.anomalies)
            self._refresh_banner()
            fill_occlusion(self.robot, None, threshold=self.studio.occlusion_threshold)
            self._refresh_review()
        self._on_episode_splat(ep)  # outside the atomic block: a capture takes a second or two to load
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

    def close(self) -> None:
        if self._solve_timer is not None:
            self._solve_timer.cancel()
        self.player.stop()
        self.renderer.submit(None)  # the painter's GL contexts are closed on the thread that made them
        self.renderer.flush(10.0)
        self.renderer.stop()
        self.studio.close()
