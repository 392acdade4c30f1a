"""Least-squares key values: the kept frames' values that interpolate a packet best.

Culling keeps a subset of a channel's frames; a player draws straight lines (slerp for
rotations) between them.  The original values at the kept times are rarely the best
knots for those lines: moving each interior knot to the least-squares fit of the
piecewise-linear curve through every original frame of the packet lowers the error
between the knots.  The two edge frames keep their values, so neighbouring packets still
meet, and vectors stay inside the packet's range of values (a block costs no more bits).
Rotations are fitted as quaternion components (each aligned with the previous one) and
normalized, which is slerp's chord to first order.

The normal equations of a hat basis are tridiagonal, so every block of a packet is
solved together (:func:`refit_blocks`): one accumulation of all samples, then one
Thomas sweep across the blocks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vrmltools.mocap.kinematics import quaternion_to_axis_angle
from vrmltools.shcm.adapters import quaternions


@dataclass(frozen=True)
class Block:
    """One channel's frames in a packet: sample ``times`` (n,), ``values`` (n, width) and
    the ``kept`` frame indices (ascending, both edges in)."""

    times: np.ndarray
    values: np.ndarray
    kept: np.ndarray
    rotation: bool


def refit(times: np.ndarray, values: np.ndarray, kept: np.ndarray, rotation: bool) -> np.ndarray:
    """The values (len(kept), width) to send for the frames ``kept`` (indices, ascending,
    first and last included) of a channel sampled at ``times`` (n,) with ``values``."""
    return refit_blocks([Block(times, values, np.asarray(kept), rotation)])[0]


def refit_blocks(blocks: list[Block]) -> list[np.ndarray]:
    """:func:`refit` of many blocks, solved together per kind and value width."""
    out: list[np.ndarray] = [b.values[np.asarray(b.kept, dtype=np.intp)] for b in blocks]
    fit = np.flatnonzero(_fits(blocks)).tolist()
    spins: list[tuple[int, np.ndarray]] = []
    for kind in sorted({(blocks[i].rotation, blocks[i].values.shape[1]) for i in fit}):
        group = [i for i in fit if (blocks[i].rotation, blocks[i].values.shape[1]) == kind]
        members = [blocks[i] for i in group]
        goals = _targets(members)
        for i, goal, knots in zip(group, goals, _solve(goals, members), strict=True):
            if not np.isfinite(knots).all():
                continue  # left as it is (no such case is known; a guard, not a path)
            if blocks[i].rotation:
                spins.append((i, knots))
            else:  # within the packet's range: the block costs no more bits
                out[i] = np.clip(knots, goal.min(axis=0), goal.max(axis=0))
    if spins:  # normalized, back to SFRotations together, the edges exactly as they were
        knots = np.concatenate([k for _, k in spins])
        knots /= np.linalg.norm(knots, axis=1, keepdims=True)
        values = quaternion_to_axis_angle(knots)
        at = 0
        for i, k in spins:
            b, mine = blocks[i], values[at : at + len(k)]
            mine[[0, -1]] = b.values[b.kept[[0, -1]]]
            out[i] = mine
            at += len(k)
    return out


def _fits(blocks: list[Block]) -> np.ndarray:
    """Which blocks have an interior knot to fit and frames far enough apart to fit
    between: not a jump (two frames at one time) nor keys a hair apart (a legacy file's
    1e-300), where the basis degenerates."""
    if not blocks:
        return np.zeros(0, dtype=bool)
    sizes = np.array([len(b.times) for b in blocks])
    times = np.concatenate([b.times for b in blocks])
    starts = np.cumsum(sizes) - sizes
    ends = starts + sizes - 1
    gaps = np.append(np.diff(times), np.inf)
    gaps[ends] = np.inf  # no gap from a block's last frame to the next block's first
    smallest = np.minimum.reduceat(gaps, starts)
    spread = np.maximum(1.0, times[ends] - times[starts])
    kept = np.array([len(b.kept) for b in blocks])
    return (kept > 2) & (sizes > 1) & (smallest > MIN_GAP_S * spread)


MIN_GAP_S = 1e-9


def _targets(blocks: list[Block]) -> list[np.ndarray]:
    """What each block's fit approximates: its values, or for rotations its quaternions,
    each aligned with the one before (blocks of one kind, converted together)."""
    values = np.concatenate([b.values for b in blocks]).astype(np.float64)
    sizes = [len(b.values) for b in blocks]
    if blocks[0].rotation:
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        values = _aligned(quaternions(values), starts)
    return np.split(values, np.cumsum(sizes)[:-1])


def _solve(goals: list[np.ndarray], blocks: list[Block]) -> list[np.ndarray]:
    """Every block's knot values (k, width) fitting ``goals``: edges fixed, interior by
    least squares."""
    kept = [np.asarray(b.kept, dtype=np.intp) for b in blocks]
    counts = np.array([len(k) for k in kept])
    knot_at = np.concatenate([[0], np.cumsum(counts)[:-1]])
    samples = np.array([len(b.times) for b in blocks])
    owner = np.repeat(np.arange(len(blocks)), samples)
    times = np.concatenate([b.times for b in blocks])
    goal = np.concatenate(goals)
    knots = np.concatenate([b.times[k] for b, k in zip(blocks, kept, strict=True)])
    # each sample's segment: its block's knots searched on a line where blocks never overlap
    first, last = knots[knot_at], knots[knot_at + counts - 1]
    scale = np.where(last > first, last - first, 1.0)
    lane = lambda t, who: (t - first[who]) / scale[who] + 2.0 * who  # noqa: E731
    knot_owner = np.repeat(np.arange(len(blocks)), counts)
    found = np.searchsorted(lane(knots, knot_owner), lane(times, owner), side="right") - 1
    segment = np.clip(found, knot_at[owner], knot_at[owner] + counts[owner] - 2)
    left, right = knots[segment], knots[segment + 1]
    u = np.clip((times - left) / np.where(right > left, right - left, 1.0), 0.0, 1.0)
    size = len(knots)
    diag = np.bincount(segment, (1 - u) ** 2, size) + np.bincount(segment + 1, u * u, size)
    off = np.bincount(segment, u * (1 - u), size)  # between knot i and i + 1
    rhs = np.stack(
        [
            np.bincount(segment, (1 - u) * goal[:, c], size)
            + np.bincount(segment + 1, u * goal[:, c], size)
            for c in range(goal.shape[1])
        ],
        axis=1,
    )
    sample_at = np.concatenate([[0], np.cumsum(samples)[:-1]])
    start = goal[sample_at + np.array([k[0] for k in kept])]
    end = goal[sample_at + np.array([k[-1] for k in kept])]
    rhs[knot_at + 1] -= off[knot_at, None] * start
    rhs[knot_at + counts - 2] -= off[knot_at + counts - 2, None] * end
    inner = _thomas(diag, off, rhs, knot_at + 1, counts - 2)
    out = []
    for b, (at, k) in enumerate(zip(knot_at.tolist(), counts.tolist(), strict=True)):
        out.append(np.concatenate([start[b : b + 1], inner[at + 1 : at + k - 1], end[b : b + 1]]))
    return out


def _thomas(
    diag: np.ndarray, off: np.ndarray, rhs: np.ndarray, begin: np.ndarray, length: np.ndarray
) -> np.ndarray:
    """Solve each tridiagonal system ``begin[b] .. begin[b] + length[b]`` of ``diag``
    (main), ``off`` (``i, i + 1``) and ``rhs`` (n, width), all blocks step by step; the
    result is laid out like ``rhs``.  Each interior knot has its own sample with weight 1,
    so every system is positive definite and the sweep needs no pivoting."""
    out = np.zeros_like(rhs)
    d = diag.copy()
    r = rhs.copy()
    for p in range(1, int(length.max(initial=0))):
        live = length > p
        i = begin[live] + p
        w = off[i - 1] / d[i - 1]
        d[i] -= w * off[i - 1]
        r[i] -= w[:, None] * r[i - 1]
    top = begin + length - 1
    out[top] = r[top] / d[top, None]
    for p in range(int(length.max(initial=0)) - 2, -1, -1):
        live = length - 1 > p
        i = begin[live] + p
        out[i] = (r[i] - off[i, None] * out[i + 1]) / d[i, None]
    return out


def _aligned(q: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """``q`` with each quaternion's sign chosen to be nearest its predecessor, afresh
    from each block's first (``starts``)."""
    turned = np.concatenate([[False], np.einsum("ij,ij->i", q[1:], q[:-1]) < 0])
    turned[starts] = False
    flips = np.cumsum(turned)
    parity = (flips - np.repeat(flips[starts], np.diff(np.r_[starts, len(q)]))) % 2
    return np.where(parity[:, None] == 1, -q, q)
