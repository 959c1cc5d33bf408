"""Salvage a damaged or cut-short log: every intact record, rewritten as a valid indexed MCAP.

A killed writer leaves the header, the metadata, the chunks it ended (one per simulated
`flush_period_s`, the first one holding every channel and the scene) and perhaps a partial
record at the end; the summary and footer are missing. A damaged file may have flipped bytes
anywhere. `recover` walks the data section record by record, each record length-checked
against the file size:

- a chunk whose CRC checks is kept, one output chunk per input chunk; one that fails is
  skipped, and so is any record that does not parse; after a record whose length cannot be
  trusted it resynchronises on the next record that proves itself (a chunk or attachment
  whose CRC checks, a metadata record that parses to its exact length);
- an attachment is kept if its CRC checks; metadata records are kept;
- a message whose channel record was lost with a damaged chunk is decoded with the channel
  from the file's summary section, or from the channel table the writer keeps outside the
  chunks (`forksim.channels`), its schema from the summary or rebuilt: forksim's telemetry
  types from their name and the channel's field list, Foxglove's from foxglove-schemas-protobuf.

The output (written with mcap's `Writer`, under a temporary name, then renamed; an existing file
is never replaced) gets a `forksim.recovered` record saying what was kept and dropped. With no
telemetry sample left, nothing is written and recover raises LogError.
"""

from __future__ import annotations

import io
import json
import mmap
import os
import pathlib
import struct
import zlib
from dataclasses import dataclass, field

from forksim.errors import LogError
from forksim.log import format as fmt
from forksim.log.reader import MAGIC, attachment_crc_ok, merged_metadata
from forksim.log.schemas import foxglove_schema, schema_for

_HEADER = 9  # opcode (1) + length (8)
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
_OP_CHUNK, _OP_MESSAGE_INDEX, _OP_ATTACHMENT, _OP_METADATA, _OP_DATA_END = 0x06, 0x07, 0x09, 0x0C, 0x0F
_DATA_OPCODES = {_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_MESSAGE_INDEX, _OP_ATTACHMENT,
                 _OP_METADATA, _OP_DATA_END, 0x08, 0x0A, 0x0B, 0x0D, 0x0E}  # + chunk/attachment/metadata indexes, statistics, summary offsets
_PROVABLE = (_OP_CHUNK, _OP_ATTACHMENT, _OP_METADATA)  # records that can prove themselves


