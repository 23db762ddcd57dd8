"""MP4s joined one after the other without re-encoding: their packets remuxed with PyAV into one file, each
source's timestamps shifted by the length of the sources before it, as LeRobot's ``concatenate_video_files``
does (it goes through ffmpeg's concat demuxer; the shift is the same).

A source of ``n`` frames at ``fps`` lasts exactly ``n / fps`` s, so source ``k`` starts at
``sum(n_j for j < k) / fps`` s: the ``from_timestamp`` of its episode in ``meta/episodes``, and its frame ``i``
has the presentation time ``from_timestamp + i / fps``. All sources must be of the same codec, frame size, time
base and codec parameters (SPS / PPS), which one export's settings guarantee; anything else is refused
(:class:`VideoConcatError` naming the file), because a stream copy cannot mix them.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path

import av
from av.video.stream import VideoStream

from robopaint_studio.atomic import atomic_path
from robopaint_studio.errors import RobopaintError

__all__ = ["VideoConcatError", "concat_mp4"]


class VideoConcatError(RobopaintError):
    """MP4s that cannot be joined by a stream copy (a different codec, size or time base, a wrong length)."""


def _video_stream(container: av.container.InputContainer, path: Path) -> VideoStream:
    if not container.streams.video:
        raise VideoConcatError(f"{path}: no video stream")
    return container.streams.video[0]


def _signature(stream: VideoStream) -> tuple[object, ...]:
    """What two streams must share to be joined by a stream copy."""
    cc = stream.codec_context
    return (cc.name, cc.width, cc.height, cc.format.name if cc.format else None, stream.time_base,
            bytes(cc.extradata or b""))  # fmt: skip


def concat_mp4(*, sources: Sequence[Path], out: Path, frame_counts: Sequence[int], fps: float) -> list[float]:
    """Join ``sources`` (MP4s of ``frame_counts`` frames at ``fps``) into ``out`` (MP4, atomically) by remuxing;
    returns each source's start time in ``out`` in seconds (see the module docstring)."""
    if not sources or len(sources) != len(frame_counts):
        raise ValueError(f"{out}: expected one frame count per source, got {len(frame_counts)} for {len(sources)}")
    frame_period = Fraction(1) / Fraction(fps).limit_denominator(1001)
    starts: list[float] = []
    with av.open(str(sources[0])) as first:
        template_stream = _video_stream(first, sources[0])
        signature = _signature(template_stream)
        time_base = template_stream.time_base
        if time_base is None:
            raise VideoConcatError(f"{sources[0]}: the video stream has no time base")
        with atomic_path(out) as tmp:
            # bitexact: no muxing date or library version in the file; faststart: the index first, as LeRobot
            options = {"movflags": "faststart", "fflags": "+bitexact"}
            with av.open(str(tmp), mode="w", format="mp4", options=options) as sink:
                out_stream = sink.add_stream_from_template(template=template_stream, opaque=True)
                out_stream.time_base = time_base  # the template's codec context has none
                offset = 0  # in ticks of time_base
                last_dts: int | None = None
                for path, n in zip(sources, frame_counts, strict=True):
                    length = Fraction(n) * frame_period / time_base
                    if length.denominator != 1:
                        raise VideoConcatError(f"{path}: {n} frames at {fps} fps is not a whole number of "
                                               f"ticks of the time base {time_base}")  # fmt: skip
                    starts.append(float(offset * time_base))
                    last_dts = _copy_packets(path, n, signature, int(length), offset, last_dts, out_stream, sink)
                    offset += int(length)
    return starts


def _copy_packets(
    path: Path,
    n: int,
    signature: tuple[object, ...],
    length: int,
    offset: int,
    last_dts: int | None,
    out_stream: object,
    sink: av.container.OutputContainer,
) -> int | None:
    """Mux the packets of ``path`` into ``sink`` shifted by ``offset`` ticks; checks it holds ``n`` frames that
    end at ``length`` ticks. Returns the last muxed dts."""
    count = 0
    end = 0
    with av.open(str(path)) as src:
        stream = _video_stream(src, path)
        if _signature(stream) != signature:
            raise VideoConcatError(f"{path}: codec, frame size, time base or codec parameters differ from the "
                                   "first video's; a stream copy cannot join them")  # fmt: skip
        for packet in src.demux(stream):
            if packet.dts is None:  # the demuxer's flush packet
                continue
            if packet.pts is None:
                raise VideoConcatError(f"{path}: a packet without a presentation time")
            end = max(end, packet.pts + (packet.duration or 0))
            packet.pts += offset
            packet.dts += offset
            if last_dts is not None and packet.dts <= last_dts:
                raise VideoConcatError(f"{path}: decoding times would not increase across the join")
            last_dts = packet.dts
            packet.stream = out_stream  # type: ignore[assignment]
            sink.mux(packet)
            count += 1
    if count != n:
        raise VideoConcatError(f"{path}: {count} frames, expected {n}")
    if end != length:
        raise VideoConcatError(f"{path}: lasts {end} ticks, expected {length} ({n} frames)")
    return last_dts
