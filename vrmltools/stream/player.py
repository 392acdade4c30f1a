"""Random access for players: the values of every channel at any time, from one packet.

A :class:`Player` reads the header and the packet index once; :meth:`Player.sample` then
finds the packet of the requested time and level through the index, reads that packet alone
(checking its CRC) and samples it, so seeking, rewinding and skipping cost one packet each.
Description packets up to the requested time are applied to the channel table first.

A channel a packet left out (culled at a rate level) holds the last value it showed, which
only earlier packets know: each level keeps what its packets showed (:class:`_Shown`),
read forward once, so playing a level reads each of its packets once, and a seek reads at
most the packets between it and the furthest point read so far.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable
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
        self._shown: dict[int, _Shown] = {}
        self._last: tuple[tuple[int, int], DataPacket] | None = None  # the packet read last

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

    def _packet(self, level: int, k: int, keep: bool = True) -> DataPacket:
        """Packet ``k`` of ``level``; the one read last to be sampled is kept (a player
        samples it again every frame until the next)."""
        if self._last is not None and self._last[0] == (level, k):
            return self._last[1]
        number, entry = self.entries[level][k]
        packet = self._read(number, entry["offset"], self.channels_at(entry["time"]))
        assert isinstance(packet, DataPacket)
        if keep:
            self._last = ((level, k), packet)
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
        history = self._history(level)
        history.offer(k, packet)  # played in order, each packet is read once
        values = sample_packet(packet, rows, np.array([t], dtype=np.float64))
        out = {number: v[0] for number, v in values.items()}
        for number in rows:
            if number not in out:
                held = history.held(k, number)
                if held is not None:
                    out[number] = held
        return out

    def sample_channel(self, number: int, t: float, level: int | None = None) -> np.ndarray:
        """One channel's value at ``t`` from level ``level`` (KeyError if it has none)."""
        return self.sample(t, level)[number]

    def _history(self, level: int) -> _Shown:
        """What the packets of ``level`` showed, as far as read."""
        shown = self._shown.get(level)
        if shown is None:
            count = len(self.entries[level])
            shown = self._shown[level] = _Shown(lambda j: self._packet(level, j, False), count)
        return shown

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


class _Shown:
    """What the packets of one level showed, read forward from the first packet as far as
    asked: before packet ``k``, the last value each channel showed (``before[k]``), and the
    first value each channel showed at all."""

    def __init__(self, packet: Callable[[int], DataPacket], count: int) -> None:
        self._packet, self._count = packet, count
        self.before: list[dict[int, np.ndarray]] = [{}]
        self.first: dict[int, np.ndarray] = {}

    def held(self, k: int, number: int) -> np.ndarray | None:
        """Channel ``number``'s value over packet ``k``, which lacks it: the last it showed
        before, else the first it shows after (None when it never shows)."""
        self._read_to(k)
        value = self.before[k].get(number)
        if value is not None:
            return value
        while number not in self.first and len(self.before) <= self._count:
            self._read_to(len(self.before))  # shown nothing yet: read on to its first
        return self.first.get(number)

    def offer(self, k: int, packet: DataPacket) -> None:
        """Packet ``k``, read to be sampled: taken in when it is the next to read."""
        if len(self.before) == k + 1:
            self._take(packet)

    def _read_to(self, k: int) -> None:
        """Read on until ``before[k]`` is known."""
        while len(self.before) <= k:
            self._take(self._packet(len(self.before) - 1))

    def _take(self, packet: DataPacket) -> None:
        shown = dict(self.before[-1])
        for frames in packet.frames:
            shown[frames.channel] = frames.values[-1]
            self.first.setdefault(frames.channel, frames.values[0])
        self.before.append(shown)
