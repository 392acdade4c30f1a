"""Reading quantized packet bodies (the layout is in :mod:`vrmltools.stream.qcode`).

A body is read in two passes.  The first walks its bit fields block by block into plain
Python numbers: a block holds a few small fields, and a numpy call each would cost more
than reading them.  The second turns the numbers of the whole packet into arrays at once
(the keys, the TimeSensor cycles, the rotations, the vectors), so a packet costs a few
numpy calls whatever its block count; each block's :class:`Frames` are views of those
arrays.
"""

from __future__ import annotations

from itertools import chain

import numpy as np

from vrmltools.anim.channels import Channel
from vrmltools.mocap.kinematics import quaternion_multiply, quaternion_to_axis_angle
from vrmltools.shcm.quantize import smallest_three_values
from vrmltools.stream.packets import LEAD, TRAIL, Frames, Level
from vrmltools.stream.qcode import (
    EXPONENT_BIAS,
    EXPONENT_FIELD,
    LOW_FIELD,
    MAX_CODE_BITS,
    MIN_ROTATION_BITS,
    WIDTH_FIELD,
    PacketTime,
    packet_span,
    packet_start,
)
from vrmltools.stream.qrot import INDEX_BITS, SHIFT_FIELD, radii, steps

MAX_CYCLE = 0xFFFFFFFF  # TimeSensor cycles are uint32


class FieldReader:
    """Reads the bit fields a :class:`~vrmltools.shcm.bits.BitWriter` wrote: a body's many
    small fields through one Python integer (a shift and a mask each, far cheaper than a
    numpy call), long runs through numpy."""

    def __init__(self, data: bytes) -> None:
        self.total = 8 * len(data)
        self.text = format(int.from_bytes(data, "big"), f"0{self.total}b") if data else ""
        self.position = 0
        self._bits: np.ndarray | None = None
        self._data = data

    def take(self, bits: int) -> int:
        """The next field of ``bits`` (at least 1) bits."""
        end = self.position + bits
        if end > self.total:
            raise ValueError(f"truncated: needs {end} bits, has {self.total}")
        start, self.position = self.position, end
        return int(self.text[start:end], 2)

    def read_int(self, width: int) -> int:
        return self.take(width) if width else 0

    def read_ints(self, count: int, width: int) -> list[int]:
        """A run of fields as Python ints (no array: most runs are a few fields)."""
        if count == 0 or width == 0:
            return [0] * count
        if count * width > self.total - self.position:
            raise ValueError(f"truncated: needs {self.position + count * width} bits")
        run, mask = self.take(count * width), (1 << width) - 1
        return [(run >> s) & mask for s in range(width * (count - 1), -1, -width)]

    def read(self, count: int, width: int) -> np.ndarray:
        if count == 0 or width == 0:
            return np.zeros(count, dtype=np.uint64)
        if count * width <= 256:
            return np.array(self.read_ints(count, width), dtype=np.uint64)
        if self._bits is None:
            self._bits = np.unpackbits(np.frombuffer(self._data, dtype=np.uint8))
        start = self.position
        if start + count * width > self.total:
            raise ValueError(f"truncated: needs {start + count * width} bits, has {self.total}")
        self.position += count * width
        chunk = self._bits[start : start + count * width].reshape(count, width).astype(np.uint64)
        return (chunk << np.arange(width - 1, -1, -1, dtype=np.uint64)).sum(axis=1, dtype=np.uint64)

    def read_float64(self, count: int) -> np.ndarray:
        return self.read(count, 64).astype("<u8").view("<f8")


def decode_body(
    data: bytes, rows: dict[int, Channel], level: Level, at: PacketTime
) -> tuple[list[Frames], int]:
    """The frames of a quantized body and the number of bits it used."""
    body = _Body(data, level, at)
    numbers = sorted(rows)
    present = body.src.read_ints(len(numbers), 1)
    for number, bit in zip(numbers, present, strict=True):
        if bit:
            body.read_block(rows[number])
    return body.frames(), body.src.position


def _unzigzag(value: int) -> int:
    """The inverse of ``qcode``'s zigzag coding of a signed lowest code."""
    return value // 2 if value % 2 == 0 else -(value + 1) // 2


