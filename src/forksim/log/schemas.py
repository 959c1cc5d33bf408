"""The message types of a log: forksim's telemetry types, built at run time, and Foxglove's.

A channel's field names come from the ride (the damper's `state_names` among them), so its
message types are described at run time with `descriptor_pb2` and stored in the MCAP file as
a `FileDescriptorSet` (schema encoding "protobuf"): any protobuf-aware reader (Foxglove,
mcap-protobuf-support) decodes them without forksim. Each channel has two types:

- `<Stem>Block_<digest>`: many samples in one message: `repeated sfixed64 t_ns = 1`, then one
  `repeated double` per field (numbers 2, 3, ...), packed; the full-rate record.
- `<Stem>Sample_<digest>`: one sample per message, the same fields as scalars; the viewer copy.

Names live in the versioned package `forksim.log.v2`, and `<digest>` (8 hex digits of the
SHA-256 of the field names) makes one schema name mean one field set: two dampers with
different fields never share a name. `schema_for(name, fields)` rebuilds a type from its name
and the field list the channel metadata carries, byte for byte as the writer built it, which is
how `forksim recover` restores a schema record lost with a damaged chunk. Foxglove's types come
from `foxglove-schemas-protobuf` (`foxglove_schema`).
"""

from __future__ import annotations

import hashlib
import keyword
import re
from dataclasses import dataclass

from google.protobuf import descriptor_pb2

from forksim.errors import LogError
from forksim.log.format import NAMESPACE

#: Field name reserved for the sample times (integer nanoseconds, MCAP convention).
TIME_FIELD = "t_ns"
#: Names the reader adds to every channel; not allowed as channel fields.
RESERVED_FIELDS = (TIME_FIELD, "t_s")
#: What a channel's field name may be when a log is written (a damper's `state_names` are the
#: /damper channel's fields): an ASCII identifier that is no Python keyword, so it is its own
#: protobuf field name and the name a reader finds, never renamed on the way.
FIELD_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
FIELD_NAME_RULE = "an ASCII identifier [A-Za-z_][A-Za-z0-9_]*, not a Python keyword"
BLOCK, SAMPLE = "Block", "Sample"

_F = descriptor_pb2.FieldDescriptorProto


def proto_identifier(name: str) -> str:
    """A valid protobuf field identifier for `name` (invalid characters become '_')."""
    ident = re.sub(r"[^A-Za-z0-9_]", "_", name)
    if not ident or ident[0].isdigit():
        ident = "f_" + ident
    if keyword.iskeyword(ident):
        ident += "_"
    return ident


def message_stem(name: str) -> str:
    """CamelCase message-name stem: '/fork' -> 'Fork', 'rider_accel' -> 'RiderAccel'."""
    parts = [p for p in re.split(r"[^A-Za-z0-9]+", name) if p]
    stem = "".join(p[:1].upper() + p[1:] for p in parts) or "Channel"
    return stem if not stem[0].isdigit() else "C" + stem


def fields_digest(field_names: tuple[str, ...]) -> str:
    """8 hex digits naming a field set (SHA-256 of the names, one per line)."""
    return hashlib.sha256("\n".join(field_names).encode()).hexdigest()[:8]


def field_names_problem(field_names: tuple[str, ...]) -> str | None:
    """What is wrong with the field names a new channel is given (None: nothing): each must be
    FIELD_NAME_RULE, none the reserved sample time (RESERVED_FIELDS), none twice. The writer
    holds every channel to it, and the damper registry holds a damper's `state_names` to it
    before any log is opened (forksim.fork.registry.check_damper)."""
    for name in field_names:
        if not isinstance(name, str):
            return f"field names must be strings, got {name!r}"
        if not (FIELD_NAME.fullmatch(name) and name.isascii()) or keyword.iskeyword(name):
            return f"{name!r} is not {FIELD_NAME_RULE}"
        if name in RESERVED_FIELDS:
            return f"{name!r} is reserved for the sample time (the log's {', '.join(RESERVED_FIELDS)})"
    dup = sorted({n for n in field_names if field_names.count(n) > 1})
    if dup:
        return f"{', '.join(map(repr, dup))} named twice"
    return None


