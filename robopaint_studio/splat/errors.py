"""The splat package's one error (a :class:`~robopaint_studio.errors.RobopaintError` and a ``ValueError``)."""

from __future__ import annotations

from robopaint_studio.errors import RobopaintError

__all__ = ["SplatError"]


class SplatError(RobopaintError, ValueError):
    """A splat file that cannot be read as one, or input the splat tools refuse (degenerate alignment points,
    a bad camera size): one line naming the file or the input and what was expected."""
