"""What a ``.vas`` file holds, for people and machines: ``stream-info`` and an annotated
hex dump (the golden fixtures' first form)."""

from __future__ import annotations

import contextlib
import struct
from typing import Any

from vrmltools.anim.channels import Channel
from vrmltools.errors import StreamError
from vrmltools.stream import format as fmt
from vrmltools.stream.pack import Unpacked, unpack_lenient
from vrmltools.stream.packets import DataPacket


def channel_info(channel: Channel) -> dict[str, Any]:
    t = channel.timing
    return {
        "number": channel.number,
        "type": channel.type,
        "kind": channel.kind,
        "object": channel.object,
        "parent": channel.parent,
        "field": channel.field,
        "interpolator": channel.interpolator,
        "time_sensor": channel.time_sensor,
        "scope": channel.scope,
        "width": channel.width,
        "cycle_interval": t.cycle_interval,
        "loop": t.loop,
        "start_time": t.start_time,
        "stop_time": t.stop_time,
        "enabled": t.enabled,
    }


def stream_info(data: bytes, name: str | None = None) -> dict[str, Any]:
    """Header, channel table, and per packet and level: time, size, channels, frames.
    A corrupt header raises; corrupt packets are listed under ``errors``."""
    unpacked = unpack_lenient(data, name)
    header = unpacked.header
    assert header is not None
    packets = []
    for (number, offset, size), packet in zip(
        unpacked.places, unpacked.stream.packets, strict=True
    ):
        row: dict[str, Any] = {
            "packet": number,
            "offset": offset,
            "size": size,
            "time": packet.time,
        }
        if isinstance(packet, DataPacket):
            row.update(
                kind="data",
                level=packet.level,
                duration=packet.duration,
                channels=len(packet.frames),
                frames=sum(len(f.keys) for f in packet.frames),
            )
        else:
            row.update(
                kind="description",
                changes=[{"op": c.op, "channel": c.channel.number} for c in packet.changes],
            )
        packets.append(row)
    return {
        "file": name,
        "version": header.version,
        "header_size": header.header_size,
        "stream": {k: header.info[k] for k in fmt.fields_of("stream_info")},
        "levels": [
            {
                "level": lv.level,
                "kind": lv.kind,
                "parameter": lv.parameter,
                "coding": lv.coding,
                "rotation_bits": lv.rotation_bits,
                "vector_bits": lv.vector_bits,
                "frame_rate": lv.frame_rate,
                "largest_packet_bits": 8
                * max((r["size"] for r in packets if r.get("level") == lv.level), default=0),
            }
            for lv in unpacked.stream.levels
        ],
        "channels": [channel_info(c) for c in unpacked.stream.channels],
        "packets": packets,
        "errors": [d.as_dict() for e in unpacked.errors for d in e.diagnostics],
        "warnings": [d.as_dict() for d in unpacked.warnings],
    }


def _rate(level: dict[str, Any]) -> str:
    """A compressed level: its bit rate, coding and largest packet in bits."""
    return (
        f" {level['parameter']:g} bit/s {level['coding']}"
        f" (largest packet {level['largest_packet_bits']} bits)"
    )


