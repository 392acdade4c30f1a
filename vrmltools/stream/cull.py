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

import functools
import itertools
import math
from collections.abc import Callable, Collection, Iterator, Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from vrmltools.anim.channels import Channel
from vrmltools.shcm import DROPPED, BudgetError, ChannelFrames, budget_bits
from vrmltools.shcm.adapters import quaternions
from vrmltools.shcm.levels import PacketCull, cull_packets
from vrmltools.shcm.rd import Greedies, rd_greedies
from vrmltools.shcm.refit import Block, refit_blocks
from vrmltools.shcm.types import CullResult, Kind, channels_of
from vrmltools.stream import fanout
from vrmltools.stream import format as fmt
from vrmltools.stream.packets import QUANTIZED, DataPacket, Frames, Level
from vrmltools.stream.qcode import MIN_ROTATION_BITS, body_bits_bound
from vrmltools.stream.qrot import rotation_shifts, value_bits
from vrmltools.stream.qwrite import BlockPlan, plan_blocks, plan_packets

PACKET_HEAD_BITS = 8 * fmt.STRUCTS["packet"].size  # the header, its CRC included
BLOCK_HEAD_BITS = 8 * fmt.STRUCTS["block"].size


# rd holds the nearest Humanoid's Joints within 5 cm where the budget allows (the issue's
# target; H-Anim lengths are metres; docs/shcm.md)
DEFAULT_MAX_ERROR = 0.05


@dataclass(frozen=True)
class RateOptions:
    """What ``split --rate`` asks for; the level of ``rates[k]`` is ``k``.

    rd guards by default (:mod:`vrmltools.stream.guard`): the nearest Humanoid's (or
    ``guard``'s) Joints within ``max_error`` where the budget allows, nothing when the
    scene has none to guard unless ``guard_required`` (``--max-error``: then it is
    refused); ``max_error=None`` is rd's culls alone."""

    rates: tuple[float, ...]
    method: str = "rd"
    coding: str = QUANTIZED
    rotation_bits: int = 9  # measured best on the paper scene from 10 to 40 kbit/s
    vector_bits: int = 10  # (docs/shcm.md, "Quantizer widths of split --rate")
    frame_rate: float = 30.0
    early_drops: bool = True  # rd: dropping a channel competes with frame removals
    dynamic: bool = False
    adaptive: bool = True  # quantized: each block's quantizer from its channel's weight
    refit: bool = True  # kept interior frames take least-squares values (shcm.refit)
    # rd: the guarded Humanoid's Joint error, metres (stream.guard); None: no guard
    max_error: float | None = DEFAULT_MAX_ERROR
    guard_required: bool = False  # --max-error: a scene with nothing to guard is refused
    guard: str | None = None  # its DEF name; None: the Humanoid nearest the viewpoint
    jobs: int = 1  # processes that cull (stream.fanout); the result is the same

    def guarded(self) -> bool:
        """Whether the culling is :func:`~vrmltools.stream.guard.guarded_cull`'s: rd with a
        limit, or a limit or a Humanoid asked for (paper mode refuses them)."""
        if self.max_error is None:
            return False
        return self.method == "rd" or self.guard_required or self.guard is not None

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


FULL_WEIGHT = 0.2  # the weight at which a level's widths hold: a 1 m chain seen from 5 m
MAX_COARSER = 24  # a zero weight: 24 halvings, down to the coarsest step a block allows


def block_quantum(row: Channel, level: Level, weight: float) -> int:
    """A block's quantizer from its channel's rd weight (visual angle per unit of error).

    A level's ``rotation_bits`` and ``vector_bits`` (a step of ``2^-vector_bits``) hold
    at :data:`FULL_WEIGHT` and above; each halving of the weight below it takes a bit off
    every rotation component or doubles a vector's step, so every channel's quantization
    error spans about the same visual angle: a finger or a far character costs fewer bits.
    """
    coarser = MAX_COARSER
    if weight > 0:
        coarser = min(MAX_COARSER, max(0, math.floor(math.log2(FULL_WEIGHT / weight))))
    if row.is_rotation:
        return max(MIN_ROTATION_BITS, level.rotation_bits - coarser)
    return -level.vector_bits + coarser


