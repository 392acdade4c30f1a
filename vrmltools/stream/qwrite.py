"""Quantized packet bodies, the writing side: how each block is coded (its
:class:`BlockPlan`) and the bodies' bits, for many packets' blocks at once in numpy.

The layout is in :mod:`vrmltools.stream.qcode`.  A block is planned from the frames it
writes, so any subset of those frames costs at most ``fixed + (n - base) x per_frame``
bits (:meth:`BlockPlan.bits`): culling plans every packet from all its frames and measures
each level exactly without encoding it, and the writer plans each kept block again from
its own frames (a few dozen numpy passes plan a whole level's blocks, whatever their
count).  The bodies are written as one list of fields, ordered by packet, block and
layout slot, and packed into bytes by numpy.
"""

from __future__ import annotations

import enum
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from vrmltools.anim.channels import Channel
from vrmltools.errors import StreamError
from vrmltools.shcm.adapters import quaternions
from vrmltools.stream.packets import DataPacket, Frames, Level
from vrmltools.stream.qcode import (
    EXPONENT_BIAS,
    EXPONENT_FIELD,
    FLOAT64_BITS,
    GRID_TOLERANCE,
    LOW_FIELD,
    MAX_CODE_BITS,
    MAX_WIDTH,
    MIN_ROTATION_BITS,
    WIDTH_FIELD,
    PacketTime,
    packet_span,
    packet_start,
)
from vrmltools.stream.qrot import (
    INDEX_BITS,
    SHIFT_FIELD,
    PacketRotations,
    packet_rotations,
    rotation_shifts,
)
from vrmltools.stream.qrot import value_bits as rotation_value_bits


class BlockPlan(NamedTuple):
    """How one channel's frames in one packet are coded (module notes; a tuple: culling
    plans every block of the stream, a frozen dataclass costs four times more)."""

    count_width: int
    constant: bool
    spans: bool  # first and last frames on the packet's first and last grid frames
    implied: bool  # every frame in the cycle of the packet start, keys from its fraction
    quantum: int  # rotation bits, or a vector's step exponent
    shift: int | None  # a non-constant rotation block's turn shift; None: absolute frames
    fixed_bits: int
    frame_bits: int
    base_frames: int  # frames the fixed bits already pay for (a spanning block's edges)

    def written(self, n: int) -> int:
        """Frames actually written for ``n`` kept: a constant channel sends its two ends."""
        return min(n, 2) if self.constant else n

    def bits(self, n: int) -> int:
        return self.fixed_bits + max(0, self.written(n) - self.base_frames) * self.frame_bits


def plan_blocks(
    blocks: list[Frames], rows: dict[int, Channel], level: Level, time: float, duration: float
) -> list[BlockPlan]:
    """The plan of each block (all of its channel's frames in the packet at ``time``)."""
    return plan_packets([DataPacket(time, duration, blocks)], rows, level)[0]


def plan_packets(
    packets: Sequence[DataPacket], rows: dict[int, Channel], level: Level
) -> list[list[BlockPlan]]:
    """:func:`plan_blocks` of each packet's blocks, all planned together."""
    blocks = [f for p in packets for f in p.frames]
    at = [PacketTime(p.time, p.duration) for p in packets for _ in p.frames]
    plan = _Plans.of(blocks, [rows[f.channel] for f in blocks], level, at, coded=False)
    fields = zip(
        plan.count_width.tolist(),
        plan.constant.tolist(),
        plan.spans.tolist(),
        plan.implied.tolist(),
        plan.quantum.tolist(),
        [None if s < 0 else s for s in plan.shift.tolist()],
        plan.fixed_bits.tolist(),
        plan.frame_bits.tolist(),
        np.where(plan.spans, 2, 0).tolist(),
        strict=True,
    )
    plans = [BlockPlan(*f) for f in fields]
    ends = np.cumsum([len(p.frames) for p in packets]).tolist()
    return [plans[a:b] for a, b in itertools.pairwise([0, *ends])]


def plan_block(
    frames: Frames, row: Channel, level: Level, time: float, duration: float
) -> BlockPlan:
    """The coding of ``frames`` (all of the channel's frames in the packet at ``time``)."""
    return plan_blocks([frames], {frames.channel: row}, level, time, duration)[0]


Body = tuple[list[Frames], dict[int, Channel], PacketTime]  # blocks, table, where


