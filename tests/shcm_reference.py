"""The first rate-distortion greedy, kept as a reference: one heap over every candidate
of the packet with versioned entries.  The library merges per-channel greedy orders
instead (faster); tests check that both give the same order.  Equal costs break by
channel id, then (within a channel) by least error increment, then frame index: the
increment before the index keeps a channel's own order its increments' order whatever
its weight, where rounding ``increment x weight`` can tie two increments."""

from __future__ import annotations

import heapq
from collections.abc import Mapping, Sequence

import numpy as np

from vrmltools.shcm.adapters import hold_errors, span_error_sums
from vrmltools.shcm.rd import bits_per_frame, channel_edge_bits
from vrmltools.shcm.types import ChannelFrames, SizeBits

_NEVER = np.iinfo(np.int64).max
Key = tuple[int, float, int, float, int, int]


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
        inc = s[p][q] - s[p][i] - s[i][q]
        return (int(self.bits <= 0), inc * self.scale, self.id, inc, i, self.version[i])

    def drop_key(self) -> Key:
        size = self.edge_bits + max(0, self.kept - 2) * self.bits
        cost = self.weight * (self.hold_error - self.error) / size if size > 0 else 0.0
        # a frame of equal cost goes first
        return (int(size <= 0), cost, self.id, np.inf, self.n, self.version[self.n])

    def remove(self, i: int, rank: int) -> list[int]:
        """Unlink frame ``i``; returns its interior neighbours, whose costs changed."""
        p, q, s = self.prev[i], self.next[i], self.sums
        self.error += s[p][q] - s[p][i] - s[i][q]
        self.kept -= 1
        self.rank[i] = rank
        self.next[p], self.prev[q] = q, p
        return [j for j in (p, q) if 0 < j < self.n - 1]


def reference_ranks(
    channels: Sequence[ChannelFrames],
    size_bits: SizeBits,
    weights: Mapping[int, float],
    early_drops: bool = False,
) -> dict[int, _Channel]:
    """Run the greedy: every channel's frame removal steps (``rank``) and, with
    ``early_drops``, the step at which it is dropped (``dropped``; else ``_NEVER``)."""
    tables = {c.id: span_error_sums(c) for c in channels}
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
        _, _, cid, _, i, version = heapq.heappop(heap)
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