class RateError(ValueError):
    """A rate too low for even an empty packet (a usage mistake, naming the rate)."""


def kind_of(row: Channel) -> Kind:
    if row.is_rotation:
        return "rotation"
    return "scalar" if row.width == 1 else "vector"


def packet_channels(packet: DataPacket, rows: dict[int, Channel]) -> list[ChannelFrames]:
    """Every block of ``packet`` as the culling methods see it (stream times and values),
    their times made at once."""
    frames = packet.frames
    if not frames:
        return []
    mine = [rows[f.channel] for f in frames]
    sizes = [len(f.keys) for f in frames]
    cycles = np.concatenate([f.cycles for f in frames]).astype(np.float64)
    keys = np.concatenate([f.keys for f in frames])
    interval = np.repeat([r.timing.cycle_interval for r in mine], sizes)
    return channels_of(
        [f.channel for f in frames],
        [kind_of(r) for r in mine],
        (cycles + keys) * interval,
        sizes,
        [f.values for f in frames],
    )


class PacketSize:
    """Bits of a culled packet as written at ``level`` (a
    :class:`~vrmltools.shcm.types.CountedSize`).

    float64 levels: exact.  Quantized levels: each channel costs ``fixed + n x per_frame``
    by the :class:`~vrmltools.stream.qwrite.BlockPlan` of all its frames in the packet,
    the body's padding counts as 7 bits; the writer plans each block from the frames it
    keeps, which never costs more, so a packet is never larger than this says."""

    def __init__(
        self,
        packet: DataPacket,
        rows: dict[int, Channel],
        level: Level,
        plans: list[BlockPlan] | None = None,
    ) -> None:
        """``plans``: the blocks' :func:`~vrmltools.stream.qwrite.plan_blocks` when made
        already (:func:`packet_sizes`)."""
        self.quantized = level.coding == QUANTIZED
        self.rows = rows
        self.plans = {}
        if self.quantized:
            if plans is None:
                plans = plan_blocks(packet.frames, rows, level, packet.time, packet.duration)
            self.plans = {f.channel: plan for f, plan in zip(packet.frames, plans, strict=True)}
        self.widths = {n: r.width for n, r in rows.items()}
        self.empty = PACKET_HEAD_BITS + (body_bits_bound(len(rows)) if self.quantized else 0)
        self.most_frames = max((len(f.keys) for f in packet.frames), default=0)

    def __call__(self, channels: Sequence[ChannelFrames]) -> int:
        return self.empty_bits() + sum(self.channel_bits(c) for c in channels)

    def empty_bits(self) -> int:
        return self.empty

    def channel_bits(self, channel: ChannelFrames) -> int:
        if self.quantized:
            return self.plans[channel.id].bits(channel.n)
        return BLOCK_HEAD_BITS + channel.n * 8 * (4 + 8 + 8 * self.widths[channel.id])

    def count_bits(self, channel: ChannelFrames, counts: np.ndarray) -> np.ndarray:
        """``channel_bits`` with ``m`` frames kept for each ``m`` of ``counts``, up to the
        channel's frames in the packet (it depends on the count only: a
        :class:`~vrmltools.shcm.types.CountedSize`)."""
        m = np.asarray(counts, dtype=np.int64)
        if self.quantized:
            return self._count_tables[channel.id][m]
        return BLOCK_HEAD_BITS + m * 8 * (4 + 8 + 8 * self.widths[channel.id])

    @functools.cached_property
    def _count_tables(self) -> dict[int, np.ndarray]:
        """Each block's bits with 0 .. :attr:`most_frames` kept (``BlockPlan.bits``), every
        block's in one numpy pass: rd asks for the table of every block of the stream."""
        plans = list(self.plans.values())
        m = np.arange(self.most_frames + 1, dtype=np.int64)
        constant = np.array([p.constant for p in plans], dtype=bool)[:, None]
        base = np.array([p.base_frames for p in plans], dtype=np.int64)[:, None]
        fixed = np.array([p.fixed_bits for p in plans], dtype=np.int64)[:, None]
        frame = np.array([p.frame_bits for p in plans], dtype=np.int64)[:, None]
        written = np.where(constant, np.minimum(m, 2), m)
        bits = fixed + np.maximum(0, written - base) * frame
        return dict(zip(self.plans, bits, strict=True))


