"""Images logged as JPEG ``EncodedImage`` per observation frame: the hook painted renders use, and the fallback
for a camera whose video cannot be stream-copied into an MP4."""

from __future__ import annotations

from collections.abc import Iterable

import cv2
import numpy as np
import rerun as rr

from ._columns import frame_column, time_column

__all__ = ["log_image_frames"]


def log_image_frames(
    rec: rr.RecordingStream,
    entity: str,
    images: Iterable[np.ndarray],
    *,
    frames: Iterable[int],
    times_us: Iterable[int],
    jpeg_quality: int = 80,
    chunk: int = 32,
) -> int:
    """Log (H, W, 3) uint8 RGB images as JPEG ``EncodedImage`` at observation ``frames`` / ``times_us``.

    ``images`` is consumed lazily (an iterator of an (n, H, W, 3) stream is fine): at most ``chunk`` encoded
    JPEGs are held at a time. Returns the number of images logged. This is the hook painted renders use:
    ``log_image_frames(rec, "world/cameras/RGB_Camera0/painted", renders, frames=..., times_us=...)``.
    """
    blobs: list[bytes] = []
    idx: list[int] = []
    n = 0
    frames = list(frames)
    times = list(times_us)

    def flush() -> None:
        if not blobs:
            return
        rec.send_columns(
            entity,
            indexes=[
                frame_column(np.asarray([frames[i] for i in idx])),
                time_column(np.asarray([times[i] for i in idx])),
            ],
            columns=rr.EncodedImage.columns(blob=blobs, media_type=["image/jpeg"] * len(blobs)),
        )
        blobs.clear()
        idx.clear()

    for i, img in enumerate(images):
        if i >= len(frames):
            raise ValueError(f"more images than frames ({len(frames)}) for {entity}")
        ok, enc = cv2.imencode(".jpg", cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2BGR),
                               [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])  # fmt: skip
        if not ok:
            raise ValueError(f"JPEG encoding failed for {entity} frame {frames[i]}")
        blobs.append(enc.tobytes())
        idx.append(i)
        n += 1
        if len(blobs) >= chunk:
            flush()
    flush()
    return n
