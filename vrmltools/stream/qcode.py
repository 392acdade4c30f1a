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
block is written is decided from its frames (:mod:`vrmltools.stream.qwrite`, which plans
and writes bodies); this module holds the layout's constants and reads bodies back.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from vrmltools.anim.channels import Channel, Timing
from vrmltools.anim.interpolate import cycle_position
from vrmltools.mocap.kinematics import quaternion_to_axis_angle
from vrmltools.stream.packets import LEAD, TRAIL, Frames, Level
from vrmltools.stream.qrot import INDEX_BITS, SHIFT_FIELD, RotationCodes, packet_rotation_values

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


def _unzigzag(value: int) -> int:
    return value // 2 if value % 2 == 0 else -(value + 1) // 2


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


# --- read --------------------------------------------------------------------------------


class FieldReader:
    """Reads the bit fields a :class:`~vrmltools.shcm.bits.BitWriter` wrote: a body's many
    small fields through one Python integer (a shift and a mask each, far cheaper than a
    numpy call), long runs through numpy."""

    def __init__(self, data: bytes) -> None:
        self.value = int.from_bytes(data, "big")
        self.total = 8 * len(data)
        self.position = 0
        self._bits: np.ndarray | None = None
        self._data = data

    def _take(self, bits: int) -> int:
        end = self.position + bits
        if end > self.total:
            raise ValueError(f"truncated: needs {end} bits, has {self.total}")
        self.position = end
        return (self.value >> (self.total - end)) & ((1 << bits) - 1)

    def read_int(self, width: int) -> int:
        return self._take(width) if width else 0

    def read_ints(self, count: int, width: int) -> list[int]:
        """A run of fields as Python ints (no array: most runs are a few fields)."""
        if count == 0 or width == 0:
            return [0] * count
        if count * width > self.total - self.position:
            raise ValueError(f"truncated: needs {self.position + count * width} bits")
        run, mask = self._take(count * width), (1 << width) - 1
        return [(run >> s) & mask for s in range(width * (count - 1), -1, -width)]

    def read(self, count: int, width: int) -> np.ndarray:
        if count == 0 or width == 0:
            return np.zeros(count, dtype=np.uint64)
        if count * width <= 256:
            run, mask = self._take(count * width), (1 << width) - 1
            shifts = range(width * (count - 1), -1, -width)
            return np.array([(run >> s) & mask for s in shifts], dtype=np.uint64)
        if self._bits is None:
            self._bits = np.unpackbits(np.frombuffer(self._data, dtype=np.uint8))
        start = self.position
        self._take_checked(count * width)
        chunk = self._bits[start : start + count * width].reshape(count, width).astype(np.uint64)
        return (chunk << np.arange(width - 1, -1, -1, dtype=np.uint64)).sum(axis=1, dtype=np.uint64)

    def _take_checked(self, bits: int) -> None:
        if self.position + bits > self.total:
            raise ValueError(f"truncated: needs {self.position + bits} bits, has {self.total}")
        self.position += bits

    def read_float64(self, count: int) -> np.ndarray:
        return self.read(count, 64).astype("<u8").view("<f8")


def _read(src: FieldReader, count: int, width: int) -> np.ndarray:
    if width == 0 or count == 0:
        return np.zeros(count, dtype=np.int64)
    return src.read(count, width).astype(np.int64)


def _read_sized(src: FieldReader) -> int:
    return src.read_int(src.read_int(WIDTH_FIELD))


@dataclass(frozen=True)
class PacketTime:
    """Where a packet sits: what a block's implied keys count from."""

    time: float
    duration: float


def read_block(
    src: FieldReader, row: Channel, level: Level, at: PacketTime, pending: list[_Rotations]
) -> Frames:
    """The frames :func:`write_block` wrote for ``row`` in the packet ``at``; its first
    and last frames count as edge frames."""
    scale = level.frame_rate * row.timing.cycle_interval
    if src.read_int(1):  # spans the packet
        span = packet_span(at.duration, level)
        start_cycle, start_key = packet_start(row, at.time, level)
        if span is None or start_key is None:
            raise ValueError("a spanning block in a packet whose ends are off the key grid")
        width = _bitlen(span)
        inner = src.read_int(width)
        grid = [start_key, *(start_key + k for k in src.read_ints(inner, width))]
        n, constant = inner + 2, bool(src.read_int(1))
        if constant and n > 2:
            raise ValueError("a constant block of more than two frames")
        cycles = np.full(n, start_cycle, dtype=np.uint32)
        keys = np.array([*grid, start_key + span], dtype=np.float64) / scale
    else:
        n = src.read_int(src.read_int(WIDTH_FIELD))
        constant, implied = bool(src.read_int(1)), bool(src.read_int(1))
        if (constant and n > 2) or n > src.total - src.position or n < 1:
            raise ValueError(f"a block of {n} frames does not fit the packet")  # hostile counts
        if implied:
            start_cycle, start_key = packet_start(row, at.time, level)
            if start_key is None:
                raise ValueError("an implied block in a packet that starts off the key grid")
            cycles = np.full(n, start_cycle, dtype=np.uint32)  # a TimeSensor state: in range
            offsets = src.read(n, src.read_int(WIDTH_FIELD)).astype(np.float64)
            keys = (start_key + offsets) / scale
        else:
            base = _read_sized(src)
            wide = base + _read(src, n, src.read_int(WIDTH_FIELD))
            if int(wide.max()) > 0xFFFFFFFF:  # base and offsets are non-negative
                raise ValueError("a cycle number out of range")
            cycles = wide.astype(np.uint32)
            if src.read_int(1):
                keys = _read(src, n, src.read_int(WIDTH_FIELD)) / scale
            else:
                keys = src.read_float64(n)
    values, quantum = _read_values(src, n, constant, row, pending)
    edges = (LEAD | TRAIL) if n > 1 else LEAD
    return Frames(row.number, cycles, keys, values, edges, quantum)


