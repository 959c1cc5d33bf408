"""Many MCAP messages in one call: mcap's `Writer.add_message`, vectorised.

mcap's Python writer spends ~3 us on each message (a Message object, five struct packs, an
index tuple) and ~1 us more on its message-index entry when the chunk closes. A ride logs
~14,000 viewer messages per simulated minute (per-sample plot copies, /tf), so that was a
third of the logging cost. `BulkMessages` appends ready-made Message records (from
`forksim.log.records`, or built here from payloads by `add_many`) with their index entries
and statistics in one piece, and chunk message indexes are written from one array.

It works on the internals of mcap's `Writer` (mcap 1.x: the chunk builder, its record
buffer and the statistics). They are checked once; where they differ, every call falls
back to `add_message`, which writes the same file (tests/log/test_log_bulk.py compares
the two byte for byte). The chunk-size check runs after each call rather than each
message: the writer closes chunks on simulated time, far below mcap's size backstop.
"""

from __future__ import annotations

import struct
import zlib
from io import BytesIO
from typing import Iterable, Sequence

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.records import ChunkIndex, MessageIndex
from mcap.writer import CompressionType, IndexType, Writer

from forksim.log.records import HEADER_BYTES

assert struct.calcsize("<BQHIQQ") == HEADER_BYTES  # a Message record's header, as records.py writes it
_OPCODE_MESSAGE = 0x05
_OPCODE_CHUNK = 0x06
_OPCODE_MESSAGE_INDEX = 0x07
#: One channel's messages in a records buffer: (channel id, log times (m,), record offsets (m,)).
Entry = tuple[int, np.ndarray, np.ndarray]


class _ArrayMessageIndex(MessageIndex):
    """A MessageIndex that also takes entries as arrays (`add`) and writes them all from one array
    (the same bytes as mcap's loop over `records`, which add_message may still append to)."""

    def __init__(self, channel_id: int):
        super().__init__(channel_id=channel_id, records=[])
        self.times: list[np.ndarray] = []
        self.offsets: list[np.ndarray] = []

    def add(self, t: np.ndarray, at: np.ndarray) -> None:
        """Entries (log time, record offset in the chunk); both arrays are copied."""
        self.times.append(np.array(t, dtype="<u8"))
        self.offsets.append(np.array(at, dtype="<u8"))

    def write(self, stream) -> None:
        n = sum(t.size for t in self.times)
        entries = np.empty((n + len(self.records), 2), dtype="<u8")
        entries[:n, 0] = np.concatenate(self.times) if len(self.times) > 1 else self.times[0]
        entries[:n, 1] = np.concatenate(self.offsets) if len(self.offsets) > 1 else self.offsets[0]
        if self.records:  # add_message's entries too: all in record order, as they were appended
            entries[n:] = np.asarray(self.records, dtype="<u8").reshape(-1, 2)
            entries = entries[np.argsort(entries[:, 1], kind="stable")]
        stream.start_record(_OPCODE_MESSAGE_INDEX)
        stream.write(struct.pack("<HI", self.channel_id, len(entries) * 16))
        stream.write(entries.data)
        stream.finish_record()


