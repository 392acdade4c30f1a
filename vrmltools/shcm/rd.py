"""Our method: greedy rate-distortion frame removal across all channels of a packet.

Every interior frame has a cost: the increase in the channel's summed interpolation error
(:func:`~vrmltools.shcm.adapters.span_error_sums`, over the frames between its kept
neighbours) if it is removed, times the channel's weight, per bit the removal saves.  The
weight carries Global Priority and the chain below a joint (``vrmltools.shcm.priority.
rd_weight``): a rotation error at the shoulder moves the hand, and a far character's
errors look smaller.  The cheapest frame goes first; its two neighbours' costs are
recomputed (a heap with versioned entries); ties break by channel id, then frame index.
When every channel is down to its edge frames, whole channels go, lowest weight first
(lowest ``weight x motion amount`` with ``dynamic=True``, see :mod:`.dynamic`).

Removals that save no bits (under the caller's size model) are ordered after every one
that does, so they are taken only if nothing else is left before dropping channels.
"""

from __future__ import annotations

import heapq
from collections.abc import Mapping, Sequence

import numpy as np

from vrmltools.shcm.adapters import span_error_tables
from vrmltools.shcm.dynamic import dynamic_weights, motion_amounts
from vrmltools.shcm.schedule import Plan
from vrmltools.shcm.types import (
    DROPPED,
    ChannelFrames,
    CullResult,
    SizeBits,
    check_packet,
    edges,
    ordered_ids,
)

_NEVER = np.iinfo(np.int64).max


def bits_per_frame(channel: ChannelFrames, size_bits: SizeBits) -> int:
    """The bits one interior frame of ``channel`` costs under the caller's size model."""
    if channel.n <= 2:
        return 0
    without = channel.subset([0, *range(2, channel.n)])
    return int(size_bits([channel])) - int(size_bits([without]))


class _Channel:
    """Greedy state of one channel: linked kept frames and the span error table."""

    def __init__(self, channel: ChannelFrames, table: np.ndarray, weight: float, bits: int) -> None:
        self.id = channel.id
        self.sums: list[list[float]] = table.tolist()  # Python floats: fast in the heap loop
        self.scale = weight / bits if bits > 0 else 0.0
        self.saves_nothing = bits <= 0
        self.prev = list(range(-1, channel.n - 1))
        self.next = list(range(1, channel.n + 1))
        self.version = [0] * channel.n
        self.rank = np.full(channel.n, _NEVER, dtype=np.int64)

    def key(self, i: int) -> tuple[int, float, int, int, int]:
        p, q, s = self.prev[i], self.next[i], self.sums
        cost = (s[p][q] - s[p][i] - s[i][q]) * self.scale
        return (int(self.saves_nothing), cost, self.id, i, self.version[i])

    def remove(self, i: int, rank: int) -> list[int]:
        """Unlink frame ``i``; returns its interior neighbours, whose costs changed."""
        self.rank[i] = rank
        p, q = self.prev[i], self.next[i]
        self.next[p], self.prev[q] = q, p
        n = len(self.prev)
        return [j for j in (p, q) if 0 < j < n - 1]


def removal_ranks(
    channels: Sequence[ChannelFrames], size_bits: SizeBits, weights: Mapping[int, float]
) -> dict[int, np.ndarray]:
    """For each channel, the step at which each frame is removed (edges: never)."""
    tables = span_error_tables(channels)
    states = {
        c.id: _Channel(c, tables[c.id], weights[c.id], bits_per_frame(c, size_bits))
        for c in channels
    }
    heap = [states[c.id].key(i) for c in channels for i in range(1, c.n - 1)]
    heapq.heapify(heap)
    rank = 0
    while heap:
        *_, cid, i, version = heapq.heappop(heap)
        state = states[cid]
        if version != state.version[i] or state.rank[i] != _NEVER:
            continue
        for j in state.remove(i, rank):
            state.version[j] += 1
            heapq.heappush(heap, state.key(j))
        rank += 1
    return {cid: s.rank for cid, s in states.items()}


def rd_plan(
    channels: Sequence[ChannelFrames],
    size_bits: SizeBits,
    weights: Mapping[int, float] | None = None,
    dynamic: bool = False,
) -> Plan:
    """The greedy removal order of one packet as a :class:`Plan` (one plan serves every
    level).  ``weights`` maps channel id to a weight >= 0 (default 1 for every channel)."""
    check_packet(channels)
    w = {c.id: 1.0 for c in channels} if weights is None else dict(weights)
    bad = [c.id for c in channels if not (np.isfinite(w.get(c.id, np.nan)) and w[c.id] >= 0)]
    if bad:
        raise ValueError(f"channels {bad} need a finite weight >= 0")
    ranks = removal_ranks(channels, size_bits, w)
    removals = sum(max(0, c.n - 2) for c in channels)
    drop_keys = dynamic_weights(w, motion_amounts(channels)) if dynamic else w
    drop_order = ordered_ids(drop_keys, channels)

    def state(k: int) -> CullResult:
        result: CullResult = {
            c.id: tuple(np.flatnonzero(ranks[c.id] >= k).tolist()) or edges(c.n) for c in channels
        }
        for cid in drop_order[: max(0, k - removals)]:
            result[cid] = DROPPED
        return result

    return Plan(channels, removals + len(channels), state, size_bits)


def rd_cull(
    channels: Sequence[ChannelFrames],
    size_bits: SizeBits,
    budget_bits: int,
    weights: Mapping[int, float] | None = None,
    dynamic: bool = False,
) -> CullResult:
    """Cull one packet to ``budget_bits`` by greedy rate-distortion (module notes).

    Raises :class:`BudgetError` when even the empty packet is over the budget.
    """
    return rd_plan(channels, size_bits, weights, dynamic).fit(budget_bits)
