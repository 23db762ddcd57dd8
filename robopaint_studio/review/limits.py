"""What the review store accepts: text lengths, tags per episode, frame indices and user names.

A page (or a crafted client) can send any length, and every change is kept for ever in the history, so every
text is bounded here before anything is written.
"""

from __future__ import annotations

import operator

__all__ = ["MAX_TAGS", "TEXT_LIMITS", "check_frame", "check_text", "check_user"]

#: the longest text kept per field, in characters: a page (or a crafted client) can send any length, and
#: every change is kept for ever in the history
TEXT_LIMITS: dict[str, int] = {"tag": 64, "label": 128, "note": 2_000, "notes": 20_000, "user": 64, "preset": 128,
                               "kind": 64, "detail": 1_000, "error": 20_000}  # fmt: skip
#: most tags one episode may carry
MAX_TAGS = 100


def check_text(name: str, value: str, *, empty: bool, strip: bool = True) -> str:
    """``value`` (surrounding blanks stripped unless not ``strip``) when it is a str within
    ``TEXT_LIMITS[name]`` characters (and non-empty unless ``empty``); else TypeError / ValueError naming it."""
    if not isinstance(value, str):
        raise TypeError(f"{name}: expected a str, got {type(value).__name__}")
    text = value.strip() if strip else value
    if not empty and not text:
        raise ValueError(f"{name}: expected a non-empty string")
    limit = TEXT_LIMITS[name]
    if len(text) > limit:
        raise ValueError(f"{name}: {len(text)} characters, at most {limit} are kept")
    return text


def check_user(user: str) -> str:
    """``user`` when it is a non-empty user name within its limit; else ValueError."""
    if not isinstance(user, str) or not user.strip():
        raise ValueError(f"user: expected a non-empty user name, got {str(user)[:80]!r}")
    check_text("user", user, empty=False, strip=False)
    return user


def check_frame(frame: int) -> int:
    """``frame`` as an int when it is a non-negative int or numpy integer (not a bool); else ValueError."""
    try:
        index = operator.index(frame)  # int or numpy integer
    except TypeError:
        index = -1
    if isinstance(frame, bool) or index < 0:
        raise ValueError(f"frame {frame!r}: expected a non-negative int (observation frame index)")
    return index
