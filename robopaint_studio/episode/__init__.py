"""Episode I/O: lazy DF-2 / DF-2R reading, layout probing, clocks, conventions and validation."""

from .clock import Alignment, align_nearest
from .conventions import DepthUnit, ExtrinsicsConvention, ExtrinsicsProbe, probe_extrinsics
from .errors import Anomaly, EpisodeError
from .reader import Camera, Episode, Hand, ObjectTrack, open_episode
from .tactile import PadFrames, PadLayout, TactileLayout

__all__ = [
    "Alignment",
    "Anomaly",
    "Camera",
    "DepthUnit",
    "Episode",
    "EpisodeError",
    "ExtrinsicsConvention",
    "ExtrinsicsProbe",
    "Hand",
    "ObjectTrack",
    "PadFrames",
    "PadLayout",
    "TactileLayout",
    "align_nearest",
    "open_episode",
    "probe_extrinsics",
]
