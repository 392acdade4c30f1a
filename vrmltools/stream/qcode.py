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
and writes bodies; :mod:`vrmltools.stream.qread` reads them back); this module holds the
layout's constants and what both sides compute alike.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from vrmltools.anim.channels import Channel, Timing
from vrmltools.anim.interpolate import cycle_position
from vrmltools.stream.packets import Level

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


def _grid(keys: np.ndarray, interval: float, level: Level) -> tuple[np.ndarray, bool]:
    return _grid_at(keys, interval, level.frame_rate)


def _grid_at(keys: np.ndarray, interval: float, frame_rate: float) -> tuple[np.ndarray, bool]:
    scale = frame_rate * interval
    k = np.rint(keys * scale)
    ok = bool(
        (np.abs(k / scale - keys) * frame_rate * interval <= GRID_TOLERANCE).all()
        and k.min(initial=0) >= 0
        and k.max(initial=0) < 1 << MAX_WIDTH
    )
    return k.astype(np.int64), ok


def packet_start(row: Channel, time: float, level: Level) -> tuple[int, int | None]:
    """The TimeSensor's cycle at the packet start and its fraction on the key grid (or
    ``None`` off the grid): what an ``implied`` block's frames count from."""
    timing = row.timing
    return _packet_start(timing.cycle_interval, timing.loop, time, level.frame_rate)


# Channels of one TimeSensor share it, packet by packet; keyed by the plain values a
# TimeSensor's position depends on (cycle_position), which hash far faster than a Timing.
@functools.lru_cache(maxsize=4096)
def _packet_start(
    interval: float, loop: bool, time: float, frame_rate: float
) -> tuple[int, int | None]:
    timing = Timing(cycle_interval=interval, loop=loop)
    clock = Channel(0, "", "", "", "", "", "", "", timing, np.zeros(0), np.zeros((0, 1)))
    cycle, fraction = cycle_position(clock, np.array([time]))[0]
    k, ok = _grid_at(np.array([fraction]), interval, frame_rate)
    return int(cycle), (int(k[0]) if ok else None)


def packet_span(duration: float, level: Level) -> int | None:
    """Grid frames from a packet's start to its end, when the end is on the grid."""
    frames = duration * level.frame_rate
    span = round(frames) if math.isfinite(frames) else 0
    return span if 1 <= span < MAX_SPAN and abs(frames - span) <= GRID_TOLERANCE else None


# --- whole bodies ------------------------------------------------------------------------


@dataclass(frozen=True)
class PacketTime:
    """Where a packet sits: what a block's implied keys count from."""

    time: float
    duration: float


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
        and 0 < level.frame_rate <= MAX_FRAME_RATE  # NaN fails too
    )


MAX_FRAME_RATE = 100_000.0  # frames a second: any more and no key grid is meant
