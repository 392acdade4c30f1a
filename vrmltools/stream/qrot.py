"""Rotation blocks of quantized packets: every frame absolute, or the later ones as turns
from the first.

Absolute: each frame in smallest three (a 2-bit index, three components of ``bits``).
Delta: the first frame so, then each later frame ``q`` as the turn ``r = first' ⁻¹ q`` from
the *decoded* first frame ``first'`` (so errors do not add up), ``w >= 0``, its three
vector components on the same step as the absolute ones but in ``[-R, R]``,
``R = radius(bits, shift)``, ``bits - shift`` bits each.  A joint that turns little in a
packet (most of a walking body, over a second) saves ``2 + 3 x shift`` bits a frame.  The
error bound is the absolute one (:func:`~vrmltools.shcm.quantize.smallest_three_bound`):
every component is off by at most half a step, and a turn is used only while its vector
part stays within ``√3/2``, as the smallest three of a unit quaternion do.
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


def step(bits: int) -> float:
    """The quantizer step of a smallest-three component of ``bits``."""
    return 2 * _HALF_SQRT2 / ((1 << bits) - 1)


def radius(bits: int, shift: int) -> float:
    """The half-range of a delta component of ``bits - shift`` bits on :func:`step`."""
    return step(bits) * ((1 << (bits - shift)) - 1) / 2


@dataclass(frozen=True)
class RotationCodes:
    """One block's codes: ``index`` (k,) and ``codes`` (k, 3) of its absolute frames (all
    of them, or the first of a delta block), and a delta block's ``turns`` (n - 1, 3)."""

    bits: int
    shift: int | None  # None: every frame absolute
    index: np.ndarray
    codes: np.ndarray
    turns: np.ndarray | None

    def value_bits(self) -> tuple[int, int]:
        """``(fixed, per frame)`` bits of the values after the mode bit and the width."""
        absolute = INDEX_BITS + 3 * self.bits
        if self.shift is None:
            return 0, absolute
        per = 3 * (self.bits - self.shift)
        return SHIFT_FIELD + absolute - per, per


def rotation_codes(q: np.ndarray, bits: int) -> RotationCodes:
    """The cheaper coding of unit quaternions ``q`` (n, 4) at ``bits``."""
    index, codes = smallest_three_codes(q, bits)
    absolute = RotationCodes(bits, None, index, codes, None)
    if len(q) < 2:
        return absolute
    first = smallest_three_values(index[:1], codes[:1], bits)
    turn = quaternion_multiply(quaternion_conjugate(first), q[1:])
    turn = np.where(turn[:, :1] < 0, -turn, turn)
    vector = turn[:, 1:]
    if float(np.linalg.norm(vector, axis=1).max()) > _MAX_TURN:
        return absolute
    largest = float(np.abs(vector).max())
    shifts = [s for s in range(min(MAX_SHIFT, bits - 1) + 1) if largest <= radius(bits, s)]
    if not shifts:
        return absolute
    shift = shifts[-1]
    top = (1 << (bits - shift)) - 1
    turns = np.clip(np.rint((vector + radius(bits, shift)) / step(bits)), 0, top)
    delta = RotationCodes(bits, shift, index[:1], codes[:1], turns.astype(np.uint64))
    cost = lambda c: c.value_bits()[0] + len(q) * c.value_bits()[1]  # noqa: E731
    return delta if cost(delta) < cost(absolute) else absolute


def rotation_values(codes: RotationCodes, count: int) -> np.ndarray:
    """The unit quaternions (count, 4) of a block's codes (a constant block: one value
    repeated)."""
    first = smallest_three_values(codes.index, codes.codes, codes.bits)
    if codes.shift is None:
        return np.repeat(first, count, axis=0) if len(first) < count else first
    assert codes.turns is not None
    vector = codes.turns.astype(np.float64) * step(codes.bits) - radius(codes.bits, codes.shift)
    w = np.sqrt(np.maximum(0.0, 1.0 - np.sum(vector * vector, axis=1)))
    turn = np.concatenate([w[:, None], vector], axis=1)
    later = quaternion_multiply(first, turn)
    out = np.concatenate([first, later])
    return out / np.linalg.norm(out, axis=1, keepdims=True)
