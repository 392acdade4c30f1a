"""Reading quantized packet bodies (the layout is in :mod:`vrmltools.stream.qcode`).

A body is read in two passes.  The first walks it block by block in Python, as the writer
laid it out, reading only the small fields that say how the rest is laid out (flags,
counts, widths, quantizers); each run of bulk fields (key offsets, cycles, rotation
codes and turns, vector offsets) it only notes as a :class:`_Runs` entry (where it
starts, how many fields, how wide) and steps over.  The second reads every noted field
of the packet from the body's bits in one numpy gather (:func:`_read_runs`) and makes the
packet's arrays at once (the keys, the TimeSensor cycles, the rotations, the vectors),
so a packet costs a few dozen numpy calls whatever its block count; each block's
:class:`Frames` are views of those arrays.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vrmltools.anim.channels import Channel, Timing
from vrmltools.mocap.kinematics import quaternion_multiply, quaternion_to_axis_angle
from vrmltools.shcm.quantize import smallest_three_values
from vrmltools.stream.packets import LEAD, TRAIL, Frames, Level
from vrmltools.stream.qcode import (
    EXPONENT_BIAS,
    EXPONENT_FIELD,
    FLOAT64_BITS,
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
    small fields through one Python string of its bits (a slice and an ``int`` each, far
    cheaper than a numpy call), long runs through numpy."""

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

    def skip(self, count: int, width: int) -> int:
        """Step over a run of ``count`` fields of ``width`` bits; where it starts."""
        start = self.position
        end = start + count * width
        if end > self.total:
            raise ValueError(f"truncated: needs {end} bits, has {self.total}")
        self.position = end
        return start

    def bits(self) -> np.ndarray:
        """The body's bits (uint8, 0 or 1), most significant first."""
        if self._bits is None:
            self._bits = np.unpackbits(np.frombuffer(self._data, dtype=np.uint8))
        return self._bits

    def read(self, count: int, width: int) -> np.ndarray:
        """The next ``count`` fields of ``width`` bits (uint64)."""
        start = self.skip(count, width)
        return _field_values(self.bits(), start + width * np.arange(count), np.full(count, width))


class _Runs:
    """Runs of one kind of field, in the order their values are wanted: per run where it
    starts (a bit offset), how many fields it has and how wide they are (a zero-width run
    reads as zeros)."""

    def __init__(self) -> None:
        self.runs: list[tuple[int, int, int]] = []
        self.fields = 0

    def step_over(self, src: FieldReader, count: int, width: int) -> None:
        self.runs.append((src.skip(count, width), count, width))
        self.fields += count


def _read_runs(src: FieldReader, kinds: Sequence[_Runs]) -> list[np.ndarray]:
    """The fields of every kind's runs (uint64), all of them gathered at once."""
    runs = np.array([r for kind in kinds for r in kind.runs], dtype=np.int64).reshape(-1, 3)
    starts, counts, widths = runs.T
    width = np.repeat(widths, counts)  # per field
    first = np.cumsum(counts) - counts  # each run's first field
    starts = np.repeat(starts - first * widths, counts) + np.arange(len(width)) * width
    values = _field_values(src.bits(), starts, width)
    return np.split(values, np.cumsum([kind.fields for kind in kinds[:-1]]).tolist())


