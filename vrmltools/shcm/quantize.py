"""Quantized frame coding of one channel of one packet, with exact error bounds.

Each piece is a switch of :class:`Coding`, so a benchmark can show what each one buys:

* ``rotation_bits = N``: smallest-three quaternions, a 2-bit index of the largest component
  (made positive, then dropped) and the other three in ``[-1/√2, 1/√2]`` with ``N`` bits
  each; the rotation error is at most :func:`smallest_three_bound` (``None``: four float64).
* ``vector_bits = N``: each component in the channel's own per-packet ``[min, max]`` range
  (sent as float64) with ``N`` bits; error at most ``(max - min) / (2 (2^N - 1))`` per
  component (:func:`uniform_bound`) (``None``: float64, lossless).
* ``frame_rate = f``: times as frame numbers ``k`` with ``t = t0 + k / f`` from the
  packet start ``t0``, as wide as the largest needs (a 4-bit width field: 5 bits each in a
  1 s packet at 30 frames/s), used for a channel only when all its times are within
  ``GRID_TOLERANCE_S`` of that grid (one flag bit says which); otherwise float64 times.
* ``constants``: a channel whose values are all equal sends its first and last time and
  one value (float64, exact), and decodes as those two frames (the same animation).

Channel payload, bit fields most significant bit first (:mod:`.bits`): the frame count
``n`` (``width - 1`` in 4 bits, then ``n`` in ``width`` bits: 9 bits for 31 frames),
``constant:1`` (only with ``constants``), ``on_grid:1`` (only with ``frame_rate``), the
times (on the grid ``width - 1`` in 4 bits then each frame number in ``width`` bits, else
64 bits each; 2 of them for a constant channel), then the values: constant ``width x 64``;
rotation ``n x (2 + 3N)``; vector ``width x 2 x 64`` for the range then ``n x width x N``;
float64 ``n x width x 64``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vrmltools.mocap.kinematics import quaternion_to_axis_angle
from vrmltools.shcm.adapters import quaternions
from vrmltools.shcm.bits import BitReader, BitWriter
from vrmltools.shcm.types import ChannelFrames, Kind

GRID_TOLERANCE_S = 1e-9
COUNT_BITS = 16  # frame counts up to 2^16 - 1, sent as width:4 then the count
FRAME_BITS = 16  # frame numbers up to 2^16 - 1 from the packet start
WIDTH_BITS = 4  # the width (1..16) of this channel's frame numbers, minus one
FLOAT_BITS = 64
_HALF_SQRT2 = math.sqrt(0.5)
Bound = np.ndarray | float  # per-component range ends, or one for all


@dataclass(frozen=True)
class Coding:
    """Which quantizers are on (module notes); ``Coding()`` is everything on."""

    rotation_bits: int | None = 12
    vector_bits: int | None = 16
    frame_rate: float | None = 30.0
    constants: bool = True

    def __post_init__(self) -> None:
        for name in ("rotation_bits", "vector_bits"):
            bits = getattr(self, name)
            if bits is not None and not (4 if name == "rotation_bits" else 1) <= bits <= 32:
                raise ValueError(f"{name} must be in 4..32 for rotations, 1..32 for vectors")
        if self.frame_rate is not None and not self.frame_rate > 0:
            raise ValueError("frame_rate must be positive")


PLAIN = Coding(None, None, None, False)  # lossless: float64 everywhere


# --- uniform quantization ------------------------------------------------------------------


Bits = int | np.ndarray  # one width, or one per row (a packet's blocks of any widths at once)


def uniform_codes(values: np.ndarray, lo: Bound, hi: Bound, bits: Bits) -> np.ndarray:
    """Codes ``0 .. 2^bits - 1`` of ``values`` in ``[lo, hi]`` (nearest level); ``bits``
    one width, or one per row of ``values``."""
    top = _top(bits, np.ndim(values))
    span = np.where(hi > lo, hi - lo, 1.0)
    return np.clip(np.rint((values - lo) / span * top), 0, top).astype(np.uint64)


def uniform_values(codes: np.ndarray, lo: Bound, hi: Bound, bits: Bits) -> np.ndarray:
    top = _top(bits, np.ndim(codes))
    return lo + codes.astype(np.float64) * ((hi - lo) / top)


def _top(bits: Bits, ndim: int) -> int | np.ndarray:
    """The largest code of ``bits``, per row shaped to broadcast over the row's values."""
    if not isinstance(bits, np.ndarray):
        return (1 << bits) - 1
    top = (1 << bits.astype(np.int64)) - 1
    return top.reshape(top.shape + (1,) * (ndim - top.ndim))


def uniform_bound(lo: Bound, hi: Bound, bits: int) -> np.ndarray:
    """The largest error of :func:`uniform_codes` then :func:`uniform_values`: half a step
    (exact in real arithmetic; float rounding adds a few ulps of the range's ends)."""
    return (np.asarray(hi) - np.asarray(lo)) / (2 * ((1 << bits) - 1))


