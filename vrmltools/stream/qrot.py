"""Rotation blocks of quantized packets: every frame absolute, or the later ones as turns
from the first.

Absolute: each frame in smallest three (a 2-bit index, three components of ``bits``).
Turns: the first frame so, then each later frame ``q`` as the turn ``r = first'⁻¹ q``
from the *decoded* first frame ``first'`` (so errors do not add up), ``w >= 0``, its
three vector components on the smallest-three step ``√2 / (2^bits - 1)`` but in
``[-R, R]``, ``R = step x (2^(bits - shift) - 1) / 2``, ``bits - shift`` bits each.  A
joint that turns little in a packet (most of a walking body, over a second) saves
``2 + 3 x shift`` bits a frame.  The error bound is the absolute one
(:func:`~vrmltools.shcm.quantize.smallest_three_bound`): every component is off by at
most half a step, and turns are used only while their vector parts stay within ``√3/2``,
as the smallest three of a unit quaternion do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vrmltools.mocap.kinematics import quaternion_conjugate, quaternion_multiply
from vrmltools.shcm.quantize import smallest_three_codes, smallest_three_values

INDEX_BITS = 2  # smallest three: which component was largest
SHIFT_FIELD = 3  # a delta block's shift, 0..7
MAX_SHIFT = (1 << SHIFT_FIELD) - 1
_HALF_SQRT2 = math.sqrt(0.5)
_MAX_TURN = math.sqrt(3.0) / 2  # a turn's vector part at most this: w >= 1/2


def value_bits(bits: np.ndarray, shift: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(fixed, per frame)`` bits of rotation blocks' values after the mode bit and the
    width, per block of ``bits`` and ``shift`` (-1: every frame absolute)."""
    absolute = INDEX_BITS + 3 * bits
    per = np.where(shift >= 0, 3 * (bits - shift), absolute)
    return np.where(shift >= 0, SHIFT_FIELD + absolute - per, 0), per


@dataclass(frozen=True, eq=False)
class PacketRotations:
    """The codes of a packet's rotation blocks side by side: per block its ``bits`` and
    ``shift`` (-1: every frame absolute), its rows ``starts`` and ``sizes``; per row the
    smallest-three ``index`` (R,) and ``codes`` (R, 3), what a delta block sends of its
    first row, and the ``turns`` (R, 3) its later rows send."""

    bits: np.ndarray
    shift: np.ndarray
    starts: np.ndarray
    sizes: np.ndarray
    index: np.ndarray
    codes: np.ndarray
    turns: np.ndarray

    def absolute_rows(self) -> np.ndarray:
        """Which rows are sent in smallest three (the others as turns)."""
        turned = np.repeat(self.shift >= 0, self.sizes)
        turned[self.starts] = False
        return ~turned


def packet_rotations(q: np.ndarray, sizes: np.ndarray, widths: np.ndarray) -> PacketRotations:
    """The cheaper coding of each block of unit quaternions (``sizes`` rows of ``q`` (R,
    4) each) at its ``widths`` (absolute or turns), a packet's blocks together in a few
    numpy passes."""
    starts = np.cumsum(sizes) - sizes
    block_bits = np.asarray(widths, dtype=np.int64)
    index, codes = smallest_three_codes(q, np.repeat(block_bits, sizes))
    if not len(sizes):
        return PacketRotations(block_bits, block_bits, starts, sizes, index, codes, codes)
    first = smallest_three_values(index[starts], codes[starts], block_bits)
    vector, shift, use = _turns(q, first, starts, sizes, block_bits)
    step_rows = np.repeat(steps(block_bits), sizes)
    radius_rows = np.repeat(radii(block_bits, np.maximum(shift, 0)), sizes)
    top_rows = np.repeat((1 << (block_bits - np.maximum(shift, 0))) - 1, sizes)
    turns = np.clip(np.rint((vector + radius_rows[:, None]) / step_rows[:, None]), 0, None)
    turns = np.minimum(turns, top_rows[:, None]).astype(np.uint64)
    return PacketRotations(block_bits, np.where(use, shift, -1), starts, sizes, index, codes, turns)


def rotation_shifts(q: np.ndarray, sizes: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """The ``shift`` of each block of :func:`packet_rotations` (-1: every frame absolute)
    alone, coding only each block's first row."""
    starts = np.cumsum(sizes) - sizes
    block_bits = np.asarray(widths, dtype=np.int64)
    if not len(sizes):
        return block_bits
    first = smallest_three_values(*smallest_three_codes(q[starts], block_bits), block_bits)
    _, shift, use = _turns(q, first, starts, sizes, block_bits)
    return np.where(use, shift, -1)


def _turns(
    q: np.ndarray, first: np.ndarray, starts: np.ndarray, sizes: np.ndarray, bits: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row the vector part of its turn from its block's decoded ``first`` row (0 on
    the first rows), per block the largest shift that holds them and whether turns are
    used (they fit, and cost less than every frame absolute)."""
    owner = np.repeat(np.arange(len(sizes)), sizes)
    inverse = quaternion_conjugate(first).take(owner, axis=0)  # a sign flip: exact
    turn = quaternion_multiply(inverse, q)
    turn = np.where(turn[:, :1] < 0, -turn, turn)
    vector = turn[:, 1:].copy()
    vector[starts] = 0.0
    # per row the largest component and the length, a column at a time: numpy's
    # reductions along a 3-wide axis cost several times more (the same values)
    x, y, z = vector[:, 0], vector[:, 1], vector[:, 2]
    largest = np.maximum.reduceat(np.maximum(np.maximum(np.abs(x), np.abs(y)), np.abs(z)), starts)
    longest = np.maximum.reduceat(np.sqrt(x * x + y * y + z * z), starts)
    shift = _shifts(largest, bits)
    absolute = INDEX_BITS + 3 * bits
    delta_cost = SHIFT_FIELD + absolute + (sizes - 1) * 3 * (bits - shift)
    use = (sizes >= 2) & (shift >= 0) & (longest <= _MAX_TURN) & (delta_cost < sizes * absolute)
    return vector, shift, use


def steps(bits: np.ndarray) -> np.ndarray:
    """The smallest-three step of each width."""
    return 2 * _HALF_SQRT2 / ((1 << bits) - 1).astype(np.float64)


def radii(bits: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """The largest turn component of each width and shift (module notes)."""
    return steps(bits) * ((1 << (bits - shift)) - 1) / 2


def _shifts(largest: np.ndarray, bits: np.ndarray) -> np.ndarray:
    """Per block the largest shift whose radius holds ``largest`` (-1: none does)."""
    candidates = np.arange(MAX_SHIFT + 1)[None, :]
    allowed = candidates <= (bits - 1)[:, None]
    safe = np.minimum(candidates, (bits - 1)[:, None])
    fits = allowed & (largest[:, None] <= radii(bits[:, None], safe))
    return np.where(fits.any(axis=1), MAX_SHIFT - np.argmax(fits[:, ::-1], axis=1), -1)
