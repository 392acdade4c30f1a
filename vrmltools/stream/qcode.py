"""Quantized data packets: the body of a packet at a level coded ``quantized``, one bit stream.

The layout (``docs/stream-format.md``, "Quantized data packets") in bit fields, most
significant bit first (:mod:`vrmltools.shcm.bits`), padded with zero bits to a whole byte
at the end of the body:

* a presence bit per channel of the table in force, ascending channel number;
* per present channel, ascending: ``spans:1``; a spanning block (its first and last
  frames on the packet's first and last grid frames, one TimeSensor cycle) sends only
  its interior frames' key offsets; any other block its count, ``constant:1``,
  ``implied:1`` and the TimeSensor states of its frames; then its quantizer (rotation
  bits, or a vector step's exponent) and its values.

Each block carries its own quantizer (``Frames.quantum``), so culling can give a far or
short-chained channel coarser steps (:func:`vrmltools.stream.cull.block_quantum`).  How a
block is written is decided from all of the channel's frames in the packet (a
:class:`BlockPlan`), so any subset of those frames costs at most ``fixed + (n - base) x
per_frame`` bits: that is what lets culling measure a packet exactly without encoding it
(:meth:`BlockPlan.bits`), and a test checks the two agree byte for byte.  The reader is
:mod:`vrmltools.stream.qread`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from vrmltools.anim.channels import Channel, Timing
from vrmltools.anim.interpolate import cycle_position
from vrmltools.errors import StreamError
from vrmltools.shcm.adapters import quaternions
from vrmltools.shcm.quantize import smallest_three_codes
from vrmltools.stream.packets import Frames, Level
from vrmltools.stream.qrot import (
    INDEX_BITS,
    SHIFT_FIELD,
    RotationCodes,
    packet_rotation_codes,
)

WIDTH_FIELD = 5  # every width field: 0..31 bits
MAX_WIDTH = (1 << WIDTH_FIELD) - 1
GRID_TOLERANCE = 1e-3  # a key is on the grid within a thousandth of a frame (keys written
# as decimal text, 0.0333333 for 1/30, miss the grid by far more than float rounding)
FLOAT64_BITS = 64
MIN_ROTATION_BITS = 4  # a block's bits per smallest-three component: 4..31
EXPONENT_FIELD, EXPONENT_BIAS = 7, 64  # a vector step is 2^(field - 64)
LOW_FIELD = 6  # width of a component's lowest code, zigzag-coded
MAX_CODE_BITS = 52  # vector codes times their step stay exact in float64
MAX_SPAN = 1 << 16  # grid frames in one packet that a spanning block can describe


def _bitlen(value: int) -> int:
    return int(value).bit_length()


def _zigzag(value: int) -> int:
    return 2 * value if value >= 0 else -2 * value - 1


@dataclass(frozen=True)
class VectorCodes:
    """A vector block on the grid of ``2^exponent``: per component the lowest code and the
    widths its field and its frames' offsets take."""

    exponent: int
    low: np.ndarray  # (width,) int64, the lowest code of each component
    low_widths: np.ndarray  # (width,) bits of each zigzag-coded lowest code
    widths: np.ndarray  # (width,) bits of each component's offsets from its lowest code
    offsets: np.ndarray  # (n, width) uint64


@dataclass(frozen=True)
class BlockPlan:
    """How one channel's frames in one packet are coded (module notes)."""

    count_width: int
    constant: bool
    spans: bool  # first and last frames on the packet's first and last grid frames
    implied: bool  # every frame in the cycle of the packet start, keys from its fraction
    cycle_base: int
    cycle_width: int
    on_grid: bool
    key_base: int
    key_width: int
    quantum: int | None  # rotation bits, or a vector's step exponent
    rotation: RotationCodes | None  # a non-constant rotation block's codes
    fixed_bits: int
    frame_bits: int
    base_frames: int  # frames the fixed bits already pay for (a spanning block's edges)

    def written(self, n: int) -> int:
        """Frames actually written for ``n`` kept: a constant channel sends its two ends."""
        return min(n, 2) if self.constant else n

    def bits(self, n: int) -> int:
        return self.fixed_bits + max(0, self.written(n) - self.base_frames) * self.frame_bits