@dataclass
class RecoverReport:
    """What recover() kept and dropped."""

    chunks: int = 0                # intact chunks copied
    bad_chunks: int = 0            # chunks whose CRC or compression failed (skipped)
    messages: int = 0              # messages copied
    undecodable: int = 0           # messages of intact chunks whose channel is unknown (dropped)
    samples: int = 0               # telemetry samples kept (summed over the Block channels)
    metadata: int = 0
    attachments: int = 0
    bad_attachments: int = 0       # attachments whose CRC failed (skipped)
    skipped_bytes: int = 0         # bytes of records that did not parse, skipped by resynchronising
    dropped_bytes: int = 0         # bytes after the last complete record (a cut file)
    was_complete: bool = False     # the input had its data-section end
    rebuilt_schemas: int = 0       # schemas rebuilt from their names (their records were lost)
    end_time_s: float = 0.0        # latest sample time kept (a block's last sample, else a message's log time)
    completion: str = fmt.INCOMPLETE  # the input's completion marker outcome, if it had one
    #: the input's data-section CRC (MCAP's Data End): "matched", "mismatch" (a record without a CRC
    #: of its own, such as metadata, is damaged and was copied as read) or "absent" (cut short)
    input_crc: str = "absent"
    notes: list[str] = field(default_factory=list)

    def line(self, src, dst) -> str:
        state = "complete input" if self.was_complete else f"cut short, {self.dropped_bytes} trailing bytes dropped"
        extra = [f"{self.bad_chunks} corrupt chunk(s) skipped"] if self.bad_chunks else []
        if self.bad_attachments:
            extra.append(f"{self.bad_attachments} corrupt attachment(s) skipped")
        if self.skipped_bytes:
            extra.append(f"{self.skipped_bytes} unreadable bytes skipped")
        if self.undecodable:
            extra.append(f"{self.undecodable} message(s) of unknown channels dropped")
        if self.rebuilt_schemas:
            extra.append(f"{self.rebuilt_schemas} schema(s) rebuilt")
        if self.input_crc == "mismatch" and not (self.bad_chunks or self.bad_attachments):
            extra.append("its data-section CRC does not match: a record without a CRC of its own (metadata, "
                         "an index) is damaged and was copied as read")
        extra += self.notes
        tail = "".join(f", {e}" for e in extra)
        return (f"recovered {self.chunks} chunk(s), {self.messages} message(s) ({self.samples} telemetry samples), "
                f"{self.metadata} metadata record(s), {self.attachments} attachment(s) up to t = {self.end_time_s:.3f} s "
                f"from {src} ({state}{tail}; ride {self.completion}) into {dst}")

    def record(self, src) -> dict[str, str]:
        return {"source": pathlib.Path(src).name, "chunks": str(self.chunks), "bad_chunks": str(self.bad_chunks),
                "undecodable_messages": str(self.undecodable), "bad_attachments": str(self.bad_attachments),
                "skipped_bytes": str(self.skipped_bytes), "dropped_bytes": str(self.dropped_bytes),
                "input_complete": str(self.was_complete), "end_time_s": repr(self.end_time_s),
                "input_completion": self.completion, "input_data_crc": self.input_crc}

    def salvage_problems(self) -> list[str]:
        """What makes the recovered log less than its input's whole ride (empty: nothing lost)."""
        return salvage_problems(self.record(""))


def salvage_problems(record: dict[str, str], *, attachments: bool = True) -> list[str]:
    """From a `forksim.recovered` record: what the salvage lost or could not vouch for.
    attachments=False: only what touches the ride's telemetry and configuration (a skipped
    attachment, the model or the terrain a video and an export read, leaves the ride's record whole)."""
    kinds = (("bad_chunks", "corrupt chunk(s) skipped"), ("bad_attachments", "corrupt attachment(s) skipped"),
             ("undecodable_messages", "undecodable message(s) dropped"))
    out = [f"{record[key]} {what}" for key, what in kinds
           if record.get(key, "0") != "0" and (attachments or key != "bad_attachments")]
    skipped = any(record.get(key, "0") != "0" for key, _ in kinds)
    if record.get("input_data_crc") == "mismatch" and not skipped:   # (a skipped record explains it)
        out.append("its input's data-section CRC did not match (metadata may be damaged)")
    return out


def lost_attachments(log) -> str | None:
    """What `forksim recover` skipped of a RideLog's attachments (the model, the terrain), or None."""
    if log.recovered is None or log.recovered.get("bad_attachments", "0") == "0":
        return None
    return (f"{log.recovered['bad_attachments']} corrupt attachment(s) skipped by forksim recover from "
            f"{log.recovered.get('source', '?')}; attachments left: {', '.join(sorted(log.attachments)) or 'none'}")


def missing_attachment(log, name: str) -> str | None:
    """Why a RideLog holds no attachment `name` ("no model.mjb attachment", with what recover
    skipped when it did), or None when it holds it."""
    if name in log.attachments:
        return None
    why = lost_attachments(log)
    return f"no {name} attachment" + (f" ({why})" if why else "")


def _parse(buf, pos: int, end: int):
    """The record in buf[pos:end], parsed by mcap's StreamReader (chunks not broken up)."""
    from mcap.stream_reader import StreamReader

    return next(StreamReader(io.BytesIO(buf[pos:end]), skip_magic=True, emit_chunks=True).records)


def _chunk_records(chunk):
    """The records of a chunk, its CRC checked; None if it is damaged."""
    from mcap.stream_reader import breakup_chunk

    try:
        return breakup_chunk(chunk, validate_crc=True)
    except Exception:  # noqa: BLE001 -- CRC mismatch, or lz4/zstd errors of their own types
        return None