def packet_sizes(
    packets: Sequence[DataPacket], rows: dict[int, Channel], level: Level
) -> list[PacketSize]:
    """The :class:`PacketSize` of each packet, their blocks planned together."""
    if level.coding != QUANTIZED:
        return [PacketSize(p, rows, level) for p in packets]
    plans = plan_packets(packets, rows, level)
    return [PacketSize(p, rows, level, mine) for p, mine in zip(packets, plans, strict=True)]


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
        frames.quantum,
    )


def with_quanta(
    packet: DataPacket, rows: dict[int, Channel], level: Level, weights: dict[int, float]
) -> DataPacket:
    """``packet`` with each block's quantizer chosen from ``weights``
    (:func:`block_quantum`)."""
    frames = [
        _quantized(f, block_quantum(rows[f.channel], level, weights.get(f.channel, 0.0)))
        for f in packet.frames
    ]
    return DataPacket(packet.time, packet.duration, frames, packet.level)


def _quantized(frames: Frames, quantum: int) -> Frames:
    """``frames`` with its own quantizer (``dataclasses.replace`` costs more than the cull
    of a block)."""
    f = frames
    return Frames(f.channel, f.cycles, f.keys, f.values, f.edges, quantum)


def _settled(packet: DataPacket, size: PacketSize) -> DataPacket:
    """``packet`` with the quantizers its plans settled on (a vector step can widen to
    fit the values), so the writer codes every kept subset the way culling counted it."""
    if not size.quantized:
        return packet
    frames = [
        f if f.quantum == (q := size.plans[f.channel].quantum) else _quantized(f, q)
        for f in packet.frames
    ]
    return DataPacket(packet.time, packet.duration, frames, packet.level)


Importance = Callable[[int], dict[int, float]]  # packet index -> per channel FP or weight


def cull_stream(
    packets: Sequence[DataPacket],
    rows: dict[int, Channel],
    options: RateOptions,
    importance: Importance,
    precision: Importance | None = None,
    levels: Sequence[Level] | None = None,
) -> list[DataPacket]:
    """Every packet at every level (levels of one time side by side); the packets are
    culled together (:func:`~vrmltools.shcm.levels.cull_packets`), each on its own, in
    runs of packets in up to ``options.jobs`` processes (:mod:`~vrmltools.stream.fanout`);
    ``precision`` gives each packet's rd weights for the quantizers."""
    levels = options.levels() if levels is None else levels

    def cull(first: int, stop: int) -> fanout.Outcome:
        mine = None if precision is None else _from(precision, first)
        sized = sized_packets(packets[first:stop], rows, levels[0], mine)
        return fanout.Outcome(cull_sized(sized, options, _from(importance, first), levels))

    parts = fanout.fan_out(cull, len(packets), worth_jobs(packets, options.jobs))
    return [packet for outcome in parts for packet in outcome.packets]


