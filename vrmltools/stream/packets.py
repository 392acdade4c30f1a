"""Packets: a stream's data cut into time slices that each decode on their own (section 2.4).

Pipeline: ``[Channel] --packetize--> [DataPacket] --pack--> bytes`` and back through
``unpack`` and :func:`channels_from_packets`.  A packet holds, per channel, the keys inside
its span plus edge frames at both ends sampled from the original keys, so a player can seek
to any packet.  Compression (culling, several bit-rate levels) works on ``[DataPacket]``
between packetize and pack; every packet carries its ``level``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from vrmltools.anim.channels import Channel, Timing
from vrmltools.anim.interpolate import (
    Side,
    cycle_position,
    sample_channels,
    sample_runs,
    sharing_keys,
)
from vrmltools.errors import StreamError

LEAD, TRAIL = 1, 2  # Frames.edges bits: the first / last frame is an edge frame
LOSSLESS = "lossless"
FLOAT64, QUANTIZED = "float64", "quantized"


@dataclass(eq=False, slots=True)
class Frames:
    """One channel's frames in one packet: the TimeSensor's state, ``cycles`` (n,) uint32
    and ``keys`` (n,) fractions of the cycle, with ``values`` (n, width).  A key frame's
    stream time is (cycle + key) x cycleInterval; edge frames hold the state at the
    packet's boundary."""

    channel: int
    cycles: np.ndarray
    keys: np.ndarray
    values: np.ndarray
    edges: int = 0  # LEAD | TRAIL
    quantum: int | None = None  # quantized levels: the block's rotation bits or vector step
    # exponent (``vrmltools.stream.qcode``); None: the level's own

    def times(self, interval: float) -> np.ndarray:
        return self.cycles * interval + self.keys * interval

    def keyframes(self) -> slice:
        """The frames that are original keys (not edge frames)."""
        start = 1 if self.edges & LEAD else 0
        stop = len(self.keys) - (1 if self.edges & TRAIL else 0)
        return slice(start, max(start, stop))


@dataclass(eq=False)
class DataPacket:
    """Frames of up to every channel over ``[time, time + duration]`` at one level."""

    time: float
    duration: float
    frames: list[Frames]
    level: int = 0


@dataclass(eq=False)
class Change:
    """One channel-table change: ``add``, ``remove`` or ``redefine`` (a table row)."""

    op: str
    channel: Channel


@dataclass(eq=False)
class DescriptionPacket:
    """A channel-table change in mid-stream, effective from ``time`` on."""

    time: float
    changes: list[Change]


Packet = DataPacket | DescriptionPacket


@dataclass(frozen=True)
class Level:
    """A bit-rate level: ``kind`` lossless (level 0), or a compression with its parameter."""

    level: int = 0
    kind: str = LOSSLESS
    parameter: float = 0.0  # bit rate or error bound of the compression; 0 for lossless
    coding: str = FLOAT64  # how its data packets are written: float64 blocks or quantized
    rotation_bits: int = 0  # quantized: bits per smallest-three component
    vector_bits: int = 0  # quantized: bits per vector component in its packet range
    frame_rate: float = 0.0  # quantized: the key grid, frames a second

    @property
    def lossy(self) -> bool:
        return self.kind != LOSSLESS


@dataclass(eq=False)
class Stream:
    """A whole stream: the channel table (rows without keys), packets, timing and levels."""

    channels: list[Channel]
    packets: list[Packet]
    duration: float
    packet_duration: float
    levels: list[Level] = field(default_factory=lambda: [Level()])

    def data_packets(self, level: int = 0) -> list[DataPacket]:
        return [p for p in self.packets if isinstance(p, DataPacket) and p.level == level]


def table_row(channel: Channel) -> Channel:
    """The channel as a row of the channel table: everything but its keys."""
    return replace(channel, keys=np.zeros(0), values=np.zeros((0, channel.width), dtype=np.float64))


