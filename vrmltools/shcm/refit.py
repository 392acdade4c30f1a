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

from typing import NamedTuple

import numpy as np

from vrmltools.mocap.kinematics import quaternion_to_axis_angle
from vrmltools.shcm.adapters import quaternions


class Block(NamedTuple):
    """One channel's frames in a packet: sample ``times`` (n,), ``values`` (n, width) and
    the ``kept`` frame indices (strictly ascending, both edges in: other blocks are sent
    as they are)."""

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
    for i, b in enumerate(blocks):
        groups.setdefault((b.rotation, b.values.shape[1]), []).append(i)
    for (rotation, _), group in sorted(groups.items()):
        lanes = _Lanes([blocks[i] for i in group])
        fitting = lanes.fits()
        if fitting.any():
            mine = _fitted(lanes, fitting, rotation)
            for j, fitted in zip(np.flatnonzero(fitting).tolist(), mine, strict=True):
                out[group[j]] = fitted
    return [
        b.values[np.asarray(b.kept, dtype=np.intp)] if mine is None else mine
        for b, mine in zip(blocks, out, strict=True)
    ]


class _Lanes:
    """Blocks of one kind and width with their distinct samples end to end: the levels of
    a packet cull the same frames (one ``times`` and ``values`` array) to different knots,
    so each distinct block's samples are converted and checked once."""

    def __init__(self, blocks: list[Block]) -> None:
        self.blocks = blocks
        first: dict[tuple[int, int], int] = {}  # (id(times), id(values)) -> distinct index
        distinct: list[Block] = []
        owner = []
        for b in blocks:
            key = (id(b.times), id(b.values))
            if key not in first:
                first[key] = len(distinct)
                distinct.append(b)
            owner.append(first[key])
        self.owner = np.array(owner, dtype=np.intp)  # block -> its distinct samples
        self.sizes = np.array([len(b.times) for b in distinct], dtype=np.intp)
        self.starts = np.cumsum(self.sizes) - self.sizes
        self.times = np.concatenate([b.times for b in distinct])
        self.values = np.concatenate([b.values for b in distinct]).astype(np.float64, copy=False)
        kept = [np.asarray(b.kept, dtype=np.intp) for b in blocks]
        self.counts = np.array([len(k) for k in kept], dtype=np.intp)  # knots of each block
        self.kept = np.concatenate(kept)  # every block's knots, end to end

    def fits(self) -> np.ndarray:
        """Which blocks have an interior knot to fit, knots rising strictly within their
        frames and frames far enough apart to fit between: not a jump (two frames at one
        time) nor keys a hair apart (a legacy file's 1e-300), where the basis
        degenerates."""
        times, starts = self.times, self.starts
        ends = starts + self.sizes - 1
        gaps = np.append(np.diff(times), np.inf)
        gaps[ends] = np.inf  # no gap from a block's last frame to the next block's first
        smallest = np.minimum.reduceat(gaps, starts)
        spread = np.maximum(1.0, times[ends] - times[starts])
        distinct = (self.sizes > 1) & (smallest > MIN_GAP_S * spread)
        kept, counts = self.kept, self.counts
        knot_at = np.cumsum(counts) - counts
        wrong = np.ones(len(kept), dtype=bool)  # a knot not after the one before
        wrong[1:] = kept[1:] <= kept[:-1]
        wrong[knot_at[counts > 0]] = False
        wrong |= (kept < 0) | (kept >= np.repeat(self.sizes[self.owner], counts))
        wrongs = np.concatenate([[0], np.cumsum(wrong)])
        rising = wrongs[knot_at + counts] == wrongs[knot_at]
        return (counts > 2) & rising & distinct[self.owner]


MIN_GAP_S = 1e-9


def _fitted(lanes: _Lanes, fitting: np.ndarray, rotation: bool) -> list[np.ndarray]:
    """The knots of the blocks ``fitting`` (a mask over ``lanes.blocks``), each block's
    own array: rotations normalized, back to SFRotations, the edges exactly as they were;
    vectors within the packet's range (the block costs no more bits)."""
    owner = lanes.owner[fitting]
    counts = lanes.counts[fitting]
    knot_at = np.cumsum(counts) - counts
    # each knot's row among the distinct samples
    kept = lanes.kept if fitting.all() else lanes.kept[np.repeat(fitting, lanes.counts)]
    knot_rows = kept + np.repeat(lanes.starts[owner], counts)
    goal = _aligned(quaternions(lanes.values), lanes.starts) if rotation else lanes.values
    knots = _solve(lanes, goal, owner, knot_rows, knot_at, counts)
    finite = np.logical_and.reduceat(np.isfinite(knots).all(axis=1), knot_at)
    if rotation:
        knots = quaternion_to_axis_angle(knots / np.linalg.norm(knots, axis=1, keepdims=True))
        ends = np.stack([knot_at, knot_at + counts - 1], axis=1).ravel()
        knots[ends] = lanes.values[knot_rows[ends]]
    else:
        low = np.minimum.reduceat(goal, lanes.starts)[owner]
        high = np.maximum.reduceat(goal, lanes.starts)[owner]
        knots = np.clip(knots, np.repeat(low, counts, axis=0), np.repeat(high, counts, axis=0))
    bounds = np.append(knot_at, len(knots)).tolist()
    out = []
    for i, ok, a, b in zip(
        np.flatnonzero(fitting).tolist(), finite.tolist(), bounds[:-1], bounds[1:], strict=True
    ):
        block = lanes.blocks[i]  # not finite: left as it is (a guard, not a known path)
        out.append(knots[a:b] if ok else block.values[np.asarray(block.kept, dtype=np.intp)])
    return out