def _grid(keys: np.ndarray, interval: float, level: Level) -> tuple[np.ndarray, bool]:
    scale = level.frame_rate * interval
    k = np.rint(keys * scale)
    ok = bool(
        (np.abs(k / scale - keys) * level.frame_rate * interval <= GRID_TOLERANCE).all()
        and k.min(initial=0) >= 0
        and k.max(initial=0) < 1 << MAX_WIDTH
    )
    return k.astype(np.int64), ok


def packet_start(row: Channel, time: float, level: Level) -> tuple[int, int | None]:
    """The TimeSensor's cycle at the packet start and its fraction on the key grid (or
    ``None`` off the grid): what an ``implied`` block's frames count from."""
    return _packet_start(row.timing, time, level)


@functools.lru_cache(maxsize=4096)  # channels of one TimeSensor share it, packet by packet
def _packet_start(timing: Timing, time: float, level: Level) -> tuple[int, int | None]:
    clock = Channel(0, "", "", "", "", "", "", "", timing, np.zeros(0), np.zeros((0, 1)))
    cycle, fraction = cycle_position(clock, np.array([time]))[0]
    k, ok = _grid(np.array([fraction]), timing.cycle_interval, level)
    return int(cycle), (int(k[0]) if ok else None)


def packet_span(duration: float, level: Level) -> int | None:
    """Grid frames from a packet's start to its end, when the end is on the grid."""
    frames = duration * level.frame_rate
    span = round(frames) if math.isfinite(frames) else 0
    return span if 1 <= span < MAX_SPAN and abs(frames - span) <= GRID_TOLERANCE else None


def plan_blocks(
    blocks: list[Frames], rows: dict[int, Channel], level: Level, time: float, duration: float
) -> list[BlockPlan]:
    """:func:`plan_block` of a packet's blocks, their rotation codes computed together."""
    shaped = [_written(f) for f in blocks]
    spins = [
        i for i, (f, constant) in enumerate(shaped) if rows[f.channel].is_rotation and not constant
    ]
    parts = [shaped[i][0].values for i in spins]
    together = quaternions(np.concatenate(parts)) if parts else np.zeros((0, 4))
    bounds = np.cumsum([len(v) for v in parts])[:-1]
    codes = packet_rotation_codes(
        np.split(together, bounds) if parts else [],
        [_rotation_bits(shaped[i][0], rows[shaped[i][0].channel], level) for i in spins],
    )
    given = dict(zip(spins, codes, strict=True))
    return [
        _plan(f, constant, rows[f.channel], level, time, duration, given.get(i))
        for i, (f, constant) in enumerate(shaped)
    ]


def _written(frames: Frames) -> tuple[Frames, bool]:
    """The frames a block writes (a constant one: its first and last) and if constant."""
    values = frames.values
    constant = bool((values == values[:1]).all())
    return (_ends(frames) if constant and len(frames.keys) > 2 else frames), constant


def _rotation_bits(frames: Frames, row: Channel, level: Level) -> int:
    bits = frames.quantum if frames.quantum is not None else level.rotation_bits
    if not MIN_ROTATION_BITS <= bits <= MAX_WIDTH:
        raise StreamError(f"channel {row.number}: {bits} bits a rotation component")
    return bits


def plan_block(
    frames: Frames, row: Channel, level: Level, time: float, duration: float
) -> BlockPlan:
    """The coding of ``frames`` (all of the channel's frames in the packet at ``time``)."""
    return _plan(*_written(frames), row, level, time, duration, None)