def format_stream_info(info: dict[str, Any]) -> str:
    s = info["stream"]
    lines = [
        f"file: {info['file']}",
        f"version {info['version']}, header {info['header_size']} bytes, "
        f"data {s['data_length']} bytes at {s['data_offset']}, "
        f"index {s['index_length']} bytes at {s['index_offset']}",
        f"duration {s['duration']:g} s in {s['packet_count']} packets of "
        f"{s['packet_duration']:g} s (average {s['average_packet_size']} bytes, "
        f"largest {s['largest_packet_size']})",
        "levels: "
        + ", ".join(
            f"{lv['level']} {lv['kind']}" + (_rate(lv) if lv["parameter"] else "")
            for lv in info["levels"]
        ),
        f"channels ({len(info['channels'])}):",
    ]
    for c in info["channels"]:
        scope = f" in PROTO {c['scope']}" if c["scope"] else ""
        lines.append(
            f"  {c['number']:>3} {c['type']:<11} {c['object']}.{c['field']} "
            f"(parent {c['parent'] or '-'}) from {c['kind']} {c['interpolator']}{scope}, "
            f"width {c['width']}, {c['time_sensor']} {c['cycle_interval']:g} s"
            f"{' loop' if c['loop'] else ''}{'' if c['enabled'] else ' disabled'}"
        )
    lines.append(f"packets ({len(info['packets'])}):")
    for p in info["packets"]:
        if p["kind"] == "data":
            what = (
                f"level {p['level']} {p['time']:g}+{p['duration']:g} s, "
                f"{p['channels']} channels, {p['frames']} frames"
            )
        else:
            what = f"description at {p['time']:g} s: " + ", ".join(
                f"{c['op']} {c['channel']}" for c in p["changes"]
            )
        lines.append(f"  {p['packet']:>4} @{p['offset']} {p['size']} bytes: {what}")
    if info["errors"]:
        lines.append(f"faults: {len(info['errors'])} (on stderr)")
    if info["warnings"]:
        lines.append(f"warnings: {len(info['warnings'])} (on stderr)")
    return "\n".join(lines) + "\n"


def fault_lines(info: dict[str, Any]) -> list[str]:
    """Each fault and warning of :func:`stream_info` as every command reports one:
    ``FILE:@OFFSET: error: MESSAGE [CODE]``."""
    return [
        f"{e['file']}:@{e['offset']}: {e['severity']}: {e['message']} [{e['code']}]"
        for e in info["errors"] + info["warnings"]
    ]


# --- annotated hex ---------------------------------------------------------------------


class _Annotator:
    """Walks the bytes with the same layouts as ``unpack``, one line per field."""

    def __init__(self, data: bytes) -> None:
        self.data, self.offset = data, 0
        self.lines: list[str] = []

    def take(self, size: int, label: str) -> bytes:
        chunk = self.data[self.offset : self.offset + size]
        if len(chunk) < size:
            raise StreamError(f"truncated at {label}", code="S112")
        for start in range(0, max(size, 1), 16):  # 16 bytes a line
            piece = chunk[start : start + 16].hex(" ")
            tail = f"  # {label}" if start == 0 else ""
            self.lines.append(f"{self.offset + start:06x}  {piece:<47}{tail}".rstrip())
        self.offset += size
        return chunk

    def record(self, layout: str, prefix: str = "") -> dict[str, Any]:
        values = fmt.unpack_record(layout, self.data, self.offset)
        for name, code, _ in fmt.LAYOUTS[layout]:
            size = fmt.struct_of_code(code)
            self.take(size, f"{prefix}{layout}.{name} = {values[name]!r}")
        return values

    def channel(self, prefix: str) -> int:
        rec = self.record("channel", prefix)
        for name in fmt.NAME_FIELDS:
            (length,) = fmt.STRUCTS["string"].unpack_from(self.data, self.offset)
            self.take(2, f"{prefix}{name} length = {length}")
            text = self.data[self.offset : self.offset + length].decode("utf-8", "replace")
            self.take(length, f"{prefix}{name} = {text!r}")
        return int(rec["value_width"])