def stream_duration(channels: list[Channel]) -> float:
    """The longest cycle (the default stream duration)."""
    return max((c.timing.cycle_interval for c in channels), default=0.0)


MAX_PACKETS = 1_000_000
MAX_FRAMES = 20_000_000  # frames of one channel over the whole stream


def packet_count(duration: float, packet: float) -> int:
    ratio = duration / packet - 1e-9  # inf for a packet of a denormal length
    if not ratio <= MAX_PACKETS:
        raise StreamError(
            f"{duration:g} s in packets of {packet:g} s makes {math.ceil(ratio):.3g} packets "
            f"(at most {MAX_PACKETS}); choose longer packets"
            if math.isfinite(ratio)
            else f"packets of {packet:g} s are too short for {duration:g} s; choose longer ones",
            code="S104",
        )
    return max(1, math.ceil(ratio))


def unrolled(channel: Channel, duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cycles, keys, row index into values) of every key up to ``duration``, loops unrolled."""
    interval = channel.timing.cycle_interval
    count = max(1, math.ceil(duration / interval)) if channel.timing.loop else 1
    k = channel.keys.size
    if count * k > MAX_FRAMES:
        raise StreamError(
            f"channel {channel.number} ({channel.interpolator}) would have {count * k} frames "
            f"over {duration:g} s (at most {MAX_FRAMES}); choose a shorter --duration",
            code="S104",
        )
    cycles = np.repeat(np.arange(count, dtype=np.uint32), k)
    keys = np.tile(channel.keys, count)
    rows = np.tile(np.arange(k), count)
    times = cycles * interval + keys * interval
    keep = times <= duration
    return cycles[keep], keys[keep], rows[keep]


def packetize(
    channels: list[Channel], duration: float, packet: float = 1.0, level: int = 0
) -> list[DataPacket]:
    """Cut channels into packets of ``packet`` seconds over ``[0, duration]``."""
    count = packet_count(duration, packet)
    bounds = np.array([min(i * packet, duration) for i in range(count)] + [duration])
    packets = [
        DataPacket(float(bounds[i]), float(bounds[i + 1] - bounds[i]), [], level)
        for i in range(count)
    ]
    made: list[list[Frames]] = [[] for _ in channels]  # each channel's frames, packet by packet
    for group in sharing_keys(channels):
        made_together = _group_frames([channels[i] for i in group], bounds)
        for i, mine in zip(group, made_together, strict=True):
            made[i] = mine
    for mine in made:
        for target, frames in zip(packets, mine, strict=True):
            target.frames.append(frames)
    return packets


def channel_frames(channel: Channel, bounds: np.ndarray) -> list[Frames]:
    """One channel's frames in each packet between ``bounds`` (count + 1 times)."""
    return _group_frames([channel], bounds)[0]


def _settled_slots(
    slot: np.ndarray, cycles: np.ndarray, keys: np.ndarray, lead_at: np.ndarray
) -> np.ndarray:
    """``slot`` (each frame's packet, by its time) with the frames that lie strictly on the
    other side of a packet's start in the TimeSensor's own terms (cycle, then key) moved
    across it: a key a hair after a cycle's start (1e-38) has the same time as the start
    and may round to before the packet, which would lose it there."""
    if slot.size == 0:
        return slot
    after = np.minimum(slot + 1, len(lead_at) - 1)  # the next packet's start
    cycle, key = lead_at[after, 0], lead_at[after, 1]
    late = (slot + 1 < len(lead_at)) & ((cycles > cycle) | ((cycles == cycle) & (keys > key)))
    cycle, key = lead_at[slot, 0], lead_at[slot, 1]
    early = (slot > 0) & ((cycles < cycle) | ((cycles == cycle) & (keys < key)))
    if not (late.any() or early.any()):
        return slot
    moved = slot + late - early
    return np.maximum.accumulate(moved)  # frames stay in order