def _plan(
    frames: Frames,
    constant: bool,
    row: Channel,
    level: Level,
    time: float,
    duration: float,
    rotation: RotationCodes | None,
) -> BlockPlan:
    """:func:`plan_block` of the frames a block writes; a rotation block's codes may come
    computed (``rotation``, :func:`plan_blocks`)."""
    n = len(frames.keys)
    count_width = max(1, _bitlen(n))
    if count_width > MAX_WIDTH:
        raise StreamError(f"channel {row.number}: {n} frames in one packet is too many")
    k, on_grid = _grid(frames.keys, row.timing.cycle_interval, level)
    start_cycle, start_key = packet_start(row, time, level)
    implied = (
        on_grid
        and start_key is not None
        and bool((frames.cycles == start_cycle).all())
        and int(k.min()) >= start_key
    )
    span = packet_span(duration, level) or 0
    spans = _spans(k, start_key, span, n) if implied else False
    cycle_base = cycle_width = key_base = key_width = 0
    base = 0
    if spans:
        assert start_key is not None
        key_base, key_width, base = start_key, _bitlen(span), 2
        fixed, per_frame = 1 + key_width + 1, key_width
    else:
        fixed, per_frame = 1 + WIDTH_FIELD + count_width + 2, 0
    if implied and not spans:
        assert start_key is not None
        key_base, key_width = start_key, _bitlen(int(k.max()) - start_key)
        fixed += WIDTH_FIELD
        per_frame += key_width
    elif not implied:
        # the lowest cycle, not always the first frame's: a packet starting on a cycle
        # boundary holds (c, key 0) and then (c - 1, key 1), the same instant, for the jump
        cycle_base = int(frames.cycles.min())
        cycle_width = _bitlen(int(frames.cycles.max()) - cycle_base)
        fixed += 2 * WIDTH_FIELD + _bitlen(cycle_base) + 1
        per_frame += cycle_width
        if on_grid:  # absolute frame numbers: a subset never needs wider fields
            key_width = _bitlen(int(k.max()))
            fixed += WIDTH_FIELD
            per_frame += key_width
        else:
            per_frame += FLOAT64_BITS
    quantum, rotation, value_fixed, value_frame = _value_plan(
        frames, row, level, constant, rotation
    )
    fixed += value_fixed + (0 if constant else base * value_frame)
    return BlockPlan(
        count_width,
        constant,
        spans,
        implied,
        cycle_base,
        cycle_width,
        on_grid,
        key_base,
        key_width,
        quantum,
        rotation,
        fixed,
        per_frame + (0 if constant else value_frame),
        base,
    )


def _ends(frames: Frames) -> Frames:
    take = [0, len(frames.keys) - 1]
    return Frames(
        frames.channel,
        frames.cycles[take],
        frames.keys[take],
        frames.values[take],
        frames.edges,
        frames.quantum,
    )


def _spans(k: np.ndarray, start_key: int | None, span: int, n: int) -> bool:
    if start_key is None or span == 0 or n < 2 or n - 2 >= 1 << _bitlen(span):
        return False
    end = start_key + span
    inner = k[1:-1]
    return bool(
        k[0] == start_key and k[-1] == end and (inner > start_key).all() and (inner < end).all()
    )


def _value_plan(
    frames: Frames, row: Channel, level: Level, constant: bool, codes: RotationCodes | None
) -> tuple[int | None, RotationCodes | None, int, int]:
    """``(quantum, rotation codes, fixed bits, bits per written frame)`` of the block's
    values: the fixed bits are what ``n`` frames cost less ``n`` times the second."""
    if row.is_rotation:
        bits = _rotation_bits(frames, row, level)
        if constant:
            return bits, None, WIDTH_FIELD + INDEX_BITS + 3 * bits, 0
        if codes is None:
            (codes,) = packet_rotation_codes([quaternions(frames.values)], [bits])
        fixed, per_frame = codes.value_bits()
        return bits, codes, WIDTH_FIELD + 1 + fixed, per_frame
    # a constant is one frame on the grid (cheaper than float32 at any useful step, and a
    # subset that turns constant then never costs more than its block did)
    values = frames.values[:1] if constant else frames.values
    grid = vector_codes(values, _vector_exponent(frames, level), row.number)
    fixed = EXPONENT_FIELD + int(grid.low_widths.sum()) + row.width * (LOW_FIELD + WIDTH_FIELD)
    return grid.exponent, None, fixed, int(grid.widths.sum())


