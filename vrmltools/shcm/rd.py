"""Our method: greedy rate-distortion frame removal across all channels of a packet.

Every interior frame has a cost: the increase in the channel's summed interpolation error
(:func:`~vrmltools.shcm.adapters.span_error_sums`, over the frames between its kept
neighbours) if it is removed, times the channel's weight, per bit the removal saves.  The
weight carries Global Priority and the chain below a joint (``vrmltools.shcm.priority.
rd_weight``): a rotation error at the shoulder moves the hand, and a far character's
errors look smaller.  The cheapest frame of the packet goes first and its two neighbours'
costs are recomputed; ties break by channel id, then frame index.  (A channel's costs change
only through its own removals, so each channel's own greedy is run for all channels at
once in numpy and the orders are merged by a heap over each channel's next candidate.)
When every channel is down to its edge frames, whole channels go, lowest weight first
(lowest ``weight x motion amount`` with ``dynamic=True``, see :mod:`.dynamic`).

``early_drops=True`` makes dropping a channel one more candidate in the same order instead
of the last resort: its cost is the weight times the error of holding the packet's first
value (:func:`~vrmltools.shcm.adapters.hold_errors`) minus the channel's current error,
per bit the channel currently takes.  A far, slow channel then goes before a near one
loses frames it needs.

Removals that save no bits (under the caller's size model) are ordered after every one
that does, so they are taken only if nothing else is left before dropping channels.
"""

from __future__ import annotations

import heapq
from bisect import bisect_left
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from vrmltools.shcm.adapters import WINDOW, hold_errors, span_error_bands
from vrmltools.shcm.dynamic import dynamic_weights, motion_amounts
from vrmltools.shcm.schedule import Plan
from vrmltools.shcm.types import (
    DROPPED,
    AdditiveSize,
    ChannelFrames,
    CullResult,
    SizeBits,
    check_packet,
    edges,
    ordered_ids,
)

_NEVER = np.iinfo(np.int64).max
Key = tuple[int, float, int, int, int]  # (saves nothing, cost, channel id, frame, step)


def bits_per_frame(channel: ChannelFrames, size_bits: SizeBits) -> int:
    """The bits one interior frame of ``channel`` costs under the caller's size model."""
    if channel.n <= 2:
        return 0
    without = channel.subset([0, *range(2, channel.n)])
    if isinstance(size_bits, AdditiveSize):
        return int(size_bits.channel_bits(channel)) - int(size_bits.channel_bits(without))
    return int(size_bits([channel])) - int(size_bits([without]))


def channel_edge_bits(channel: ChannelFrames, size_bits: SizeBits) -> int:
    """The bits ``channel`` takes with its edge frames only (what dropping it saves then)."""
    edge_only = channel.subset(edges(channel.n))
    if isinstance(size_bits, AdditiveSize):
        return int(size_bits.channel_bits(edge_only))
    return int(size_bits([edge_only])) - int(size_bits([]))


@dataclass(eq=False)
class _Greedy:
    """One channel's greedy on its own: its interior frames in removal order with their
    keys' costs, the error after each removal, and the outcome of the merge (``rank`` of
    each frame, ``dropped`` step; ``_NEVER`` when it does not happen)."""

    id: int
    n: int
    frames: list[int]
    costs: list[float]
    errors: list[float]  # summed interpolation error after 0, 1, ... removals
    last: list[int]  # 1 for removals ordered after every other (no bits saved, long gap)
    bits: int  # one interior frame's bits under the caller's size model
    rank: np.ndarray
    dropped: int = _NEVER


