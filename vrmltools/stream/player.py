"""Random access for players: the values of every channel at any time, from one packet.

A :class:`Player` reads the header and the packet index once; :meth:`Player.sample` then
finds the packet of the requested time and level through the index, reads that packet alone
(checking its CRC) and samples it, so seeking, rewinding and skipping cost one packet each.
Description packets up to the requested time are applied to the channel table first.

A channel a packet left out (culled at a rate level) holds the last value it showed
(before it first shows, the first value it shows).  Which packets hold each channel comes
from their presence bits or block headers, read once for the level the first time a
channel is missing (:class:`_Shown`); then only the packet that last showed the channel is
read, unless it was read already: playing a level reads each of its packets once, and a
seek reads the packet it lands in and, at most, one more for each channel it lacks.
"""

from __future__ import annotations

import bisect
from array import array
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np

from vrmltools.anim.channels import Channel
from vrmltools.errors import StreamError
from vrmltools.stream import format as fmt
from vrmltools.stream.pack import (
    Reader,
    packet_presence,
    unpack_data_packets,
    unpack_header,
    unpack_index,
    unpack_packet,
)
from vrmltools.stream.packets import DataPacket, DescriptionPacket, apply_changes, sample_packet

DATA, DESCRIPTION = fmt.PACKET_KINDS.index("data"), fmt.PACKET_KINDS.index("description")
_NONE = array("l")  # the packets holding a channel that never shows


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

    def _packet(self, level: int, k: int) -> DataPacket:
        """Packet ``k`` of ``level``; the one read last to be sampled is kept (a player
        samples it again every frame until the next)."""
        if self._last is not None and self._last[0] == (level, k):
            return self._last[1]
        (packet,) = self._read_data(level, [k])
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
        history.offer(k, packet)  # what it shows, for the packets after it that lack some
        values = sample_packet(packet, rows, np.array([t], dtype=np.float64))
        out = {number: v[0] for number, v in values.items()}
        missing = [number for number in rows if number not in out]
        return out | history.held(k, missing) if missing else out

    def sample_channel(self, number: int, t: float, level: int | None = None) -> np.ndarray:
        """One channel's value at ``t`` from level ``level`` (KeyError if it has none)."""
        return self.sample(t, level)[number]

    def _history(self, level: int) -> _Shown:
        """What the packets of ``level`` show, as far as known."""
        shown = self._shown.get(level)
        if shown is None:
            count = len(self.entries[level])
            packets = lambda ks: self._read_data(level, ks)  # noqa: E731
            shown = self._shown[level] = _Shown(packets, self._holds(level), count)
        return shown

    def _read_data(self, level: int, ks: list[int]) -> list[DataPacket]:
        """Data packets ``ks`` of ``level``, read together."""
        places = [
            (n, e["offset"], self.channels_at(e["time"]))
            for n, e in map(self.entries[level].__getitem__, ks)
        ]
        return unpack_data_packets(self.reader, places, self.levels)

    def _holds(self, level: int) -> Callable[[int], list[int]]:
        """The channels packet ``k`` of ``level`` holds, its frames not read."""

        def holds(k: int) -> list[int]:
            number, entry = self.entries[level][k]
            rows = self.channels_at(entry["time"])
            self.reader.packet = number
            try:
                return packet_presence(self.reader, entry["offset"], rows, self.levels)
            finally:
                self.reader.packet = None

        return holds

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
    """What the packets of one level show of the channels other packets leave out: which
    packets hold each channel (their presence read once, the first time a channel is
    missing), and the first and last value of each channel in the packets read lately
    (``KEPT`` of them: a long stream's would fill memory, and a packet lacking a channel
    mostly needs a recent one)."""

    KEPT = 64

    def __init__(
        self,
        packets: Callable[[list[int]], list[DataPacket]],
        holds: Callable[[int], list[int]],
        count: int,
    ) -> None:
        self._packets, self._holds, self._count = packets, holds, count
        self._holding: dict[int, array[int]] | None = None  # channel -> its packets, ascending
        self._ends: OrderedDict[int, dict[int, tuple[np.ndarray, np.ndarray]]] = OrderedDict()
        self._last_held: tuple[tuple[int, list[int]] | None, dict[int, np.ndarray]] = (None, {})

    def held(self, k: int, numbers: list[int]) -> dict[int, np.ndarray]:
        """The value over packet ``k``, which lacks them, of each channel of ``numbers``
        that shows at all: the last it showed before, else the first it shows after (the
        packets that hold those read together)."""
        if self._last_held[0] == (k, numbers):  # the same packet's next frame
            return self._last_held[1]
        index = self._index()
        where = {}  # channel -> (packet, 0 for its first value or 1 for its last)
        for number in numbers:
            holding = index.get(number, _NONE)
            i = bisect.bisect_left(holding, k)
            if i > 0:
                where[number] = (holding[i - 1], 1)
            elif i < len(holding):
                where[number] = (holding[i], 0)
        wanted = {j for j, _ in where.values()}
        ends = {j: self._ends[j] for j in wanted if j in self._ends}
        unread = sorted(wanted - ends.keys())
        for j, packet in zip(unread, self._packets(unread), strict=True):
            ends[j] = _ends(packet)
        for j in sorted(wanted):
            self._keep(j, ends[j])
        held = {number: ends[j][number][side] for number, (j, side) in where.items()}
        self._last_held = ((k, numbers), held)
        return held

    def offer(self, k: int, packet: DataPacket) -> None:
        """Packet ``k``, read to be sampled: what it shows, kept among the latest."""
        ends = self._ends.get(k)
        self._keep(k, _ends(packet) if ends is None else ends)

    def _keep(self, k: int, ends: dict[int, tuple[np.ndarray, np.ndarray]]) -> None:
        self._ends[k] = ends
        self._ends.move_to_end(k)
        if len(self._ends) > self.KEPT:
            self._ends.popitem(last=False)

    def _index(self) -> dict[int, array[int]]:
        if self._holding is None:
            self._holding = {}
            for k in range(self._count):
                for number in self._holds_intact(k):
                    self._holding.setdefault(number, array("l")).append(k)
        return self._holding

    def _holds_intact(self, k: int) -> list[int]:
        """What packet ``k`` holds; nothing when it is damaged: the others play on, and it
        fails when sampled itself."""
        try:
            return self._holds(k)
        except StreamError:
            return []


def _ends(packet: DataPacket) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Each channel's first and last value in ``packet`` (copies: the packet may go)."""
    return {f.channel: (f.values[0].copy(), f.values[-1].copy()) for f in packet.frames}
