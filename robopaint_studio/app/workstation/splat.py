"""The room's aligned splat in the workstation's 3D view (viser's Gaussian splats, in the world frame: after
``S_world_splat``), so that virtual views are picked against the real room; toggled and capped by the splat
controls (:mod:`..panels.splat`)."""

from __future__ import annotations

import viser

from ...render.splat_plate import SplatPlates
from ...splat import SplatError, SplatScene, display_gaussians, find_splat_scene
from ..panels.splat import SplatHandles
from ..studio import LoadedEpisode
from ..text import md_text
from .core import WorkstationCore

__all__ = ["SPLAT_NODE", "SplatShowing"]

#: the splat's scene node (outside the episode's tree: the room outlives an episode of it)
SPLAT_NODE = "/room_splat"


class SplatShowing(WorkstationCore):
    """Finds the open episode's splat scene and shows it (see the module docstring)."""

    splat_controls: SplatHandles

    def _init_splat(self) -> None:
        #: the open episode's splat scene (None: it has none)
        self.splat_scene: SplatScene | None = None
        self._splat_plates: SplatPlates | None = None
        self._splat_node: viser.GaussianSplatHandle | None = None

    @property
    def splat_node(self) -> viser.GaussianSplatHandle | None:
        """The splat's node in the 3D scene (None: not shown)."""
        return self._splat_node

    def _on_episode_splat(self, ep: LoadedEpisode) -> None:
        try:
            self.splat_scene = find_splat_scene(ep.episode.path)
        except SplatError as exc:  # a bad scene file is said, the episode still opens
            self.splat_scene = None
            self._report(exc)
        # the same room (same file and alignment) keeps its loaded splat
        same = (self._splat_plates is not None and self.splat_scene is not None
                and self._splat_plates.identity == SplatPlates(self.splat_scene).identity)  # fmt: skip
        if not same:
            self._splat_plates = None if self.splat_scene is None else SplatPlates(self.splat_scene)
        self._refresh_splat()

    def show_splat(self, on: bool) -> None:
        self._refresh_splat()

    def set_splat_cap(self, max_gaussians: int) -> None:
        self._refresh_splat()

    def _refresh_splat(self) -> None:
        h = self.splat_controls
        if self._splat_node is not None:
            self._splat_node.remove()
            self._splat_node = None
        scene, plates = self.splat_scene, self._splat_plates
        h.show.disabled = h.cap.disabled = scene is None
        if scene is None or plates is None:
            h.status.content = ("No splat scene for this episode: a splat_scene.json in its folder or one above "
                                "it (`robopaint-studio align-splat`) puts the room here.")  # fmt: skip
            return
        S = scene.S_world_splat
        fit = "" if S.residual_rms_mm is None else f", aligned to {S.residual_rms_mm:.1f} mm RMS"
        name = md_text(scene.splat.name)
        if not h.show.value:
            h.status.content = f"Room splat **{name}** hidden{fit}."
            return
        try:
            shown = display_gaussians(plates.world_splat(), max_gaussians=max(1, int(h.cap.value)))
        except (OSError, SplatError) as exc:
            h.status.content = f"Room splat **{name}** not shown: {md_text(str(exc))}"
            return
        self._splat_node = self.server.scene.add_gaussian_splats(
            SPLAT_NODE, centers=shown.centers, covariances=shown.covariances, rgbs=shown.rgbs,
            opacities=shown.opacities,
        )  # fmt: skip
        h.status.content = f"Room splat **{name}**: {len(shown):,} of {shown.total:,} Gaussians shown{fit}."
