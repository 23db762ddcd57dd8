"""The Rerun blueprint of an episode log: a camera grid, the 3D scene and the time series.

:func:`episode_blueprint` builds it for the episode's camera entities; ``layouts/make_blueprint.py`` saves the
one for the DF-2 rig as ``layouts/episode.rbl`` (open it beside any of our ``.rrd`` files:
``rerun episode.rrd layouts/episode.rbl``; same application id). Entity paths are those of
:mod:`.rerun_log` (``/world/cameras/<camera>``, ``/series/...``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import rerun.blueprint as rrb

__all__ = ["APPLICATION_ID", "DEFAULT_RIG_CAMERAS", "LAYOUT_RBL", "camera_entity", "episode_blueprint"]

#: Rerun application id of every recording and blueprint this package writes.
APPLICATION_ID = "robopaint_studio"

#: The blueprint kept in the repository (``layouts/episode.rbl``).
LAYOUT_RBL = Path(__file__).resolve().parents[2] / "layouts" / "episode.rbl"

#: Camera streams of the DF-2 capture rig (11 RGB cameras and 3 RGB-D colour streams), as ``CameraStream.name``.
DEFAULT_RIG_CAMERAS: tuple[str, ...] = (
    *(f"RGB_Camera{i}" for i in (0, 1, 2, 4, 6, 7, 8, 9, 11, 12, 14)),
    *(f"RGBD_{i}/color" for i in range(3)),
)


def camera_entity(name: str) -> str:
    """Entity path of camera ``name`` (``RGBD_0/color`` -> ``world/cameras/RGBD_0/color``)."""
    return f"world/cameras/{name}"


def episode_blueprint(
    cameras: Sequence[str] = DEFAULT_RIG_CAMERAS, *, sides: Sequence[str] = ("right", "left"), retarget: bool = True
) -> rrb.Blueprint:
    """Camera grid (left), 3D scene over the glove / tactile / retargeting series (right).

    ``cameras``: camera names (``CameraStream.name``) in grid order; RGB-D stereo eyes are best left out (they
    stay reachable in the entity tree). ``retarget``: include the retargeting series pane (False for a
    recording logged without a solution, where it would be an empty pane).
    """
    cols = max(1, math.ceil(math.sqrt(len(cameras))))
    grid = rrb.Grid(
        *[rrb.Spatial2DView(origin=camera_entity(c), name=c) for c in cameras],
        grid_columns=cols,
        name="cameras",
    )
    plots = [
        rrb.TimeSeriesView(origin="series/glove", name="glove joints (rad)"),
        rrb.TimeSeriesView(origin="series/tactile", name="tactile pad totals (N)"),
    ]
    if retarget:
        plots.append(rrb.TimeSeriesView(origin="series/retarget", name="retargeting"))
    series = rrb.Vertical(*plots, name="series")
    right = rrb.Vertical(rrb.Spatial3DView(origin="world", name="scene"), series, row_shares=[3, 2])
    return rrb.Blueprint(
        rrb.Horizontal(grid, right, column_shares=[3, 2]),
        rrb.TimePanel(timeline="frame"),
        collapse_panels=False,
    )
