# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The intact part of an MCAP file, read front to back without its summary.

A recording killed with SIGKILL (or stopped by a full disk) leaves an MCAP file without its summary and
footer, possibly ending inside a chunk; a damaged file may fail a chunk's CRC or decompression. The
:class:`IntactReader` walks the records with the ``mcap`` library's :class:`~mcap.stream_reader.StreamReader`
(chunks emitted whole and checked: CRC, decompression, an uncompressed chunk's size), reads no further than
the first record that is incomplete or fails its check, and says where it stopped (:class:`Stop`: the byte
offset where that record starts, the file size, the reason). Every message of a complete chunk before that
point is yielded, with its channel, in file order.
"""
from __future__ import annotations

import dataclasses
import os

from mcap.exceptions import EndOfFile
from mcap.records import Channel, Chunk, Header, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk


class BagError(ValueError):
    """An MCAP file with nothing readable (not an MCAP file, no channel before the damage)."""


@dataclasses.dataclass(frozen=True)
class Stop:
    """Where an MCAP file stops being readable: ``offset`` (bytes) is where the first bad record starts."""

    offset: int
    size: int
    reason: str
    truncated: bool  # the file ends inside that record (or right after the last complete one)

    def __str__(self):
        return f"unreadable from byte {self.offset} of {self.size}: {self.reason}"


class _ExactReads:
    """A file whose short read (the file ends inside a record) raises EndOfFile instead of returning less."""

    def __init__(self, f):
        self._f = f

    def read(self, n=-1):
        data = self._f.read(n)
        if n is not None and 0 <= n != len(data):
            raise EndOfFile(f"the file ends at byte {self._f.tell()}, {n - len(data)} bytes short of the record")
        return data

    def tell(self):
        return self._f.tell()


def _check_chunk(chunk: Chunk):
    """The chunk's records (CRC and decompression checked; an uncompressed chunk must hold its size)."""
    if not chunk.compression and len(chunk.data) != chunk.uncompressed_size:
        raise ValueError(f"uncompressed chunk holds {len(chunk.data)} of its {chunk.uncompressed_size} bytes")
    return breakup_chunk(chunk, validate_crc=True)


class IntactReader:
    """Reads an MCAP file's intact records (see the module docstring); after :meth:`messages` has run,
    ``stop`` is None for a complete, finalised file (footer reached) and otherwise says where and why
    reading stopped. ``schemas`` / ``channels`` (by id) and ``chunks`` count what was read."""

    def __init__(self, path):
        self.path = os.fspath(path)
        self.size = os.path.getsize(self.path)
        self._reset()

    def _reset(self):
        """Forget what an earlier read found."""
        self.header, self.stop = None, None
        self.schemas, self.channels = {}, {}
        self.chunks, self.orphans = 0, 0   # complete chunks read; messages whose channel never appeared

    def messages(self):
        """Yield ``(channel, message)`` for every message of the intact records, in file order (each read
        starts afresh: ``stop`` and the counts are the last read's)."""
        self._reset()
        with open(self.path, "rb") as f:
            records = StreamReader(_ExactReads(f), emit_chunks=True, validate_crcs=True,
                                   record_size_limit=self.size).records
            offset = 0
            while True:
                try:
                    record = next(records)
                    inner = _check_chunk(record) if isinstance(record, Chunk) else [record]
                except StopIteration:
                    return
                except Exception as e:  # noqa: BLE001 - a damaged file fails in struct, zstd, lz4, utf-8, mcap
                    self.stop = self._stop_at(offset, e)
                    return
                self.chunks += isinstance(record, Chunk)
                if isinstance(record, Header):
                    self.header = record
                for r in inner:
                    item = self._take(r)
                    if item is not None:
                        yield item
                offset = f.tell()  # (after the footer, the next step checks the closing magic)

    def read_all(self) -> int:
        """Read the whole intact part (channels, ``stop``); returns its message count."""
        return sum(1 for _ in self.messages())

    def _take(self, record):
        if isinstance(record, Message):
            channel = self.channels.get(record.channel_id)
            self.orphans += channel is None
            return None if channel is None else (channel, record)
        if isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel):
            self.channels[record.id] = record
        return None

    def _stop_at(self, offset, error):
        if self.size == 0:
            return Stop(0, 0, "the file is empty", True)
        if offset == self.size and isinstance(error, EndOfFile):
            return Stop(offset, self.size, "no footer: the file ends after its last complete record (an "
                        "unfinalised recording)", True)
        return Stop(offset, self.size, f"{type(error).__name__}: {error}", isinstance(error, EndOfFile))
