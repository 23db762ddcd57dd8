"""The command line's progress: one bar per stage on a terminal (tqdm), plain lines anywhere else.

tqdm knows whether its output is a terminal; a log file, a pipe or CI gets no ``\\r`` redraws from us: with
stderr not a terminal, each stage is one line when it ends (``solve right hand: 150/150 (100%) in 3.2 s``); a
command that finishes items one by one (``check``) also writes one line per item (:meth:`ProgressBar.item`).
"""

from __future__ import annotations

import os
import sys
import time
from types import TracebackType
from typing import TextIO

from tqdm import tqdm

__all__ = ["ProgressBar", "is_terminal"]


def is_terminal(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


def _known_width(stream: TextIO) -> bool:
    """Whether the terminal says its size (a pseudo-terminal may say 0 x 0: tqdm then draws nothing)."""
    try:
        return os.get_terminal_size(stream.fileno()).columns > 0
    except (AttributeError, ValueError, OSError):
        return False


class ProgressBar:
    """The progress callback ``bar(stage, done, total)`` the library functions take, for a command's stages.

    A new ``stage`` ends the previous one. On a terminal (``stream``, default stderr) each stage is a tqdm bar
    redrawn in place and left on its own line; elsewhere each stage is one plain line when it ends (a new
    stage, :meth:`finish`, or the end of a ``with`` block).
    """

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.interactive = is_terminal(self.stream)
        self._stage: str | None = None
        self._bar: tqdm | None = None
        self._done = self._total = 0
        self._started = 0.0

    def __call__(self, stage: str, done: int, total: int) -> None:
        if stage != self._stage:
            self.finish()
            self._stage, self._started = stage, time.perf_counter()
            if self.interactive:
                # follows the window's size; 80 x 24 where the terminal does not say (tqdm hides a bar below
                # a screen of 0 lines)
                size = {"dynamic_ncols": True} if _known_width(self.stream) else {"ncols": 80, "nrows": 24}
                self._bar = tqdm(total=max(total, 0), desc=stage, file=self.stream, leave=True, **size)
        self._done, self._total = done, total
        bar = self._bar
        if bar is not None:
            if bar.total != max(total, 0):
                bar.total = max(total, 0)
            bar.update(min(max(done, 0), bar.total) - bar.n)

    def item(self, line: str) -> None:
        """One finished item's line (an episode checked): above the bar on a terminal, plain elsewhere."""
        if self._bar is not None:
            self._bar.write(line, file=self.stream)
        else:
            self.stream.write(line + "\n")
            self.stream.flush()

    def finish(self) -> None:
        """End the current stage (its bar stays on screen; off a terminal its one line is written)."""
        if self._stage is None:
            return
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        else:
            frac = 1.0 if self._total <= 0 else min(max(self._done / self._total, 0.0), 1.0)
            seconds = time.perf_counter() - self._started
            self.stream.write(f"{self._stage}: {self._done}/{self._total} ({frac:.0%}) in {seconds:.1f} s\n")
            self.stream.flush()
        self._stage = None

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.finish()
