"""Foxglove's well-known message schemas as JSON Schema, taken from the foxglove-sdk package.

Foxglove's panels (3D, Log, Map) recognise a channel by its schema name
(`foxglove.FrameTransform`, `foxglove.Log`, ...) in any of its encodings; burnout records
JSON, so it needs the JSON Schema form. The foxglove-sdk wheel ships each schema as the
protobuf `FileDescriptorSet` its compiled core encodes with (`foxglove.messages.X
.get_schema()`); this module turns that descriptor into the JSON Schema of the JSON
encoding Foxglove documents (proto field names; `google.protobuf.Timestamp` and
`Duration` as `{sec, nsec}` objects; enums as their integer values; bytes as base64
strings), so the definitions come from the installed SDK rather than a hand-written copy.

The descriptor is read with a small protobuf wire-format decoder (the protobuf runtime is
not a dependency): only the `descriptor.proto` fields a schema needs.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator

# descriptor.proto field numbers (google/protobuf/descriptor.proto)
_FILE, _FILE_PACKAGE, _FILE_MESSAGE, _FILE_ENUM = 1, 2, 4, 5
_MSG_NAME, _MSG_FIELD, _MSG_NESTED, _MSG_ENUM = 1, 2, 3, 4
_FIELD_NAME, _FIELD_LABEL, _FIELD_TYPE, _FIELD_TYPE_NAME, _FIELD_PROTO3_OPTIONAL = 1, 4, 5, 6, 17
_ENUM_NAME, _ENUM_VALUE = 1, 2
_LABEL_REPEATED = 3
_T_BOOL, _T_STRING, _T_MESSAGE, _T_BYTES, _T_ENUM = 8, 9, 11, 12, 14
_T_FLOAT = {1, 2}  # double, float
_T_UNSIGNED = {4, 6, 7, 13}  # uint64, fixed64, fixed32, uint32
_T_SIGNED = {3, 5, 15, 16, 17, 18}  # int64, int32, sfixed32, sfixed64, sint32, sint64

_NSEC = {"type": "integer", "minimum": 0, "maximum": 999_999_999}
_WELL_KNOWN = {
    "google.protobuf.Timestamp": {"type": "object", "title": "time", "properties": {
        "sec": {"type": "integer", "minimum": 0}, "nsec": _NSEC}},
    "google.protobuf.Duration": {"type": "object", "title": "duration", "properties": {
        "sec": {"type": "integer"}, "nsec": _NSEC}},
}


def _varint(buf: bytes, pos: int) -> tuple[int, int]:
    out = shift = 0
    while True:
        b = buf[pos]
        pos += 1
        out |= (b & 0x7F) << shift
        if b < 0x80:
            return out, pos
        shift += 7


def _fields(buf: bytes) -> Iterator[tuple[int, int | bytes]]:
    """(field number, value) of each field of one protobuf message: varints as int,
    length-delimited as bytes; fixed-width fields are skipped (descriptors use none)."""
    pos = 0
    while pos < len(buf):
        key, pos = _varint(buf, pos)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, pos = _varint(buf, pos)
            yield number, value
        elif wire == 2:
            n, pos = _varint(buf, pos)
            yield number, buf[pos:pos + n]
            pos += n
        elif wire == 1:
            pos += 8
        elif wire == 5:
            pos += 4
        else:
            raise ValueError(f"protobuf descriptor: wire type {wire} at byte {pos}")


def _collect(data: bytes) -> tuple[dict[str, list], dict[str, list]]:
    """Messages (full name -> fields) and enums (full name -> [(name, number)]) of a
    FileDescriptorSet."""
    messages: dict[str, list] = {}
    enums: dict[str, list] = {}

    def enum(prefix: str, body: bytes) -> None:
        name, values = "", []
        for num, v in _fields(body):
            if num == _ENUM_NAME:
                name = bytes(v).decode()
            elif num == _ENUM_VALUE:
                vf = dict(_fields(v))  # type: ignore[arg-type]
                values.append((bytes(vf.get(1, b"")).decode(), int(vf.get(2, 0))))
        enums[f"{prefix}.{name}"] = values

    def message(prefix: str, body: bytes) -> None:
        items = list(_fields(body))
        name = next(bytes(v).decode() for n, v in items if n == _MSG_NAME)
        full = f"{prefix}.{name}"
        fields = []
        for num, v in items:
            if num == _MSG_FIELD:
                fields.append(dict(_fields(v)))  # type: ignore[arg-type]
            elif num == _MSG_NESTED:
                message(full, v)  # type: ignore[arg-type]
            elif num == _MSG_ENUM:
                enum(full, v)  # type: ignore[arg-type]
        messages[full] = fields

    for num, fbody in _fields(data):
        if num != _FILE:
            continue
        items = list(_fields(fbody))  # type: ignore[arg-type]
        package = next((bytes(v).decode() for n, v in items if n == _FILE_PACKAGE), "")
        for n, v in items:
            if n == _FILE_MESSAGE:
                message(package, v)  # type: ignore[arg-type]
            elif n == _FILE_ENUM:
                enum(package, v)  # type: ignore[arg-type]
    return messages, enums


def descriptor_to_jsonschema(full_name: str, data: bytes) -> dict:
    """The JSON Schema of message `full_name` (e.g. "foxglove.Log") described by the
    protobuf FileDescriptorSet `data`."""
    messages, enums = _collect(data)

    def field_schema(f: dict) -> dict:
        t = f.get(_FIELD_TYPE)
        type_name = bytes(f.get(_FIELD_TYPE_NAME, b"")).lstrip(b".").decode()
        if t in _T_FLOAT:
            s: dict = {"type": "number"}
        elif t in _T_UNSIGNED:
            s = {"type": "integer", "minimum": 0}
        elif t in _T_SIGNED:
            s = {"type": "integer"}
        elif t == _T_BOOL:
            s = {"type": "boolean"}
        elif t == _T_STRING:
            s = {"type": "string"}
        elif t == _T_BYTES:
            s = {"type": "string", "contentEncoding": "base64"}
        elif t == _T_ENUM:
            s = {"title": type_name, "oneOf": [{"title": n, "const": v}
                                               for n, v in enums[type_name]]}
        elif t == _T_MESSAGE:
            s = dict(_WELL_KNOWN[type_name]) if type_name in _WELL_KNOWN else obj(type_name)
        else:
            raise ValueError(f"{full_name}: protobuf field type {t} not supported")
        if f.get(_FIELD_LABEL) == _LABEL_REPEATED:
            return {"type": "array", "items": s}
        return s

    def obj(name: str) -> dict:
        fields = messages[name]
        props = {bytes(f[_FIELD_NAME]).decode(): field_schema(f) for f in fields}
        required = [bytes(f[_FIELD_NAME]).decode() for f in fields
                    if not f.get(_FIELD_PROTO3_OPTIONAL)]
        return {"title": name, "type": "object", "properties": props, "required": required}

    if full_name not in messages:
        raise ValueError(f"{full_name}: not in the descriptor ({', '.join(messages)})")
    return obj(full_name)


@functools.cache
def foxglove_jsonschema(name: str) -> dict:
    """JSON Schema of the Foxglove message `name` ("FrameTransform", "Log", ...) from the
    installed foxglove-sdk. Cached: the schema of a given SDK never changes. Callers get
    the shared dict and must copy it before changing it."""
    from foxglove import messages

    schema = getattr(messages, name).get_schema()
    if schema.encoding != "protobuf":
        raise ValueError(f"foxglove.{name}: expected a protobuf schema from the SDK, "
                         f"got {schema.encoding!r}")
    return descriptor_to_jsonschema(schema.name, bytes(schema.data))
