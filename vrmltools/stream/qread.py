"""Reading quantized packet bodies (the layout is in :mod:`vrmltools.stream.qcode`).

A body is read in two passes.  The first (:func:`read_body`) walks it block by block in
Python, as the writer laid it out, reading only the small fields that say how the rest is
laid out (flags, counts, widths, quantizers) and making every check; each run of bulk
fields (key offsets, cycles, rotation codes and turns, vector offsets) it only notes as a
:class:`_Runs` entry (where it starts, how many fields, how wide) and steps over.  The
second (:func:`body_frames`) reads every noted field of many bodies (a level's packets)
from their bits in one numpy gather (:func:`_read_runs`) and makes their arrays at once
(the keys, the TimeSensor cycles, the rotations, the vectors), so a level costs the same
numpy calls whatever its packet and block counts; each block's :class:`Frames` are views
of those arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import compress

import numpy as np

from vrmltools.anim.channels import Channel
from vrmltools.mocap.kinematics import quaternion_multiply, quaternion_to_axis_angle
from vrmltools.shcm.quantize import smallest_three_values
from vrmltools.stream.packets import LEAD, TRAIL, Frames, Level
from vrmltools.stream.qcode import (
    EXPONENT_BIAS,
    EXPONENT_FIELD,
    FLOAT64_BITS,
    GRID_TOLERANCE,
    LOW_FIELD,
    MAX_CODE_BITS,
    MIN_ROTATION_BITS,
    WIDTH_FIELD,
    PacketTime,
    packet_span,
    packet_start,
)
from vrmltools.stream.qrot import INDEX_BITS, SHIFT_FIELD, radii, steps

# Every bit string of up to _TABLE_BITS bits and its value: looking up a short field's
# slice of the body's bits is about twice as fast as ``int(slice, 2)``.
_TABLE_BITS = 8  # nearly every layout field; the table takes well under a millisecond
_FIELD_VALUES = {"": 0} | {  # a zero-width field reads as 0
    format(value, f"0{width}b"): value
    for width in range(1, _TABLE_BITS + 1)
    for value in range(1 << width)
}


class FieldReader:
    """Reads the bit fields a :class:`~vrmltools.shcm.bits.BitWriter` wrote: a body's many
    small fields through one Python string of its bits (a slice and a table lookup each,
    far cheaper than a numpy call), long runs through numpy."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.total = 8 * len(data)
        self.text = format(int.from_bytes(data, "big"), f"0{self.total}b") if data else ""
        self.position = 0

    def take(self, bits: int) -> int:
        """The next field of ``bits`` bits (of none: 0)."""
        end = self.position + bits
        if end > self.total:
            raise _truncated(end, self.total)
        start, self.position = self.position, end
        if bits <= _TABLE_BITS:
            return _FIELD_VALUES[self.text[start:end]]
        return int(self.text[start:end], 2)

    def flags(self, count: int) -> str:
        """The next ``count`` one-bit fields, as a string of ``0`` and ``1``."""
        start, end = self.position, self.position + count
        if end > self.total:
            raise _truncated(end, self.total)
        self.position = end
        return self.text[start:end]

    def read(self, count: int, width: int) -> np.ndarray:
        """The next ``count`` fields of ``width`` (0 to 64) bits, uint64."""
        runs = _Runs()
        runs.step_over(self, count, width)
        return _read_runs(self.data, [[runs]])[0]


def _truncated(end: int, total: int) -> ValueError:
    return ValueError(f"truncated: needs {end} bits, has {total}")


class _Runs:
    """Runs of one kind of field, in the order their values are wanted: per run where it
    starts (a bit offset), how many fields it has and how wide they are (0 to 64 bits; a
    zero-width run reads as zeros)."""

    def __init__(self) -> None:
        self.runs: list[int] = []  # start, count, width, run after run

    def step_over(self, src: FieldReader, count: int, width: int) -> None:
        """Note the run at ``src``'s position and move past it."""
        start = src.position
        end = start + count * width
        if end > src.total:
            raise _truncated(end, src.total)
        src.position = end
        self.runs += (start, count, width)