def _vector_exponent(frames: Frames, level: Level) -> int:
    """The block's wanted vector step exponent: its own, or the level's ``2^-vector_bits``."""
    return frames.quantum if frames.quantum is not None else -level.vector_bits


def vector_codes(values: np.ndarray, exponent: int, number: int) -> VectorCodes:
    """``values`` (n, width) as integer codes on the grid of ``2^e``, ``e`` the finest at or
    above ``exponent`` that keeps every code exact and every width in its field."""
    magnitude = float(np.abs(values).max(initial=0.0))
    spread = float(np.ptp(values, axis=0).max(initial=0.0)) if len(values) else 0.0
    e = exponent
    if magnitude > 0:
        e = max(e, math.frexp(magnitude)[1] - MAX_CODE_BITS)
    if spread > 0:
        e = max(e, math.frexp(spread)[1] - MAX_WIDTH + 1)
    if not (np.all(np.isfinite(values)) and -EXPONENT_BIAS <= e < EXPONENT_BIAS):
        raise StreamError(f"channel {number}: values beyond the range of a quantized level")
    codes = np.rint(np.ldexp(values, -e)).astype(np.int64)
    low, high = codes.min(axis=0), codes.max(axis=0)
    offsets = (codes - low).astype(np.uint64)
    widths = np.array([_bitlen(int(v)) for v in high - low], dtype=np.int64)
    # the lowest code's field is as wide as the highest code would need, so the lowest
    # code of any subset (between the two) fits a field no wider
    low_widths = np.array(
        [
            max(_bitlen(_zigzag(int(a))), _bitlen(_zigzag(int(b))))
            for a, b in zip(low, high, strict=True)
        ],
        dtype=np.int64,
    )
    return VectorCodes(e, low, low_widths, widths, offsets)


# --- write -------------------------------------------------------------------------------


class FieldWriter:
    """Collects bit fields, most significant bit first, into one Python integer (the same
    bits as :class:`~vrmltools.shcm.bits.BitWriter`, without a numpy call per field)."""

    def __init__(self) -> None:
        self.value = 0
        self.bits = 0

    def write(self, values: np.ndarray | int, width: int) -> None:
        if not 1 <= width <= 64:
            raise ValueError(f"a field is 1 to 64 bits wide, not {width}")
        if isinstance(values, int):  # most fields: one number, no list
            if not 0 <= values < 1 << width:
                raise ValueError(f"a value does not fit in {width} bits")
            self.value = (self.value << width) | values
            self.bits += width
            return
        items = np.asarray(values).ravel().tolist()
        top = 1 << width
        value = self.value
        for item in items:
            item = int(item)
            if not 0 <= item < top:
                raise ValueError(f"a value does not fit in {width} bits")
            value = (value << width) | item
        self.value = value
        self.bits += width * len(items)

    def write_float64(self, values: np.ndarray | float) -> None:
        self.write(np.atleast_1d(np.asarray(values, dtype="<f8")).view("<u8"), 64)

    def to_bytes(self) -> bytes:
        size = (self.bits + 7) // 8
        return (self.value << (8 * size - self.bits)).to_bytes(size, "big")


def _write(out: FieldWriter, value: int | np.ndarray, width: int) -> None:
    if width > 0 and np.size(value) > 0:
        out.write(np.asarray(value, dtype=np.uint64), width)


def _write_sized(out: FieldWriter, value: int) -> None:
    """A width field then the value in that many bits."""
    out.write(_bitlen(value), WIDTH_FIELD)
    _write(out, value, _bitlen(value))