def _group_frames(group: list[Channel], bounds: np.ndarray) -> list[list[Frames]]:
    """:func:`channel_frames` of channels that sample alike
    (:func:`~vrmltools.anim.interpolate.sharing_keys`), made together: each channel's
    packets are views into one array of cycles, one of keys and one of values."""
    channel = group[0]
    count = bounds.size - 1
    duration = float(bounds[-1])
    cycles, keys, rows = unrolled(channel, duration)
    interval = channel.timing.cycle_interval
    times = cycles * interval + keys * interval
    slot = np.minimum(np.searchsorted(bounds, times, side="right") - 1, count - 1)
    # edge frames at every boundary, sampled at once: the value after it and the one before,
    # each with the TimeSensor's state there (cycle, fraction)
    lead_at = cycle_position(channel, bounds[:-1])
    slot = _settled_slots(slot, cycles, keys, lead_at)
    starts = np.searchsorted(slot, np.arange(count + 1), side="left")
    inner = np.diff(starts)
    trail_at = cycle_position(channel, bounds[1:], "left")
    lead = sample_channels(group, bounds[:-1]).transpose(1, 0, 2)
    trail = sample_channels(group, bounds[1:], "left").transpose(1, 0, 2)
    # a key at the packet's start is its lead frame only in the TimeSensor's cycle there:
    # on a cycle boundary the sensor still shows the end of the cycle before (fraction 1,
    # ISO/IEC 14772-1 6.50), and the next cycle's first key follows it
    has_lead = np.ones(count, dtype=bool)
    has_trail = np.ones(count, dtype=bool)
    if times.size:
        first = np.minimum(starts[:-1], times.size - 1)
        keyed = (times[first] == bounds[:-1]) & (cycles[first] == lead_at[:, 0])
        has_lead = ~((inner > 0) & keyed)
        has_trail[-1] = not (inner[-1] > 0 and times[-1] == bounds[-1])
    sizes = inner + has_lead + has_trail
    ends = np.cumsum(sizes)
    begin = ends - sizes
    total = int(ends[-1])
    values = np.stack([c.values for c in group])[:, rows]  # (channels, frames, width)
    out_cycles = np.empty(total, dtype=np.uint32)
    out_keys = np.empty(total, dtype=np.result_type(keys, lead_at, trail_at))
    out_values = np.empty(
        (len(group), total, *values.shape[2:]), dtype=np.result_type(values, lead, trail)
    )
    at = np.arange(times.size) + np.repeat(begin + has_lead - starts[:-1], inner)
    out_cycles[at], out_keys[at], out_values[:, at] = cycles, keys, values
    at = begin[has_lead]
    out_cycles[at], out_keys[at] = lead_at[has_lead, 0], lead_at[has_lead, 1]
    out_values[:, at] = lead[:, has_lead]
    at = ends[has_trail] - 1
    out_cycles[at], out_keys[at] = trail_at[has_trail, 0], trail_at[has_trail, 1]
    out_values[:, at] = trail[:, has_trail]
    edges = (np.where(has_lead, LEAD, 0) | np.where(has_trail, TRAIL, 0)).tolist()
    spans = list(zip(begin.tolist(), ends.tolist(), edges, strict=True))
    return [
        [Frames(c.number, out_cycles[a:b], out_keys[a:b], mine[a:b], e) for a, b, e in spans]
        for c, mine in zip(group, out_values, strict=True)
    ]


