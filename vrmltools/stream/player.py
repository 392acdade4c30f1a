"""Random access for players: the values of every channel at any time, from one packet.

A :class:`Player` reads the header and the packet index once; :meth:`Player.sample` then
finds the packet of the requested time and level through the index, reads that packet alone
(checking its CRC) and samples it, so seeking, rewinding and skipping cost one packet each.
Description packets up to the requested time are applied to the channel table first.
"""

from __future__ import annotations

import bisect
from typing import Any

import numpy as np

from vrmltools.anim.channels import Channel
from vrmltools.stream import format as fmt
from vrmltools.stream.pack import Reader, unpack_header, unpack_index, unpack_packet
from vrmltools.stream.packets import DataPacket, DescriptionPacket, apply_changes, sample_packet

DATA, DESCRIPTION = fmt.PACKET_KINDS.index("data"), fmt.PACKET_KINDS.index("description")


class Player:
    """Seekable access to a ``.vas`` file's bytes at one bit-rate level."""

    def __init__(self, data: bytes, name: str | None = None, level: int = 0) -> None:
        self.reader = Reader(data, name)
        self.header = unpack_header(self.reader)
        self.level = level
        self.levels = {lv.level: lv for lv in self.header.levels}
        entries = unpack_index(self.reader, self.header)
        self.entries: dict[int, list[tuple[int, dict[str, Any]]]] = {k: [] for k in self.levels}
        for n, e in enumerate(entries):
            if e["kind"] == DATA:
                self.entries.setdefault(e["level"], []).append((n, e))
        self.times = {k: [e["time"] for _, e in v] for k, v in self.entries.items()}
        self.descriptions = [(n, e) for n, e in enumerate(entries) if e["kind"] == DESCRIPTION]

    @property
    def data_entries(self) -> list[tuple[int, dict[str, Any]]]:
        return self.entries.get(self.level, [])

    @property
    def duration(self) -> float:
        return float(self.header.info["duration"])

    def channels_at(self, t: float) -> dict[int, Channel]:
        """The channel table in force at time ``t``."""
        rows = {c.number: c for c in self.header.channels}
        for number, entry in self.descriptions:
            if entry["time"] > t:
                break
            packet = self._read(number, entry["offset"], rows)
            assert isinstance(packet, DescriptionPacket)
            apply_changes(rows, packet)
        return rows

    def packet_index(self, t: float, level: int | None = None) -> int:
        """Which data packet of the level holds ``t`` (the first or last outside the stream)."""
        level = self.level if level is None else level
        entries = self.entries.get(level)
        if not entries:
            raise ValueError(f"the stream has no data packets at level {level}")
        k = bisect.bisect_right(self.times[level], t) - 1
        return min(max(k, 0), len(entries) - 1)

    def packet_at(self, t: float, level: int | None = None) -> DataPacket:
        """The data packet whose span holds ``t`` (the first or last one outside the stream)."""
        level = self.level if level is None else level
        return self._packet(level, self.packet_index(t, level))

    def _packet(self, level: int, k: int) -> DataPacket:
        number, entry = self.entries[level][k]
        packet = self._read(number, entry["offset"], self.channels_at(entry["time"]))
        assert isinstance(packet, DataPacket)
        return packet

    def sample(self, t: float, level: int | None = None) -> dict[int, np.ndarray]:
        """Every channel's value (width,) at stream time ``t`` at ``level`` (default: the
        player's), from one packet (at the stream's end: the value the last cycle reached).
        Any level can be asked for at any time: each packet decodes on its own, so a player
        switches level at a packet boundary by asking for the next packet at another.  A
        channel the packet left out (culled) holds the last value it showed."""
        level = self.level if level is None else level
        rows = self.channels_at(t)
        k = self.packet_index(t, level)
        packet = self._packet(level, k)
        values = sample_packet(packet, rows, np.array([t], dtype=np.float64))
        out = {number: v[0] for number, v in values.items()}
        for number in rows:
            if number not in out:
                held = self._held(level, k, number)
                if held is not None:
                    out[number] = held
        return out

    def sample_channel(self, number: int, t: float, level: int | None = None) -> np.ndarray:
        """One channel's value at ``t`` from level ``level`` (KeyError if it has none)."""
        return self.sample(t, level)[number]

    def _held(self, level: int, k: int, number: int) -> np.ndarray | None:
        """The last value channel ``number`` showed before packet ``k`` of ``level`` (or the
        first it shows after, when it has shown none yet)."""
        count = len(self.entries[level])
        for j in [*range(k - 1, -1, -1), *range(k + 1, count)]:
            for frames in self._packet(level, j).frames:
                if frames.channel == number:
                    return frames.values[-1] if j < k else frames.values[0]
        return None

    def _read(
        self, number: int, offset: int, rows: dict[int, Channel]
    ) -> DataPacket | DescriptionPacket:
        self.reader.packet = number
        try:
            packet, _ = unpack_packet(
                self.reader, offset, {n: c.width for n, c in rows.items()}, rows, self.levels
            )
        finally:
            self.reader.packet = None
        return packet
