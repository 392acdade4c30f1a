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

``early_drops=True`` makes dropping a channel one more candidate in the same heap instead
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

import numpy as np

from vrmltools.shcm.adapters import hold_errors, span_error_tables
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
Key = tuple[int, float, int, int, int]  # (saves nothing, cost, channel id, frame, version)


def bits_per_frame(channel: ChannelFrames, size_bits: SizeBits) -> int:
    """The bits one interior frame of ``channel`` costs under the caller's size model."""
    if channel.n <= 2:
        return 0
    without = channel.subset([0, *range(2, channel.n)])
    return int(size_bits([channel])) - int(size_bits([without]))


def channel_edge_bits(channel: ChannelFrames, size_bits: SizeBits) -> int:
    """The bits ``channel`` takes with its edge frames only (what dropping it saves then)."""
    return int(size_bits([channel.subset(edges(channel.n))])) - int(size_bits([]))


class _Channel:
    """Greedy state of one channel: linked kept frames, the span error table, and (for
    early drops) its current error and size."""

    def __init__(self, channel: ChannelFrames, table: np.ndarray, weight: float, bits: int) -> None:
        self.id, self.n = channel.id, channel.n
        self.sums: list[list[float]] = table.tolist()  # Python floats: fast in the heap loop
        self.weight, self.bits = weight, bits
        self.scale = weight / bits if bits > 0 else 0.0
        self.prev = list(range(-1, channel.n - 1))
        self.next = list(range(1, channel.n + 1))
        self.version = [0] * (channel.n + 1)  # the last slot versions the drop candidate
        self.rank = np.full(channel.n, _NEVER, dtype=np.int64)
        self.dropped = _NEVER
        self.error = 0.0  # summed error of the kept frames' interpolation
        self.kept = channel.n
        self.hold_error = 0.0
        self.edge_bits = 0

    def key(self, i: int) -> Key:
        p, q, s = self.prev[i], self.next[i], self.sums
        cost = (s[p][q] - s[p][i] - s[i][q]) * self.scale
        return (int(self.bits <= 0), cost, self.id, i, self.version[i])

    def drop_key(self) -> Key:
        size = self.edge_bits + max(0, self.kept - 2) * self.bits
        cost = self.weight * (self.hold_error - self.error) / size if size > 0 else 0.0
        return (int(size <= 0), cost, self.id, self.n, self.version[self.n])

    def remove(self, i: int, rank: int) -> list[int]:
        """Unlink frame ``i``; returns its interior neighbours, whose costs changed."""
        p, q, s = self.prev[i], self.next[i], self.sums
        self.error += s[p][q] - s[p][i] - s[i][q]
        self.kept -= 1
        self.rank[i] = rank
        self.next[p], self.prev[q] = q, p
        return [j for j in (p, q) if 0 < j < self.n - 1]


def removal_ranks(
    channels: Sequence[ChannelFrames],
    size_bits: SizeBits,
    weights: Mapping[int, float],
    early_drops: bool = False,
) -> dict[int, _Channel]:
    """Run the greedy: every channel's frame removal steps (``rank``) and, with
    ``early_drops``, the step at which it is dropped (``dropped``; else ``_NEVER``)."""
    tables = span_error_tables(channels)
    states = {
        c.id: _Channel(c, tables[c.id], weights[c.id], bits_per_frame(c, size_bits))
        for c in channels
    }
    heap = [states[c.id].key(i) for c in channels for i in range(1, c.n - 1)]
    if early_drops:
        for c in channels:
            state = states[c.id]
            state.hold_error = float(hold_errors(c).sum())
            state.edge_bits = channel_edge_bits(c, size_bits)
            heap.append(state.drop_key())
    heapq.heapify(heap)
    rank = 0
    while heap:
        *_, cid, i, version = heapq.heappop(heap)
        state = states[cid]
        if version != state.version[i] or state.dropped != _NEVER:
            continue
        if i == state.n:
            state.dropped = rank
        else:
            if state.rank[i] != _NEVER:
                continue
            for j in state.remove(i, rank):
                state.version[j] += 1
                heapq.heappush(heap, state.key(j))
            if early_drops:
                state.version[state.n] += 1
                heapq.heappush(heap, state.drop_key())
        rank += 1
    return states


class _KeptSets:
    """A channel's kept frames after the first ``k`` steps, built once per distinct count
    of its removals (the budget search asks for the same ones again and again)."""

    def __init__(self, states: Mapping[int, _Channel]) -> None:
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
) -> Plan:
    """The greedy removal order of one packet as a :class:`Plan` (one plan serves every
    level).  ``weights`` maps channel id to a weight >= 0 (default 1 for every channel)."""
    check_packet(channels)
    w = {c.id: 1.0 for c in channels} if weights is None else dict(weights)
    bad = [c.id for c in channels if not (np.isfinite(w.get(c.id, np.nan)) and w[c.id] >= 0)]
    if bad:
        raise ValueError(f"channels {bad} need a finite weight >= 0")
    states = removal_ranks(channels, size_bits, w, early_drops)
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
) -> CullResult:
    """Cull one packet to ``budget_bits`` by greedy rate-distortion (module notes).

    Raises :class:`BudgetError` when even the empty packet is over the budget.
    """
    return rd_plan(channels, size_bits, weights, dynamic, early_drops).fit(budget_bits)
