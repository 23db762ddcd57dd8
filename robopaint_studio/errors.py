"""The one base of every error this package raises on purpose.

Bad input (a damaged file, a wrong option), a request that cannot be met (an output that cannot be written, a
read-only store) and a cancelled job are all :class:`RobopaintError`: a caller catches that one type to tell
them from bugs, and the command line prints any of them as one line (``error: ...``, exit 2) instead of a
traceback. The specific errors (``EpisodeError``, ``VideoError``, ``ReviewStoreError``, ``OutputError``, ...)
stay where their modules define them, under this base; those that were a ``ValueError`` or ``RuntimeError`` still
are.
"""

from __future__ import annotations

__all__ = ["RobopaintError"]


class RobopaintError(Exception):
    """Something this package refuses or cannot do, said in one line a person can act on."""