# --- smallest three --------------------------------------------------------------------------


def smallest_three_codes(q: np.ndarray, bits: Bits) -> tuple[np.ndarray, np.ndarray]:
    """``(index (n,), codes (n, 3))`` of unit quaternions ``q`` (n, 4); ``bits`` one width,
    or one per row."""
    q = np.asarray(q, dtype=np.float64)
    index = np.argmax(np.abs(q), axis=1)
    q = np.where(np.take_along_axis(q, index[:, None], axis=1) < 0, -q, q)
    rest = q[np.arange(len(q))[:, None], _others(index)]
    return index.astype(np.uint64), uniform_codes(rest, -_HALF_SQRT2, _HALF_SQRT2, bits)


def smallest_three_values(index: np.ndarray, codes: np.ndarray, bits: Bits) -> np.ndarray:
    """The unit quaternions (n, 4) of :func:`smallest_three_codes`; ``bits`` one width, or
    one per row."""
    rest = uniform_values(codes, -_HALF_SQRT2, _HALF_SQRT2, bits)
    largest = np.sqrt(np.maximum(0.0, 1.0 - np.sum(rest * rest, axis=1)))
    q = np.empty((len(rest), 4))
    rows = np.arange(len(rest))
    q[rows, index.astype(np.intp)] = largest
    q[rows[:, None], _others(index.astype(np.intp))] = rest
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _others(index: np.ndarray) -> np.ndarray:
    """The three component indices other than ``index``, ascending, (n, 3)."""
    every = np.arange(4)
    return np.array([every[every != i] for i in range(4)]).take(index, axis=0)


def smallest_three_bound(bits: int) -> float:
    """The largest rotation angle (radians) between a quaternion and its decoding.

    Each of the three components is off by at most half a step ``δ = Δ/2``,
    ``Δ = √2 / (2^N - 1)``, so by ``ε = √3 δ`` together; the largest component of a unit
    quaternion is at least 1/2, so the other three have norm ``r <= √3/2``.  The map
    ``c -> (√(1 - |c|²), c)`` has Lipschitz constant ``1 / √(1 - r_max²)`` on
    ``|c| <= r_max = √3/2 + ε``, so the chord between the quaternions is at most
    ``ε / √(1 - r_max²)`` and the rotation angle at most ``4 asin(chord / 2)``.
    """
    eps = math.sqrt(3) * (math.sqrt(2) / ((1 << bits) - 1)) / 2
    r_max = math.sqrt(3) / 2 + eps
    if r_max >= 1:
        return math.pi
    chord = eps / math.sqrt(1 - r_max * r_max)
    return 4 * math.asin(min(1.0, chord / 2))


# --- times -----------------------------------------------------------------------------------


def frame_numbers(times: np.ndarray, t0: float, frame_rate: float) -> np.ndarray | None:
    """Frame numbers of ``times`` on the grid ``t0 + k / frame_rate``, or ``None`` off it."""
    k = np.rint((times - t0) * frame_rate)
    on_grid = np.all(np.abs(t0 + k / frame_rate - times) <= GRID_TOLERANCE_S)
    if not on_grid or k.min(initial=0) < 0 or k.max(initial=0) >= 1 << FRAME_BITS:
        return None
    return k.astype(np.uint64)


# --- one channel -----------------------------------------------------------------------------


def is_constant(channel: ChannelFrames) -> bool:
    return bool(np.all(channel.values == channel.values[:1]))


def coded_bits(channel: ChannelFrames, coding: Coding, t0: float) -> int:
    """The exact bit count of :func:`encode_channel` (before byte padding), computed
    without encoding: what a size model for quantized packets needs."""
    n, width = channel.n, channel.width
    constant = coding.constants and is_constant(channel)
    times = channel.times[[0, -1]] if constant and n > 1 else channel.times
    bits = WIDTH_BITS + len(times).bit_length()
    bits += int(coding.constants) + int(coding.frame_rate is not None)
    frames = None if coding.frame_rate is None else frame_numbers(times, t0, coding.frame_rate)
    bits += len(times) * FLOAT_BITS if frames is None else WIDTH_BITS + len(times) * _width(frames)
    if constant:
        return bits + width * FLOAT_BITS
    return bits + _value_bits(channel.kind, n, width, coding)


def _value_bits(kind: Kind, n: int, width: int, coding: Coding) -> int:
    if kind == "rotation" and coding.rotation_bits is not None:
        return n * (2 + 3 * coding.rotation_bits)
    if kind != "rotation" and coding.vector_bits is not None:
        return width * 2 * FLOAT_BITS + n * width * coding.vector_bits
    return n * width * FLOAT_BITS


