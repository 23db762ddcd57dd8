"""A process kept to a CPU budget (a batch's task) encodes and decodes video without a thread per core: the
budget is read from the environment that :func:`keep_to_cpus` sets, by a fresh process as a Ray worker is."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from robopaint_studio.cpus import CPUS_ENV, cpu_budget

#: encodes a real H.264 MP4 and decodes it back, and prints the most OS threads the process had meanwhile
_PROBE = """
import io, sys
import numpy as np
from robopaint_studio.cpus import keep_to_cpus
from robopaint_studio.video import VideoStream
from robopaint_studio.video.encode import VideoEncoder

def threads():
    return int(next(l for l in open("/proc/self/status") if l.startswith("Threads:")).split()[1])

if sys.argv[1] == "budget":
    keep_to_cpus(1)
before, most = threads(), 0
buf = io.BytesIO()
rng = np.random.default_rng(0)
with VideoEncoder(buf, codec="h264", container="mp4", width=320, height=240, fps=30) as enc:
    for _ in range(40):
        enc.add(rng.integers(0, 255, (240, 320, 3), dtype=np.uint8))
        most = max(most, threads())
stream = VideoStream(np.frombuffer(buf.getvalue(), dtype=np.uint8), index_cache=False)
for k in range(0, 40, 3):
    stream.frame(k)
    most = max(most, threads())
print(before, most)
"""


def _threads_while_coding(mode: str) -> tuple[int, int]:
    env = {k: v for k, v in os.environ.items() if k != CPUS_ENV}
    out = subprocess.run([sys.executable, "-c", _PROBE, mode], capture_output=True, text=True, env=env, check=True)
    before, most = out.stdout.split()
    return int(before), int(most)


def test_the_budget_is_read_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(CPUS_ENV, raising=False)
    assert cpu_budget() is None
    for value, expected in (("2", 2), ("0", None), ("many", None), ("", None)):
        monkeypatch.setenv(CPUS_ENV, value)
        assert cpu_budget() == expected, value


def test_a_process_kept_to_one_cpu_starts_no_codec_threads() -> None:
    before, most = _threads_while_coding("budget")
    assert most == before, (before, most)
    if (os.cpu_count() or 1) >= 2:  # where FFmpeg and x264 have cores to thread over, unbudgeted they do
        before, most = _threads_while_coding("free")
        assert most > before, (before, most)
