"""The shared search of both methods: the first state of a removal schedule that fits.

A method describes its culling of one packet as a :class:`Plan`, a sequence of states
``0 .. last``: state 0 keeps everything, each later state removes more (frames first,
then whole channels), the last state drops every channel.  Which state is taken depends
only on the budget, so one plan serves every bit-rate level of a packet.  Sizes are
monotone along a plan for any sensible framing, so a binary search finds the first
fitting state with ``O(log states)`` calls of the caller's size model; the state returned
always fits, even under a model that is not monotone.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from vrmltools.shcm.types import (
    DROPPED,
    AdditiveSize,
    BudgetError,
    ChannelFrames,
    CountedSize,
    CullResult,
    Kept,
    SizeBits,
    apply_cull,
    size_of,
)


@dataclass(frozen=True, eq=False)
class Plan:
    """One packet's removal schedule: ``state(k)`` for ``k`` in ``0 .. last``.

    Sizes are remembered per state (the searches of several levels share probes) and,
    when the size model is additive (:class:`~vrmltools.shcm.types.AdditiveSize`), per
    channel and kept set, so each distinct subset of a channel is measured once (a
    channel's bits for every kept count at once when the model is a
    :class:`~vrmltools.shcm.types.CountedSize`).
    """

    channels: Sequence[ChannelFrames]
    last: int
    state: Callable[[int], CullResult]
    size_bits: SizeBits
    known_sizes: np.ndarray | None = None  # every state's size, when the method has them
    _sizes: dict[int, int] = field(default_factory=dict)
    _channel_sizes: dict[tuple[int, Kept], int] = field(default_factory=dict)
    _count_tables: dict[int, list[int]] = field(default_factory=dict)  # bits by kept count

    def size(self, k: int) -> int:
        if self.known_sizes is not None:
            return int(self.known_sizes[k])
        if k not in self._sizes:
            self._sizes[k] = self._measure(self.state(k))
        return self._sizes[k]

    def _measure(self, result: CullResult) -> int:
        model = self.size_bits
        if isinstance(model, CountedSize):  # bits by count: no subsets to build
            return self._measure_counts(result, model)
        if not isinstance(model, AdditiveSize):
            return size_of(self.channels, result, model)
        total = model.empty_bits()
        for channel in self.channels:
            kept = result[channel.id]
            if kept == DROPPED:
                continue
            key = (channel.id, kept)
            if key not in self._channel_sizes:
                self._channel_sizes[key] = model.channel_bits(apply_cull([channel], result)[0])
            total += self._channel_sizes[key]
        return total

    def _measure_counts(self, result: CullResult, model: CountedSize) -> int:
        total = model.empty_bits()
        for channel in self.channels:
            kept = result[channel.id]
            if kept == DROPPED:
                continue
            table = self._count_tables.get(channel.id)
            if table is None:  # every count at once: one numpy call per channel, not per count
                table = model.count_bits(channel, np.arange(channel.n + 1)).tolist()
                self._count_tables[channel.id] = table
            total += table[len(kept)]
        return total

    def fit(self, budget_bits: int) -> CullResult:
        """The earliest state whose packet fits ``budget_bits``; :class:`BudgetError` when
        not even the empty packet does."""
        if self.size(0) <= budget_bits:
            return self.state(0)
        if self.size(self.last) > budget_bits:
            raise BudgetError(budget_bits, self.size(self.last))
        lo, hi = 0, self.last  # lo does not fit, hi fits
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if self.size(mid) <= budget_bits:
                hi = mid
            else:
                lo = mid
        return self.state(hi)