def encode_channel(channel: ChannelFrames, coding: Coding, t0: float) -> bytes:
    """One channel's frames as bytes (layout in the module notes); ``t0`` is the packet's
    start time, the origin of frame numbers."""
    out = BitWriter()
    constant = coding.constants and is_constant(channel)
    keep = [0, channel.n - 1] if constant and channel.n > 1 else list(range(channel.n))
    if len(keep) >= 1 << COUNT_BITS:
        raise ValueError(f"channel {channel.id}: more than {(1 << COUNT_BITS) - 1} frames")
    out.write(len(keep).bit_length() - 1, WIDTH_BITS)
    out.write(len(keep), len(keep).bit_length())
    if coding.constants:
        out.write(int(constant), 1)
    _write_times(out, channel.times[keep], coding, t0)
    if constant:
        out.write_float64(channel.values[0])
    else:
        _write_values(out, channel, coding)
    return out.to_bytes()


def decode_channel(
    data: bytes, channel_id: int, kind: Kind, width: int, coding: Coding, t0: float
) -> ChannelFrames:
    """The frames :func:`encode_channel` wrote (a constant channel as two frames)."""
    src = BitReader(data)
    n = src.read_int(src.read_int(WIDTH_BITS) + 1)
    constant = bool(src.read_int(1)) if coding.constants else False
    times = _read_times(src, n, coding, t0)
    if constant:
        values = np.repeat(src.read_float64(width)[None, :], n, axis=0)
    else:
        values = _read_values(src, kind, n, width, coding)
    return ChannelFrames(channel_id, kind, times, values)


def _width(frames: np.ndarray) -> int:
    """Bits for the largest frame number (at least 1): 5 for a 1 s packet at 30 frames/s."""
    return max(1, int(frames.max(initial=0)).bit_length())


def _write_times(out: BitWriter, times: np.ndarray, coding: Coding, t0: float) -> None:
    frames = None if coding.frame_rate is None else frame_numbers(times, t0, coding.frame_rate)
    if coding.frame_rate is not None:
        out.write(int(frames is not None), 1)
    if frames is not None:
        out.write(_width(frames) - 1, WIDTH_BITS)
        out.write(frames, _width(frames))
    else:
        out.write_float64(times)


def _read_times(src: BitReader, n: int, coding: Coding, t0: float) -> np.ndarray:
    if coding.frame_rate is not None and src.read_int(1):
        width = src.read_int(WIDTH_BITS) + 1
        return t0 + src.read(n, width).astype(np.float64) / coding.frame_rate
    return src.read_float64(n)


def _write_values(out: BitWriter, channel: ChannelFrames, coding: Coding) -> None:
    v = channel.values
    if channel.kind == "rotation" and coding.rotation_bits is not None:
        index, codes = smallest_three_codes(quaternions(v), coding.rotation_bits)
        fields = np.column_stack([index, codes])
        out.write(fields[:, 0], 2)
        out.write(fields[:, 1:], coding.rotation_bits)  # row-major: frame by frame
    elif channel.kind != "rotation" and coding.vector_bits is not None:
        lo, hi = v.min(axis=0), v.max(axis=0)
        out.write_float64(np.concatenate([lo, hi]))
        out.write(uniform_codes(v, lo, hi, coding.vector_bits), coding.vector_bits)
    else:
        out.write_float64(v)


def _read_values(src: BitReader, kind: Kind, n: int, width: int, coding: Coding) -> np.ndarray:
    if kind == "rotation" and coding.rotation_bits is not None:
        index = src.read(n, 2)
        codes = src.read(n * 3, coding.rotation_bits).reshape(n, 3)
        return quaternion_to_axis_angle(smallest_three_values(index, codes, coding.rotation_bits))
    if kind != "rotation" and coding.vector_bits is not None:
        bounds = src.read_float64(2 * width)
        codes = src.read(n * width, coding.vector_bits).reshape(n, width)
        return uniform_values(codes, bounds[:width], bounds[width:], coding.vector_bits)
    return src.read_float64(n * width).reshape(n, width)


@dataclass(frozen=True)
class CodedSizeModel:
    """A size model for culling quantized packets: framing bits plus :func:`coded_bits` of
    each channel; ``t0`` ``None`` takes each channel's first time as the packet start."""

    coding: Coding
    packet_header_bits: int = 0
    channel_header_bits: int = 0
    t0: float | None = None

    def __call__(self, channels: Sequence[ChannelFrames]) -> int:
        return self.empty_bits() + sum(self.channel_bits(c) for c in channels)

    def empty_bits(self) -> int:
        return self.packet_header_bits

    def channel_bits(self, channel: ChannelFrames) -> int:
        t0 = channel.times[0] if self.t0 is None else self.t0
        return self.channel_header_bits + coded_bits(channel, self.coding, t0)