class _Walk:
    """The data section of buf, record by record (see the module docstring)."""

    def __init__(self, buf):
        self.buf = buf
        self.size = len(buf)

    def length_at(self, pos: int) -> tuple[int, int] | None:
        """(opcode, end) of a record header at pos whose length fits the file, else None."""
        if pos + _HEADER > self.size:
            return None
        opcode, length = struct.unpack_from("<BQ", self.buf, pos)
        end = pos + _HEADER + length
        return (opcode, end) if end <= self.size else None

    def plausible(self, pos: int) -> bool:
        """Whether a valid record may start at pos (a known opcode whose length fits, or the file's end)."""
        if pos == self.size or (pos + len(MAGIC) == self.size and self.buf[pos:] == MAGIC):
            return True
        at = self.length_at(pos)
        return at is not None and (at[0] in _DATA_OPCODES or at[0] == _OP_FOOTER)

    def _u(self, fmt_: str, pos: int):
        if pos + struct.calcsize(fmt_) > self.size:
            raise ValueError("past the end")
        return struct.unpack_from(fmt_, self.buf, pos)[0]

    def _content_size(self, opcode: int, pos: int) -> int | None:
        """The content bytes of a chunk, attachment or metadata record at pos, from its own fields
        (not from its record length, which may be the damaged part)."""
        p = pos + _HEADER
        try:
            if opcode == _OP_CHUNK:  # times, sizes, crc (28 bytes), compression, records
                c = self._u("<I", p + 28)
                return 28 + 4 + c + 8 + self._u("<Q", p + 32 + c)
            if opcode == _OP_ATTACHMENT:  # times (16), name, media type, data, crc
                n = self._u("<I", p + 16)
                m = self._u("<I", p + 20 + n)
                return 16 + 4 + n + 4 + m + 8 + self._u("<Q", p + 24 + n + m) + 4
            if opcode == _OP_METADATA:  # name, map
                n = self._u("<I", p)
                return 4 + n + 4 + self._u("<I", p + 4 + n)
        except ValueError:
            return None
        return None

    def proven(self, pos: int, opcode: int):
        """(record, end) if a record of `opcode` at pos proves itself: a chunk or attachment whose CRC
        checks, a metadata record that parses to its size and is followed by a record (its opcode
        and length bytes may be damaged: they are rebuilt from its fields); else None."""
        from mcap.records import Attachment, Chunk, Metadata

        size = self._content_size(opcode, pos)
        if size is None or pos + _HEADER + size > self.size:
            return None
        end = pos + _HEADER + size
        raw = bytes([opcode]) + struct.pack("<Q", size) + bytes(self.buf[pos + _HEADER:end])
        try:
            record = _parse(raw, 0, len(raw))
        except Exception:  # noqa: BLE001 -- garbage parses fail in many ways
            return None
        if isinstance(record, Chunk):
            inner = _chunk_records(record) if record.uncompressed_crc else None
            return ((record, inner), end) if inner is not None else None
        if isinstance(record, Attachment):
            crc = struct.unpack_from("<I", raw, len(raw) - 4)[0]
            return (record, end) if crc and attachment_crc_ok(raw) else None
        if isinstance(record, Metadata):
            return (record, end) if self.plausible(end) else None
        return None

    def resync(self, start: int) -> int:
        """The first position >= start where a record proves itself; the file size if none."""
        nxt = {op: self.buf.find(bytes([op]), start) for op in _PROVABLE}
        while True:
            live = [p for p in nxt.values() if p >= 0]
            if not live:
                return self.size
            p = min(live)
            if any(self.proven(p, op) is not None for op, q in nxt.items() if q == p):
                return p
            for op, q in nxt.items():
                if q == p:
                    nxt[op] = self.buf.find(bytes([op]), p + 1)