def encode_body(
    frames: list[Frames], rows: dict[int, Channel], level: Level, at: PacketTime
) -> bytes:
    """A quantized packet body: the presence bits over ``rows`` (ascending number), then
    the blocks of the channels in ``frames``, each planned from the frames it writes."""
    return encode_bodies([(frames, rows, at)], level)[0]


def encode_bodies(bodies: Sequence[Body], level: Level) -> list[bytes]:
    """:func:`encode_body` of packets of one level, all planned and written together."""
    values, widths, bounds = _fields(bodies, level)
    return _packed(values, widths, bounds)


def body_fields(
    frames: list[Frames], rows: dict[int, Channel], level: Level, at: PacketTime
) -> tuple[np.ndarray, np.ndarray]:
    """The fields of :func:`encode_body`, in order: their values and widths in bits."""
    values, widths, _ = _fields([(frames, rows, at)], level)
    return values, widths


def _fields(bodies: Sequence[Body], level: Level) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every body's fields in order, and where each body starts (and the last ends)."""
    blocks: list[Frames] = []
    tables: list[Channel] = []
    where: list[PacketTime] = []
    firsts, presence = [], []
    for body, (frames, rows, at) in enumerate(bodies):
        kept = {f.channel: f for f in frames}
        unknown = sorted(set(kept) - set(rows))
        if unknown or len(kept) != len(frames):
            raise StreamError(f"a packet's channels {unknown or sorted(kept)} do not fit its table")
        numbers = sorted(rows)
        firsts.append(len(blocks) + body)  # a body's place: its presence bits
        presence.append(np.array([n in kept for n in numbers], dtype=np.uint64))
        mine = [kept[n] for n in numbers if n in kept]
        blocks += mine
        tables += [rows[f.channel] for f in mine]
        where += [at] * len(mine)
    places = np.arange(len(blocks)) + np.repeat(
        np.arange(len(bodies)) + 1, np.diff([*firsts, len(blocks) + len(bodies)]) - 1
    )
    out = _Fields(places)
    out.add_at(np.repeat(firsts, [len(p) for p in presence]), np.concatenate(presence), 1)
    _Plans.of(blocks, tables, level, where).write(out)
    keys, values, widths = out.ordered()
    starts = np.array([*firsts, len(blocks) + len(bodies)]) * _SLOT_COUNT
    return values, widths, np.searchsorted(keys, starts)


