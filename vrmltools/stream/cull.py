"""SHCM levels of a stream: every lossless packet culled to each ``--rate`` budget.

``[DataPacket] --cull--> [DataPacket] x levels`` (``docs/stream-format.md``, "Levels and
compression").  Per packet the frames become :class:`~vrmltools.shcm.ChannelFrames`
(stream times), :func:`~vrmltools.shcm.levels.cull_packets` builds each packet's removal
plan (rd: the channels' greedies of a few packets at once) and fits it to every budget, and
each level's packet keeps the frames it chose (edge frames always).
The size model counts what the writer emits: the 28-byte packet header with its CRC and
the body, bit for bit (:class:`PacketSize`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from vrmltools.anim.channels import Channel
from vrmltools.shcm import DROPPED, BudgetError, ChannelFrames, budget_bits
from vrmltools.shcm.levels import PacketCull, cull_packets
from vrmltools.shcm.types import CullResult, Kind
from vrmltools.stream import format as fmt
from vrmltools.stream.packets import QUANTIZED, DataPacket, Frames, Level
from vrmltools.stream.qcode import body_bits_bound, plan_block

PACKET_HEAD_BITS = 8 * fmt.STRUCTS["packet"].size  # the header, its CRC included
BLOCK_HEAD_BITS = 8 * fmt.STRUCTS["block"].size


@dataclass(frozen=True)
class RateOptions:
    """What ``split --rate`` asks for; the level of ``rates[k]`` is ``k``."""

    rates: tuple[float, ...]
    method: str = "rd"
    coding: str = QUANTIZED
    rotation_bits: int = 9  # measured best on the paper scene from 10 to 40 kbit/s
    vector_bits: int = 12  # (docs/shcm.md, "Quantizer widths of split --rate")
    frame_rate: float = 30.0
    early_drops: bool = True  # rd: dropping a channel competes with frame removals
    dynamic: bool = False

    def levels(self) -> list[Level]:
        quantized = self.coding == QUANTIZED
        return [
            Level(
                k,
                "shcm",
                rate,
                self.coding,
                self.rotation_bits if quantized else 0,
                self.vector_bits if quantized else 0,
                self.frame_rate if quantized else 0.0,
            )
            for k, rate in enumerate(self.rates)
        ]


class RateError(ValueError):
    """A rate too low for even an empty packet (a usage mistake, naming the rate)."""


def kind_of(row: Channel) -> Kind:
    if row.is_rotation:
        return "rotation"
    return "scalar" if row.width == 1 else "vector"


def channel_frames(frames: Frames, row: Channel) -> ChannelFrames:
    """One block as the culling methods see it: stream times and values."""
    interval = row.timing.cycle_interval
    times = (frames.cycles.astype(np.float64) + frames.keys) * interval
    return ChannelFrames(frames.channel, kind_of(row), times, frames.values)


class PacketSize:
    """Bits of a culled packet as written at ``level`` (a
    :class:`~vrmltools.shcm.types.CountedSize`).

    float64 levels: exact.  Quantized levels: each channel costs ``fixed + n x per_frame``
    by the :class:`~vrmltools.stream.qcode.BlockPlan` of all its frames in the packet,
    the body's padding counts as 7 bits; the writer plans each block from the frames it
    keeps, which never costs more, so a packet is never larger than this says."""

    def __init__(self, packet: DataPacket, rows: dict[int, Channel], level: Level) -> None:
        self.quantized = level.coding == QUANTIZED
        self.plans = (
            {f.channel: plan_block(f, rows[f.channel], level, packet.time) for f in packet.frames}
            if self.quantized
            else {}
        )
        self.widths = {n: r.width for n, r in rows.items()}
        self.empty = PACKET_HEAD_BITS + (body_bits_bound(len(rows)) if self.quantized else 0)

    def __call__(self, channels: Sequence[ChannelFrames]) -> int:
        return self.empty_bits() + sum(self.channel_bits(c) for c in channels)

    def empty_bits(self) -> int:
        return self.empty

    def channel_bits(self, channel: ChannelFrames) -> int:
        if self.quantized:
            return self.plans[channel.id].bits(channel.n)
        return BLOCK_HEAD_BITS + channel.n * 8 * (4 + 8 + 8 * self.widths[channel.id])

    def count_bits(self, channel: ChannelFrames, counts: np.ndarray) -> np.ndarray:
        """``channel_bits`` with ``m`` frames kept for each ``m`` of ``counts`` (it depends
        on the count only: a :class:`~vrmltools.shcm.types.CountedSize`)."""
        m = np.asarray(counts, dtype=np.int64)
        if self.quantized:
            plan = self.plans[channel.id]
            written = np.minimum(m, 2) if plan.constant else m
            return plan.fixed_bits + written * plan.frame_bits
        return BLOCK_HEAD_BITS + m * 8 * (4 + 8 + 8 * self.widths[channel.id])


def culled_frames(frames: Frames, kept: Sequence[int]) -> Frames:
    index = np.asarray(kept, dtype=np.intp)
    if index.size == len(frames.keys):
        return frames
    return Frames(
        frames.channel,
        frames.cycles[index],
        frames.keys[index],
        frames.values[index],
        frames.edges,
    )


Importance = Callable[[int], dict[int, float]]  # packet index -> per channel FP or weight


def cull_packet(
    packet: DataPacket,
    rows: dict[int, Channel],
    options: RateOptions,
    levels: Sequence[Level],
    importance: dict[int, float],
) -> list[DataPacket]:
    """The packet at every level of ``levels`` (the ``--rate`` order)."""
    return cull_stream([packet], rows, options, lambda _: importance, levels)


def cull_stream(
    packets: Sequence[DataPacket],
    rows: dict[int, Channel],
    options: RateOptions,
    importance: Importance,
    levels: Sequence[Level] | None = None,
) -> list[DataPacket]:
    """Every packet at every level (levels of one time side by side); the packets are
    culled together (:func:`~vrmltools.shcm.levels.cull_packets`), each on its own."""
    levels = options.levels() if levels is None else levels
    jobs = [_job(p, rows, options, levels, importance(i)) for i, p in enumerate(packets)]
    results = cull_packets(
        jobs,
        method=options.method,
        dynamic=options.dynamic,
        early_drops=options.early_drops and options.method == "rd",
    )
    out: list[DataPacket] = []
    for packet, job in zip(packets, jobs, strict=True):
        try:
            culled: list[CullResult] = next(results)
        except BudgetError as error:
            raise _rate_error(error, packet, job.budgets, options.rates) from None
        out.extend(_at_levels(packet, culled, levels))
    return out


def _at_levels(
    packet: DataPacket, culled: Sequence[CullResult], levels: Sequence[Level]
) -> list[DataPacket]:
    out = []
    for level, result in zip(levels, culled, strict=True):
        frames = [
            culled_frames(f, kept) for f in packet.frames if (kept := result[f.channel]) != DROPPED
        ]
        out.append(DataPacket(packet.time, packet.duration, frames, level.level))
    return out


def _rate_error(
    error: BudgetError, packet: DataPacket, budgets: Sequence[int], rates: Sequence[float]
) -> RateError:
    rate = next(r for r, b in zip(rates, budgets, strict=True) if b < error.empty_bits)
    return RateError(
        f"--rate {rate:g}: a {packet.duration:g} s packet may take {error.budget_bits} bits, "
        f"but an empty packet takes {error.empty_bits}"
    )


def _job(
    packet: DataPacket,
    rows: dict[int, Channel],
    options: RateOptions,
    levels: Sequence[Level],
    importance: dict[int, float],
) -> PacketCull:
    """What culling ``packet`` takes: its frames as the methods see them, its budgets and
    size model, and its channels' priorities (paper) or weights (rd)."""
    if not packet.duration > 0:
        raise RateError("--rate: the stream lasts 0 s, there is nothing to send at a rate")
    return PacketCull(
        [channel_frames(f, rows[f.channel]) for f in packet.frames],
        [budget_bits(rate, packet.duration) for rate in options.rates],
        PacketSize(packet, rows, levels[0]),
        priorities=importance if options.method == "paper" else None,
        weights=importance if options.method == "rd" else None,
    )