def recover(src, dst) -> RecoverReport:
    """Write every intact record of the MCAP file `src` into a new indexed MCAP `dst`."""
    src, dst = pathlib.Path(src), pathlib.Path(dst)
    if not src.exists():
        raise LogError(path=src, problem="no such file")
    if src.is_dir():
        raise LogError(path=src, problem="is a directory, not an MCAP log")
    if dst.exists() or dst.is_symlink():
        same = dst.exists() and dst.resolve() == src.resolve()
        raise LogError(path=dst, problem=("is the input; write the recovered log to another file" if same else
                                           "exists; recover never replaces a file: choose another output path"))
    size = src.stat().st_size
    if size < len(MAGIC):
        raise LogError(path=src, problem=f"not an MCAP file ({size} bytes, no MCAP magic)")
    with open(src, "rb") as f:
        buf = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    try:
        if buf[:len(MAGIC)] != MAGIC:
            raise LogError(path=src, problem="not an MCAP file (no MCAP magic at its start)")
        return _recover(buf, src, dst)
    finally:
        buf.close()


def _scan(buf, report: RecoverReport):
    """(header, items, summary records) of the file: items are the data section's intact records in
    file order (chunks as (Chunk, its records)), summary records the Schema/Channel records after
    the data section's end."""
    from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Header, Message, Schema

    walk = _Walk(buf)
    header, items, summary = None, [], []
    pos = len(MAGIC)
    while pos < walk.size:
        opcode = buf[pos]
        got = walk.proven(pos, opcode) if opcode in _PROVABLE else None
        if got is None:  # a record that cannot prove itself (or a damaged one): its length must lead on
            at = walk.length_at(pos)
            record = None
            if at is not None and (opcode in _DATA_OPCODES or opcode in (_OP_HEADER, _OP_FOOTER)):
                try:
                    record = _parse(buf, pos, at[1])
                except Exception:  # noqa: BLE001 -- a damaged record
                    record = None
            if isinstance(record, Footer) and at[1] + len(MAGIC) == walk.size:
                break
            if isinstance(record, DataEnd) and at[1] - pos == _HEADER + 4 and walk.plausible(at[1]):
                report.was_complete = True
                if record.data_section_crc:
                    report.input_crc = "matched" if zlib.crc32(buf[:pos]) == record.data_section_crc else "mismatch"
                summary = _summary_records(walk, at[1])
                break
            ok = record is not None and not isinstance(record, (Footer, DataEnd)) and walk.plausible(at[1])
            if not ok:  # its opcode may be the damaged byte: does a record of another kind prove itself here?
                got = next((g for op in _PROVABLE if op != opcode and (g := walk.proven(pos, op)) is not None), None)
            if got is None:
                if ok:
                    if isinstance(record, Chunk):
                        report.bad_chunks += 1  # intact length, damaged content
                    elif isinstance(record, Attachment):
                        report.bad_attachments += 1
                    elif isinstance(record, Header):
                        header = record
                    elif isinstance(record, (Schema, Channel, Message)):
                        items.append(record)
                    pos = at[1]
                    continue
                nxt = walk.resync(pos + 1)  # nothing here can be trusted, its length included
                if nxt >= walk.size and at is None:
                    report.dropped_bytes = walk.size - pos  # a record cut by the end of the file
                else:
                    report.skipped_bytes += nxt - pos
                pos = nxt
                continue
        record, end = got
        items.append(record)
        pos = end
    return header, items, summary


def _summary_records(walk: _Walk, pos: int) -> list:
    """The Schema and Channel records of the summary section from pos on, as far as they parse."""
    from mcap.records import Channel, Footer, Schema

    out = []
    while pos < walk.size:
        at = walk.length_at(pos)
        if at is None:
            break
        try:
            record = _parse(walk.buf, pos, at[1])
        except Exception:  # noqa: BLE001
            break
        if isinstance(record, (Schema, Channel)):
            out.append(record)
        elif isinstance(record, Footer):
            break
        pos = at[1]
    return out


