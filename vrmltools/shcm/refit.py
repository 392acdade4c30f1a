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
    out: list[np.ndarray | None] = [None] * len(blocks)
    groups: dict[tuple[bool, int], list[int]] = {}
    for i in np.flatnonzero(_fits(blocks)).tolist():
        groups.setdefault((blocks[i].rotation, blocks[i].values.shape[1]), []).append(i)
    for (rotation, _), group in sorted(groups.items()):
        members = [blocks[i] for i in group]
        values, sample_at = _samples(members)
        goal = _aligned(quaternions(values), sample_at) if rotation else values
        knots, knot_at = _solve(goal, sample_at, members)
        finite = np.logical_and.reduceat(np.isfinite(knots).all(axis=1), knot_at)
        counts = np.diff(np.r_[knot_at, len(knots)])
        if rotation:  # normalized, back to SFRotations, the edges exactly as they were
            knots = quaternion_to_axis_angle(knots / np.linalg.norm(knots, axis=1, keepdims=True))
            ends = np.stack([knot_at, knot_at + counts - 1], axis=1).ravel()
            kept_ends = np.array([b.kept[[0, -1]] for b in members]).ravel()
            knots[ends] = values[np.repeat(sample_at, 2) + kept_ends]
        else:  # within the packet's range: the block costs no more bits
            low = np.repeat(np.minimum.reduceat(goal, sample_at), counts, axis=0)
            knots = np.clip(
                knots, low, np.repeat(np.maximum.reduceat(goal, sample_at), counts, axis=0)
            )
        for i, mine, ok in zip(group, np.split(knots, knot_at[1:]), finite.tolist(), strict=True):
            if ok:  # else left as it is (no such case is known; a guard, not a path)
                out[i] = mine
    return [
        b.values[np.asarray(b.kept, dtype=np.intp)] if mine is None else mine
        for b, mine in zip(blocks, out, strict=True)
    ]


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


def _samples(blocks: list[Block]) -> tuple[np.ndarray, np.ndarray]:
    """The blocks' values end to end, and where each block's first sample is."""
    values = np.concatenate([b.values for b in blocks]).astype(np.float64)
    sizes = np.array([len(b.values) for b in blocks])
    return values, np.cumsum(sizes) - sizes


def _solve(
    goal: np.ndarray, sample_at: np.ndarray, blocks: list[Block]
) -> tuple[np.ndarray, np.ndarray]:
    """Every block's knot values fitting its rows of ``goal`` (from ``sample_at``): edges
    fixed, interior by least squares; the knots end to end, and where each block's start."""
    kept = [np.asarray(b.kept, dtype=np.intp) for b in blocks]
    counts = np.array([len(k) for k in kept])
    knot_at = np.concatenate([[0], np.cumsum(counts)[:-1]])
    samples = np.diff(np.r_[sample_at, len(goal)])
    owner = np.repeat(np.arange(len(blocks)), samples)
    times = np.concatenate([b.times for b in blocks])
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
    start = goal[sample_at + np.array([k[0] for k in kept])]
    end = goal[sample_at + np.array([k[-1] for k in kept])]
    rhs[knot_at + 1] -= off[knot_at, None] * start
    rhs[knot_at + counts - 2] -= off[knot_at + counts - 2, None] * end
    out = _thomas(diag, off, rhs, knot_at + 1, counts - 2)
    out[knot_at], out[knot_at + counts - 1] = start, end
    return out, knot_at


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