def _field_values(bits: np.ndarray, starts: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """The fields (uint64) of ``widths`` (0 to 64) bits at ``starts`` in ``bits``: the
    inverse of the writer's ``_bits``, each bit shifted to its place and summed."""
    ends = np.cumsum(widths)
    total = int(ends[-1]) if len(ends) else 0
    at = np.repeat(starts - (ends - widths), widths) + np.arange(total)
    shifts = np.repeat(ends - 1, widths) - np.arange(total)
    placed = bits[at].astype(np.uint64) << shifts.astype(np.uint64)
    # sums modulo 2^64 (uint64 wraps), so each field's difference is exact
    sums = np.concatenate([np.zeros(1, dtype=np.uint64), np.cumsum(placed, dtype=np.uint64)])
    return sums[ends] - sums[ends - widths]


def decode_body(
    data: bytes, rows: dict[int, Channel], level: Level, at: PacketTime
) -> tuple[list[Frames], int]:
    """The frames of a quantized body and the number of bits it used."""
    body = _Body(data, level, at)
    numbers = sorted(rows)
    present = body.src.take(len(numbers)) if numbers else 0
    for k, number in enumerate(numbers):
        if present >> (len(numbers) - 1 - k) & 1:
            body.read_block(rows[number])
    return body.frames(), body.src.position


def _unzigzag(value: int) -> int:
    """The inverse of ``qcode``'s zigzag coding of a signed lowest code."""
    return value // 2 if value % 2 == 0 else -(value + 1) // 2


class _Body:
    """One body's blocks: their layout fields read and their runs noted block by block,
    then every run read and the arrays made together."""

    def __init__(self, data: bytes, level: Level, at: PacketTime) -> None:
        self.src = FieldReader(data)
        self.level, self.at = level, at
        self.span = packet_span(at.duration, level)
        self.blocks: list[tuple[int, int, int, bool]] = []  # channel, frames, quantum, spins
        self.scales: list[float] = []  # per block: key grid frames per cycle
        # per block: the base of its key offsets and of its cycles, what its last key adds
        # (a spanning block's end), whether its keys are float64
        self.times: list[tuple[int, int, int, bool]] = []
        self.keys = _Runs()  # per frame (float64 keys: zero-width here)
        self.cycles = _Runs()  # per frame
        self.float_keys = _Runs()
        self.rotations = _Rotations()
        self.vectors = _Vectors()
        self._starts: dict[Timing, tuple[int, int | None]] = {}

    def read_block(self, row: Channel) -> None:
        """One block's fields (``docs/stream-format.md``); its first and last frames
        count as edge frames."""
        n, constant = self._read_times(row)
        if row.is_rotation:
            quantum = self.rotations.read(self.src, n, constant)
        else:
            quantum = self.vectors.read(self.src, n, constant, row.width)
        self.blocks.append((row.number, n, quantum, row.is_rotation))

    def _start(self, row: Channel) -> tuple[int, int | None]:
        """:func:`packet_start`, once per TimeSensor timing in the body."""
        start = self._starts.get(row.timing)
        if start is None:
            start = self._starts[row.timing] = packet_start(row, self.at.time, self.level)
        return start

    def _read_times(self, row: Channel) -> tuple[int, bool]:
        src = self.src
        self.scales.append(self.level.frame_rate * row.timing.cycle_interval)
        if src.take(1):  # spans the packet
            start_cycle, start_key = self._start(row)
            if self.span is None or start_key is None:
                raise ValueError("a spanning block in a packet whose ends are off the key grid")
            width = self.span.bit_length()
            inner = src.read_int(width)
            self.keys.step_over(src, 1, 0)  # the first frame: the packet start
            self.keys.step_over(src, inner, width)
            self.keys.step_over(src, 1, 0)  # the last: the packet end
            n, constant = inner + 2, bool(src.take(1))
            if constant and n > 2:
                raise ValueError("a constant block of more than two frames")
            self.cycles.step_over(src, n, 0)
            self.times.append((start_key, start_cycle, self.span, False))
            return n, constant
        n = src.read_int(src.take(WIDTH_FIELD))
        constant, implied = bool(src.take(1)), bool(src.take(1))
        if (constant and n > 2) or n > src.total - src.position or n < 1:
            raise ValueError(f"a block of {n} frames does not fit the packet")  # hostile counts
        if implied:
            start_cycle, start_key = self._start(row)
            if start_key is None:
                raise ValueError("an implied block in a packet that starts off the key grid")
            self.cycles.step_over(src, n, 0)  # a TimeSensor state: in range
            self.keys.step_over(src, n, src.take(WIDTH_FIELD))
            self.times.append((start_key, start_cycle, 0, False))
            return n, constant
        base = src.read_int(src.take(WIDTH_FIELD))
        self.cycles.step_over(src, n, src.take(WIDTH_FIELD))
        on_grid = bool(src.take(1))
        if on_grid:
            self.keys.step_over(src, n, src.take(WIDTH_FIELD))
        else:
            self.keys.step_over(src, n, 0)
            self.float_keys.step_over(src, n, FLOAT64_BITS)
        self.times.append((0, base, 0, not on_grid))
        return n, constant

    def frames(self) -> list[Frames]:
        """Every block's :class:`Frames`, views of the packet's arrays."""
        fields = _read_runs(
            self.src,
            [self.keys, self.cycles, self.float_keys, *self.rotations.kinds, self.vectors.offsets],
        )
        keys, cycles = self._keys_and_cycles(*fields[:3])
        rotations = self.rotations.values(*fields[3:6])
        vectors = self.vectors.values(fields[6])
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

    def _keys_and_cycles(
        self, offsets: np.ndarray, cycle_offsets: np.ndarray, floats: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Every frame's key (a fraction of its cycle) and cycle (uint32)."""
        counts = np.array([b[1] for b in self.blocks], dtype=np.int64)
        key_base, cycle_base, last_key, off_grid = np.array(self.times, dtype=np.int64).T
        grid = offsets.astype(np.int64) + np.repeat(key_base, counts)
        grid[np.cumsum(counts) - 1] += last_key
        keys = grid / np.repeat(self.scales, counts)
        keys[np.repeat(off_grid > 0, counts)] = floats.astype("<u8").view("<f8")
        cycles = cycle_offsets.astype(np.int64) + np.repeat(cycle_base, counts)
        if cycles.min(initial=0) < 0 or cycles.max(initial=0) > MAX_CYCLE:
            raise ValueError("a cycle number out of range")
        return keys, cycles.astype(np.uint32)


class _Rotations:
    """A body's rotation fields: the frames sent absolute ("heads"), the turns from a
    head, and per block its frames, heads, bits and turn shift (-1: no turns)."""

    def __init__(self) -> None:
        self.index, self.codes, self.turns = _Runs(), _Runs(), _Runs()
        self.kinds = (self.index, self.codes, self.turns)
        self.blocks: list[tuple[int, int, int, int]] = []  # frames, heads, bits, shift

    def read(self, src: FieldReader, n: int, constant: bool) -> int:
        """One block's layout, its values stepped over; its bits per component."""
        bits = src.take(WIDTH_FIELD)
        if bits < MIN_ROTATION_BITS:
            raise ValueError(f"{bits} bits a rotation component")
        shift = -1
        if not constant and src.take(1):
            shift = src.take(SHIFT_FIELD)
            if shift >= bits:
                raise ValueError(f"a turn shifted {shift} of {bits} bits")
        first = 1 if shift >= 0 or constant else n  # a constant block's one frame repeated
        self.index.step_over(src, first, INDEX_BITS)
        self.codes.step_over(src, first * 3, bits)
        if shift >= 0:
            self.turns.step_over(src, (n - 1) * 3, bits - shift)
        self.blocks.append((n, first, bits, shift))
        return bits

    def values(self, index: np.ndarray, codes: np.ndarray, turn_codes: np.ndarray) -> np.ndarray:
        """Every block's frames (n, 4) as VRML axis-angle, in block order."""
        if not self.blocks:
            return np.zeros((0, 4))
        n, first, bits, shift = np.array(self.blocks, dtype=np.int64).T
        heads = smallest_three_values(index, codes.reshape(-1, 3), np.repeat(bits, first))
        turned = shift >= 0
        later = np.where(turned, n - 1, 0)
        turns = np.zeros((0, 4))
        if turned.any():
            widths, shifts = np.repeat(bits, later), np.repeat(shift, later)
            vector = turn_codes.reshape(-1, 3) * steps(widths)[:, None]
            vector -= radii(widths, shifts)[:, None]
            w = np.sqrt(np.maximum(0.0, 1.0 - np.sum(vector * vector, axis=1)))
            turn = np.concatenate([w[:, None], vector], axis=1)
            head = np.cumsum(first) - first
            turns = quaternion_multiply(heads[np.repeat(head, later)], turn)
            turns /= np.linalg.norm(turns, axis=1, keepdims=True)
        return quaternion_to_axis_angle(np.concatenate([heads, turns])[self._rows(len(heads))])

    def _rows(self, heads: int) -> np.ndarray:
        """Each frame's row of ``[heads; turns]``: a block's heads in turn (a constant
        block's one head repeated), then its turns after its first frame."""
        n, first, _, shift = np.array(self.blocks, dtype=np.int64).T
        later = np.where(shift >= 0, n - 1, 0)
        frame = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)  # within its block
        head = np.repeat(np.cumsum(first) - first, n) + np.minimum(frame, np.repeat(first - 1, n))
        turn = heads + np.repeat(np.cumsum(later) - later, n) + frame - 1
        return np.where(np.repeat(shift >= 0, n) & (frame > 0), turn, head)


class _Vectors:
    """A body's vector fields: per block its frames, components, frames sent (one for a
    constant block) and step exponent, per component its lowest code, and the offsets
    column after column."""

    def __init__(self) -> None:
        self.offsets = _Runs()
        self.lows: list[int] = []
        self.blocks: list[tuple[int, int, int, int]] = []  # frames, width, sent, exponent
        self.sizes: list[int] = []  # frames x width

    def read(self, src: FieldReader, n: int, constant: bool, width: int) -> int:
        """One block's layout, its offsets stepped over; its step's exponent."""
        exponent = src.take(EXPONENT_FIELD) - EXPONENT_BIAS
        lows, widths = [], []
        for _ in range(width):
            lows.append(_unzigzag(src.read_int(src.take(LOW_FIELD))))
            widths.append(src.take(WIDTH_FIELD))
        if max(abs(v) for v in lows) >= 1 << (MAX_CODE_BITS + 1):
            raise ValueError("a vector code out of range")
        sent = 1 if constant else n
        for w in widths:
            self.offsets.step_over(src, sent, w)
        self.lows.extend(lows)
        self.blocks.append((n, width, sent, exponent))
        self.sizes.append(n * width)
        return exponent

    def values(self, offsets: np.ndarray) -> np.ndarray:
        """Every block's codes times its step, frame after frame, one flat array in block
        order."""
        if not self.blocks:
            return np.zeros(0)
        n, width, sent, exponent = np.array(self.blocks, dtype=np.int64).T
        size = n * width
        block = np.repeat(np.arange(len(n)), size)
        code = np.arange(size.sum()) - np.repeat(np.cumsum(size) - size, size)
        frame, component = np.divmod(code, width[block])
        column = (np.cumsum(width) - width)[block] + component
        sent_codes = sent * width
        at = (np.cumsum(sent_codes) - sent_codes)[block] + component * sent[block]
        at += np.minimum(frame, sent[block] - 1)  # a constant block's one frame repeated
        grid = offsets[at].astype(np.int64) + np.array(self.lows, dtype=np.int64)[column]
        return np.ldexp(grid.astype(np.float64), exponent[block])
