"""Protobuf schemas for forksim's telemetry channels, built at runtime, and their encoders.

A channel's field names come from the ride (the damper's `state_names` among
them), so its message types are described at runtime with `descriptor_pb2`
and registered in the MCAP file as a `FileDescriptorSet` (schema encoding
"protobuf"): any protobuf-aware reader (Foxglove, mcap-protobuf-support)
decodes them without forksim.

Each channel gets two message types:

- `<Name>Block`: many samples in one message, one packed repeated field per
  channel field plus `t_ns`; this is the full-rate record (one message per
  channel per block, so logging at 1 kHz costs one row copy per sample).
- `<Name>Sample`: one sample per message, for viewers' plots (decimated).

Both are encoded straight from the writer's buffers by compiled code
(`forksim.log.records`); the bytes are standard protobuf wire format for the
descriptors built here (tests decode them with the protobuf runtime), which
is far cheaper than filling message objects field by field. The foxglove
FrameTransforms encoder is here.
"""

from __future__ import annotations

import keyword
import re
from dataclasses import dataclass

import numpy as np
from google.protobuf import descriptor_pb2

from forksim.errors import LogError
from forksim.log import records as rec
from forksim.log.records import WIRE_I64, WIRE_LEN

PACKAGE = "forksim.log"
#: Field name reserved for the sample times (integer nanoseconds, MCAP convention).
TIME_FIELD = "t_ns"
#: Names the reader adds to every channel; not allowed as channel fields.
RESERVED_FIELDS = (TIME_FIELD, "t_s")


_F = descriptor_pb2.FieldDescriptorProto


def varint(value: int) -> bytes:
    """Protobuf base-128 varint of a non-negative int."""
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def proto_identifier(name: str) -> str:
    """A valid protobuf field identifier for `name` (invalid characters become '_')."""
    ident = re.sub(r"[^A-Za-z0-9_]", "_", name)
    if not ident or ident[0].isdigit():
        ident = "f_" + ident
    if keyword.iskeyword(ident):
        ident += "_"
    return ident


def message_stem(topic: str) -> str:
    """CamelCase message-name stem for a topic: '/fork' -> 'Fork', 'rider_inputs' -> 'RiderInputs'."""
    parts = [p for p in re.split(r"[^A-Za-z0-9]+", topic) if p]
    stem = "".join(p[:1].upper() + p[1:] for p in parts) or "Channel"
    return stem if not stem[0].isdigit() else "C" + stem


@dataclass(frozen=True)
class ChannelSchema:
    """The two runtime message types of one channel and how to encode them."""

    topic: str
    field_names: tuple[str, ...]  # as the ride named them
    proto_names: tuple[str, ...]  # the protobuf identifiers, same order
    block_type: str               # full name, e.g. forksim.log.ForkBlock
    sample_type: str              # full name, e.g. forksim.log.ForkSample
    block_fds: bytes              # serialized FileDescriptorSet
    sample_fds: bytes


def check_field_names(topic: str, field_names: tuple[str, ...]) -> tuple[str, ...]:
    """Validate a channel's field names and return their protobuf identifiers."""
    if not field_names:
        raise LogError(f"channel '{topic}': needs at least one field, got none")
    for name in field_names:
        if not isinstance(name, str) or not name:
            raise LogError(f"channel '{topic}': field names must be non-empty strings, got {name!r}")
        if name in RESERVED_FIELDS:
            raise LogError(f"channel '{topic}': field name '{name}' is reserved for the sample time")
    if len(set(field_names)) != len(field_names):
        dup = sorted({n for n in field_names if field_names.count(n) > 1})
        raise LogError(f"channel '{topic}': duplicate field names {dup}")
    proto = tuple(proto_identifier(n) for n in field_names)
    if len(set(proto)) != len(proto) or TIME_FIELD in proto:
        raise LogError(f"channel '{topic}': field names {field_names} collide once made protobuf identifiers")
    return proto


def _file_descriptor_set(message_name: str, proto_names: tuple[str, ...], repeated: bool) -> bytes:
    fdp = descriptor_pb2.FileDescriptorProto(
        name=f"forksim/log/{message_name}.proto", package=PACKAGE, syntax="proto3"
    )
    msg = fdp.message_type.add(name=message_name)
    label = _F.LABEL_REPEATED if repeated else _F.LABEL_OPTIONAL
    msg.field.add(name=TIME_FIELD, number=1, type=_F.TYPE_SFIXED64, label=label)
    for i, name in enumerate(proto_names):
        msg.field.add(name=name, number=i + 2, type=_F.TYPE_DOUBLE, label=label)
    return descriptor_pb2.FileDescriptorSet(file=[fdp]).SerializeToString()