def write_block(
    out: FieldWriter, plan: BlockPlan, frames: Frames, row: Channel, level: Level
) -> None:
    """``frames`` as bits, the way ``plan`` (made from them) says."""
    n = plan.written(len(frames.keys))
    take = np.array([0, len(frames.keys) - 1])[:n] if plan.constant else slice(None)
    cycles, keys, values = frames.cycles[take], frames.keys[take], frames.values[take]
    k, _ = _grid(keys, row.timing.cycle_interval, level)
    out.write(int(plan.spans), 1)
    if plan.spans:
        out.write(n - 2, plan.key_width)
        _write(out, k[1:-1] - plan.key_base, plan.key_width)
        out.write(int(plan.constant), 1)
    else:
        out.write(plan.count_width, WIDTH_FIELD)
        out.write(n, plan.count_width)
        out.write(int(plan.constant), 1)
        out.write(int(plan.implied), 1)
        if not plan.implied:
            _write_sized(out, plan.cycle_base)
            out.write(plan.cycle_width, WIDTH_FIELD)
            _write(out, cycles.astype(np.int64) - plan.cycle_base, plan.cycle_width)
            out.write(int(plan.on_grid), 1)
        if plan.implied or plan.on_grid:
            out.write(plan.key_width, WIDTH_FIELD)
            _write(out, k - plan.key_base, plan.key_width)
        else:
            out.write_float64(keys)
    _write_values(out, plan, values, row)


def _write_values(out: FieldWriter, plan: BlockPlan, values: np.ndarray, row: Channel) -> None:
    if plan.constant:
        values = values[:1]
    if row.is_rotation:
        assert plan.quantum is not None
        out.write(plan.quantum, WIDTH_FIELD)
        if plan.constant:
            index, codes = smallest_three_codes(quaternions(values), plan.quantum)
            out.write(index, INDEX_BITS)
            out.write(codes, plan.quantum)
            return
        rotation = plan.rotation
        assert rotation is not None
        out.write(int(rotation.shift is not None), 1)
        if rotation.shift is not None:
            out.write(rotation.shift, SHIFT_FIELD)
        out.write(rotation.index, INDEX_BITS)
        out.write(rotation.codes, plan.quantum)
        if rotation.turns is not None and rotation.shift is not None:
            _write(out, rotation.turns, plan.quantum - rotation.shift)
    else:
        assert plan.quantum is not None
        grid = vector_codes(values, plan.quantum, row.number)
        out.write(grid.exponent + EXPONENT_BIAS, EXPONENT_FIELD)
        for low, low_width, width in zip(
            grid.low.tolist(), grid.low_widths.tolist(), grid.widths.tolist(), strict=True
        ):
            out.write(low_width, LOW_FIELD)
            _write(out, _zigzag(low), low_width)
            out.write(width, WIDTH_FIELD)
        for column, width in enumerate(grid.widths.tolist()):
            _write(out, grid.offsets[:, column], width)


# --- whole bodies ------------------------------------------------------------------------


@dataclass(frozen=True)
class PacketTime:
    """Where a packet sits: what a block's implied keys count from."""

    time: float
    duration: float


def encode_body(
    frames: list[Frames], rows: dict[int, Channel], level: Level, at: PacketTime
) -> bytes:
    """A quantized packet body: the presence bits over ``rows`` (ascending number), then
    the blocks of the channels in ``frames``, each planned from the frames it writes."""
    kept = {f.channel: f for f in frames}
    unknown = sorted(set(kept) - set(rows))
    if unknown or len(kept) != len(frames):
        raise StreamError(f"a packet's channels {unknown or sorted(kept)} do not fit its table")
    out = FieldWriter()
    numbers = sorted(rows)
    if numbers:
        out.write(np.array([int(n in kept) for n in numbers], dtype=np.uint64), 1)
    order = [n for n in numbers if n in kept]
    blocks = [kept[n] for n in order]
    plans = plan_blocks(blocks, rows, level, at.time, at.duration)
    for block, plan in zip(blocks, plans, strict=True):
        write_block(out, plan, block, rows[block.channel], level)
    return out.to_bytes()


def body_bits_bound(rows: int) -> int:
    """Bits of an empty quantized body, padding counted at its most (7 bits)."""
    return rows + 7


def padded_bytes(bits: int) -> int:
    return math.ceil(bits / 8)


def valid_quantized(level: Level) -> bool:
    """Whether a quantized level's parameters can be decoded."""
    return (
        MIN_ROTATION_BITS <= level.rotation_bits <= MAX_WIDTH
        and 1 <= level.vector_bits <= 32
        and math.isfinite(level.frame_rate)
        and level.frame_rate > 0
    )