def _read_runs(
    data: bytes, kinds: Sequence[Sequence[_Runs]], bases: Sequence[int] = (0,)
) -> list[np.ndarray]:
    """The fields (uint64) of every kind's runs, all of them gathered at once:
    ``kinds[b][k]`` are body ``b``'s runs of kind ``k``, its bits from ``bases[b]`` of
    ``data``; per kind, the fields of every body, body after body."""
    flat: list[int] = []
    shifts: list[int] = []
    kind_runs = []  # runs of each kind, all bodies
    for k in range(len(kinds[0])):
        before = len(flat)
        for body, base in zip(kinds, bases, strict=True):
            mine = body[k].runs
            flat += mine
            shifts += [base] * (len(mine) // 3)
        kind_runs.append((len(flat) - before) // 3)
    starts, counts, widths = np.array(flat, dtype=np.int64).reshape(-1, 3).T
    starts = starts + np.array(shifts, dtype=np.int64)
    width = np.repeat(widths, counts)  # per field
    first = np.cumsum(counts) - counts  # each run's first field
    starts = np.repeat(starts - first * widths, counts) + np.arange(len(width)) * width
    values = _field_values(data, starts, width)
    kind_ends = np.cumsum(kind_runs)  # in runs
    return np.split(values, np.append(first, len(width))[kind_ends[:-1]].tolist())


def _field_values(data: bytes, starts: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """The fields (uint64) of ``widths`` (0 to 64) bits at bit offsets ``starts`` in
    ``data``: the 64 bits from each field's start, from the 9 bytes that hold them,
    shifted down to its width (numpy shifts by 64 or more give 0: a zero-width field)."""
    padded = data + bytes(9)
    words = np.ndarray((len(data) + 1,), dtype=">u8", buffer=padded, strides=(1,))  # per byte
    byte, bit = starts >> 3, (starts & 7).astype(np.uint64)
    after = np.frombuffer(padded, dtype=np.uint8)[byte + 8].astype(np.uint64)
    window = words[byte].astype(np.uint64) << bit | after >> (np.uint64(8) - bit)
    return window >> (64 - widths).astype(np.uint64)


def decode_body(
    data: bytes, rows: dict[int, Channel], level: Level, at: PacketTime
) -> tuple[list[Frames], int]:
    """The frames of a quantized body and the number of bits it used."""
    body = read_body(data, rows, level, at)
    return body_frames([body])[0], body.bits


def read_body(data: bytes, rows: dict[int, Channel], level: Level, at: PacketTime) -> BodyLayout:
    """The first pass over a quantized body: its layout read, its runs noted
    (:func:`body_frames` makes the frames); raises ``ValueError`` on a bad layout.  Every
    check is here: the second pass reads fields the first has bounded, and never fails."""
    body = BodyLayout(data, level, at)
    numbers = sorted(rows)
    for number, present in zip(numbers, body.src.flags(len(numbers)), strict=True):
        if present == "1":
            body.read_block(rows[number])
    body.bits = body.src.position
    return body


def present_channels(data: bytes, numbers: Sequence[int]) -> list[int]:
    """The channels of ``numbers`` (the table in force, ascending) a quantized body holds,
    from its presence bits alone: its blocks are not read."""
    flags = FieldReader(data[: (len(numbers) + 7) // 8]).flags(len(numbers))
    return list(compress(numbers, (bit == "1" for bit in flags)))


def body_frames(bodies: Sequence[BodyLayout]) -> list[list[Frames]]:
    """Each body's frames (:func:`read_body`'s second pass), every body's fields read and
    arrays made together: a level's packets cost the same numpy calls as one packet."""
    if not bodies:
        return []
    sizes = [len(b.src.data) for b in bodies]
    bases = (8 * (np.cumsum(sizes) - sizes)).tolist()
    fields = _read_runs(
        b"".join(b.src.data for b in bodies),
        [[b.keys, b.cycles, b.float_keys, *b.rotations.kinds, b.vectors.offsets] for b in bodies],
        bases,
    )
    table = np.array([f for b in bodies for f in b.blocks], dtype=np.int64)
    table = table.reshape(-1, _BLOCK_FIELDS)
    scales = np.array([s for b in bodies for s in b.scales], dtype=np.float64)
    keys, cycles = _keys_and_cycles(table, scales, *fields[:3])
    rotations = _rotation_values([f for b in bodies for f in b.rotations.blocks], *fields[3:6])
    vector_blocks = [f for b in bodies for f in b.vectors.blocks]
    lows = [v for b in bodies for v in b.vectors.lows]
    vectors = _vector_values(vector_blocks, lows, fields[6])
    blocks = _block_frames(table, keys, cycles, rotations, vectors, vector_blocks[1::4])
    ends = np.cumsum([b.block_count for b in bodies]).tolist()
    return [blocks[a:z] for a, z in zip([0, *ends[:-1]], ends, strict=True)]


def _unzigzag(value: int) -> int:
    """The inverse of ``qcode``'s zigzag coding of a signed lowest code."""
    return value // 2 if value % 2 == 0 else -(value + 1) // 2


# how a block's keys and cycles are sent (``docs/stream-format.md``)
SPANS, IMPLIED, ON_GRID, FLOAT_KEYS = range(4)
# per block: channel, frames, quantum, spins, how, key base, cycle base, and for a block
# spanning the packet the packet's grid frames (its last key's offset from its first)
_BLOCK_FIELDS = 8


class BodyLayout:
    """One body's blocks: their layout fields read and their runs noted block by block,
    then every run read and the arrays made together."""

    def __init__(self, data: bytes, level: Level, at: PacketTime) -> None:
        self.src = FieldReader(data)
        self.level, self.at = level, at
        self.span = packet_span(at.duration, level)
        self.blocks: list[int] = []  # _BLOCK_FIELDS a block
        self.bits = 0  # what the body's fields take, once read (padding not included)
        self.scales: list[float] = []  # per block: key grid frames per cycle
        self.keys = _Runs()  # per frame, but a spanning block's ends and float64 keys
        self.cycles = _Runs()  # per frame of a block that is not implied
        self.float_keys = _Runs()
        self.rotations = _Rotations()
        self.vectors = _Vectors()

    @property
    def block_count(self) -> int:
        return len(self.blocks) // _BLOCK_FIELDS

    def read_block(self, row: Channel) -> None:
        """One block's fields (``docs/stream-format.md``); its first and last frames
        count as edge frames."""
        n, constant, how, key_base, cycle_base = self._read_times(row)
        spins = row.is_rotation
        if spins:
            quantum = self.rotations.read(self.src, n, constant)
        else:
            quantum = self.vectors.read(self.src, n, constant, row.width)
        span = (self.span or 0) if how == SPANS else 0
        self.blocks += (row.number, n, quantum, spins, how, key_base, cycle_base, span)

    def on_grid(self, n: int, row: Channel) -> None:
        """Refuse more frames than the key grid has times in the packet, each met at most
        three times (a jump's two values and an edge): keys of a few bits each could
        otherwise claim millions of frames from a small file."""
        duration = self.at.duration
        grid = math.ceil(duration * self.level.frame_rate) + 2
        most = 3 * grid * (math.ceil(duration / row.timing.cycle_interval) + 1)
        if n > most:
            raise ValueError(
                f"a block of {n} frames, where a {duration:g} s packet on a grid of "
                f"{self.level.frame_rate:g} frames a second has at most {most}"
            )

    def _read_times(self, row: Channel) -> tuple[int, bool, int, int, int]:
        """A block's frame count, constant flag, how its times are sent, and the bases
        of its key offsets and cycles; its key and cycle fields noted."""
        src = self.src
        self.scales.append(self.level.frame_rate * row.timing.cycle_interval)
        if src.take(1):  # spans the packet: its ends are the packet's
            start_cycle, start_key = packet_start(row, self.at.time, self.level)
            if self.span is None or start_key is None:
                raise ValueError("a spanning block in a packet whose ends are off the key grid")
            width = self.span.bit_length()  # at least 1
            inner = src.take(width)
            self.keys.step_over(src, inner, width)
            n, constant = inner + 2, bool(src.take(1))
            if constant and n > 2:
                raise ValueError("a constant block of more than two frames")
            return n, constant, SPANS, start_key, start_cycle
        n = src.take(src.take(WIDTH_FIELD))
        constant, implied = bool(src.take(1)), bool(src.take(1))
        if (constant and n > 2) or n > src.total - src.position or n < 1:
            raise ValueError(f"a block of {n} frames does not fit the packet")  # hostile counts
        if implied:  # every frame in the packet start's cycle (a TimeSensor state: in range)
            start_cycle, start_key = packet_start(row, self.at.time, self.level)
            if start_key is None:
                raise ValueError("an implied block in a packet that starts off the key grid")
            self.on_grid(n, row)
            self.keys.step_over(src, n, src.take(WIDTH_FIELD))
            return n, constant, IMPLIED, start_key, start_cycle
        base = src.take(src.take(WIDTH_FIELD))
        self.cycles.step_over(src, n, src.take(WIDTH_FIELD))
        if src.take(1):  # on the grid
            self.on_grid(n, row)
            self.keys.step_over(src, n, src.take(WIDTH_FIELD))
            return n, constant, ON_GRID, 0, base
        self.float_keys.step_over(src, n, FLOAT64_BITS)
        return n, constant, FLOAT_KEYS, 0, base


def _block_frames(
    table: np.ndarray,
    keys: np.ndarray,
    cycles: np.ndarray,
    rotations: np.ndarray,
    vectors: np.ndarray,
    vector_widths: list[int],
) -> list[Frames]:
    """Every block's :class:`Frames`, views of the arrays of all its bodies' frames
    (``vector_widths``: each vector block's components, in block order)."""
    out, frame, rotation, vector = [], 0, 0, 0
    widths = iter(vector_widths)
    for number, n, quantum, spins, _, _, _, _ in table.tolist():
        if spins:
            values = rotations[rotation : rotation + n]
            rotation += n
        else:
            width = next(widths)
            values = vectors[vector : vector + n * width].reshape(n, width)
            vector += n * width
        end = frame + n
        edges = (LEAD | TRAIL) if n > 1 else LEAD
        out.append(Frames(number, cycles[frame:end], keys[frame:end], values, edges, quantum))
        frame = end
    return out


def _keys_and_cycles(
    table: np.ndarray,
    scales: np.ndarray,
    offsets: np.ndarray,
    cycle_offsets: np.ndarray,
    floats: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Every frame's key (a fraction of its cycle) and cycle (uint32); ``scales`` are
    the blocks' key grid frames per cycle."""
    n, how, key_base, cycle_base = table[:, 1], table[:, 4], table[:, 5], table[:, 6]
    first = np.cumsum(n) - n
    spans = how == SPANS
    grid = np.repeat(key_base, n)
    grid[first[spans] + n[spans] - 1] += table[spans, 7]  # a spanning block's end
    keyed = np.repeat(how != FLOAT_KEYS, n)
    keyed[first[spans]] = keyed[first[spans] + n[spans] - 1] = False
    grid[keyed] += offsets.astype(np.int64)
    scale = np.repeat(scales, n)
    keys = grid / scale
    # a cycle of 6.99999999 grid frames ends at grid frame 7: the writer's key 1, which
    # 7 / 6.99999999 would overshoot; every key that near the end is the end (not grid
    # frame 0 of a cycle shorter than the tolerance: its key 0 stays 0)
    keys[(np.abs(grid - scale) <= GRID_TOLERANCE) & (grid > 0)] = 1.0
    keys[np.repeat(how == FLOAT_KEYS, n)] = floats.astype("<u8").view("<f8")
    cycles = np.repeat(cycle_base, n)
    # a base and an offset of at most 31 bits each: every cycle fits a uint32
    cycles[np.repeat(how >= ON_GRID, n)] += cycle_offsets.astype(np.int64)
    return keys, cycles.astype(np.uint32)


class _Rotations:
    """A body's rotation fields: the frames sent absolute ("heads"), the turns from a
    head, and per block its frames, heads, bits and turn shift (-1: no turns)."""

    def __init__(self) -> None:
        self.index, self.codes, self.turns = _Runs(), _Runs(), _Runs()
        self.kinds = (self.index, self.codes, self.turns)
        self.blocks: list[int] = []  # frames, heads, bits, shift, block after block

    def read(self, src: FieldReader, n: int, constant: bool) -> int:
        """One block's layout, its values stepped over; its bits per component."""
        if constant:
            bits, turns = src.take(WIDTH_FIELD), 0
        else:  # the width and the turns bit in one take
            bits, turns = divmod(src.take(WIDTH_FIELD + 1), 2)
        if bits < MIN_ROTATION_BITS:
            raise ValueError(f"{bits} bits a rotation component")
        shift = -1
        if turns:
            shift = src.take(SHIFT_FIELD)
            if shift >= bits:
                raise ValueError(f"a turn shifted {shift} of {bits} bits")
        first = 1 if shift >= 0 or constant else n  # a constant block's one frame repeated
        self.index.step_over(src, first, INDEX_BITS)
        self.codes.step_over(src, first * 3, bits)
        if shift >= 0:
            self.turns.step_over(src, (n - 1) * 3, bits - shift)
        self.blocks += (n, first, bits, shift)
        return bits


class _Vectors:
    """A body's vector fields: per block its frames, components, frames sent (one for a
    constant block) and step exponent, per component its lowest code, and the offsets
    column after column."""

    def __init__(self) -> None:
        self.offsets = _Runs()
        self.lows: list[int] = []
        self.blocks: list[int] = []  # frames, width, sent, exponent, block after block

    def read(self, src: FieldReader, n: int, constant: bool, width: int) -> int:
        """One block's layout, its offsets stepped over; its step's exponent."""
        exponent = src.take(EXPONENT_FIELD) - EXPONENT_BIAS
        lows, widths = [], []
        for _ in range(width):
            low_width = src.take(LOW_FIELD)  # then the lowest code and the offsets' width
            low, offset_width = divmod(src.take(low_width + WIDTH_FIELD), 1 << WIDTH_FIELD)
            lows.append(_unzigzag(low))
            widths.append(offset_width)
        if max(map(abs, lows)) >= 1 << (MAX_CODE_BITS + 1):
            raise ValueError("a vector code out of range")
        sent = 1 if constant else n
        for w in widths:
            self.offsets.step_over(src, sent, w)
        self.lows += lows
        self.blocks += (n, width, sent, exponent)
        return exponent


def _rotation_values(
    blocks: list[int], index: np.ndarray, codes: np.ndarray, turn_codes: np.ndarray
) -> np.ndarray:
    """Every block's frames (n, 4) as VRML axis-angle, in block order (``blocks`` as
    :attr:`_Rotations.blocks`, of one or more bodies)."""
    if not blocks:
        return np.zeros((0, 4))
    n, first, bits, shift = np.array(blocks, dtype=np.int64).reshape(-1, 4).T
    heads = smallest_three_values(index, codes.reshape(-1, 3), np.repeat(bits, first))
    head = np.cumsum(first) - first  # each block's first head
    later = np.where(shift >= 0, n - 1, 0)  # its turns
    turns = np.zeros((0, 4))
    if len(turn_codes):
        widths, shifts = np.repeat(bits, later), np.repeat(shift, later)
        vector = turn_codes.reshape(-1, 3) * steps(widths)[:, None]
        vector -= radii(widths, shifts)[:, None]
        w = np.sqrt(np.maximum(0.0, 1.0 - np.sum(vector * vector, axis=1)))
        turn = np.concatenate([w[:, None], vector], axis=1)
        turns = quaternion_multiply(heads[np.repeat(head, later)], turn)
        turns /= np.linalg.norm(turns, axis=1, keepdims=True)
    # each frame's row of [heads; turns]: a block's heads in turn (a constant block's
    # one head repeated), or after its first frame its turns
    frame = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)  # within its block
    rows = np.repeat(head, n) + np.minimum(frame, np.repeat(first - 1, n))
    turned = np.repeat(later > 0, n) & (frame > 0)
    rows[turned] = len(heads) + np.arange(len(turns))
    return quaternion_to_axis_angle(np.concatenate([heads, turns])[rows])


def _vector_values(blocks: list[int], lows: list[int], offsets: np.ndarray) -> np.ndarray:
    """Every block's codes times its step, frame after frame, one flat array in block
    order (``blocks`` and ``lows`` as :class:`_Vectors` has them, of one or more bodies)."""
    if not blocks:
        return np.zeros(0)
    n, width, sent, exponent = np.array(blocks, dtype=np.int64).reshape(-1, 4).T
    size = n * width
    block = np.repeat(np.arange(len(n)), size)
    code = np.arange(size.sum()) - np.repeat(np.cumsum(size) - size, size)
    frame, component = np.divmod(code, width[block])
    column = (np.cumsum(width) - width)[block] + component
    sent_codes = sent * width
    at = (np.cumsum(sent_codes) - sent_codes)[block] + component * sent[block]
    at += np.minimum(frame, sent[block] - 1)  # a constant block's one frame repeated
    grid = offsets[at].astype(np.int64) + np.array(lows, dtype=np.int64)[column]
    return np.ldexp(grid.astype(np.float64), exponent[block])