class _Body:
    """One body's blocks: read field by field into lists, then made arrays together."""

    def __init__(self, data: bytes, level: Level, at: PacketTime) -> None:
        self.src = FieldReader(data)
        self.level, self.at = level, at
        self.span = packet_span(at.duration, level)
        self.blocks: list[tuple[int, int, int, bool]] = []  # channel, frames, quantum, spins
        self.scales: list[float] = []  # per block: key grid frames per cycle
        self.cycles: list[int] = []  # per frame
        self.grid: list[int] = []  # per frame: its key in grid frames (0 where sent as float)
        self.float_keys: list[tuple[int, np.ndarray]] = []  # (first frame, keys)
        self.rotations = _Rotations()
        self.vectors = _Vectors()

    def read_block(self, row: Channel) -> None:
        """One block's fields (``docs/stream-format.md``); its first and last frames
        count as edge frames."""
        n, constant = self._read_times(row)
        if row.is_rotation:
            quantum = self.rotations.read(self.src, n, constant)
        else:
            quantum = self.vectors.read(self.src, n, constant, row.width)
        self.blocks.append((row.number, n, quantum, row.is_rotation))

    def _read_times(self, row: Channel) -> tuple[int, bool]:
        src = self.src
        self.scales.append(self.level.frame_rate * row.timing.cycle_interval)
        if src.take(1):  # spans the packet
            start_cycle, start_key = packet_start(row, self.at.time, self.level)
            if self.span is None or start_key is None:
                raise ValueError("a spanning block in a packet whose ends are off the key grid")
            width = self.span.bit_length()
            inner = src.read_int(width)
            self.grid.append(start_key)
            self.grid.extend([start_key + k for k in src.read_ints(inner, width)])
            self.grid.append(start_key + self.span)
            n, constant = inner + 2, bool(src.take(1))
            if constant and n > 2:
                raise ValueError("a constant block of more than two frames")
            self.cycles.extend([start_cycle] * n)
            return n, constant
        n = src.read_int(src.take(WIDTH_FIELD))
        constant, implied = bool(src.take(1)), bool(src.take(1))
        if (constant and n > 2) or n > src.total - src.position or n < 1:
            raise ValueError(f"a block of {n} frames does not fit the packet")  # hostile counts
        if implied:
            start_cycle, start_key = packet_start(row, self.at.time, self.level)
            if start_key is None:
                raise ValueError("an implied block in a packet that starts off the key grid")
            self.cycles.extend([start_cycle] * n)  # a TimeSensor state: in range
            offsets = src.read_ints(n, src.take(WIDTH_FIELD))
            self.grid.extend([start_key + k for k in offsets])
            return n, constant
        base = src.read_int(src.take(WIDTH_FIELD))
        cycles = [base + c for c in src.read_ints(n, src.take(WIDTH_FIELD))]
        if max(cycles) > MAX_CYCLE:  # base and offsets are non-negative
            raise ValueError("a cycle number out of range")
        self.cycles.extend(cycles)
        if src.take(1):  # on the grid
            self.grid.extend(src.read_ints(n, src.take(WIDTH_FIELD)))
        else:
            self.float_keys.append((len(self.grid), src.read_float64(n)))
            self.grid.extend([0] * n)
        return n, constant

    def frames(self) -> list[Frames]:
        """Every block's :class:`Frames`, views of the packet's arrays."""
        counts = [b[1] for b in self.blocks]
        cycles = np.array(self.cycles, dtype=np.uint32)
        keys = np.array(self.grid, dtype=np.float64) / np.repeat(self.scales, counts)
        for at, given in self.float_keys:
            keys[at : at + len(given)] = given
        rotations, vectors = self.rotations.values(), self.vectors.values()
        sizes = iter(self.vectors.sizes)
        out, frame, rotation, vector = [], 0, 0, 0
        for number, n, quantum, spins in self.blocks:
            if spins:
                values = rotations[rotation : rotation + n]
                rotation += n
            else:
                size = next(sizes)
                values = vectors[vector : vector + size].reshape(n, size // n)
                vector += size
            end = frame + n
            edges = (LEAD | TRAIL) if n > 1 else LEAD
            out.append(Frames(number, cycles[frame:end], keys[frame:end], values, edges, quantum))
            frame = end
        return out


class _Rotations:
    """A body's rotation fields: the frames sent absolute ("heads"), the turns from a
    head, and for each frame of each block the row of ``[heads; turns]`` it takes."""

    def __init__(self) -> None:
        self.head_index: list[int] = []
        self.head_codes: list[int] = []
        self.head_bits: list[int] = []  # per block, with its number of heads
        self.head_counts: list[int] = []
        self.turn_codes: list[int] = []
        self.turn_bits: list[int] = []  # per turned block: bits, shift, head, turns
        self.turn_shifts: list[int] = []
        self.turn_heads: list[int] = []
        self.turn_counts: list[int] = []
        self.heads = self.turns = 0
        self.rows: list[int] = []  # a turn's row as -1 - its number

    def read(self, src: FieldReader, n: int, constant: bool) -> int:
        """One block's values; its bits per component."""
        bits = src.take(WIDTH_FIELD)
        if bits < MIN_ROTATION_BITS:
            raise ValueError(f"{bits} bits a rotation component")
        shift = None
        if not constant and src.take(1):
            shift = src.take(SHIFT_FIELD)
            if shift >= bits:
                raise ValueError(f"a turn shifted {shift} of {bits} bits")
        first = 1 if shift is not None or constant else n
        head = self.heads
        self.head_index.extend(src.read_ints(first, INDEX_BITS))
        self.head_codes.extend(src.read_ints(first * 3, bits))
        self.head_bits.append(bits)
        self.head_counts.append(first)
        self.heads += first
        if shift is None:  # every frame absolute; a constant block's one frame repeated
            self.rows.extend(range(head, head + n) if first == n else [head] * n)
            return bits
        turn = self.turns
        self.turn_codes.extend(src.read_ints((n - 1) * 3, bits - shift))
        self.turn_bits.append(bits)
        self.turn_shifts.append(shift)
        self.turn_heads.append(head)
        self.turn_counts.append(n - 1)
        self.turns += n - 1
        self.rows.append(head)
        self.rows.extend(range(-1 - turn, -n - turn, -1))
        return bits

    def values(self) -> np.ndarray:
        """Every block's frames (n, 4) as VRML axis-angle, in block order."""
        if not self.rows:
            return np.zeros((0, 4))
        index = np.array(self.head_index, dtype=np.uint64)
        codes = np.array(self.head_codes, dtype=np.uint64).reshape(-1, 3)
        heads = smallest_three_values(index, codes, _per_row(self.head_bits, self.head_counts))
        turns = np.zeros((0, 4))
        if self.turn_bits:
            widths = _per_row(self.turn_bits, self.turn_counts)
            shifts = _per_row(self.turn_shifts, self.turn_counts)
            turn_codes = np.array(self.turn_codes, dtype=np.uint64).reshape(-1, 3)
            vector = turn_codes * steps(widths)[:, None] - radii(widths, shifts)[:, None]
            w = np.sqrt(np.maximum(0.0, 1.0 - np.sum(vector * vector, axis=1)))
            turn = np.concatenate([w[:, None], vector], axis=1)
            turns = quaternion_multiply(heads[_per_row(self.turn_heads, self.turn_counts)], turn)
            turns /= np.linalg.norm(turns, axis=1, keepdims=True)
        rows = np.array(self.rows, dtype=np.intp)
        rows = np.where(rows < 0, len(heads) - 1 - rows, rows)
        return quaternion_to_axis_angle(np.concatenate([heads, turns])[rows])


def _per_row(values: list[int], counts: list[int]) -> np.ndarray:
    """Per-block ``values`` repeated for each of the block's ``counts`` rows."""
    return np.repeat(np.array(values, dtype=np.int64), counts)


class _Vectors:
    """A body's vector fields, frame by frame: each code's offset, its component's
    lowest code, and per block its step's exponent and its number of codes."""

    def __init__(self) -> None:
        self.offsets: list[int] = []
        self.lows: list[int] = []
        self.exponents: list[int] = []
        self.sizes: list[int] = []  # frames x width

    def read(self, src: FieldReader, n: int, constant: bool, width: int) -> int:
        """One block's values; its step's exponent."""
        exponent = src.take(EXPONENT_FIELD) - EXPONENT_BIAS
        lows, widths = [], []
        for _ in range(width):
            lows.append(_unzigzag(src.read_int(src.take(LOW_FIELD))))
            widths.append(src.take(WIDTH_FIELD))
        if max(abs(v) for v in lows) >= 1 << (MAX_CODE_BITS + 1):
            raise ValueError("a vector code out of range")
        columns = [src.read_ints(1 if constant else n, w) for w in widths]
        frames = list(chain.from_iterable(zip(*columns, strict=True)))
        self.offsets.extend(frames * n if constant else frames)
        self.lows.extend(lows * n)
        self.exponents.append(exponent)
        self.sizes.append(n * width)
        return exponent

    def values(self) -> np.ndarray:
        """Every block's codes times its step, one flat array in block order."""
        if not self.offsets:
            return np.zeros(0)
        grid = np.array(self.offsets, dtype=np.int64) + np.array(self.lows, dtype=np.int64)
        return np.ldexp(grid.astype(np.float64), np.repeat(self.exponents, self.sizes))