class BulkMessages:
    """Appends Message records to an mcap Writer that has been start()ed."""

    def __init__(self, writer: Writer):
        self._writer = writer
        self._chunk = getattr(writer, "_Writer__chunk_builder", None)
        self._stats = getattr(writer, "_Writer__statistics", None)
        self._maybe_finalize = getattr(writer, "_Writer__maybe_finalize_chunk", None)
        self.active = self._internals_ok()
        # flush(): chunks written straight from the chunk buffer (uncompressed chunks only)
        self.fast_flush = self.active and self._flush_internals_ok()

    def _internals_ok(self) -> bool:
        c, s = self._chunk, self._stats
        try:
            return (callable(self._maybe_finalize)
                    and isinstance(c.message_indices, dict) and isinstance(c.num_messages, int)
                    and isinstance(c.message_start_time, int) and isinstance(c.message_end_time, int)
                    and callable(c.record_writer._buffer.write) and isinstance(c.record_writer.count, int)
                    and isinstance(s.message_count, int) and isinstance(s.message_start_time, int)
                    and isinstance(s.message_end_time, int) and hasattr(s.channel_message_counts, "__getitem__"))
        except AttributeError:
            return False

    def _flush_internals_ok(self) -> bool:
        w = self._writer
        try:
            return (getattr(w, "_Writer__compression") == CompressionType.NONE
                    and getattr(w, "_Writer__enable_data_crcs") is False
                    and isinstance(getattr(w, "_Writer__enable_crcs"), bool)
                    and isinstance(getattr(w, "_Writer__index_types"), IndexType)
                    and isinstance(getattr(w, "_Writer__chunk_indices"), list)
                    and callable(getattr(w, "_Writer__flush"))
                    and callable(getattr(w, "_Writer__stream").tell)
                    and isinstance(self._stats.chunk_count, int)
                    and isinstance(self._chunk.record_writer._buffer, BytesIO))
        except AttributeError:
            return False

    def flush(self) -> None:
        """Writer.flush(): close the open chunk, write everything, flush the stream.

        mcap copies a chunk's records three times on the way to the file (getvalue, into the
        Chunk record, getvalue again); here they go from the chunk buffer to the file once."""
        if not self.fast_flush:
            self._writer.flush()
            return
        w, c = self._writer, self._chunk
        write_pending = getattr(w, "_Writer__flush")  # records outside chunks (metadata, attachments)
        stream = getattr(w, "_Writer__stream")
        if c.num_messages:
            write_pending()
            self._stats.chunk_count += 1
            records = c.record_writer._buffer.getbuffer()
            size = records.nbytes
            crc = zlib.crc32(records) if getattr(w, "_Writer__enable_crcs") else 0
            # Chunk record: start and end time, uncompressed size and CRC, compression "", records
            head = struct.pack("<BQQQQIIQ", _OPCODE_CHUNK, 8 + 8 + 8 + 4 + 4 + 8 + size, c.message_start_time,
                               c.message_end_time, size, crc, 0, size)
            start = stream.tell()
            stream.write(head)
            stream.write(records)
            records.release()
            chunk_index = ChunkIndex(message_start_time=c.message_start_time, message_end_time=c.message_end_time,
                                     chunk_start_offset=start, chunk_length=len(head) + size, message_index_offsets={},
                                     message_index_length=0, compression="", compressed_size=size,
                                     uncompressed_size=size)
            indexes = RecordBuilder()
            if getattr(w, "_Writer__index_types") & IndexType.MESSAGE:
                index_start = start + len(head) + size
                for cid, index in c.message_indices.items():
                    chunk_index.message_index_offsets[cid] = index_start + indexes.count
                    index.write(indexes)
            chunk_index.message_index_length = indexes.count
            stream.write(indexes.end())
            getattr(w, "_Writer__chunk_indices").append(chunk_index)
            # ChunkBuilder.reset(), without its copy of the records just written
            c.message_end_time = 0
            c.message_indices.clear()
            c.message_start_time = 0
            c.record_writer._buffer = BytesIO()
            c.num_messages = 0
        write_pending()
        stream.flush()

    def add_many(self, channel_id: int, times: Sequence[int], payloads: Sequence[bytes]) -> None:
        """Same as add_message(channel_id, t, data, t) for each (t, data), in order; times ascending.
        (For a few messages at a time, e.g. events; bulk data comes as records, forksim.log.records.)"""
        times = [int(t) for t in times]
        if len(times) != len(payloads):
            raise ValueError(f"add_many: {len(times)} times for {len(payloads)} payloads")
        if not times:
            return
        parts, starts, at = [], [], 0
        for t, data in zip(times, payloads):
            parts.append(struct.pack("<BQHIQQ", _OPCODE_MESSAGE, HEADER_BYTES - 9 + len(data), channel_id, 0, t, t))
            parts.append(data)
            starts.append(at)
            at += HEADER_BYTES + len(data)
        records = np.frombuffer(b"".join(parts), dtype=np.uint8)
        self.add_records(records, ((channel_id, np.asarray(times, dtype=np.int64), np.asarray(starts, dtype=np.int64)),))

    def add_records(self, records: np.ndarray, entries: Iterable[Entry]) -> None:
        """Append `records` (uint8: Message records back to back, in log-time order within each
        channel), whose messages are listed per channel in `entries`; the bytes are copied."""
        entries = [(int(cid), t, at) for cid, t, at in entries if len(t)]
        if not entries:
            return
        if not self.active:
            self._add_one_by_one(records, entries)
            return
        c, s = self._chunk, self._stats
        offset0 = c.record_writer.count
        for cid, t, at in entries:  # statistics first, then the chunk builder, as add_message does
            t_first, t_last, m = int(t[0]), int(t[-1]), len(t)
            s.message_start_time = t_first if s.message_count == 0 else min(t_first, s.message_start_time)
            s.message_end_time = max(t_last, s.message_end_time)
            s.channel_message_counts[cid] += m
            s.message_count += m
            c.message_start_time = t_first if c.num_messages == 0 else min(c.message_start_time, t_first)
            c.message_end_time = max(c.message_end_time, t_last)
            index = c.message_indices.get(cid)
            if index is None:
                index = c.message_indices[cid] = _ArrayMessageIndex(cid)
            if isinstance(index, _ArrayMessageIndex):
                index.add(t, at + offset0)
            else:  # opened by add_message in this chunk
                index.records.extend(zip(np.asarray(t).tolist(), (np.asarray(at) + offset0).tolist()))
            c.num_messages += m
        c.record_writer._buffer.write(np.ascontiguousarray(records).data)
        self._maybe_finalize()

    def _add_one_by_one(self, records: np.ndarray, entries: list[Entry]) -> None:
        """add_message per record, in buffer order (the fallback: the same file)."""
        order = sorted((int(a), cid, int(t)) for cid, ts, ats in entries for t, a in zip(ts, ats))
        ends = [a for a, _, _ in order[1:]] + [len(records)]
        add = self._writer.add_message
        for (a, cid, t), e in zip(order, ends):
            add(cid, t, bytes(records[a + HEADER_BYTES:e]), t)
