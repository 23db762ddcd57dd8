"""LeRobot dataset export (v3.0 default, v2.1 for openpi) written with pyarrow + PyAV, resumable.

See :mod:`robopaint_studio.export.lerobot` for the writer and the on-disk layouts,
:mod:`robopaint_studio.export.features` for the state / action layout, :mod:`robopaint_studio.export.stats` for the
normalisation statistics and :mod:`robopaint_studio.export.manifest` for the resume manifest.
"""

from __future__ import annotations

from .features import HandArrays, state_action, state_names
from .lerobot import CODEBASE_VERSIONS, EpisodeData, ExportResult, LeRobotWriter
from .manifest import Manifest, ManifestEntry

__all__ = [
    "CODEBASE_VERSIONS",
    "EpisodeData",
    "ExportResult",
    "HandArrays",
    "LeRobotWriter",
    "Manifest",
    "ManifestEntry",
    "state_action",
    "state_names",
]
