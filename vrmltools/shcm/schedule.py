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
from dataclasses import dataclass

from vrmltools.shcm.types import BudgetError, ChannelFrames, CullResult, SizeBits, size_of


@dataclass(frozen=True, eq=False)
class Plan:
    """One packet's removal schedule: ``state(k)`` for ``k`` in ``0 .. last``."""

    channels: Sequence[ChannelFrames]
    last: int
    state: Callable[[int], CullResult]
    size_bits: SizeBits

    def size(self, k: int) -> int:
        return size_of(self.channels, self.state(k), self.size_bits)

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