@dataclass
class _Rotations:
    """A rotation block's fields as read (Python ints: most blocks hold a few frames),
    turned into values together with the packet's others."""

    values: np.ndarray  # (n, 4), filled in by :func:`_finish_rotations`
    bits: int
    shift: int | None
    index: list[int]
    codes: list[int]
    turns: list[int]


def _finish_rotations(pending: list[_Rotations]) -> None:
    """Every rotation block's values, the packet's together (one array per kind of field)."""
    if not pending:
        return
    index = np.array([i for p in pending for i in p.index], dtype=np.uint64)
    codes = np.array([c for p in pending for c in p.codes], dtype=np.uint64).reshape(-1, 3)
    turns = np.array([t for p in pending for t in p.turns], dtype=np.uint64).reshape(-1, 3)
    blocks, at, t_at = [], 0, 0
    for p in pending:
        k, m = len(p.index), len(p.turns) // 3
        mine = turns[t_at : t_at + m] if p.shift is not None else None
        blocks.append(RotationCodes(p.bits, p.shift, index[at : at + k], codes[at : at + k], mine))
        at, t_at = at + k, t_at + m
    counts = [len(p.values) for p in pending]
    quaternions_ = packet_rotation_values(blocks, counts)
    values = quaternion_to_axis_angle(np.concatenate(quaternions_))
    at = 0
    for p, count in zip(pending, counts, strict=True):
        p.values[:] = values[at : at + count]
        at += count


def _read_values(
    src: FieldReader,
    n: int,
    constant: bool,
    row: Channel,
    pending: list[_Rotations],
) -> tuple[np.ndarray, int | None]:
    width = row.width
    count = 1 if constant else n
    if row.is_rotation:
        bits = src.read_int(WIDTH_FIELD)
        if bits < MIN_ROTATION_BITS:
            raise ValueError(f"{bits} bits a rotation component")
        shift = None
        if not constant and src.read_int(1):
            shift = src.read_int(SHIFT_FIELD)
            if shift >= bits:
                raise ValueError(f"a turn shifted {shift} of {bits} bits")
        first = 1 if shift is not None else count
        index = src.read_ints(first, INDEX_BITS)
        codes = src.read_ints(first * 3, bits)
        turns = src.read_ints((n - 1) * 3, bits - shift) if shift is not None else []
        out = np.zeros((n, 4))
        pending.append(_Rotations(out, bits, shift, index, codes, turns))
        return out, bits
    exponent = src.read_int(EXPONENT_FIELD) - EXPONENT_BIAS
    lows, widths = [], []
    for _ in range(width):
        lows.append(_unzigzag(src.read_int(src.read_int(LOW_FIELD))))
        widths.append(src.read_int(WIDTH_FIELD))
    if max(abs(v) for v in lows) >= 1 << (MAX_CODE_BITS + 1):
        raise ValueError("a vector code out of range")
    columns = [_read(src, count, w) for w in widths]
    grid = np.stack(columns, axis=1) + np.array(lows, dtype=np.int64)
    values = np.ldexp(grid.astype(np.float64), exponent)
    return (np.repeat(values, n, axis=0) if constant else values), exponent


# --- whole bodies ------------------------------------------------------------------------


def decode_body(
    data: bytes, rows: dict[int, Channel], level: Level, at: PacketTime
) -> tuple[list[Frames], int]:
    """The frames of a quantized body and the number of bits it used."""
    src = FieldReader(data)
    numbers = sorted(rows)
    present = src.read(len(numbers), 1) if numbers else np.zeros(0)
    pending: list[_Rotations] = []
    frames = [
        read_block(src, rows[number], level, at, pending)
        for number, bit in zip(numbers, present, strict=True)
        if bit
    ]
    _finish_rotations(pending)
    return frames, src.position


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