def _solve(
    lanes: _Lanes,
    goal: np.ndarray,
    owner: np.ndarray,
    knot_rows: np.ndarray,
    knot_at: np.ndarray,
    counts: np.ndarray,
) -> np.ndarray:
    """Every block's knot values fitting its distinct samples' rows of ``goal``: edges
    fixed, interior by least squares; the knots end to end (block ``b``'s from
    ``knot_at[b]``, ``counts[b]`` of them, at rows ``knot_rows`` of the samples)."""
    samples = lanes.sizes[owner]
    sample_at = np.cumsum(samples) - samples
    # each block's samples, a block of every level on a lane of its own
    rows = np.arange(int(samples.sum())) + np.repeat(lanes.starts[owner] - sample_at, samples)
    block = np.repeat(np.arange(len(owner)), samples)
    times = lanes.times[rows]
    knots = lanes.times[knot_rows]
    # each sample's segment: the last knot at or before it (a fitted block's times rise
    # strictly, and its knots are some of its samples), counted over all blocks at once
    is_knot = np.zeros(len(rows), dtype=np.intp)
    is_knot[knot_rows - np.repeat(lanes.starts[owner] - sample_at, counts)] = 1
    found = np.cumsum(is_knot) - 1
    segment = np.clip(found, knot_at[block], knot_at[block] + counts[block] - 2)
    after = segment + 1
    left, right = knots[segment], knots[after]
    u = np.clip((times - left) / np.where(right > left, right - left, 1.0), 0.0, 1.0)
    rest = 1 - u
    size = len(knots)
    diag = np.bincount(segment, rest**2, size) + np.bincount(after, u * u, size)
    off = np.bincount(segment, u * rest, size)  # between knot i and i + 1
    mine = goal.take(rows, axis=0)  # take: several times indexing's speed on short rows
    rhs = np.stack(
        [
            np.bincount(segment, rest * mine[:, c], size) + np.bincount(after, u * mine[:, c], size)
            for c in range(goal.shape[1])
        ],
        axis=1,
    )
    start = goal[knot_rows[knot_at]]
    end = goal[knot_rows[knot_at + counts - 1]]
    rhs[knot_at + 1] -= off[knot_at, None] * start
    rhs[knot_at + counts - 2] -= off[knot_at + counts - 2, None] * end
    out = _thomas(diag, off, rhs, knot_at + 1, counts - 2)
    out[knot_at], out[knot_at + counts - 1] = start, end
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
    # the systems longest first, so those still going at a step are a prefix
    order = np.argsort(-length, kind="stable")
    begin, length = begin[order], length[order]
    live = np.searchsorted(-length, -np.arange(int(length.max(initial=0)) + 1), side="left")
    for p in range(1, len(live) - 1):
        i = begin[: live[p]] + p  # the systems longer than p
        w = off[i - 1] / d[i - 1]
        d[i] -= w * off[i - 1]
        r[i] = r.take(i, axis=0) - w[:, None] * r.take(i - 1, axis=0)  # take: rows gathered fast
    top = begin + length - 1
    out[top] = r[top] / d[top, None]
    for p in range(len(live) - 3, -1, -1):
        i = begin[: live[p + 1]] + p  # the systems longer than p + 1
        out[i] = (r.take(i, axis=0) - off[i, None] * out.take(i + 1, axis=0)) / d[i, None]
    return out


def _aligned(q: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """``q`` with each quaternion's sign chosen to be nearest its predecessor, afresh
    from each block's first (``starts``)."""
    turned = np.concatenate([[False], np.einsum("ij,ij->i", q[1:], q[:-1]) < 0])
    turned[starts] = False
    flips = np.cumsum(turned)
    parity = (flips - np.repeat(flips[starts], np.diff(np.r_[starts, len(q)]))) % 2
    return np.where(parity[:, None] == 1, -q, q)
