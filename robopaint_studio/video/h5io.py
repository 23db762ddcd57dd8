"""A seekable, readable file-like view over a 1-D uint8 byte array (an HDF5 dataset, a memmap, bytes)."""

from __future__ import annotations

import io
import os
from typing import Any, BinaryIO, Protocol

import numpy as np

#: Bytes fetched from the dataset per underlying read (aligned to HDF5 chunks when the dataset is chunked).
DEFAULT_BLOCK = 1 << 20


#: A seekable binary file the index and the demuxer read: an :class:`H5ByteReader` or any opened file.
SeekableReader = io.RawIOBase | BinaryIO


class ByteSource(Protocol):
    """A 1-D uint8 byte array sliced in blocks: an ``h5py.Dataset``, a ``np.ndarray`` / memmap, bytes."""

    def __len__(self) -> int: ...

    def __getitem__(self, key: slice, /) -> Any: ...


def _byte_len(source: ByteSource) -> int:
    shape = getattr(source, "shape", None)
    if shape is not None:
        if len(shape) != 1:
            raise ValueError(f"expected a 1-D uint8 byte array, got shape {shape}")
        return int(shape[0])
    return len(source)


class H5ByteReader(io.RawIOBase):
    """Read-only, seekable file view over ``source[start:start+length]``, optionally preceded by ``prefix``.

    ``source`` is anything 1-D and sliceable that yields uint8 (``h5py.Dataset``, ``np.ndarray``/memmap,
    bytes).  Data is fetched in blocks (one block cached), never the whole payload.  Suitable for
    ``av.open(reader, format=...)``.
    """

    def __init__(
        self,
        source: ByteSource,
        start: int = 0,
        length: int | None = None,
        *,
        prefix: bytes = b"",
        block_size: int = DEFAULT_BLOCK,
    ) -> None:
        super().__init__()
        if isinstance(source, bytes | bytearray | memoryview):
            source = np.frombuffer(source, dtype=np.uint8)
        dtype = getattr(source, "dtype", np.dtype(np.uint8))
        if np.dtype(dtype).itemsize != 1:
            raise ValueError(f"expected a 1-D uint8 byte array, got dtype {dtype}")
        total = _byte_len(source)
        if not 0 <= start <= total:
            raise ValueError(f"start {start} outside the payload of {total} bytes")
        avail = total - start
        self._src = source
        self._start = int(start)
        self._len = avail if length is None else max(0, min(int(length), avail))
        self._prefix = bytes(prefix)
        self._pos = 0
        chunks = getattr(source, "chunks", None)
        if chunks:
            c = int(chunks[0])
            block_size = max(c, (block_size // c) * c)
        self._block = int(block_size)
        self._cache_off = -1
        self._cache = b""

    # -- io.RawIOBase -------------------------------------------------------------------------------
    @property
    def size(self) -> int:
        """Length of the view in bytes (prefix included)."""
        return len(self._prefix) + self._len

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def tell(self) -> int:
        return self._pos

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        if whence == os.SEEK_SET:
            pos = offset
        elif whence == os.SEEK_CUR:
            pos = self._pos + offset
        elif whence == os.SEEK_END:
            pos = self.size + offset
        else:
            raise ValueError(f"invalid whence {whence}")
        if pos < 0:
            raise OSError(f"negative seek position {pos}")
        self._pos = int(pos)
        return self._pos

    def readinto(self, b: Any) -> int:
        mv = memoryview(b).cast("B")
        want = min(len(mv), self.size - self._pos)
        if want <= 0:
            return 0
        done = 0
        np_pre = len(self._prefix)
        if self._pos < np_pre:
            n = min(want, np_pre - self._pos)
            mv[:n] = self._prefix[self._pos : self._pos + n]
            done = n
        while done < want:
            off = self._pos + done - np_pre  # offset inside the ranged view
            blk = (off // self._block) * self._block
            if blk != self._cache_off:
                hi = min(blk + self._block, self._len)
                self._cache = np.asarray(self._src[self._start + blk : self._start + hi], dtype=np.uint8).tobytes()
                self._cache_off = blk
            i = off - blk
            n = min(want - done, len(self._cache) - i)
            if n <= 0:
                break
            mv[done : done + n] = self._cache[i : i + n]
            done += n
        self._pos += done
        return done

    def read_at(self, offset: int, n: int) -> bytes:
        """``n`` bytes at ``offset`` (the file position is restored)."""
        keep = self._pos
        try:
            self.seek(offset)
            return self.read(n) or b""
        finally:
            self._pos = keep

    def close(self) -> None:
        self._cache = b""
        super().close()
