"""The one exception type of the video package."""

from __future__ import annotations

from ..errors import RobopaintError


class VideoError(RobopaintError):
    """A video payload could not be read, indexed or decoded as expected.

    Messages say what was expected; callers add file/HDF5-path context (or pass ``label=`` to
    :class:`~robopaint_studio.video.stream.VideoStream`, which prefixes it).
    """
