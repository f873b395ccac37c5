"""How much of an ``.rrd`` file is a readable stream, found from its framing alone.

An ``.rrd`` file (rerun >= 0.23) is a 12-byte stream header (``RRF2``, the writer's
version, its options), then messages, each a 16-byte header (kind, u64 little-endian;
length, u64) and its payload: kind 1 a recording's store info, 2 an Arrow chunk, 3 a
blueprint activation, 0 the end (its payload the footer's manifest, then a 32-byte
trailer ending in ``RRF2FOOT``). Streams may follow one another.

A power cut, or a disk that loses what was not yet on it, leaves a file whose tail is
zeros (or whatever was in those blocks): rerun's reader takes every 16 zero bytes for
one more empty message, and a gigabyte of them takes it minutes and gigabytes of memory.
:func:`readable_extent` walks the message headers (a read of 16 bytes per message, none
of the payloads) up to the first one that cannot be a message, so the reader is handed
only the stream before it. A file that ends in its footer is whole and is not walked.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

STREAM_MAGIC = b"RRF2"
STREAM_HEADER_BYTES = 12
MESSAGE_HEADER_BYTES = 16
FOOTER_MAGIC = b"RRF2FOOT"
FOOTER_TRAILER_BYTES = 32  # manifest offset and length (u64 each), crc (u32), magic, version
KINDS = (0, 1, 2, 3)  # end, store info, Arrow chunk, blueprint activation
CUT = "cut short"  # the file ends inside a message (a copy cut, a process killed mid-write)


@dataclass(frozen=True)
class RrdExtent:
    """``end``: the bytes from the start that form whole messages; ``size``: the file's."""

    size: int
    end: int
    why: str = ""  # what stopped the walk before the end of the file

    @property
    def whole(self) -> bool:
        return self.end >= self.size


def readable_extent(path: str | Path) -> RrdExtent:
    """The readable extent of an .rrd file (see the module docstring)."""
    path = Path(path)
    size = path.stat().st_size
    with path.open("rb") as fh:
        if size >= STREAM_HEADER_BYTES + FOOTER_TRAILER_BYTES:
            fh.seek(size - FOOTER_TRAILER_BYTES)
            trailer = fh.read(FOOTER_TRAILER_BYTES)
            if trailer[20:28] == FOOTER_MAGIC:  # closed and whole
                return RrdExtent(size, size)
        off = 0
        while off < size:
            fh.seek(off)
            if fh.read(4) != STREAM_MAGIC:
                return RrdExtent(size, off, _zero_or_garbage(fh, off, "no stream header"))
            off += STREAM_HEADER_BYTES
            while True:
                fh.seek(off)
                head = fh.read(MESSAGE_HEADER_BYTES)
                if len(head) < MESSAGE_HEADER_BYTES:
                    return RrdExtent(size, off, "a message header cut short" if head else "")
                kind, length = struct.unpack("<QQ", head)
                if kind in KINDS and 0 < length and length > size - off - MESSAGE_HEADER_BYTES:
                    return RrdExtent(size, off, CUT)  # the file ends inside this message
                if kind not in KINDS or length > size - off - MESSAGE_HEADER_BYTES:
                    return RrdExtent(size, off, _zero_or_garbage(fh, off, "not a message"))
                if kind == 0 and length == 0:  # an empty end: a zero tail, or a stream's end
                    fh.seek(off + MESSAGE_HEADER_BYTES)
                    if fh.read(4) != STREAM_MAGIC:
                        return RrdExtent(size, off, _zero_or_garbage(fh, off, "not a message"))
                start, off = off, off + MESSAGE_HEADER_BYTES + length
                if kind == 0:
                    fh.seek(off)
                    trailer = fh.read(FOOTER_TRAILER_BYTES)
                    if trailer[20:28] == FOOTER_MAGIC:
                        off += FOOTER_TRAILER_BYTES
                    elif length:  # a manifest without its trailer: cut, then zeros or garbage
                        return RrdExtent(size, start, "an end message without its footer")
                    break
    return RrdExtent(size, min(off, size))


def _zero_or_garbage(fh, off: int, otherwise: str) -> str:
    """ "zero-filled" where the next bytes are zeros, else ``otherwise``."""
    fh.seek(off)
    sample = fh.read(1 << 16)
    return "zero-filled" if sample and not sample.strip(b"\0") else otherwise
