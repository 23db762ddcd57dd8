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


#: encodes a few AV1 frames (the library alone, or through our VideoEncoder), then prints the calling thread's
#: scheduling policy, how many of the process's threads are real-time, and a child process's policy
_AV1_PROBE = """
import io, os, subprocess, sys
import av
import numpy as np
from robopaint_studio.cpus import realtime_threads
from robopaint_studio.video.encode import VideoEncoder

frames = [np.full((64, 64, 3), 40 * k, np.uint8) for k in range(5)]
buf = io.BytesIO()
if sys.argv[1] == "library":
    out = av.open(buf, "w", format="mp4")
    st = out.add_stream("libsvtav1", rate=30)
    st.width, st.height, st.pix_fmt = 64, 64, "yuv420p"
    for f in frames:
        for p in st.encode(av.VideoFrame.from_ndarray(f, format="rgb24")):
            out.mux(p)
    for p in st.encode():
        out.mux(p)
    out.close()
else:
    with VideoEncoder(buf, codec="av1", container="mp4", width=64, height=64, fps=30) as enc:
        for f in frames:
            enc.add(f)
child = subprocess.run([sys.executable, "-c", "import os; print(os.sched_getscheduler(0))"], capture_output=True,
                       text=True, check=True).stdout.strip()
print(os.sched_getscheduler(0), len(realtime_threads()), child)
"""


def _av1_probe(how: str) -> tuple[int, int, int]:
    env = {**os.environ, "SVT_LOG": "1"}
    out = subprocess.run([sys.executable, "-c", _AV1_PROBE, how], capture_output=True, text=True, timeout=120,
                         env=env, check=True).stdout  # fmt: skip
    policy, realtime, child = (int(v) for v in out.split()[-3:])
    return policy, realtime, child


def test_an_av1_encode_leaves_no_thread_or_child_real_time() -> None:
    """SVT-AV1 run as root switches the thread that opens it (and the threads and processes started after) to
    SCHED_FIFO 99: a served workstation's Chromium, and a test run's browsers, then starved the machine (CI hung).
    Our encoder puts every thread it made real-time back; measured in fresh processes, as the server runs it."""
    library = _av1_probe("library")
    print(f"SVT-AV1 alone (euid {os.geteuid()}): calling thread policy {library[0]}, {library[1]} real-time "
          f"threads, child {library[2]}")  # fmt: skip
    if library[0] != os.SCHED_FIFO:  # not root, or no CAP_SYS_NICE: nothing for the check below to catch here
        print("the library did not go real-time on this machine")
    policy, realtime, child = _av1_probe("ours")
    assert (policy, realtime, child) == (os.SCHED_OTHER, 0, os.SCHED_OTHER)