class _Channels:
    """What each input channel id is: from records of intact chunks, the summary, the channel table."""

    def __init__(self, items, summary, table: dict[int, dict], report: RecoverReport):
        from mcap.records import Channel, Schema

        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        records = [r for item in items for r in (item[1] if isinstance(item, tuple) else [item])]
        for r in records + list(summary):
            if isinstance(r, Schema):
                self.schemas.setdefault(r.id, r)
            elif isinstance(r, Channel):
                self.channels.setdefault(r.id, r)
        self.table = table
        clash = [cid for cid, c in self.channels.items() if cid in table and table[cid]["topic"] != c.topic]
        if clash:
            report.notes.append(f"channel table disagrees with the channel records (ids {clash}); not used")
            self.table = {}
        self.report = report
        self._resolved: dict[int, tuple | None] = {}

    def resolve(self, cid: int):
        """(topic, encoding, metadata, schema name, schema encoding, schema data) of channel cid, or None."""
        if cid in self._resolved:
            return self._resolved[cid]
        out = None
        ch = self.channels.get(cid)
        entry = self.table.get(cid)
        if ch is not None:
            schema = self.schemas.get(ch.schema_id)
            if schema is not None:
                out = (ch.topic, ch.message_encoding, dict(ch.metadata), schema.name, schema.encoding, schema.data)
            elif entry is not None:
                out = self._rebuilt(ch.topic, ch.message_encoding, dict(ch.metadata), entry["schema"])
        elif entry is not None:
            out = self._rebuilt(entry["topic"], entry["encoding"], entry["metadata"], entry["schema"])
        self._resolved[cid] = out
        return out

    def _rebuilt(self, topic, encoding, metadata, schema_name):
        try:
            if schema_name.startswith("foxglove."):
                data = foxglove_schema(schema_name)
            else:
                data = schema_for(schema_name, tuple(json.loads(metadata[fmt.FIELDS_KEY]))).data
        except (LogError, KeyError, ValueError, TypeError) as exc:
            self.report.notes.append(f"channel '{topic}': schema '{schema_name}' cannot be rebuilt ({exc})")
            return None
        self.report.rebuilt_schemas += 1
        return topic, encoding, metadata, schema_name, "protobuf", data


def _block_samples(data: bytes) -> tuple[int, int | None]:
    """Samples in a forksim Block message and its last sample's time [ns]: its first field, t_ns
    (field 1, packed sfixed64), holds 8 bytes per sample (forksim.log.schemas)."""
    if len(data) < 2 or data[0] != 0x0A:  # key of field 1, wire type 2
        return 0, None
    length, shift, p = 0, 0, 1
    while p < len(data):
        byte = data[p]
        length |= (byte & 0x7F) << shift
        p += 1
        if byte < 0x80:
            n = length // 8
            if n == 0 or p + length > len(data):
                return n, None
            return n, int.from_bytes(data[p + length - 8:p + length], "little", signed=True)
        shift += 7
    return 0, None


def _channel_table(meta_records, src, report: RecoverReport) -> dict[int, dict]:
    """The writer's channel table, entry by entry: a damaged entry (metadata has no CRC) is left
    out, and its channel comes from the summary or the chunk records if they hold it."""
    out, bad = {}, 0
    for m in meta_records:
        if m.name != fmt.CHANNELS_RECORD:
            continue
        for key, text in m.metadata.items():
            try:
                out.update(fmt.read_channel_table([{key: text}], src))
            except LogError:
                bad += 1
    if bad:
        report.notes.append(f"{bad} damaged channel-table entr{'y' if bad == 1 else 'ies'} left out")
    return out