def annotate(data: bytes, name: str | None = None, read: Unpacked | None = None) -> str:
    """The file as annotated hex: offset, bytes, and the field each run of bytes is.  The
    file is checked first (``read``: :func:`unpack_lenient` of it, when the caller has
    it): a corrupt header raises a located StreamError; a corrupt packet (its fault says
    why), or an index that is not there, is shown unread."""
    read = unpack_lenient(data, name) if read is None else read
    good = {number: offset for number, offset, _ in read.places}
    a = _Annotator(data)
    info, quantized, widths = _header_part(a)
    a.lines.append("# Data Part")
    data_end = min(info["data_offset"] + info["data_length"], len(data))
    for p in range(info["packet_count"]):
        if good.get(p) == a.offset:
            _packet(a, p, quantized, widths)
            continue
        # its fields cannot be trusted, nor where it ends: unread up to the next good one
        after = min((at for n, at in good.items() if n > p), default=data_end)
        if after > a.offset:
            a.lines.append(f"# packet {p}: corrupt, not read (the errors say why)")
            a.take(after - a.offset, f"{after - a.offset} bytes")
    a.lines.append("# Index")
    try:
        index = a.record("index")
        for e in range(index["entry_count"]):
            a.record("index_entry", f"entry[{e}] ")
        a.record("index_crc")
    except (StreamError, struct.error):
        a.lines.append("# no whole index: the rest unread")
        a.take(len(data) - a.offset, f"{len(data) - a.offset} bytes")
    if a.offset < len(data):  # S115: shown, as every byte of the file is
        a.lines.append("# After the stream (not part of it)")
        a.take(len(data) - a.offset, f"{len(data) - a.offset} bytes, ignored")
    return "\n".join(a.lines) + "\n"


def annotate_unread(data: bytes) -> str:
    """The annotated dump of a file whose header does not read (cut short, or its CRC
    wrong): its fields as far as they go, then every other byte, unread."""
    a = _Annotator(data)
    # the field that does not read is where the unread bytes start
    with contextlib.suppress(StreamError, struct.error, KeyError, UnicodeDecodeError):
        _header_part(a)
    a.lines.append("# the header does not read (the error says why): the rest unread")
    if a.offset < len(data):
        a.take(len(data) - a.offset, f"{len(data) - a.offset} bytes")
    return "\n".join(a.lines) + "\n"


def _header_part(a: _Annotator) -> tuple[dict[str, Any], set[int], dict[int, int]]:
    """The header's lines; its stream info, quantized levels and channel widths."""
    a.lines.append("# Header Part")
    a.record("preamble")
    info = a.record("stream_info")
    quantized = set()
    for i in range(info["level_count"]):
        rec = a.record("level", f"level[{i}] ")
        if fmt.LEVEL_CODINGS[rec["coding"]] == "quantized":
            quantized.add(rec["level"])
    table = a.record("channel_table")
    widths = {}
    for i in range(table["channel_count"]):
        number = fmt.unpack_record("channel", a.data, a.offset)["number"]
        widths[number] = a.channel(f"channel[{i}] ")
    a.record("header_crc")
    return info, quantized, widths


def _packet(a: _Annotator, p: int, quantized: set[int], widths: dict[int, int]) -> None:
    """Packet ``p``'s lines (a description packet changes ``widths`` from here on)."""
    head = a.record("packet", f"packet[{p}] ")
    if head["kind"] == 0 and head["level"] in quantized:
        size = head["body_length"]
        a.take(size, f"packet[{p}] quantized body ({head['count']} blocks, {size} bytes)")
        return
    for b in range(head["count"]):
        if head["kind"] == 1:  # the channel table as it stands from here on
            change = a.record("change", f"packet[{p}] change[{b}] ")
            number = fmt.unpack_record("channel", a.data, a.offset)["number"]
            width = a.channel(f"packet[{p}] change[{b}] ")
            if fmt.CHANGE_OPS[change["op"]] != "remove":
                widths[number] = width
            continue
        block = a.record("block", f"packet[{p}] block[{b}] ")
        n, width = block["frame_count"], widths[block["channel"]]
        a.take(4 * n, f"packet[{p}] block[{b}] cycles (uint32 x {n})")
        a.take(8 * n, f"packet[{p}] block[{b}] keys (float64 x {n})")
        a.take(8 * n * width, f"packet[{p}] block[{b}] values (float64 x {n * width})")


def parse_hex(text: str) -> bytes:
    """The bytes of an annotated hex dump (comments and offsets ignored)."""
    out = bytearray()
    for line in text.splitlines():
        body = line.split("#", 1)[0].split()
        if body:
            out.extend(bytes.fromhex("".join(body[1:])))
    return bytes(out)