def worth_jobs(packets: Sequence[DataPacket], jobs: int) -> int:
    """At most ``jobs`` processes, as many as the stream's frames pay for
    (:data:`~vrmltools.stream.fanout.FRAMES_PER_JOB` each), one at least."""
    frames = sum(len(f.keys) for p in packets for f in p.frames)
    return max(1, min(jobs, frames // fanout.FRAMES_PER_JOB))


def _from(importance: Importance, first: int) -> Importance:
    """``importance`` of a run of packets starting at packet ``first``."""
    if first == 0:
        return importance
    return lambda i: importance(first + i)


Sized = list[tuple[DataPacket, "PacketSize"]]


def cull_sized(
    sized: Sized,
    options: RateOptions,
    importance: Importance,
    levels: Sequence[Level],
) -> list[DataPacket]:
    """:func:`cull_stream` of packets already sized (:func:`sized_packets`)."""
    jobs = [_job(p, size, options, importance(i)) for i, (p, size) in enumerate(sized)]
    results = cull_packets(
        jobs,
        method=options.method,
        dynamic=options.dynamic,
        early_drops=options.early_drops and options.method == "rd",
    )
    return _level_packets(sized, jobs, results, options, levels)


class Reculls:
    """rd culls of a stream's packets, and again under other weights (the first cull and
    the rounds of ``split --max-error``): the same packets as :func:`cull_stream` gives,
    each packet sized (:func:`sized_packets`, at ``level``'s widths and the quantizers
    ``precision`` gives) and its channels and greedies (:class:`~vrmltools.shcm.rd.
    Greedies`: a channel's own greedy does not depend on its weight) made the first time
    it is culled, and kept for the next."""

    def __init__(
        self,
        packets: Sequence[DataPacket],
        rows: dict[int, Channel],
        level: Level,
        precision: Importance | None,
        options: RateOptions,
    ) -> None:
        if options.method != "rd":
            raise ValueError("only rd's greedies can be kept across weights")
        self.packets, self.rows, self.level = packets, rows, level
        self.precision, self.options = precision, options
        self._sized: dict[int, tuple[DataPacket, PacketSize]] = {}
        self._channels: dict[int, list[ChannelFrames]] = {}
        self._greedies: dict[int, Greedies] = {}
        self._fits: Fits = {}  # each block's refits, by kept frames: a round redoes few

    def cull(
        self,
        which: Sequence[int],
        importance: Importance,
        levels: Sequence[Level],
        kept: Callable[[int], Collection[int]] | None = None,
    ) -> list[DataPacket]:
        """The packets ``which`` (indices into the stream's) at ``levels``, a time's
        levels side by side, packet ``i`` under the weights ``importance(i)``, the
        channels ``kept(i)`` dropped only as a last resort (:meth:`Greedies.plan`)."""
        self._size([i for i in which if i not in self._sized])
        options = replace(self.options, rates=tuple(level.parameter for level in levels))
        jobs = [self._job(i, options, importance(i)) for i in which]
        new = [(i, job) for i, job in zip(which, jobs, strict=True) if i not in self._greedies]
        inputs = [(job.channels, job.size_bits, job.weights) for _, job in new]
        found = rd_greedies(inputs, options.early_drops)
        for (i, _), greedies in zip(new, found, strict=True):
            self._greedies[i] = greedies
        plans = (
            self._greedies[i].plan(
                job.weights or {}, options.dynamic, () if kept is None else kept(i)
            )
            for i, job in zip(which, jobs, strict=True)
        )  # one plan serves every level of a packet
        results = (
            [plan.fit(b) for b in job.budgets] for plan, job in zip(plans, jobs, strict=True)
        )
        sized = [self._sized[i] for i in which]
        return _level_packets(sized, jobs, results, options, levels, self._fits)

    def _size(self, which: list[int]) -> None:
        precision = self.precision
        mine = None if precision is None else (lambda k: precision(which[k]))
        packets = [self.packets[i] for i in which]
        for i, sized in zip(
            which, sized_packets(packets, self.rows, self.level, mine), strict=True
        ):
            self._sized[i] = sized

    def _job(self, i: int, options: RateOptions, weights: dict[int, float]) -> PacketCull:
        packet, size = self._sized[i]
        if i not in self._channels:
            self._channels[i] = packet_channels(packet, size.rows)
        return _job(packet, size, options, weights, self._channels[i])


def _level_packets(
    sized: Sized,
    jobs: Sequence[PacketCull],
    results: Iterator[list[CullResult]],
    options: RateOptions,
    levels: Sequence[Level],
    fits: Fits | None = None,
) -> list[DataPacket]:
    """Each packet at each level as its cull ``results`` keep it (levels side by side);
    ``fits`` keeps the refitted blocks for the packets' next culls (:func:`_level_frames`)."""
    culled: list[_Culled] = []
    for (packet, size), job in zip(sized, jobs, strict=True):
        try:
            levels_of_packet: list[CullResult] = next(results)
        except BudgetError as error:
            raise _rate_error(error, packet, job.budgets, options.rates) from None
        times = {c.id: c.times for c in job.channels} if options.refit else None
        culled.extend(
            _Culled(packet, level.level, r, size, times)
            for level, r in zip(levels, levels_of_packet, strict=True)
        )
    return [
        DataPacket(c.packet.time, c.packet.duration, frames, c.level)
        for c, frames in zip(culled, _level_frames(culled, fits), strict=True)
    ]


def sized_packets(
    packets: Sequence[DataPacket],
    rows: dict[int, Channel],
    level: Level,
    precision: Importance | None,
) -> Sized:
    """Each packet with its blocks' quantizers (from ``precision``, else the level's, as
    its plans settled them) and its size model."""
    if any(not p.duration > 0 for p in packets):
        raise RateError("--rate: the stream lasts 0 s, there is nothing to send at a rate")
    if precision is not None and level.coding == QUANTIZED:
        packets = [with_quanta(p, rows, level, precision(i)) for i, p in enumerate(packets)]
    sizes = packet_sizes(packets, rows, level)
    return [(_settled(p, size), size) for p, size in zip(packets, sizes, strict=True)]


@dataclass(frozen=True, eq=False)
class _Culled:
    """One packet's cull at one level, with its size model and, to refit its kept values,
    its channels' stream times."""

    packet: DataPacket
    level: int
    result: CullResult
    size: PacketSize
    times: dict[int, np.ndarray] | None


Fits = dict[tuple[int, tuple[int, ...]], Frames]  # (id of a block, frames kept) -> refitted


def _level_frames(culls: Sequence[_Culled], fits: Fits | None = None) -> list[list[Frames]]:
    """Each level's frames: each channel's kept subset, its interior values refitted
    (:mod:`vrmltools.shcm.refit`, to each channel's stream times; not when ``times`` is
    None) unless that would cost more bits than culling counted (a refitted rotation may
    turn further from its first frame than any original).  Every block of every packet
    and level is refitted together: the sweeps cost per step, not per block; a block that
    two levels cull to the same frames is refitted once (a block's fit depends on its
    own frames only), and one of two frames has no interior to refit.  With ``fits``, a
    block refitted before to the same frames is taken from it, and the new ones are put
    there (the blocks must live as long as ``fits``: it knows them by ``id``)."""
    out: list[list[Frames]] = []
    distinct: dict[tuple[int, int, tuple[int, ...]], int] = {}  # -> index in ``moved``
    moved: list[_Moved] = []
    places: list[tuple[list[Frames], int, int]] = []  # (level's frames, at, which of moved)
    for c in culls:
        mine: list[Frames] = []
        for f in c.packet.frames:
            kept = c.result[f.channel]
            if kept == DROPPED:
                continue
            if len(kept) == len(f.keys):
                mine.append(f)
            elif (
                len(kept) <= 2
                or c.times is None
                or (c.size.quantized and c.size.plans[f.channel].constant)
            ):
                mine.append(culled_frames(f, kept))
            elif fits is not None and (id(f), kept) in fits:
                mine.append(fits[id(f), kept])
            else:  # its place is filled once every block is refitted
                key = (id(c.times), id(f), kept)
                n = distinct.get(key)
                if n is None:
                    n = distinct[key] = len(moved)
                    spin = c.size.rows[f.channel].is_rotation
                    moved.append(_Moved(c, f, kept, c.times[f.channel], spin))
                places.append((mine, len(mine), n))
                mine.append(f)
        out.append(mine)
    refitted = _refitted(moved)
    for mine, at, n in places:
        mine[at] = refitted[n]
    if fits is not None:
        fits.update(((id(m.frames), m.kept), f) for m, f in zip(moved, refitted, strict=True))
    return out


def _refitted(moved: list[_Moved]) -> list[Frames]:
    """Each block's kept frames with the values :func:`_level_frames` sends."""
    indices = _Kept([m.kept for m in moved])
    blocks = [
        Block(m.times, m.frames.values, k, m.rotation)
        for m, k in zip(moved, indices.each(), strict=True)
    ]
    values = refit_blocks(blocks)
    spins = [n for n, m in enumerate(moved) if m.rotation and m.cull.size.quantized]
    within = np.ones(len(moved), dtype=bool)
    within[spins] = _within_counted([values[n] for n in spins], [moved[n].plan() for n in spins])
    cycles = indices.take([m.frames.cycles for m in moved])
    keys = indices.take([m.frames.keys for m in moved])
    out = []
    for m, b, fitted, ok, cycle, key in zip(
        moved, blocks, values, within.tolist(), cycles, keys, strict=True
    ):
        f = m.frames
        sent = fitted if ok else f.values[b.kept]
        out.append(Frames(f.channel, cycle, key, sent, f.edges, f.quantum))
    return out


class _Moved(NamedTuple):
    """A block to refit: ``frames`` of ``cull`` at ``kept`` (a tuple: thousands are made,
    a dataclass costs more)."""

    cull: _Culled
    frames: Frames
    kept: tuple[int, ...]
    times: np.ndarray  # the channel's stream times
    rotation: bool

    def plan(self) -> BlockPlan:
        return self.cull.size.plans[self.frames.channel]


class _Kept:
    """Blocks' kept frame indices end to end, to take the kept rows of every block's
    arrays at once (one gather, not one per block)."""

    def __init__(self, kept: list[tuple[int, ...]]) -> None:
        self.counts = np.array([len(k) for k in kept], dtype=np.intp)
        self.flat = np.fromiter(itertools.chain.from_iterable(kept), np.intp, self.counts.sum())
        self.bounds = list(itertools.pairwise([0, *np.cumsum(self.counts).tolist()]))

    def each(self) -> list[np.ndarray]:
        return [self.flat[a:b] for a, b in self.bounds]

    def take(self, arrays: list[np.ndarray]) -> list[np.ndarray]:
        """``arrays[b][kept of b]`` for each block ``b`` (1-d arrays of one dtype)."""
        sizes = np.array([len(a) for a in arrays], dtype=np.intp)
        inside = (self.flat >= 0) & (self.flat < np.repeat(sizes, self.counts))
        if len({a.dtype for a in arrays}) > 1 or not inside.all():  # as numpy has it
            return [a[k] for a, k in zip(arrays, self.each(), strict=True)]
        if not arrays:
            return []
        rows = self.flat + np.repeat(np.cumsum(sizes) - sizes, self.counts)
        taken = np.concatenate(arrays)[rows]
        return [taken[a:b] for a, b in self.bounds]


def _within_counted(blocks: list[np.ndarray], plans: list[BlockPlan]) -> np.ndarray:
    """Whether each refitted rotation block's values cost no more than culling counted by
    its ``plans`` (only the turn range can grow: every other field of the block depends on
    the frame times and the quantizer, which refitting keeps)."""
    if not blocks:
        return np.zeros(0, dtype=bool)
    sizes = np.array([len(v) for v in blocks], dtype=np.int64)
    bits = np.array([p.quantum for p in plans], dtype=np.int64)
    counted_shift = np.array([-1 if p.shift is None else p.shift for p in plans])
    shift = rotation_shifts(quaternions(np.concatenate(blocks)), sizes, bits)
    fixed, per_frame = value_bits(bits, shift)
    counted_fixed, counted_frame = value_bits(bits, counted_shift)
    return fixed + sizes * per_frame <= counted_fixed + sizes * counted_frame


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
    size: PacketSize,
    options: RateOptions,
    importance: dict[int, float],
    channels: list[ChannelFrames] | None = None,
) -> PacketCull:
    """What culling ``packet`` takes: its frames as the methods see them (``channels``
    when made already), its budgets and size model, and its channels' priorities (paper)
    or weights (rd)."""
    return PacketCull(
        packet_channels(packet, size.rows) if channels is None else channels,
        [budget_bits(rate, packet.duration) for rate in options.rates],
        size,
        priorities=importance if options.method == "paper" else None,
        weights=importance if options.method == "rd" else None,
    )
