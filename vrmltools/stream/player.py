"""Random access for players: the values of every channel at any time, from one packet.

A :class:`Player` reads the header and the packet index once; :meth:`Player.sample` then
finds the packet of the requested time and level through the index, reads that packet alone
(checking its CRC) and samples it, so seeking, rewinding and skipping cost one packet each.
Description packets up to the requested time are applied to the channel table first.
"""

from __future__ import annotations

import bisect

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
        entries = unpack_index(self.reader, self.header)
        self.data_entries = [
            (n, e) for n, e in enumerate(entries) if e["kind"] == DATA and e["level"] == level
        ]
        self.data_times = [e["time"] for _, e in self.data_entries]
        self.descriptions = [(n, e) for n, e in enumerate(entries) if e["kind"] == DESCRIPTION]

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

    def packet_at(self, t: float) -> DataPacket:
        """The data packet whose span holds ``t`` (the first or last one outside the stream)."""
        if not self.data_entries:
            raise ValueError(f"the stream has no data packets at level {self.level}")
        k = min(max(bisect.bisect_right(self.data_times, t) - 1, 0), len(self.data_entries) - 1)
        number, entry = self.data_entries[k]
        packet = self._read(number, entry["offset"], self.channels_at(t))
        assert isinstance(packet, DataPacket)
        return packet

    def sample(self, t: float) -> dict[int, np.ndarray]:
        """Every channel's value (width,) at stream time ``t``, from one packet (at the
        stream's end: the value the last cycle reached)."""
        rows = self.channels_at(t)
        packet = self.packet_at(t)
        values = sample_packet(packet, rows, np.array([t], dtype=np.float64))
        return {number: v[0] for number, v in values.items()}

    def _read(
        self, number: int, offset: int, rows: dict[int, Channel]
    ) -> DataPacket | DescriptionPacket:
        self.reader.packet = number
        try:
            packet, _ = unpack_packet(self.reader, offset, {n: c.width for n, c in rows.items()})
        finally:
            self.reader.packet = None
        return packet
