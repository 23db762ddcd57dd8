"""Episode I/O: lazy DF-2 / DF-2R reading, layout probing, clocks, conventions and validation.

:func:`open_episode` gives an :class:`Episode`: its :class:`Hand` and :class:`ObjectTrack` tracks, its
:class:`CameraStream` video streams (each with its :class:`~robopaint_studio.camera.Camera`), clocks and metadata.
:func:`write_df2r_file` writes a DF-2R file (robot hands, :class:`RobotHandRecord`) over a source episode.
"""

from .clock import Alignment, align_nearest
from .conventions import DepthUnit, ExtrinsicsConvention, ExtrinsicsProbe, probe_extrinsics
from .df2r_writer import METRICS_GROUP, RobotHandRecord, write_df2r_file
from .errors import Anomaly, EpisodeError
from .reader import Episode, open_episode
from .source import Frames, Read
from .streams import CameraStream
from .table import estimate_table_pose
from .tactile import PadFrames, PadLayout, TactileLayout
from .tracks import Hand, ObjectTrack

__all__ = [
    "estimate_table_pose",
    "METRICS_GROUP",
    "Alignment",
    "Anomaly",
    "CameraStream",
    "DepthUnit",
    "Episode",
    "EpisodeError",
    "ExtrinsicsConvention",
    "ExtrinsicsProbe",
    "Frames",
    "Hand",
    "ObjectTrack",
    "PadFrames",
    "PadLayout",
    "Read",
    "RobotHandRecord",
    "TactileLayout",
    "align_nearest",
    "open_episode",
    "probe_extrinsics",
    "write_df2r_file",
]