def _packed(values: np.ndarray, widths: np.ndarray, bounds: np.ndarray) -> list[bytes]:
    """The bytes of each body (fields ``bounds[k]`` to ``bounds[k + 1]``): its fields' bits
    most significant first, padded with zero bits to a whole byte.  Fields are put into
    64-bit words (a field fills the rest of its word and spills into the next), so the
    work goes by field, not by bit."""
    if ((widths < 0) | (widths > 64)).any():
        raise ValueError("a field is 0 to 64 bits wide")
    short = widths < 64
    if (values[short] >> widths[short].astype(np.uint64)).any():
        raise ValueError("a value does not fit its field")
    ends = np.concatenate([[0], np.cumsum(widths)])
    body_bits = np.diff(ends[bounds])
    byte_at = np.concatenate([[0], np.cumsum((body_bits + 7) // 8)])
    # each field's first bit, every body from a byte of its own
    mine = np.arange(bounds[0], bounds[-1])
    body = np.repeat(np.arange(len(body_bits)), np.diff(bounds))
    first = ends[mine] - ends[bounds[:-1]][body] + 8 * byte_at[:-1][body]
    sent = widths[mine] > 0
    first, width, value = first[sent], widths[mine][sent], values[mine][sent]
    word, room = first // 64, 64 - first % 64
    spill = np.maximum(width - room, 0)  # low bits that go on in the next word
    head = (value >> spill.astype(np.uint64)) << np.maximum(room - width, 0).astype(np.uint64)
    words = np.zeros((int(byte_at[-1]) + 7) // 8, dtype=np.uint64)
    if len(word):
        runs = np.flatnonzero(np.r_[True, word[1:] != word[:-1]])
        words[word[runs]] = np.bitwise_or.reduceat(head, runs)
        over = spill > 0  # at most one field spills into a word
        words[word[over] + 1] |= value[over] << (64 - spill[over]).astype(np.uint64)
    data = words.astype(">u8").tobytes()
    return [data[a:b] for a, b in itertools.pairwise(byte_at.tolist())]


class _Slot(enum.IntEnum):
    """A block's kinds of fields in the order they are written (a block has some)."""

    SPANS = enum.auto()
    SPAN_COUNT = enum.auto()
    SPAN_KEYS = enum.auto()
    SPAN_CONSTANT = enum.auto()
    COUNT_WIDTH = enum.auto()
    COUNT = enum.auto()
    CONSTANT = enum.auto()
    IMPLIED = enum.auto()
    CYCLE_BASE = enum.auto()
    CYCLES = enum.auto()
    ON_GRID = enum.auto()
    KEY_WIDTH = enum.auto()
    KEYS = enum.auto()
    FLOAT_KEYS = enum.auto()
    QUANTUM = enum.auto()
    MODE = enum.auto()
    SHIFT = enum.auto()
    INDEX = enum.auto()
    CODES = enum.auto()
    TURNS = enum.auto()
    EXPONENT = enum.auto()
    LOWS = enum.auto()
    OFFSETS = enum.auto()


_SLOT_COUNT = len(_Slot) + 1


class _Fields:
    """Bodies' fields, gathered slot by slot over all blocks and put in order at the end:
    by place (a body's presence bits, then each of its blocks), slot, then as added (each
    slot adds a block's fields in order)."""

    def __init__(self, places: np.ndarray) -> None:
        self.places = places  # each block's place among the bodies' blocks
        self.keys: list[np.ndarray] = []
        self.values: list[np.ndarray] = []
        self.widths: list[np.ndarray] = []

    def add(
        self, blocks: np.ndarray, values: np.ndarray, widths: np.ndarray | int, slot: _Slot
    ) -> None:
        """Fields of ``values`` (in order) owned by ``blocks`` (one each)."""
        self.add_at(self.places[np.asarray(blocks, dtype=np.intp).ravel()], values, widths, slot)

    def add_at(
        self, places: np.ndarray, values: np.ndarray, widths: np.ndarray | int, slot: int = 0
    ) -> None:
        values = np.asarray(values).ravel()
        self.keys.append(np.asarray(places, dtype=np.int64).ravel() * _SLOT_COUNT + slot)
        self.values.append(values.astype(np.uint64))
        self.widths.append(
            np.broadcast_to(np.asarray(widths, dtype=np.int64).ravel(), values.shape)
        )

    def ordered(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        keys = np.concatenate(self.keys)
        order = np.argsort(keys, kind="stable")
        return keys[order], np.concatenate(self.values)[order], np.concatenate(self.widths)[order]


def _bit_lengths(values: np.ndarray) -> np.ndarray:
    """``int.bit_length`` of non-negative integers below ``2^53`` (exact in float64)."""
    return np.frexp(np.asarray(values, dtype=np.float64))[1].astype(np.int64)


def _zigzag(values: np.ndarray) -> np.ndarray:
    return np.where(values >= 0, 2 * values, -2 * values - 1)


@dataclass(frozen=True, eq=False)
class _Written:
    """The frames a packet's blocks write (a constant block: its first and last), side by
    side: ``starts`` and ``sizes`` per block, and which rows carry values (a constant
    block's first only)."""

    starts: np.ndarray
    sizes: np.ndarray
    constant: np.ndarray
    cycles: np.ndarray
    keys: np.ndarray
    values: list[np.ndarray]  # per block, the rows it sends values of
    owner: np.ndarray  # each row's block

    @classmethod
    def of(cls, blocks: Sequence[Frames]) -> _Written:
        counts = np.array([len(f.keys) for f in blocks], dtype=np.int64)
        constant = _constant_blocks(blocks)
        position = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        ends = (position == 0) | (position == np.repeat(counts - 1, counts))
        take = ~np.repeat(constant, counts) | ends
        sizes = np.where(constant, np.minimum(counts, 2), counts)
        cycles = np.concatenate([f.cycles for f in blocks]) if blocks else np.zeros(0)
        keys = np.concatenate([f.keys for f in blocks]) if blocks else np.zeros(0)
        values = [
            f.values[:1] if c else f.values for f, c in zip(blocks, constant.tolist(), strict=True)
        ]
        return cls(
            np.cumsum(sizes) - sizes,
            sizes,
            constant,
            cycles[take].astype(np.int64),
            keys[take],
            values,
            np.repeat(np.arange(len(blocks)), sizes),
        )

    def first(self, per_row: np.ndarray, reduce: np.ufunc) -> np.ndarray:
        """``reduce`` of ``per_row`` over each block's rows."""
        if not len(self.sizes):
            return per_row[:0]
        return reduce.reduceat(per_row, self.starts)


def _constant_blocks(blocks: Sequence[Frames]) -> np.ndarray:
    """Whether each block's values are all equal, blocks of one width compared together."""
    out = np.zeros(len(blocks), dtype=bool)
    every = [f.values for f in blocks]
    widths = np.array([v.shape[1] for v in every], dtype=np.int64)
    for width in np.unique(widths).tolist():
        members = np.flatnonzero(widths == width)
        mine = [every[i] for i in members.tolist()]
        values = np.concatenate(mine)
        sizes = np.array([len(v) for v in mine])
        starts = np.cumsum(sizes) - sizes
        # each row equal to the one before (so to the first), a first row equal to itself
        same = np.empty(len(values), dtype=bool)
        same[1:] = (values[1:] == values[:-1]).all(axis=1)
        same[starts] = (values[starts] == values[starts]).all(axis=1)  # not NaN
        out[members] = np.logical_and.reduceat(same, starts)
    return out


@dataclass(frozen=True, eq=False)
class _Plans:
    """The plans of blocks (of one packet or several) as arrays over the blocks, with
    what writing them needs: the written frames on the key grid, the rotations' codes and
    the vectors'."""

    frames: _Written
    numbers: np.ndarray
    grid: np.ndarray  # (rows,) each written frame's key on the grid
    count_width: np.ndarray
    constant: np.ndarray
    spans: np.ndarray
    implied: np.ndarray
    on_grid: np.ndarray
    cycle_base: np.ndarray
    cycle_width: np.ndarray
    key_base: np.ndarray
    key_width: np.ndarray
    quantum: np.ndarray
    shift: np.ndarray  # -1: absolute (or not a rotation block)
    fixed_bits: np.ndarray
    frame_bits: np.ndarray
    rotations: tuple[np.ndarray, PacketRotations | None]  # the rotation blocks, their codes
    vectors: list[_VectorCodes]

    @classmethod
    def of(
        cls,
        blocks: Sequence[Frames],
        mine: Sequence[Channel],
        level: Level,
        at: Sequence[PacketTime],
        coded: bool = True,
    ) -> _Plans:
        """Every block's plan (its channel ``mine``, its packet ``at``), the arithmetic of
        the single-block coding done per array; without the rotations' codes unless
        ``coded`` (a plan's size needs only their shifts)."""
        frames = _Written.of(blocks)
        numbers = np.array([r.number for r in mine], dtype=np.int64)
        interval = np.array([r.timing.cycle_interval for r in mine], dtype=np.float64)
        start = [packet_start(r, a.time, level) for r, a in zip(mine, at, strict=True)]
        start_cycle = np.array([c for c, _ in start], dtype=np.int64)
        has_start = np.array([k is not None for _, k in start], dtype=bool)
        start_key = np.array([k or 0 for _, k in start], dtype=np.int64)
        n, owner, constant = frames.sizes, frames.owner, frames.constant
        count_width = np.maximum(1, _bit_lengths(n))
        scale = level.frame_rate * interval
        exact = np.rint(frames.keys * scale[owner])
        miss = np.abs(exact / scale[owner] - frames.keys) * level.frame_rate * interval[owner]
        fits = (miss <= GRID_TOLERANCE) & (exact >= 0) & (exact < 1 << MAX_WIDTH)
        on_grid = frames.first(fits, np.logical_and)
        grid = np.where(fits, exact, 0).astype(np.int64)
        low, high = frames.first(grid, np.minimum), frames.first(grid, np.maximum)
        same_cycle = frames.first(frames.cycles == start_cycle[owner], np.logical_and)
        implied = on_grid & has_start & same_cycle & (low >= start_key)
        spans_of = {d: packet_span(d, level) or 0 for d in {a.duration for a in at}}
        span = np.array([spans_of[a.duration] for a in at], dtype=np.int64)
        spans = implied & _spanning(frames, grid, start_key, span)
        cycle_base = frames.first(frames.cycles, np.minimum)
        cycle_width = _bit_lengths(frames.first(frames.cycles, np.maximum) - cycle_base)
        span_width = _bit_lengths(span)
        key_base = np.where(implied, start_key, 0)
        key_width = np.where(
            spans, span_width, _bit_lengths(np.where(implied, high - start_key, high))
        )
        key_width = np.where(implied | on_grid, key_width, 0)
        fixed = np.where(spans, 2 + span_width, 1 + WIDTH_FIELD + count_width + 2)
        fixed += np.where(implied & ~spans, WIDTH_FIELD, 0)
        fixed += np.where(
            implied, 0, 2 * WIDTH_FIELD + _bit_lengths(cycle_base) + 1 + WIDTH_FIELD * on_grid
        )
        per_frame = key_width + np.where(implied, 0, cycle_width)
        per_frame += np.where(implied | on_grid, 0, FLOAT64_BITS)
        spin = np.array([r.is_rotation for r in mine], dtype=bool)
        levels = np.where(spin, level.rotation_bits, -level.vector_bits).tolist()
        wanted = np.array(
            [
                own if (own := f.quantum) is not None else lv
                for f, lv in zip(blocks, levels, strict=True)
            ],
            dtype=np.int64,
        )
        value_fixed = np.zeros(len(blocks), dtype=np.int64)
        value_frame = np.zeros(len(blocks), dtype=np.int64)
        quantum, shift = wanted.copy(), np.full(len(blocks), -1, dtype=np.int64)
        bad_bits = spin & ((wanted < MIN_ROTATION_BITS) | (wanted > MAX_WIDTH))
        _refuse(numbers, n, count_width > MAX_WIDTH, wanted, bad_bits)
        turning = np.flatnonzero(spin)
        spins = [frames.values[b] for b in turning.tolist()]
        q = quaternions(np.concatenate(spins)) if spins else np.zeros((0, 4))
        sizes = np.array([len(v) for v in spins], dtype=np.int64)
        bits = wanted[turning]
        rotations = packet_rotations(q, sizes, bits) if coded else None
        shift[turning] = rotation_shifts(q, sizes, bits) if rotations is None else rotations.shift
        fixed_codes, frame_codes = rotation_value_bits(bits, shift[turning])
        value_fixed[turning] = np.where(
            constant[turning], WIDTH_FIELD + INDEX_BITS + 3 * bits,
            WIDTH_FIELD + 1 + fixed_codes,
        )  # fmt: skip
        value_frame[turning] = np.where(constant[turning], 0, frame_codes)
        vectors = _vector_codes(frames, ~spin, wanted, numbers)
        for codes in vectors:
            quantum[codes.blocks] = codes.exponent
            value_fixed[codes.blocks] = (
                EXPONENT_FIELD
                + codes.low_widths.sum(axis=1)
                + codes.low_widths.shape[1] * (LOW_FIELD + WIDTH_FIELD)
            )
            value_frame[codes.blocks] = codes.widths.sum(axis=1)
        base = np.where(spans, 2, 0)
        return cls(
            frames,
            numbers,
            grid,
            count_width,
            constant,
            spans,
            implied,
            on_grid,
            cycle_base,
            cycle_width,
            key_base,
            key_width,
            quantum,
            shift,
            fixed + value_fixed + np.where(constant, 0, base * value_frame),
            per_frame + np.where(constant, 0, value_frame),
            (turning, rotations),
            vectors,
        )

    def write(self, out: _Fields) -> None:
        """Every block's fields, in the layout of :mod:`vrmltools.stream.qcode`."""
        frames, owner = self.frames, self.frames.owner
        blocks = np.arange(len(self.spans))
        spans, implied, n = self.spans, self.implied, frames.sizes
        out.add(blocks, spans, 1, _Slot.SPANS)
        at = np.flatnonzero(spans)
        out.add(at, n[at] - 2, self.key_width[at], _Slot.SPAN_COUNT)
        position = np.arange(len(owner)) - frames.starts[owner]
        inner = spans[owner] & (position > 0) & (position < n[owner] - 1)
        offsets = self.grid - self.key_base[owner]
        out.add(owner[inner], offsets[inner], self.key_width[owner[inner]], _Slot.SPAN_KEYS)
        out.add(at, self.constant[at], 1, _Slot.SPAN_CONSTANT)
        at = np.flatnonzero(~spans)
        out.add(at, self.count_width[at], WIDTH_FIELD, _Slot.COUNT_WIDTH)
        out.add(at, n[at], self.count_width[at], _Slot.COUNT)
        out.add(at, self.constant[at], 1, _Slot.CONSTANT)
        out.add(at, implied[at], 1, _Slot.IMPLIED)
        at = np.flatnonzero(~implied)
        base_width = _bit_lengths(self.cycle_base[at])
        sized = np.stack([base_width, self.cycle_base[at], self.cycle_width[at]], axis=1)
        field = np.full(len(at), WIDTH_FIELD)
        widths = np.stack([field, base_width, field], axis=1)
        out.add(np.repeat(at, 3), sized, widths, _Slot.CYCLE_BASE)
        mine = ~implied[owner]
        cycles = frames.cycles - self.cycle_base[owner]
        out.add(owner[mine], cycles[mine], self.cycle_width[owner[mine]], _Slot.CYCLES)
        out.add(at, self.on_grid[at], 1, _Slot.ON_GRID)
        at = np.flatnonzero(~spans & (implied | self.on_grid))
        out.add(at, self.key_width[at], WIDTH_FIELD, _Slot.KEY_WIDTH)
        mine = (~spans & (implied | self.on_grid))[owner]
        out.add(owner[mine], offsets[mine], self.key_width[owner[mine]], _Slot.KEYS)
        mine = ~(implied | self.on_grid)[owner]
        floats = frames.keys[mine].astype("<f8").view("<u8")
        out.add(owner[mine], floats, FLOAT64_BITS, _Slot.FLOAT_KEYS)
        self._write_rotations(out)
        self._write_vectors(out)

    def _write_rotations(self, out: _Fields) -> None:
        blocks, codes = self.rotations
        assert codes is not None, "planned without the rotations' codes"
        out.add(blocks, codes.bits, WIDTH_FIELD, _Slot.QUANTUM)
        moving = ~self.constant[blocks]
        out.add(blocks[moving], codes.shift[moving] >= 0, 1, _Slot.MODE)
        turned = codes.shift >= 0
        out.add(blocks[turned], codes.shift[turned], SHIFT_FIELD, _Slot.SHIFT)
        row_block = np.repeat(np.arange(len(blocks)), codes.sizes)
        absolute = codes.absolute_rows()
        owner = blocks[row_block]
        out.add(owner[absolute], codes.index[absolute], INDEX_BITS, _Slot.INDEX)
        bits = codes.bits[row_block]
        out.add(
            np.repeat(owner[absolute], 3),
            codes.codes[absolute],
            np.repeat(bits[absolute], 3),
            _Slot.CODES,
        )
        later = ~absolute
        turn_bits = (codes.bits - codes.shift)[row_block[later]]
        out.add(
            np.repeat(owner[later], 3), codes.turns[later], np.repeat(turn_bits, 3), _Slot.TURNS
        )

    def _write_vectors(self, out: _Fields) -> None:
        for codes in self.vectors:
            out.add(codes.blocks, codes.exponent + EXPONENT_BIAS, EXPONENT_FIELD, _Slot.EXPONENT)
            count, width = codes.low.shape
            head = np.stack([codes.low_widths, _zigzag(codes.low), codes.widths], axis=2)
            head_widths = np.stack(
                [
                    np.full((count, width), LOW_FIELD),
                    codes.low_widths,
                    np.full((count, width), WIDTH_FIELD),
                ],
                axis=2,
            )
            out.add(np.repeat(codes.blocks, 3 * width), head, head_widths, _Slot.LOWS)
            row_block = np.repeat(np.arange(count), codes.sizes)
            by_column = np.tile(codes.blocks[row_block], width)  # column after column
            column_widths = codes.widths[row_block].T
            out.add(by_column, codes.offsets.T, column_widths, _Slot.OFFSETS)


def _spanning(
    frames: _Written, grid: np.ndarray, start: np.ndarray, span: np.ndarray
) -> np.ndarray:
    """Whether each block's first and last frames sit on the packet's first and last grid
    frames with every other frame strictly between (an implied block, the span on the
    grid), and its interior count fits the key field."""
    n, owner = frames.sizes, frames.owner
    end = start + span
    position = np.arange(len(owner)) - frames.starts[owner]
    inner = (position > 0) & (position < n[owner] - 1)
    outside = inner & ((grid <= start[owner]) | (grid >= end[owner]))
    last = frames.starts + n - 1
    room = n - 2 < np.left_shift(1, _bit_lengths(span))
    return (
        (span > 0)
        & (n >= 2)
        & room
        & (grid[frames.starts] == start)
        & (grid[last] == end)
        & ~frames.first(outside, np.logical_or)
    )


def _refuse(
    numbers: np.ndarray, n: np.ndarray, too_many: np.ndarray, bits: np.ndarray, bad: np.ndarray
) -> None:
    """A StreamError for the first block that cannot be coded."""
    for b in np.flatnonzero(too_many | bad)[:1].tolist():
        if too_many[b]:
            raise StreamError(f"channel {numbers[b]}: {n[b]} frames in one packet is too many")
        raise StreamError(f"channel {numbers[b]}: {bits[b]} bits a rotation component")


@dataclass(frozen=True, eq=False)
class _VectorCodes:
    """Vector blocks of one width on their grids: per block the step ``exponent`` and per
    component the lowest code and the widths of its field and of its frames' offsets."""

    blocks: np.ndarray  # (B,) which blocks of the packet
    sizes: np.ndarray  # (B,) rows of values each sends
    exponent: np.ndarray  # (B,)
    low: np.ndarray  # (B, width)
    low_widths: np.ndarray  # (B, width)
    widths: np.ndarray  # (B, width)
    offsets: np.ndarray  # (rows, width) uint64


def _vector_codes(
    frames: _Written, vector: np.ndarray, wanted: np.ndarray, numbers: np.ndarray
) -> list[_VectorCodes]:
    """The vector blocks' codes on the grid of ``2^e``, ``e`` the finest at or above the
    block's ``wanted`` exponent that keeps every code exact and every width in its field."""
    by_width: dict[int, list[int]] = {}
    for b in np.flatnonzero(vector).tolist():
        by_width.setdefault(frames.values[b].shape[1], []).append(b)
    out = []
    for members in by_width.values():
        blocks = np.array(members, dtype=np.int64)
        values = np.concatenate([frames.values[b] for b in members])
        sizes = np.array([len(frames.values[b]) for b in members], dtype=np.int64)
        starts = np.cumsum(sizes) - sizes
        magnitude = np.maximum.reduceat(np.abs(values).max(axis=1), starts)
        spread = (np.maximum.reduceat(values, starts) - np.minimum.reduceat(values, starts)).max(1)
        e = wanted[blocks]
        e = np.where(magnitude > 0, np.maximum(e, np.frexp(magnitude)[1] - MAX_CODE_BITS), e)
        e = np.where(spread > 0, np.maximum(e, np.frexp(spread)[1] - MAX_WIDTH + 1), e)
        finite = np.logical_and.reduceat(np.isfinite(values).all(axis=1), starts)
        _refuse_range(~finite | (e < -EXPONENT_BIAS) | (e >= EXPONENT_BIAS), numbers[blocks])
        codes, low, high = _codes_at(values, e, sizes, starts)
        # rounding can carry a code onto the next power of two (4.999... to 5 at 2^-26),
        # and the decoded values would then ask for a coarser step: take it now, once
        # (a step twice as coarse leaves a whole bit of room), so that what decodes
        # re-packs to the same bytes
        carried = (np.maximum(-low, high).max(axis=1) >= 1 << MAX_CODE_BITS) | (
            (high - low).max(axis=1) >= 1 << (MAX_WIDTH - 1)
        )
        if carried.any():
            e = e + carried
            _refuse_range(e >= EXPONENT_BIAS, numbers[blocks])
            codes, low, high = _codes_at(values, e, sizes, starts)
        offsets = (codes - np.repeat(low, sizes, axis=0)).astype(np.uint64)
        # the lowest code's field is as wide as the highest code would need, so the lowest
        # code of any subset (between the two) fits a field no wider
        low_widths = np.maximum(_bit_lengths(_zigzag(low)), _bit_lengths(_zigzag(high)))
        widths = _bit_lengths(high - low)
        out.append(_VectorCodes(blocks, sizes, e, low, low_widths, widths, offsets))
    return out


def _codes_at(
    values: np.ndarray, e: np.ndarray, sizes: np.ndarray, starts: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each block's values as integer codes on the grid of ``2^e``, with each block's
    lowest and highest code per component."""
    codes = np.rint(np.ldexp(values, -np.repeat(e, sizes)[:, None])).astype(np.int64)
    return codes, np.minimum.reduceat(codes, starts), np.maximum.reduceat(codes, starts)


def _refuse_range(bad: np.ndarray, numbers: np.ndarray) -> None:
    if bad.any():
        number = numbers[np.argmax(bad)]
        raise StreamError(f"channel {number}: values beyond the range of a quantized level")