def build_channel_schema(topic: str, field_names: tuple[str, ...], stem: str) -> ChannelSchema:
    """Describe a channel's Block and Sample message types (`stem` must be unique in the file)."""
    proto = check_field_names(topic, tuple(field_names))
    return ChannelSchema(
        topic=topic,
        field_names=tuple(field_names),
        proto_names=proto,
        block_type=f"{PACKAGE}.{stem}Block",
        sample_type=f"{PACKAGE}.{stem}Sample",
        block_fds=_file_descriptor_set(f"{stem}Block", proto, repeated=True),
        sample_fds=_file_descriptor_set(f"{stem}Sample", proto, repeated=False),
    )


def _field_number(cls, name: str) -> int:
    return cls.DESCRIPTOR.fields_by_name[name].number


class FrameTransformsEncoder:
    """Body poses as foxglove.FrameTransforms Message records (parent "world"), in compiled code.

    Field numbers are read from the foxglove descriptors, not assumed; the bytes are written
    by forksim.log.records.encode_frame_transforms.
    """

    def __init__(self, body_names: tuple[str, ...], parent: str = "world"):
        from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
        from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
        from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
        from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
        from google.protobuf.timestamp_pb2 import Timestamp

        keys = {rec.TAG_TRANSFORMS: (FrameTransforms, "transforms", WIRE_LEN),
                rec.TAG_TIMESTAMP: (FrameTransform, "timestamp", WIRE_LEN),
                rec.TAG_PARENT: (FrameTransform, "parent_frame_id", WIRE_LEN),
                rec.TAG_CHILD: (FrameTransform, "child_frame_id", WIRE_LEN),
                rec.TAG_TRANSLATION: (FrameTransform, "translation", WIRE_LEN),
                rec.TAG_ROTATION: (FrameTransform, "rotation", WIRE_LEN),
                rec.TAG_SECONDS: (Timestamp, "seconds", 0), rec.TAG_NANOS: (Timestamp, "nanos", 0)}
        keys.update({rec.TAG_VX + i: (Vector3, c, WIRE_I64) for i, c in enumerate("xyz")})
        keys.update({rec.TAG_QX + i: (Quaternion, c, WIRE_I64) for i, c in enumerate("xyzw")})
        self._tags = np.zeros((rec.N_TAGS, 10), dtype=np.uint8)
        self._tag_len = np.zeros(rec.N_TAGS, dtype=np.int64)
        for row, (cls, name, wire) in keys.items():
            key = varint((_field_number(cls, name) << 3) | wire)
            self._tags[row, :len(key)] = np.frombuffer(key, dtype=np.uint8)
            self._tag_len[row] = len(key)
        self.body_names = tuple(body_names)
        encoded = [n.encode() for n in self.body_names]
        self._names = np.frombuffer(b"".join(encoded) or b"\0", dtype=np.uint8)
        self._name_at = np.concatenate([[0], np.cumsum([len(n) for n in encoded])]).astype(np.int64)
        self._parent = np.frombuffer(parent.encode() or b"", dtype=np.uint8)
        # bytes of one record at most: the longest timestamp (10-byte seconds, 5-byte nanos)
        ts_max = int(self._tag_len[rec.TAG_SECONDS] + 10 + self._tag_len[rec.TAG_NANOS] + 5)
        self._record_max = rec.HEADER_BYTES + sum(
            int(self._tag_len[rec.TAG_TRANSFORMS]) + 3
            + int(rec._transform_bytes(ts_max, self._parent.size, len(n), self._tag_len)) for n in encoded)
        self._out = np.empty(0, dtype=np.uint8)
        self._encode = rec.encode_frame_transforms

    def records(self, channel_id: int, t_ns, pos: np.ndarray, quat_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(records, offsets): one Message record per pose on channel_id, back to back, and where
        each starts (m + 1 offsets, the last is the end). t_ns (m,), pos (m, n, 3), quat_wxyz
        (m, n, 4). The records are a view of a buffer the next call reuses."""
        t = np.asarray(t_ns, dtype=np.int64).reshape(-1)
        m, n = t.size, len(self.body_names)
        pos = np.ascontiguousarray(pos, dtype=np.float64).reshape(m, n, 3)
        quat = np.ascontiguousarray(quat_wxyz, dtype=np.float64).reshape(m, n, 4)
        if self._out.size < m * self._record_max:
            self._out = np.empty(m * self._record_max, dtype=np.uint8)
        at = np.empty(m + 1, dtype=np.int64)
        size = self._encode(t, pos.view(np.uint64), quat.view(np.uint64), self._names, self._name_at,
                            self._parent, self._tags, self._tag_len, channel_id, self._out, at)
        return self._out[:size], at