def channels_from_packets(stream: Stream, level: int = 0) -> list[Channel]:
    """One cycle of keys per channel, rebuilt from the key frames of every packet (at a
    compressed level: from every frame, see :func:`lossy_channels`)."""
    found_level = next((lv for lv in stream.levels if lv.level == level), None)
    if found_level is not None and found_level.lossy:
        return lossy_channels(stream, level)
    rows = {c.number: c for c in stream.channels}
    found: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {n: [] for n in rows}
    tails: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for packet in stream.packets:
        if isinstance(packet, DescriptionPacket):
            one_interpolator(rows, packet)
            apply_changes(rows, packet)
            for change in packet.changes:
                found.setdefault(change.channel.number, [])
            continue
        if packet.level != level:
            continue
        for frames in packet.frames:
            first = frames.keyframes()
            cycle0 = frames.cycles[first] == 0
            found.setdefault(frames.channel, []).append(
                (frames.keys[first][cycle0], frames.values[first][cycle0])
            )
            # the channel's trailing edge frame, in its last packet only (where the stream
            # ends: a key there is a key frame, and no edge is added)
            tails.pop(frames.channel, None)
            if frames.edges & TRAIL and frames.cycles[-1] == 0:
                tails[frames.channel] = (frames.keys[-1:], frames.values[-1:])
    out = []
    for number, row in rows.items():
        parts = found.get(number, [])
        keys = np.concatenate([p[0] for p in parts]) if parts else np.zeros(0)
        values = np.concatenate([p[1] for p in parts]) if parts else np.zeros((0, row.width))
        if row.timing.cycle_interval > stream.duration and number in tails:
            keys = np.concatenate([keys, tails[number][0]])  # the stream ends mid-cycle
            values = np.concatenate([values, tails[number][1]])
        out.append(replace(row, keys=keys, values=values))
    return out


def lossy_channels(stream: Stream, level: int) -> list[Channel]:
    """A compressed level rebuilt as a player shows it: every frame of cycle 0 (edge
    frames included, a repeated one once), and a channel missing from a packet held at
    the last value it showed (before its first packet: the first value it shows)."""
    rows = {c.number: c for c in stream.channels}
    parts: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {n: [] for n in rows}
    last: dict[int, Frames] = {}  # the frames each channel showed last
    waiting: dict[int, list[DataPacket]] = {}
    for packet in stream.packets:
        if isinstance(packet, DescriptionPacket):
            one_interpolator(rows, packet)
            apply_changes(rows, packet)
            continue
        if packet.level != level:
            continue
        for frames in packet.frames:
            number = frames.channel
            mine = parts.setdefault(number, [])
            if number in waiting:
                mine += [_held(rows[number], early, frames.values[0]) for early in waiting[number]]
                del waiting[number]
            if frames.cycles[-1] == 0:  # the usual case: the whole packet in cycle 0
                mine.append((frames.keys, frames.values))
            else:
                cycle0 = frames.cycles == 0
                mine.append((frames.keys[cycle0], frames.values[cycle0]))
            last[number] = frames
        for number in rows.keys() - {f.channel for f in packet.frames}:
            if number in last:
                held = _held(rows[number], packet, last[number].values[-1])
                parts.setdefault(number, []).append(held)
            else:
                waiting.setdefault(number, []).append(packet)
    out = []
    for number, row in rows.items():
        found = parts.get(number, [])
        keys = np.concatenate([p[0] for p in found]) if found else np.zeros(0)
        values = np.concatenate([p[1] for p in found]) if found else np.zeros((0, row.width))
        # The parts come in time order, but a packet boundary's fraction can differ by an
        # ulp between a held packet's end (t / interval) and the next packet's first frame
        # (a quantized grid frame / frames per cycle): sorting would put that frame before
        # the hold and ramp through the gap, so a key before its predecessor is moved up
        # to it (the same instant: a jump there, as the player shows).
        keys = np.maximum.accumulate(keys) if keys.size else keys
        repeat = np.zeros(keys.size, dtype=bool)
        repeat[1:] = (keys[1:] == keys[:-1]) & np.all(values[1:] == values[:-1], axis=1)
        out.append(replace(row, keys=keys[~repeat], values=values[~repeat]))
    return out