def _lockstep(bands: np.ndarray, scale: np.ndarray) -> tuple[np.ndarray, ...]:
    """Each channel's own greedy, all channels of one frame count at once: at every step
    each channel removes its cheapest frame (lowest index on ties) and its neighbours'
    costs are recomputed.  ``bands`` (C, n, w + 1) span bands; returns, in removal order,
    the frames (C, n-2), their key costs, error increments, and flags for removals whose
    new gap is longer than the band (taken last, in index order, counted as no error)."""
    count, n, w1 = bands.shape
    rows = np.arange(count)

    def span(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        gap = b - a
        inside = (gap >= 0) & (gap < w1) & (a >= 0) & (b < n)
        value = bands[rows, np.clip(a, 0, n - 1), np.clip(gap, 0, w1 - 1)]
        return np.where(inside, value, np.inf)

    def increment(p: np.ndarray, x: np.ndarray, q: np.ndarray) -> np.ndarray:
        whole, left, right = span(p, q), span(p, x), span(x, q)
        known = np.isfinite(whole) & np.isfinite(left) & np.isfinite(right)
        return np.where(known, np.where(known, whole, 0) - np.where(known, left + right, 0), np.inf)

    prev = np.tile(np.arange(-1, n - 1), (count, 1))
    succ = np.tile(np.arange(1, n + 1), (count, 1))
    alive = np.zeros((count, n), dtype=bool)
    alive[:, 1:-1] = True
    inc = np.full((count, n), np.inf)
    inc[:, 1:-1] = bands[:, :-2, 2] - bands[:, :-2, 1] - bands[:, 1:-1, 1]  # gaps of 2 and 1
    frames = np.zeros((count, n - 2), dtype=np.intp)
    costs, incs = np.zeros((count, n - 2)), np.zeros((count, n - 2))
    flags = np.zeros((count, n - 2), dtype=bool)
    for k in range(n - 2):
        usable = alive & np.isfinite(inc)
        cost = np.where(usable, np.where(usable, inc, 0.0) * scale[:, None], np.inf)
        best = np.argmin(cost, axis=1)
        known = np.isfinite(cost[rows, best])
        j = np.where(known, best, np.argmax(alive, axis=1))
        frames[:, k], flags[:, k] = j, ~known
        costs[:, k] = np.where(known, cost[rows, j], 0.0)
        incs[:, k] = np.where(known, inc[rows, j], 0.0)
        alive[rows, j] = False
        p, q = prev[rows, j], succ[rows, j]
        succ[rows, p], prev[rows, q] = q, p
        for x in (p, q):
            inside = (x > 0) & (x < n - 1)
            x = np.clip(x, 1, n - 2)
            fresh = increment(prev[rows, x], x, succ[rows, x])
            inc[rows, x] = np.where(inside, fresh, inc[rows, x])
    return frames, costs, incs, flags


def _greedies(
    channels: Sequence[ChannelFrames],
    size_bits: SizeBits,
    weights: Mapping[int, float],
    window: int,
) -> dict[int, _Greedy]:
    bands = span_error_bands(channels, window)
    bits = {c.id: bits_per_frame(c, size_bits) for c in channels}
    out = {}
    by_n: dict[int, list[ChannelFrames]] = {}
    for c in channels:
        by_n.setdefault(c.n, []).append(c)
    for n, group in by_n.items():
        scale = np.array([weights[c.id] / bits[c.id] if bits[c.id] > 0 else 0.0 for c in group])
        if n > 2:
            frames, costs, incs, flags = _lockstep(np.stack([bands[c.id] for c in group]), scale)
        else:
            frames = costs = incs = flags = np.zeros((len(group), 0))
        for row, c in enumerate(group):
            errors = np.concatenate([[0.0], np.cumsum(incs[row])]).tolist()
            out[c.id] = _Greedy(
                c.id,
                n,
                frames[row].astype(int).tolist(),
                costs[row].tolist(),
                errors,
                [int(f or bits[c.id] <= 0) for f in flags[row]],
                bits[c.id],
                np.full(n, _NEVER, dtype=np.int64),
            )
    return out


def removal_ranks(
    channels: Sequence[ChannelFrames],
    size_bits: SizeBits,
    weights: Mapping[int, float],
    early_drops: bool = False,
    window: int = WINDOW,
) -> dict[int, _Greedy]:
    """The greedy over the whole packet: every channel's frame removal steps (``rank``)
    and, with ``early_drops``, the step at which it is dropped (``dropped``).

    The cheapest candidate of the packet always goes next; as a channel's candidates change
    only through its own removals, that is each channel's own greedy order
    (:func:`_lockstep`) merged by the key of each channel's next candidate."""
    greedies = _greedies(channels, size_bits, weights, window)
    drop_cost = {}
    if early_drops:
        drop_cost = {
            c.id: _drop_costs(c, greedies[c.id], weights[c.id], size_bits) for c in channels
        }
    heap: list[Key] = []

    def push(g: _Greedy, k: int) -> None:
        candidates = []
        if k < len(g.frames):
            candidates.append((g.last[k], g.costs[k], g.id, g.frames[k], k))
        if early_drops:
            flag, cost = drop_cost[g.id][k]
            candidates.append((flag, cost, g.id, g.n, k))
        if candidates:
            heapq.heappush(heap, min(candidates))

    for c in channels:
        push(greedies[c.id], 0)
    rank = 0
    while heap:
        *_, cid, i, k = heapq.heappop(heap)
        g = greedies[cid]
        if i == g.n:
            g.dropped = rank
        else:
            g.rank[i] = rank
            push(g, k + 1)
        rank += 1
    return greedies


def _drop_costs(
    channel: ChannelFrames, g: _Greedy, weight: float, size_bits: SizeBits
) -> list[tuple[int, float]]:
    """The drop candidate's (saves nothing, cost) after 0, 1, ... removals: the weight
    times the error of holding the first value minus the current error, per bit the
    channel takes then."""
    hold = float(hold_errors(channel).sum())
    edge = channel_edge_bits(channel, size_bits)
    per_frame = g.bits
    out = []
    for k, error in enumerate(g.errors):
        size = edge + max(0, channel.n - k - 2) * per_frame
        out.append((int(size <= 0), weight * (hold - error) / size if size > 0 else 0.0))
    return out


class _KeptSets:
    """A channel's kept frames after the first ``k`` steps, built once per distinct count
    of its removals (the budget search asks for the same ones again and again)."""

    def __init__(self, states: Mapping[int, _Greedy]) -> None:
        self._steps: dict[int, list[int]] = {}
        self._order: dict[int, list[int]] = {}
        for cid, state in states.items():
            removed = np.flatnonzero(state.rank != _NEVER)
            by_rank = removed[np.argsort(state.rank[removed], kind="stable")]
            self._order[cid] = by_rank.tolist()
            self._steps[cid] = state.rank[by_rank].tolist()
        self._cache: dict[tuple[int, int], tuple[int, ...]] = {}

    def at(self, channel: ChannelFrames, k: int) -> tuple[int, ...]:
        count = bisect_left(self._steps[channel.id], k)
        key = (channel.id, count)
        if key not in self._cache:
            gone = set(self._order[channel.id][:count])
            kept = tuple(i for i in range(channel.n) if i not in gone)
            self._cache[key] = kept or edges(channel.n)
        return self._cache[key]


def rd_plan(
    channels: Sequence[ChannelFrames],
    size_bits: SizeBits,
    weights: Mapping[int, float] | None = None,
    dynamic: bool = False,
    early_drops: bool = False,
    window: int = WINDOW,
) -> Plan:
    """The greedy removal order of one packet as a :class:`Plan` (one plan serves every
    level).  ``weights`` maps channel id to a weight >= 0 (default 1 for every channel)."""
    check_packet(channels)
    w = {c.id: 1.0 for c in channels} if weights is None else dict(weights)
    bad = [c.id for c in channels if not (np.isfinite(w.get(c.id, np.nan)) and w[c.id] >= 0)]
    if bad:
        raise ValueError(f"channels {bad} need a finite weight >= 0")
    states = removal_ranks(channels, size_bits, w, early_drops, window)
    steps = sum(max(0, c.n - 2) for c in channels)
    if early_drops:
        steps = sum(int(np.sum(s.rank != _NEVER)) for s in states.values())
        drop_at = {cid: s.dropped for cid, s in states.items()}
    else:
        drop_keys = dynamic_weights(w, motion_amounts(channels)) if dynamic else w
        order = ordered_ids(drop_keys, channels)
        drop_at = {cid: steps + position for position, cid in enumerate(order)}
    kept_sets = _KeptSets(states)

    def state(k: int) -> CullResult:
        return {c.id: DROPPED if drop_at[c.id] < k else kept_sets.at(c, k) for c in channels}

    last = steps + len(channels)
    return Plan(channels, last, state, size_bits)


def rd_cull(
    channels: Sequence[ChannelFrames],
    size_bits: SizeBits,
    budget_bits: int,
    weights: Mapping[int, float] | None = None,
    dynamic: bool = False,
    early_drops: bool = False,
    window: int = WINDOW,
) -> CullResult:
    """Cull one packet to ``budget_bits`` by greedy rate-distortion (module notes).

    Raises :class:`BudgetError` when even the empty packet is over the budget.
    """
    return rd_plan(channels, size_bits, weights, dynamic, early_drops, window).fit(budget_bits)
