"""The retargeting's own errors (both :class:`~robopaint_studio.errors.RobopaintError`)."""

from __future__ import annotations

from robopaint_studio.errors import RobopaintError

__all__ = ["RetargetCancelled", "RetargetInputError"]


class RetargetInputError(RobopaintError, ValueError):
    """Bad input to the retargeting (unknown preset, bad parameter, output path = input path, ...): one line."""


class RetargetCancelled(RobopaintError):
    """The retargeting was cancelled before every frame was solved."""