def check_field_names(topic: str, field_names: tuple[str, ...]) -> tuple[str, ...]:
    """Validate a channel's field names and return their protobuf identifiers. Looser than
    `field_names_problem` (what a new channel is held to): a log written before that rule, with
    names a protobuf identifier renames, still reads."""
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


@dataclass(frozen=True)
class MessageType:
    """One runtime message type: its full name, its FileDescriptorSet, its fields."""

    name: str                      # e.g. forksim.log.v2.ForkBlock_1a2b3c4d
    data: bytes                    # serialized FileDescriptorSet
    field_names: tuple[str, ...]   # as the ride named them (t_ns not included)
    proto_names: tuple[str, ...]   # their protobuf identifiers, same order
    repeated: bool                 # Block (True) or Sample (False)


def _descriptor_set(message_name: str, proto_names: tuple[str, ...], repeated: bool) -> bytes:
    fdp = descriptor_pb2.FileDescriptorProto(name=f"{NAMESPACE.replace('.', '/')}/{message_name}.proto",
                                             package=NAMESPACE, syntax="proto3")
    msg = fdp.message_type.add(name=message_name)
    label = _F.LABEL_REPEATED if repeated else _F.LABEL_OPTIONAL
    msg.field.add(name=TIME_FIELD, number=1, type=_F.TYPE_SFIXED64, label=label)
    for i, name in enumerate(proto_names):
        msg.field.add(name=name, number=i + 2, type=_F.TYPE_DOUBLE, label=label)
    return descriptor_pb2.FileDescriptorSet(file=[fdp]).SerializeToString()


def channel_types(topic: str, field_names: tuple[str, ...], stem: str | None = None) -> tuple[MessageType, MessageType]:
    """The Block and Sample types of a channel (stem: default from the topic)."""
    names = tuple(field_names)
    problem = field_names_problem(names)
    if problem:
        raise LogError(f"channel '{topic}': {problem}")
    check_field_names(topic, names)
    stem = message_stem(stem or topic)
    digest = fields_digest(names)
    return (schema_for(f"{NAMESPACE}.{stem}{BLOCK}_{digest}", names),
            schema_for(f"{NAMESPACE}.{stem}{SAMPLE}_{digest}", names))


_NAME = re.compile(rf"^{re.escape(NAMESPACE)}\.[A-Za-z][A-Za-z0-9]*({BLOCK}|{SAMPLE})_([0-9a-f]{{8}})$")


def schema_for(full_name: str, field_names: tuple[str, ...]) -> MessageType:
    """The type named full_name (a name channel_types made) for these fields; LogError if the
    name is not one of forksim's or its digest does not match the fields."""
    match = _NAME.match(full_name)
    if match is None:
        raise LogError(f"schema '{full_name}': not a {NAMESPACE} telemetry type")
    names = tuple(field_names)
    if match.group(2) != fields_digest(names):
        raise LogError(f"schema '{full_name}': its digest does not match the fields {list(names)}")
    proto = check_field_names(full_name, names)
    repeated = match.group(1) == BLOCK
    return MessageType(name=full_name, data=_descriptor_set(full_name.rsplit(".", 1)[1], proto, repeated),
                       field_names=names, proto_names=proto, repeated=repeated)


def foxglove_schema(full_name: str) -> bytes:
    """The FileDescriptorSet of a Foxglove type ('foxglove.FrameTransforms', ...) from
    foxglove-schemas-protobuf; LogError if that package has no such type."""
    import importlib

    from mcap_protobuf.schema import build_file_descriptor_set

    package, _, short = full_name.partition(".")
    if package != "foxglove" or not short.isidentifier():
        raise LogError(f"schema '{full_name}': not a Foxglove type")
    try:
        module = importlib.import_module(f"foxglove_schemas_protobuf.{short}_pb2")
        cls = getattr(module, short)
    except (ImportError, AttributeError):
        raise LogError(f"schema '{full_name}': not in foxglove-schemas-protobuf") from None
    return build_file_descriptor_set(cls).SerializeToString()
