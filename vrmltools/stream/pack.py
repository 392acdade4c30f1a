"""``pack`` and ``unpack``: a :class:`Stream` to ``.vas`` bytes and back, mirrored.

Layouts come from :mod:`vrmltools.stream.format`.  ``unpack`` is strict (the first fault
raises a :class:`StreamError` naming the byte offset and packet); :func:`unpack_lenient`
returns every intact packet and the faults it met, using the packet index when it is intact
and a sequential scan otherwise.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from vrmltools.anim.channels import KINDS, MIN_CYCLE_S, MULTI_POINT, Channel, RouteNames, Timing
from vrmltools.collector import collector_paused
from vrmltools.errors import Diagnostic, Location, StreamError
from vrmltools.model.names import NAME
from vrmltools.stream import format as fmt
from vrmltools.stream.packets import (
    QUANTIZED,
    Change,
    DataPacket,
    DescriptionPacket,
    Frames,
    Level,
    Packet,
    Stream,
    apply_changes,
)
from vrmltools.stream.qcode import PacketTime, padded_bytes, valid_quantized
from vrmltools.stream.qread import BodyLayout, body_frames, present_channels, read_body
from vrmltools.stream.qwrite import Body, encode_bodies, encode_body

PACKET_HEAD = fmt.STRUCTS["packet"].size
PACKET_CRC_AT = PACKET_HEAD - 4  # the CRC is the packet header's last field
_CRC = struct.Struct(fmt.ENDIAN + "I")
INDEX_HEAD, INDEX_ENTRY = fmt.STRUCTS["index"].size, fmt.STRUCTS["index_entry"].size


# --- pack ------------------------------------------------------------------------------


MAX_U16 = 0xFFFF


def pack_string(text: str) -> bytes:
    data = text.encode("utf-8")
    if len(data) > MAX_U16:
        raise StreamError(f"a name of {len(data)} bytes does not fit a .vas string")
    return fmt.pack_record("string", {"length": len(data)}) + data


def pack_channel(channel: Channel) -> bytes:
    names = channel_names(channel)
    record = fmt.pack_record(
        "channel",
        {
            "number": channel.number,
            "type": fmt.CHANNEL_TYPES.index(channel.type),
            "kind": fmt.INTERPOLATOR_KINDS.index(channel.kind),
            "value_width": channel.width,
            "loop": int(channel.timing.loop),
            "enabled": int(channel.timing.enabled),
            "cycle_interval": channel.timing.cycle_interval,
            "start_time": channel.timing.start_time,
            "stop_time": channel.timing.stop_time,
            "name_count": len(names),
        },
    )
    return record + b"".join(pack_string(names[f]) for f in fmt.NAME_FIELDS)


def channel_names(channel: Channel) -> dict[str, str]:
    r = channel.routes
    return {
        "object": channel.object,
        "parent": channel.parent,
        "field": channel.field,
        "interpolator": channel.interpolator,
        "time_sensor": channel.time_sensor,
        "scope": channel.scope,
        "clock_out": r.clock_out,
        "clock_in": r.clock_in,
        "value_out": r.value_out,
        "value_in": r.value_in,
    }


def pack_frames(frames: Frames) -> bytes:
    head = fmt.pack_record(
        "block", {"channel": frames.channel, "edges": frames.edges, "frame_count": len(frames.keys)}
    )
    return b"".join(
        [
            head,
            np.ascontiguousarray(frames.cycles, fmt.CYCLE_DTYPE).tobytes(),
            np.ascontiguousarray(frames.keys, fmt.KEY_DTYPE).tobytes(),
            np.ascontiguousarray(frames.values, fmt.VALUE_DTYPE).tobytes(),
        ]
    )


def pack_change(change: Change) -> bytes:
    return fmt.pack_record("change", {"op": fmt.CHANGE_OPS.index(change.op)}) + pack_channel(
        change.channel
    )


def pack_packet(
    packet: Packet, rows: dict[int, Channel] | None = None, level: Level | None = None
) -> bytes:
    """One packet's bytes; a data packet of a ``quantized`` ``level`` needs the channel
    table in force (``rows``)."""
    if isinstance(packet, DataPacket) and level is not None and level.coding == QUANTIZED:
        if rows is None:
            raise ValueError("a quantized packet needs the channel table")
        at = PacketTime(packet.time, packet.duration)
        return _quantized_packet(packet, encode_body(packet.frames, rows, level, at))
    if isinstance(packet, DataPacket):
        kind, level_number, parts = 0, packet.level, [pack_frames(f) for f in packet.frames]
        duration = packet.duration
    else:
        kind, level_number, parts = 1, fmt.ALL_LEVELS, [pack_change(c) for c in packet.changes]
        duration = 0.0
    return _framed(kind, level_number, len(parts), parts, packet.time, duration)


def _quantized_packet(packet: DataPacket, body: bytes) -> bytes:
    return _framed(0, packet.level, len(packet.frames), [body], packet.time, packet.duration)


def _framed(
    kind: int, level: int, count: int, parts: list[bytes], time: float, duration: float
) -> bytes:
    """The packet header and the body; the CRC field is 0 until the packet is
    :func:`sealed` (its CRC starts from the stream header's, which counts the sizes)."""
    if count > MAX_U16:
        raise StreamError(f"{count} blocks do not fit one packet (at most {MAX_U16})")
    body = b"".join(parts)
    head = fmt.pack_record(
        "packet",
        {
            "kind": kind,
            "level": level,
            "count": count,
            "body_length": len(body),
            "time": time,
            "duration": duration,
            "crc32": 0,
        },
    )
    return head + body


def sealed(packet: bytes, seal: int) -> bytes:
    """The packet with its CRC started from ``seal``, the CRC of its stream's header: a
    packet is tied to the stream it was written for."""
    crc = fmt.crc32(packet[:PACKET_CRC_AT], packet[PACKET_HEAD:], seal=seal)
    return packet[:PACKET_CRC_AT] + _CRC.pack(crc) + packet[PACKET_HEAD:]


def pack_header(stream: Stream, info: dict[str, int | float]) -> bytes:
    parts = [
        fmt.pack_record(
            "stream_info",
            {
                **info,
                "duration": stream.duration,
                "packet_duration": stream.packet_duration,
                "level_count": len(stream.levels),
            },
        ),
        *(
            fmt.pack_record(
                "level",
                {
                    "level": lv.level,
                    "kind": fmt.LEVEL_KINDS.index(lv.kind),
                    "parameter": lv.parameter,
                    "coding": fmt.LEVEL_CODINGS.index(lv.coding),
                    "rotation_bits": lv.rotation_bits,
                    "vector_bits": lv.vector_bits,
                    "frame_rate": lv.frame_rate,
                },
            )
            for lv in stream.levels
        ),
        fmt.pack_record("channel_table", {"channel_count": len(stream.channels)}),
        *(pack_channel(c) for c in stream.channels),
    ]
    body = b"".join(parts)
    size = fmt.STRUCTS["preamble"].size + len(body) + fmt.STRUCTS["header_crc"].size
    preamble = fmt.pack_record(
        "preamble", {"magic": fmt.MAGIC, "version": fmt.VERSION, "flags": 0, "header_size": size}
    )
    return preamble + body + fmt.STRUCTS["header_crc"].pack(fmt.crc32(preamble, body))


def pack_index(entries: list[dict[str, int | float]], seal: int) -> bytes:
    body = fmt.pack_record("index", {"entry_count": len(entries)}) + b"".join(
        fmt.pack_record("index_entry", e) for e in entries
    )
    return body + fmt.STRUCTS["index_crc"].pack(fmt.crc32(body, seal=seal))


def pack_packets(stream: Stream) -> list[bytes]:
    """Every packet's bytes, following the channel table through description packets; the
    quantized bodies of each level are written together (:func:`encode_bodies`).  They
    are not :func:`sealed` yet: the header they are sealed with counts their sizes."""
    rows = {c.number: c for c in stream.channels}
    levels = {lv.level: lv for lv in stream.levels}
    out: list[bytes] = []
    bodies: dict[int, list[tuple[int, DataPacket, Body]]] = {}  # level -> where, what
    for packet in stream.packets:
        level = levels.get(packet.level) if isinstance(packet, DataPacket) else None
        if isinstance(packet, DescriptionPacket):
            rows = dict(rows)  # the bodies before it keep the table they were written under
            apply_changes(rows, packet)
            out.append(pack_packet(packet))
        elif isinstance(packet, DataPacket) and level is not None and level.coding == QUANTIZED:
            at = PacketTime(packet.time, packet.duration)
            body = (packet.frames, rows, at)
            bodies.setdefault(packet.level, []).append((len(out), packet, body))
            out.append(b"")
        else:
            out.append(pack_packet(packet, rows, level))
    for number, mine in bodies.items():
        written = encode_bodies([body for _, _, body in mine], levels[number])
        for (index, packet, _), data in zip(mine, written, strict=True):
            out[index] = _quantized_packet(packet, data)
    return out


@collector_paused
def pack(stream: Stream) -> bytes:
    """The stream as ``.vas`` bytes: Header Part, Data Part, packet index."""
    if len(stream.channels) > MAX_U16 or any(c.number > MAX_U16 for c in stream.channels):
        raise StreamError(f"{len(stream.channels)} channels: a .vas holds at most {MAX_U16}")
    packets = pack_packets(stream)
    sizes = [len(p) for p in packets]
    info: dict[str, int | float] = {
        "data_offset": 0,
        "data_length": sum(sizes),
        "index_offset": 0,
        "index_length": 0,
        "packet_count": len(packets),
        "average_packet_size": round(sum(sizes) / len(sizes)) if sizes else 0,
        "largest_packet_size": max(sizes, default=0),
    }
    header_size = len(pack_header(stream, info))
    offsets = list(np.cumsum([header_size, *sizes])[:-1]) if sizes else []
    entries: list[dict[str, int | float]] = [
        {
            "offset": int(offset),
            "size": size,
            "time": packet.time,
            "level": packet.level if isinstance(packet, DataPacket) else fmt.ALL_LEVELS,
            "kind": 0 if isinstance(packet, DataPacket) else 1,
        }
        for offset, size, packet in zip(offsets, sizes, stream.packets, strict=True)
    ]
    info.update(
        data_offset=header_size,
        index_offset=header_size + info["data_length"],
        index_length=INDEX_HEAD + len(entries) * INDEX_ENTRY + _CRC.size,
    )
    header = pack_header(stream, info)
    (seal,) = _CRC.unpack_from(header, len(header) - _CRC.size)
    return b"".join([header, *(sealed(p, seal) for p in packets), pack_index(entries, seal)])


# --- unpack ----------------------------------------------------------------------------

# Longer than any stream split writes (20 million frames), short enough that every frame
# number a reader computes from a time stays an exact integer.
MAX_STREAM_S = 1e12


@dataclass
class Reader:
    """Bounds-checked reads from the file's bytes; faults name the byte offset and packet
    (and ``duration``, once the header is read, bounds every packet's time)."""

    data: bytes
    name: str | None = None
    packet: int | None = None
    duration: float = MAX_STREAM_S
    seal: int = 0  # the header's CRC, where every later CRC starts (unpack_header sets it)

    def fail(self, message: str, offset: int, code: str = "S114") -> StreamError:
        return StreamError(
            message, Location(self.name, offset=offset), packet=self.packet, code=code
        )

    def need(self, offset: int, size: int, what: str) -> None:
        if offset < 0 or offset + size > len(self.data):
            raise self.fail(
                f"truncated: {what} needs {size} bytes at offset {offset}, "
                f"the file has {len(self.data)}",
                min(max(offset, 0), len(self.data)),
                "S112",
            )

    def record(self, layout: str, offset: int) -> tuple[dict[str, Any], int]:
        size = fmt.STRUCTS[layout].size
        self.need(offset, size, layout.replace("_", " "))
        return fmt.unpack_record(layout, self.data, offset), offset + size

    def string(self, offset: int) -> tuple[str, int]:
        # its length field read alone, without a record's dict: a header has 10 names a
        # channel, and they were half the time of reading it
        field = fmt.STRUCTS["string"]
        self.need(offset, field.size, "string")
        (length,) = field.unpack_from(self.data, offset)
        offset += field.size
        self.need(offset, length, "string")
        try:
            return self.data[offset : offset + length].decode("utf-8"), offset + length
        except UnicodeDecodeError:
            raise self.fail("a name is not UTF-8", offset) from None

    def array(self, dtype: np.dtype, count: int, offset: int) -> tuple[np.ndarray, int]:
        size = dtype.itemsize * count
        self.need(offset, size, "frame data")
        return np.frombuffer(self.data, dtype, count, offset).astype(
            dtype.newbyteorder("=")
        ), offset + size


def _code(table: tuple[str, ...], value: int, what: str, reader: Reader, at: int) -> str:
    index = int(value)
    if not 0 <= index < len(table):
        raise reader.fail(f"unknown {what} code {index}", at)
    return table[index]


def unpack_channel(reader: Reader, offset: int) -> tuple[Channel, int]:
    at = offset
    rec, offset = reader.record("channel", offset)
    if rec["name_count"] != len(fmt.NAME_FIELDS):
        raise reader.fail(f"a channel record has {rec['name_count']} names", at)
    names = {}
    for name in fmt.NAME_FIELDS:
        names[name], offset = reader.string(offset)
    width = int(rec["value_width"])
    kind = _code(fmt.INTERPOLATOR_KINDS, rec["kind"], "interpolator kind", reader, at)
    per_point = KINDS[kind]
    if width < 1 or width % per_point or (kind not in MULTI_POINT and width != per_point):
        raise reader.fail(f"channel {rec['number']} ({kind}) has values of width {width}", at)
    for name, text in names.items():  # written into the decoded world as they are
        if text and not NAME.fullmatch(text):
            raise reader.fail(f"channel {rec['number']}'s {name} {text!r} is no VRML name", at)
    if not (math.isfinite(rec["cycle_interval"]) and rec["cycle_interval"] >= MIN_CYCLE_S):
        raise reader.fail(
            f"channel {rec['number']}'s TimeSensor has cycleInterval {rec['cycle_interval']}"
            f" (it must be a finite number of at least {MIN_CYCLE_S:g} s)",
            at,
        )
    flags = {name: rec[name] for name in ("loop", "enabled")}
    if any(value not in (0, 1) for value in flags.values()):
        raise reader.fail(f"channel {rec['number']}'s TimeSensor flags are {flags}", at)
    if not math.isfinite(rec["start_time"]) or math.isnan(rec["stop_time"]):
        raise reader.fail(
            f"channel {rec['number']}'s TimeSensor has startTime {rec['start_time']} and "
            f"stopTime {rec['stop_time']} (a finite startTime, a stopTime that is a number)",
            at,
        )
    channel = Channel(
        number=int(rec["number"]),
        type=_code(fmt.CHANNEL_TYPES, rec["type"], "channel type", reader, at),
        kind=kind,
        object=names["object"],
        parent=names["parent"],
        field=names["field"],
        interpolator=names["interpolator"],
        time_sensor=names["time_sensor"],
        timing=Timing(
            float(rec["cycle_interval"]),
            bool(rec["loop"]),
            float(rec["start_time"]),
            float(rec["stop_time"]),
            bool(rec["enabled"]),
        ),
        keys=np.zeros(0),
        values=np.zeros((0, width)),
        scope=names["scope"],
        routes=RouteNames(
            names["clock_out"], names["clock_in"], names["value_out"], names["value_in"]
        ),
    )
    return channel, offset


@dataclass
class Header:
    """What the Header Part says: stream information, levels and the channel table."""

    info: dict[str, Any]
    levels: list[Level]
    channels: list[Channel]
    version: int
    header_size: int


def unpack_header(reader: Reader) -> Header:
    reader.need(0, len(fmt.MAGIC), "the magic number")
    if reader.data[: len(fmt.MAGIC)] != fmt.MAGIC:
        raise reader.fail("not a .vas stream file (no VAS magic number)", 0, "S110")
    pre, offset = reader.record("preamble", 0)
    if pre["version"] != fmt.VERSION:
        raise reader.fail(f"unsupported .vas version {pre['version']}", 8, "S111")
    size = int(pre["header_size"])
    if size < offset + fmt.STRUCTS["header_crc"].size:
        raise reader.fail(f"the header's size {size} is smaller than the header", 12, "S113")
    reader.need(0, size, "the header")
    crc_at = size - fmt.STRUCTS["header_crc"].size
    (stored,) = fmt.STRUCTS["header_crc"].unpack_from(reader.data, crc_at)
    if stored != fmt.crc32(reader.data[:crc_at]):
        raise reader.fail("the header is corrupt (CRC mismatch)", crc_at, "S113")
    reader.seal = stored
    info, offset = reader.record("stream_info", offset)
    for name in ("duration", "packet_duration"):
        if not 0 <= info[name] <= MAX_STREAM_S:  # NaN fails too
            raise reader.fail(f"the stream's {name} is {info[name]}", offset, "S113")
    levels: list[Level] = []
    for _ in range(int(info["level_count"])):
        at = offset
        rec, offset = reader.record("level", offset)
        kind = _code(fmt.LEVEL_KINDS, rec["kind"], "level kind", reader, at)
        coding = _code(fmt.LEVEL_CODINGS, rec["coding"], "level coding", reader, at)
        level = Level(
            int(rec["level"]),
            kind,
            float(rec["parameter"]),
            coding,
            int(rec["rotation_bits"]),
            int(rec["vector_bits"]),
            float(rec["frame_rate"]),
        )
        if coding == QUANTIZED and not valid_quantized(level):
            raise reader.fail(f"level {level.level} has an impossible quantized coding", at)
        if not 0 <= level.parameter < math.inf:  # NaN fails too
            raise reader.fail(f"level {level.level}'s parameter is {level.parameter}", at, "S113")
        if level.level == fmt.ALL_LEVELS or any(lv.level == level.level for lv in levels):
            raise reader.fail(f"level number {level.level} is not a level of its own", at, "S113")
        levels.append(level)
    table, offset = reader.record("channel_table", offset)
    channels = []
    for _ in range(int(table["channel_count"])):
        channel, offset = unpack_channel(reader, offset)
        channels.append(channel)
    if offset != crc_at:
        raise reader.fail("the header's size does not match its contents", offset, "S113")
    return Header(info, levels, channels, int(pre["version"]), size)


def unpack_packet(
    reader: Reader,
    offset: int,
    widths: dict[int, int],
    rows: dict[int, Channel] | None = None,
    levels: dict[int, Level] | None = None,
) -> tuple[Packet, int]:
    """The packet at ``offset`` and the offset after it; ``widths`` maps channel -> width.
    Packets of quantized levels need ``levels`` and the channel table in force (``rows``)."""
    packet, end, pending = _read_packet(reader, offset, widths, rows, levels)
    if pending is not None:
        _fill([pending])
    return packet, end


def unpack_data_packets(
    reader: Reader, places: Sequence[tuple[int, int, dict[int, Channel]]], levels: dict[int, Level]
) -> list[DataPacket]:
    """The data packets at ``places`` (packet number, offset, the channel table in force),
    the frames of their quantized bodies made together: several packets cost about the
    numpy calls of one.  Errors name the packet (``reader.packet``)."""
    out, pending = [], []
    for number, offset, rows in places:
        reader.packet = number
        try:
            widths = {n: c.width for n, c in rows.items()}
            packet, _, waiting = _read_packet(reader, offset, widths, rows, levels)
            if not isinstance(packet, DataPacket):
                raise reader.fail("a description packet where a data packet was expected", offset)
        finally:
            reader.packet = None
        out.append(packet)
        if waiting is not None:
            pending.append(waiting)
    _fill(pending)
    return out


class _Pending(NamedTuple):
    """A quantized data packet whose body's layout is read, its frames not made yet."""

    packet: DataPacket
    body: BodyLayout


def _read_packet(
    reader: Reader,
    offset: int,
    widths: dict[int, int],
    rows: dict[int, Channel] | None,
    levels: dict[int, Level] | None,
) -> tuple[Packet, int, _Pending | None]:
    """:func:`unpack_packet`, but a quantized data packet comes back without its frames,
    pending (:func:`_fill` makes the frames of many packets at once)."""
    start = offset
    head, offset, body_end = _packet_head(reader, offset)
    kind = _code(fmt.PACKET_KINDS, head["kind"], "packet kind", reader, start)
    count = int(head["count"])
    time = float(head["time"])
    if not _within(time, float(head["duration"]), reader.duration):
        raise reader.fail(
            f"a packet at {time:g} s lasting {float(head['duration']):g} s lies outside the "
            f"stream's {reader.duration:g} s",
            start,
        )
    packet: Packet
    level = (levels or {}).get(int(head["level"]))
    if kind == "data" and level is not None and level.coding == QUANTIZED:
        if rows is None:
            raise ValueError("a quantized packet needs the channel table")
        when = PacketTime(time, float(head["duration"]))
        body = _quantized_body(reader, start, offset, body_end, rows, level, when)
        if body.block_count != count:
            raise reader.fail("the packet's block count does not match its body", start)
        packet = DataPacket(time, float(head["duration"]), [], level.level)
        return packet, body_end, _Pending(packet, body)
    if kind == "data":
        frames = []
        for _ in range(count):
            block, offset = unpack_frames(reader, offset, widths)
            frames.append(block)
        packet = DataPacket(time, float(head["duration"]), frames, int(head["level"]))
    else:
        changes = []
        for _ in range(count):
            at = offset
            rec, offset = reader.record("change", offset)
            op = _code(fmt.CHANGE_OPS, rec["op"], "change", reader, at)
            channel, offset = unpack_channel(reader, offset)
            changes.append(Change(op, channel))
        packet = DescriptionPacket(time, changes)
    if offset != body_end:
        raise reader.fail("the packet body's length does not match its contents", offset)
    return packet, body_end, None


def _packet_head(reader: Reader, offset: int) -> tuple[dict[str, Any], int, int]:
    """The header of the packet at ``offset`` and where its body starts and ends, its
    CRC checked."""
    start = offset
    head, offset = reader.record("packet", offset)
    length = int(head["body_length"])
    reader.need(offset, length, "the packet body")
    if not _crc_matches(reader, start, offset + length):
        raise reader.fail(f"corrupt packet at offset {start} (CRC mismatch)", start)
    return head, offset, offset + length


def packet_presence(
    reader: Reader, offset: int, rows: dict[int, Channel], levels: dict[int, Level]
) -> list[int]:
    """The channels the data packet at ``offset`` holds (``rows``: the table in force),
    from its header and its blocks' headers, or a quantized body's presence bits: no
    frames are read, so a player finds where a channel next shows at little cost."""
    start = offset
    head, offset, end = _packet_head(reader, offset)
    if _code(fmt.PACKET_KINDS, head["kind"], "packet kind", reader, start) != "data":
        raise reader.fail("a description packet where a data packet was expected", start)
    level = levels.get(int(head["level"]))
    if level is not None and level.coding == QUANTIZED:
        try:
            present = present_channels(reader.data[offset:end], sorted(rows))
        except ValueError as failure:
            raise reader.fail(
                f"a quantized packet body does not decode: {failure}", start
            ) from None
        if len(present) != int(head["count"]):
            raise reader.fail("the packet's block count does not match its body", start)
        return present
    present = []
    for _ in range(int(head["count"])):
        block, channel, offset = _block_head(reader, offset, rows)
        frame = fmt.CYCLE_DTYPE.itemsize + fmt.KEY_DTYPE.itemsize
        frame += fmt.VALUE_DTYPE.itemsize * rows[channel].width
        offset += int(block["frame_count"]) * frame
        present.append(channel)
    if offset != end:
        raise reader.fail("the packet body's length does not match its contents", start)
    return present


def _within(time: float, duration: float, stream: float) -> bool:
    """Whether a packet's ``[time, time + duration]`` lies in a stream of ``stream``
    seconds (to a rounding of its own times)."""
    slack = 1e-9 * max(1.0, stream)
    return time >= 0 and duration >= 0 and time + duration <= stream + slack


def _quantized_body(
    reader: Reader,
    start: int,
    offset: int,
    end: int,
    rows: dict[int, Channel],
    level: Level,
    at: PacketTime,
) -> BodyLayout:
    try:
        body = read_body(reader.data[offset:end], rows, level, at)
    except (ValueError, IndexError) as failure:
        raise reader.fail(f"a quantized packet body does not decode: {failure}", start) from None
    if padded_bytes(body.bits) != end - offset:
        raise reader.fail("the packet body's length does not match its contents", start)
    return body


def _fill(pending: Sequence[_Pending]) -> None:
    """Give pending packets their frames, every body's second pass together (it never
    fails: :func:`~vrmltools.stream.qread.read_body` has checked the bodies)."""
    for p, frames in zip(pending, body_frames([p.body for p in pending]), strict=True):
        p.packet.frames = frames


def _block_head(
    reader: Reader, offset: int, table: dict[int, Any]
) -> tuple[dict[str, Any], int, int]:
    """A float64 block's header, its channel (one of ``table``'s) and where its frames start."""
    at = offset
    block, offset = reader.record("block", offset)
    channel = int(block["channel"])
    if channel not in table:
        raise reader.fail(f"frames of channel {channel}, which the channel table lacks", at)
    return block, channel, offset


def unpack_frames(reader: Reader, offset: int, widths: dict[int, int]) -> tuple[Frames, int]:
    block, channel, offset = _block_head(reader, offset, widths)
    n = int(block["frame_count"])
    cycles, offset = reader.array(fmt.CYCLE_DTYPE, n, offset)
    keys, offset = reader.array(fmt.KEY_DTYPE, n, offset)
    values, offset = reader.array(fmt.VALUE_DTYPE, n * widths[channel], offset)
    return Frames(
        channel, cycles, keys, values.reshape(n, widths[channel]), int(block["edges"])
    ), offset


@dataclass
class Unpacked:
    """A lenient read: the stream of intact packets, and every fault found on the way."""

    stream: Stream
    errors: list[StreamError] = field(default_factory=list)
    header: Header | None = None
    places: list[tuple[int, int, int]] = field(default_factory=list)  # (packet, offset, size)
    warnings: list[Diagnostic] = field(default_factory=list)  # the stream reads, but is off


def unpack(data: bytes, name: str | None = None) -> Stream:
    """The stream in ``.vas`` bytes; raises :class:`StreamError` at the first fault."""
    result = unpack_lenient(data, name)
    if result.errors:
        raise result.errors[0]
    return result.stream


def unpack_lenient(data: bytes, name: str | None = None, level: int | None = None) -> Unpacked:
    """Every intact packet (with ``level``: only that level's data packets, and every
    description packet); a bad header still raises (nothing can be read without it)."""
    reader = Reader(data, name)
    header = unpack_header(reader)
    reader.duration = float(header.info["duration"])
    errors: list[StreamError] = []
    entries = _index_entries(reader, header, errors)
    offsets = None if entries is None else [int(e["offset"]) for e in entries]
    skip = (
        set()
        if entries is None or level is None
        else {
            n
            for n, e in enumerate(entries)
            if e["kind"] == fmt.PACKET_KINDS.index("data") and e["level"] != level
        }
    )
    rows = {c.number: c for c in header.channels}
    widths = {n: c.width for n, c in rows.items()}
    levels = {lv.level: lv for lv in header.levels}
    packets: list[Packet] = []
    places: list[tuple[int, int, int]] = []
    pending: list[_Pending] = []
    number, offset = 0, int(header.info["data_offset"])
    data_end = offset + int(header.info["data_length"])
    skipped: list[int] = []
    while (offset < data_end) if offsets is None else (number < len(offsets)):
        if offsets is not None:
            offset = offsets[number]
        if number in skip:  # another level's: only whether it is intact (S116)
            skipped.append(number)
            number += 1
            continue
        reader.packet = number
        start = offset
        try:
            packet, offset, waiting = _read_packet(reader, offset, widths, rows, levels)
            if entries is not None:
                _check_entry(reader, entries[number], packet, start, offset)
        except StreamError as error:
            errors.append(error)
            if offsets is None:
                break  # no index to find the next packet by
            number += 1
            continue
        if isinstance(packet, DescriptionPacket):
            apply_changes(rows, packet)
            widths = {n: c.width for n, c in rows.items()}
        elif level is not None and packet.level != level:
            number += 1
            continue
        if waiting is not None:
            pending.append(waiting)
        packets.append(packet)
        places.append((number, start, offset - start))
        number += 1
    reader.packet = None
    _fill(pending)  # every quantized body's frames made together
    packets, places = _without_bad_frames(reader, packets, places, errors)
    stream = Stream(
        header.channels,
        packets,
        float(header.info["duration"]),
        float(header.info["packet_duration"]),
        header.levels,
    )
    damaged = [] if entries is None else [_damaged(reader, entries, n) for n in skipped]
    warnings = [d for d in damaged if d is not None] + _past_the_end(reader, header)
    return Unpacked(stream, errors, header, places, warnings)


def _crc_matches(reader: Reader, start: int, end: int) -> bool:
    """Whether the packet at ``start`` (its header read, its body up to ``end``) has the
    CRC its header says: of the header before the CRC, and of the body, started from the
    stream header's CRC."""
    data = reader.data
    (stored,) = _CRC.unpack_from(data, start + PACKET_CRC_AT)
    head, body = data[start : start + PACKET_CRC_AT], data[start + PACKET_HEAD : end]
    return bool(stored == fmt.crc32(head, body, seal=reader.seal))


def _damaged(reader: Reader, entries: list[dict[str, Any]], number: int) -> Diagnostic | None:
    """S116 when packet ``number``, of a level not read, fails its CRC: the level read
    does not need it, but the file is damaged."""
    entry = entries[number]
    start, size = int(entry["offset"]), int(entry["size"])
    whole = size >= PACKET_HEAD and start + size <= len(reader.data)
    if whole and _crc_matches(reader, start, start + size):
        return None
    return Diagnostic(
        "S116",
        f"packet {number} (level {entry['level']}) is corrupt; the level read does not use it",
        Location(reader.name, offset=start),
    )


def _past_the_end(reader: Reader, header: Header) -> list[Diagnostic]:
    """S115 for bytes after the Data Part and the index: no part of the stream says what
    they are (another file joined to this one, a write that went on), so they are left."""
    info = header.info
    end = max(
        int(info["data_offset"]) + int(info["data_length"]),
        int(info["index_offset"]) + int(info["index_length"]),
    )
    extra = len(reader.data) - end
    if extra <= 0:
        return []
    return [
        Diagnostic(
            "S115",
            f"{extra} bytes after the end of the stream (its index ends at byte {end}): ignored",
            Location(reader.name, offset=end),
        )
    ]


def _without_bad_frames(
    reader: Reader,
    packets: list[Packet],
    places: list[tuple[int, int, int]],
    errors: list[StreamError],
) -> tuple[list[Packet], list[tuple[int, int, int]]]:
    """The packets without those whose frames hold a value that is no number, or keys
    that leave [0, 1] or go back (a crafted file: the CRCs cannot tell); each such packet
    a fault at its offset.  One numpy pass over every block of the stream: the keys of
    all (a quantized block's may be doubles, or grid frames past its cycle), the values of
    lossless ones (quantized values are codes times a step, numbers by construction)."""
    blocks = [(k, f) for k, p in enumerate(packets) if isinstance(p, DataPacket) for f in p.frames]
    if not blocks:
        return packets, places
    keys = np.concatenate([f.keys for _, f in blocks])
    time = np.concatenate([f.cycles for _, f in blocks]) + keys
    sizes = np.array([len(f.keys) for _, f in blocks])
    first = np.cumsum(sizes) - sizes  # each block's first frame
    back = np.zeros(len(keys), dtype=bool)
    back[1:] = time[1:] < time[:-1]
    back[first] = False  # a block starts afresh
    bad_key = ~np.isfinite(keys) | (keys < 0) | (keys > 1) | back
    lossless = [b for b, (_, f) in enumerate(blocks) if f.quantum is None]
    values = np.concatenate([blocks[b][1].values.ravel() for b in lossless] or [np.zeros(0)])
    bad_value = ~np.isfinite(values)
    if not (bad_key.any() or bad_value.any()):
        return packets, places
    frame_block = np.repeat(np.arange(len(blocks)), sizes)
    counts = [blocks[b][1].values.size for b in lossless]
    value_block = np.repeat(np.array(lossless, dtype=np.intp), counts)
    faults: dict[int, str] = {}
    for block in np.unique(value_block[bad_value]).tolist():
        k, f = blocks[block]
        faults.setdefault(k, f"frames of channel {f.channel} hold a value that is no number")
    for block in np.unique(frame_block[bad_key]).tolist():
        k, f = blocks[block]
        faults.setdefault(k, f"frames of channel {f.channel} whose keys do not rise in [0, 1]")
    for k, message in sorted(faults.items()):
        number, start, _ = places[k]
        reader.packet = number
        errors.append(reader.fail(message, start))
    reader.packet = None
    keep = [k for k in range(len(packets)) if k not in faults]
    return [packets[k] for k in keep], [places[k] for k in keep]


def _check_entry(
    reader: Reader, entry: dict[str, Any], packet: Packet, start: int, end: int
) -> None:
    """A packet as its index entry describes it: size, time, kind and level."""
    kind = "data" if isinstance(packet, DataPacket) else "description"
    level = packet.level if isinstance(packet, DataPacket) else entry["level"]
    if (
        int(entry["size"]) != end - start
        or float(entry["time"]) != packet.time
        or fmt.PACKET_KINDS[int(entry["kind"])] != kind
        or int(entry["level"]) != level
    ):
        raise reader.fail("the packet is not the one its index entry describes", start)


def _index_entries(
    reader: Reader, header: Header, errors: list[StreamError]
) -> list[dict[str, Any]] | None:
    """The index entries, or None (and a fault) when the index is missing or corrupt."""
    try:
        return unpack_index(reader, header)
    except StreamError as error:
        errors.append(error)
        return None


def unpack_index(reader: Reader, header: Header) -> list[dict[str, Any]]:
    """The index entries (offset, size, time, level, kind of every packet); faults raise."""
    at = int(header.info["index_offset"])
    length = int(header.info["index_length"])
    reader.need(at, length, "the packet index")
    crc_at = at + length - fmt.STRUCTS["index_crc"].size
    (stored,) = fmt.STRUCTS["index_crc"].unpack_from(reader.data, crc_at)
    if stored != fmt.crc32(reader.data[at:crc_at], seal=reader.seal):
        raise reader.fail("the packet index is corrupt (CRC mismatch)", crc_at, "S113")
    head, offset = reader.record("index", at)
    if int(head["entry_count"]) != int(header.info["packet_count"]):
        raise reader.fail(
            f"the index lists {head['entry_count']} packets, the header "
            f"{header.info['packet_count']}",
            at,
            "S113",
        )
    entries = []
    for _ in range(int(head["entry_count"])):
        entry_at = offset
        entry, offset = reader.record("index_entry", offset)
        if not 0 <= int(entry["kind"]) < len(fmt.PACKET_KINDS):
            raise reader.fail(f"unknown packet kind code {entry['kind']}", entry_at, "S113")
        entries.append(entry)
    start = int(header.info["data_offset"])
    end = start + int(header.info["data_length"])
    for entry in entries:  # in file order, each in the Data Part, none over the next
        if not start <= int(entry["offset"]) <= end - int(entry["size"]):
            raise reader.fail("the packet index does not match the Data Part", at, "S113")
        start = int(entry["offset"]) + int(entry["size"])
    return entries