def _held(row: Channel, packet: DataPacket, value: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frames of cycle 0 holding ``value`` over a packet the channel is missing from."""
    timing = row.timing
    keys = _held_keys(timing.cycle_interval, timing.loop, packet.time, packet.duration)
    return keys, np.repeat(value[None, :], len(keys), axis=0)


# Channels of one TimeSensor share it, packet by packet; keyed by the plain values a
# TimeSensor's position depends on (cycle_position), which hash far faster than a Timing.
@functools.lru_cache(maxsize=4096)
def _held_keys(interval: float, loop: bool, time: float, duration: float) -> np.ndarray:
    """The cycle-0 fractions of a packet's start and end on a TimeSensor of ``interval``
    and ``loop``."""
    timing = Timing(cycle_interval=interval, loop=loop)
    clock = Channel(0, "", "", "", "", "", "", "", timing, np.zeros(0), np.zeros((0, 1)))
    start = cycle_position(clock, np.array([time]))
    end = cycle_position(clock, np.array([time + duration]), "left")
    state = np.concatenate([start, end])
    keys = state[state[:, 0] == 0][:, 1]
    keys.flags.writeable = False  # shared between calls
    return keys


def one_interpolator(rows: dict[int, Channel], packet: DescriptionPacket) -> None:
    """Refuse a change that gives a channel values of another shape or kind: a player can
    follow it, but one Interpolator cannot hold the frames from before and after."""
    for change in packet.changes:
        old, new = rows.get(change.channel.number), change.channel
        if change.op != "redefine" or old is None:
            continue
        if (old.type, old.width) != (new.type, new.width):
            raise StreamError(
                f"channel {new.number} is redefined at {packet.time:g} s from {old.type} of "
                f"width {old.width} to {new.type} of width {new.width}: one Interpolator "
                "cannot hold both",
                code="S103",
            )


def apply_changes(rows: dict[int, Channel], packet: DescriptionPacket) -> None:
    for change in packet.changes:
        if change.op == "remove":
            rows.pop(change.channel.number, None)
        else:
            rows[change.channel.number] = change.channel


def sample_packet(
    packet: DataPacket, rows: dict[int, Channel], t: np.ndarray, side: Side = "right"
) -> dict[int, np.ndarray]:
    """Every channel's values (n, width) at stream times ``t`` from this packet alone: what a
    player does each frame after a seek.  Each time is turned into its TimeSensor state
    (cycle, fraction) and sampled among the frames of that cycle, so a loop jumps from its
    last key to its first as the browser does.  Channels of one timing, kind and width are
    sampled together, whatever their frames (a rate level culls each channel its own way)."""
    groups: dict[tuple[Timing, bool, int], list[Frames]] = {}
    for frames in packet.frames:
        row = rows[frames.channel]
        groups.setdefault((row.timing, row.is_rotation, row.width), []).append(frames)
    out: dict[int, np.ndarray] = {}
    for members in groups.values():
        row = rows[members[0].channel]
        values = sample_cycles(members, row.is_rotation, cycle_position(row, t, side), side)
        for k, frames in enumerate(members):
            out[frames.channel] = values[:, k, :]
    return out


def sample_cycles(
    members: list[Frames], rotation: bool, state: np.ndarray, side: Side = "right"
) -> np.ndarray:
    """Values (n, C, width) of the channels' frames at TimeSensor states (n, 2), each
    channel among its own frames of the state's cycle; a cycle a channel's frames do not
    reach holds its nearest end."""
    counts = np.array([len(f.keys) for f in members], dtype=np.intp)
    starts = np.cumsum(counts) - counts
    cycles = np.concatenate([f.cycles for f in members])
    keys = np.concatenate([f.keys for f in members])
    values = np.concatenate([f.values for f in members])
    out = np.empty((state.shape[0], len(members), values.shape[1]))
    first = cycles[starts]
    for cycle in np.unique(state[:, 0]):
        at = state[:, 0] == cycle
        in_cycle = cycles == cycle
        inside = np.add.reduceat(in_cycle, starts)  # each channel's frames in it
        out[at] = values[np.where(cycle < first, starts, starts + counts - 1)]  # not reached
        mine = np.flatnonzero(inside > 0)
        if mine.size:
            rows = np.flatnonzero(in_cycle)  # channel after channel, in frame order
            found = sample_runs(
                keys[rows], values[rows], inside[mine], rotation, state[at, 1], side
            )
            out[np.ix_(at, mine)] = found
    return out
