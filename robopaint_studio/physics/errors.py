"""The physics check's own error (a :class:`~robopaint_studio.errors.RobopaintError`)."""

from __future__ import annotations

from robopaint_studio.errors import RobopaintError

__all__ = ["PhysicsCancelled", "PhysicsInputError"]


class PhysicsInputError(RobopaintError, ValueError):
    """An episode or parameter set the physics check cannot simulate (no object mesh, no hand, bad [physics])."""


class PhysicsCancelled(RobopaintError):
    """The physics replay was cancelled before its last frame."""