def _recover(buf, src: pathlib.Path, dst: pathlib.Path) -> RecoverReport:
    from mcap.records import Attachment, Header, Message, Metadata
    from mcap.writer import CompressionType, Writer

    report = RecoverReport()
    header, items, summary = _scan(buf, report)
    if header is None:
        if not items:
            raise LogError(path=src, problem="cut short or damaged before the end of its MCAP header; nothing to recover")
        # a damaged header carries no data: the records after it are recovered under a new one
        header = Header(profile=fmt.PROFILE, library="forksim recover")
        report.notes.append("damaged MCAP header rebuilt")
    meta_records = [r for r in items if isinstance(r, Metadata)]
    metadata = merged_metadata((m.name, m.metadata) for m in meta_records)
    fmt.check_format(metadata, src)
    table = _channel_table(meta_records, src, report)
    known = _Channels(items, summary, table, report)
    if fmt.COMPLETION_RECORD in metadata:
        try:
            report.completion = fmt.Completion.from_record(metadata[fmt.COMPLETION_RECORD], src).outcome
        except LogError:  # damaged (metadata has no CRC): the salvage says nothing of how the ride ended
            del metadata[fmt.COMPLETION_RECORD]
            report.notes.append("damaged completion marker left out")

    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(f".{dst.name}.recovering-{os.getpid()}")
    out_ids: dict[int, int] = {}
    schema_ids: dict[tuple, int] = {}
    new_table: dict[str, str] = {}
    ch_layout: dict[int, str] = {}
    end_ns = 0

    def copy(out, message: Message) -> None:
        nonlocal end_ns
        cid = out_ids.get(message.channel_id)
        if cid is None:
            info = known.resolve(message.channel_id)
            if info is None:
                report.undecodable += 1
                return
            topic, encoding, ch_meta, s_name, s_encoding, s_data = info
            key = (s_name, s_encoding, s_data)
            sid = schema_ids.get(key)
            if sid is None:
                sid = schema_ids[key] = out.register_schema(s_name, s_encoding, s_data)
            cid = out_ids[message.channel_id] = out.register_channel(topic, encoding, sid, ch_meta)
            new_table[str(cid)] = fmt.channel_table_entry(topic, s_name, encoding, ch_meta)
            ch_layout[cid] = ch_meta.get(fmt.LAYOUT_KEY, "")
        out.add_message(cid, message.log_time, message.data, message.publish_time, message.sequence)
        report.messages += 1
        last_ns = message.log_time
        if ch_layout[cid] == "block":    # a block's log time is its first sample's; its last counts
            n, block_end_ns = _block_samples(message.data)
            report.samples += n
            last_ns = block_end_ns if block_end_ns is not None else last_ns
        end_ns = max(end_ns, last_ns)

    try:
        with open(tmp, "xb") as f:
            out = Writer(f, chunk_size=64 * 1024 * 1024, compression=CompressionType.NONE)
            out.start(profile=header.profile, library=header.library)
            for item in items:
                if isinstance(item, tuple):
                    for r in item[1]:
                        if isinstance(r, Message):
                            copy(out, r)
                    out.flush()  # one output chunk per input chunk
                    report.chunks += 1
                elif isinstance(item, Message):
                    copy(out, item)
                elif isinstance(item, Attachment):
                    out.add_attachment(item.create_time, item.log_time, item.name, item.media_type, item.data)
                    report.attachments += 1
            for name, record in metadata.items():
                if name not in (fmt.CHANNELS_RECORD, fmt.RECOVERED_RECORD):
                    out.add_metadata(name, dict(record))
                    report.metadata += 1
            if new_table:
                out.add_metadata(fmt.CHANNELS_RECORD, new_table)
            report.end_time_s = end_ns * 1e-9
            if report.samples == 0:
                raise LogError(path=src, problem="nothing to recover: no intact telemetry "
                               f"({report.chunks} intact chunk(s), {report.bad_chunks} corrupt; a ride killed in its "
                               f"first flush period has none on disk)")
            out.add_metadata(fmt.RECOVERED_RECORD, report.record(src))
            out.finish()
        try:
            os.link(tmp, dst)  # never replaces a file that appeared meanwhile
        except FileExistsError:
            raise LogError(path=dst, problem="appeared while recovering; choose another output path") from None
        except OSError:
            if dst.exists():
                raise LogError(path=dst, problem="exists; choose another output path") from None
            os.replace(tmp, dst)
    except OSError as exc:
        raise LogError(path=dst, problem=f"cannot write the recovered log: {exc.strerror or exc}") from None
    finally:
        if tmp.exists():
            tmp.unlink()
    return report
