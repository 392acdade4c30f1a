"""The ``.vas`` byte layouts, declared once (the twin of ``docs/stream-format.md``).

Every layout is a list of ``(field, struct code, meaning)`` rows, little-endian, no padding;
:func:`struct_of` turns a layout into a :class:`struct.Struct` and the docs tables list the
same rows (``tests/test_stream_format.py`` checks that they agree).  Arrays of frames are
read with ``np.frombuffer`` through the dtypes at the end.
"""

from __future__ import annotations

import struct
import zlib
from typing import Any

import numpy as np

MAGIC = b"\x89VAS\r\n\x1a\n"  # PNG-style: catches text-mode and 7-bit transfer damage
VERSION = 4  # 2: level records say how their data packets are coded; 3: quantized
# blocks carry their own quantizer and spanning blocks send no edge keys; 4: the CRCs of
# packets and index start from the header's, so a packet of another stream is refused
ENDIAN = "<"

Layout = list[tuple[str, str, str]]

LAYOUTS: dict[str, Layout] = {
    "preamble": [
        ("magic", "8s", "89 56 41 53 0D 0A 1A 0A (\\x89VAS\\r\\n\\x1a\\n)"),
        ("version", "H", "format version, 4"),
        ("flags", "H", "reserved, 0"),
        ("header_size", "I", "bytes of the whole Header Part, its CRC included"),
    ],
    "stream_info": [
        ("data_offset", "Q", "byte offset of the Data Part"),
        ("data_length", "Q", "bytes of the Data Part"),
        ("index_offset", "Q", "byte offset of the packet index"),
        ("index_length", "Q", "bytes of the packet index, its CRC included"),
        ("packet_count", "I", "packets in the Data Part (every level, description packets too)"),
        ("average_packet_size", "I", "mean packet size in bytes, header included"),
        ("largest_packet_size", "I", "largest packet size in bytes"),
        ("duration", "d", "stream duration in seconds"),
        ("packet_duration", "d", "seconds per data packet"),
        ("level_count", "H", "bit-rate levels L; L level records follow"),
    ],
    "level": [
        ("level", "B", "level number: the K-th --rate, or 0 lossless without --rate"),
        ("kind", "B", "LEVEL_KINDS code"),
        ("parameter", "d", "bit rate or error bound of the level's compression (0: lossless)"),
        ("coding", "B", "LEVEL_CODINGS code: how the level's data packets are written"),
        ("rotation_bits", "B", "rotation bits a component at full weight (quantized, else 0)"),
        ("vector_bits", "B", "vector step 2^-N at full weight (quantized, else 0)"),
        ("frame_rate", "d", "the key grid, frames a second (quantized, else 0)"),
    ],
    "channel_table": [
        ("channel_count", "I", "channels TC; TC channel records follow"),
    ],
    "channel": [
        ("number", "H", "channel number"),
        ("type", "B", "CHANNEL_TYPES code"),
        ("kind", "B", "INTERPOLATOR_KINDS code"),
        ("value_width", "I", "doubles per frame value"),
        ("loop", "B", "TimeSensor.loop (0 or 1)"),
        ("enabled", "B", "TimeSensor.enabled (0 or 1)"),
        ("cycle_interval", "d", "TimeSensor.cycleInterval, seconds"),
        ("start_time", "d", "TimeSensor.startTime"),
        ("stop_time", "d", "TimeSensor.stopTime"),
        ("name_count", "B", "strings that follow, in NAME_FIELDS order"),
    ],
    "string": [
        ("length", "H", "bytes of UTF-8 text that follow"),
    ],
    "header_crc": [
        ("crc32", "I", "CRC-32 of every Header Part byte before it"),
    ],
    "packet": [
        ("kind", "B", "PACKET_KINDS code"),
        ("level", "B", "bit-rate level (255 for description packets: every level)"),
        ("count", "H", "M: channel blocks (data) or changes (description)"),
        ("body_length", "I", "bytes of the body after this header"),
        ("time", "d", "time stamp: packet start, seconds"),
        ("duration", "d", "seconds the packet covers"),
        ("crc32", "I", "CRC-32 of the header bytes before it and of the body, from `header_crc`"),
    ],
    "block": [
        ("channel", "H", "channel number"),
        ("edges", "B", "bit 0: first frame is an edge frame, bit 1: last frame is"),
        ("frame_count", "I", "n; then n uint32 cycles, n float64 keys, n x width float64"),
    ],
    "change": [
        ("op", "B", "CHANGE_OPS code; a channel record follows"),
    ],
    "index": [
        ("entry_count", "I", "index entries, one per packet, in file order"),
    ],
    "index_entry": [
        ("offset", "Q", "byte offset of the packet"),
        ("size", "I", "bytes of the packet, header included"),
        ("time", "d", "the packet's time stamp"),
        ("level", "B", "the packet's level"),
        ("kind", "B", "the packet's kind"),
    ],
    "index_crc": [
        ("crc32", "I", "CRC-32 of every index byte before it, from `header_crc`"),
    ],
}

