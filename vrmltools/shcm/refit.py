"""Least-squares key values: the kept frames' values that interpolate a packet best.

Culling keeps a subset of a channel's frames; a player draws straight lines (slerp for
rotations) between them.  The original values at the kept times are rarely the best
knots for those lines: moving each interior knot to the least-squares fit of the
piecewise-linear curve through every original frame of the packet lowers the error
between the knots.  The two edge frames keep their values, so neighbouring packets still
meet, and vectors stay inside the packet's range of values (a block costs no more bits).
Rotations are fitted as quaternion components (each aligned with the previous one) and
normalized, which is slerp's chord to first order.
"""

from __future__ import annotations

import numpy as np

from vrmltools.mocap.kinematics import quaternion_to_axis_angle
from vrmltools.shcm.adapters import quaternions


def refit(times: np.ndarray, values: np.ndarray, kept: np.ndarray, rotation: bool) -> np.ndarray:
    """The values (len(kept), width) to send for the frames ``kept`` (indices, ascending,
    first and last included) of a channel sampled at ``times`` (n,) with ``values``."""
    return refit_target(times, values, target(values, rotation), kept, rotation)


def target(values: np.ndarray, rotation: bool) -> np.ndarray:
    """What the fit approximates: the values, or a rotation's aligned quaternions (the
    same for every level of a packet, so computed once)."""
    return _aligned(quaternions(values)) if rotation else np.asarray(values, dtype=np.float64)


def refit_target(
    times: np.ndarray, values: np.ndarray, goal: np.ndarray, kept: np.ndarray, rotation: bool
) -> np.ndarray:
    """:func:`refit` with the :func:`target` of ``values`` given."""
    kept = np.asarray(kept, dtype=np.intp)
    if len(kept) <= 2 or np.any(np.diff(times) <= 0):
        return values[kept]  # nothing inside to move, or a jump (two frames at one time)
    basis = _hat_basis(times, times[kept])
    inner = basis[:, 1:-1]
    rhs = goal - basis[:, [0, -1]] @ goal[kept[[0, -1]]]
    # normal equations: each interior knot has its own frame, so the matrix is definite
    fitted = goal[kept].copy()
    fitted[1:-1] = np.linalg.solve(inner.T @ inner, inner.T @ rhs)
    if not rotation:  # within the packet's own range: the block costs no more bits
        return np.clip(fitted, goal.min(axis=0), goal.max(axis=0))
    norm = np.linalg.norm(fitted, axis=1, keepdims=True)
    fitted[1:-1] /= np.where(norm[1:-1] > 0, norm[1:-1], 1.0)
    out = quaternion_to_axis_angle(fitted)
    out[[0, -1]] = values[kept[[0, -1]]]  # the edges exactly as they were
    return out


def _aligned(q: np.ndarray) -> np.ndarray:
    """``q`` with each quaternion's sign chosen to be nearest its predecessor."""
    flips = np.concatenate([[1.0], np.sign(np.einsum("ij,ij->i", q[1:], q[:-1]) + 0.0)])
    flips[flips == 0] = 1.0
    return q * np.cumprod(flips)[:, None]


def _hat_basis(times: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """(n, k) weights of each knot's value in the straight-line curve at each time."""
    segment = np.clip(np.searchsorted(knots, times, side="right") - 1, 0, len(knots) - 2)
    left, right = knots[segment], knots[segment + 1]
    share = np.clip((times - left) / (right - left), 0.0, 1.0)
    basis = np.zeros((len(times), len(knots)))
    rows = np.arange(len(times))
    basis[rows, segment] = 1.0 - share
    basis[rows, segment + 1] += share
    return basis