# Enumerations as data: a code is the position in its tuple.
CHANNEL_TYPES: tuple[str, ...] = (
    "position",
    "rotation",
    "scale",
    "scalar",
    "color",
    "coordinates",
    "normals",
    "viewpoint",
    "center",
    "vector",
)
INTERPOLATOR_KINDS: tuple[str, ...] = (
    "PositionInterpolator",
    "OrientationInterpolator",
    "ScalarInterpolator",
    "ColorInterpolator",
    "CoordinateInterpolator",
    "NormalInterpolator",
)
LEVEL_KINDS: tuple[str, ...] = ("lossless", "shcm")
LEVEL_CODINGS: tuple[str, ...] = ("float64", "quantized")
PACKET_KINDS: tuple[str, ...] = ("data", "description")
CHANGE_OPS: tuple[str, ...] = ("add", "remove", "redefine")
NAME_FIELDS: tuple[str, ...] = (
    "object",
    "parent",
    "field",
    "interpolator",
    "time_sensor",
    "scope",
    "clock_out",
    "clock_in",
    "value_out",
    "value_in",
)
ALL_LEVELS = 255

ENUMS: dict[str, tuple[str, ...]] = {
    "CHANNEL_TYPES": CHANNEL_TYPES,
    "INTERPOLATOR_KINDS": INTERPOLATOR_KINDS,
    "LEVEL_KINDS": LEVEL_KINDS,
    "LEVEL_CODINGS": LEVEL_CODINGS,
    "PACKET_KINDS": PACKET_KINDS,
    "CHANGE_OPS": CHANGE_OPS,
    "NAME_FIELDS": NAME_FIELDS,
}

CYCLE_DTYPE = np.dtype("<u4")
KEY_DTYPE = np.dtype("<f8")
VALUE_DTYPE = np.dtype("<f8")


def struct_of(name: str) -> struct.Struct:
    return struct.Struct(ENDIAN + "".join(code for _, code, _ in LAYOUTS[name]))


STRUCTS: dict[str, struct.Struct] = {name: struct_of(name) for name in LAYOUTS}


FIELDS: dict[str, tuple[str, ...]] = {
    name: tuple(f for f, _, _ in layout) for name, layout in LAYOUTS.items()
}


def fields_of(name: str) -> tuple[str, ...]:
    return FIELDS[name]


def pack_record(name: str, values: dict[str, Any]) -> bytes:
    return STRUCTS[name].pack(*(values[f] for f in fields_of(name)))


def unpack_record(name: str, data: bytes | memoryview, offset: int) -> dict[str, Any]:
    return dict(zip(fields_of(name), STRUCTS[name].unpack_from(data, offset), strict=True))


def crc32(*parts: bytes | memoryview, seal: int = 0) -> int:
    """CRC-32 of the parts in turn, started from ``seal`` (the header's CRC, for the
    parts after the header)."""
    crc = seal
    for part in parts:
        crc = zlib.crc32(part, crc)
    return crc & 0xFFFFFFFF


def struct_of_code(code: str) -> int:
    """Bytes of one field's struct code."""
    return struct.calcsize(ENDIAN + code)
