"""Paper mode: the staircase of Hijiri et al. 2000, §3.2, done literally.

Channels are ordered by Final Priority, lowest first (ties by channel id).  Round ``r``
(1, 2, ...) reduces the channel at position ``p`` (0-based) by ``max(0, r - p)`` frames
from its original count, never below its two edge frames: round 1 takes one frame from the
lowest channel, round 2 two from it and one from the next, and so on.  After each round
the packet is measured; the first round that fits is the result.  When every channel is
down to its edge frames and the packet is still over, whole channels are dropped, lowest
Final Priority first, one per step.

Which frames a reduced channel keeps: ``m`` of its ``n`` frames evenly spaced in index,
``round(j (n - 1) / (m - 1))`` for ``j = 0 .. m - 1`` (halves rounded up), so the edge
frames always stay and the channel keeps the most even frame rate it can (what "reducing
the frame count" means for full-frame motion capture).  Between rounds the kept sets are
recomputed from the original frames, so they need not be nested.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence

import numpy as np

from vrmltools.shcm.schedule import Plan
from vrmltools.shcm.types import (
    DROPPED,
    ChannelFrames,
    CountedSize,
    CullResult,
    SizeBits,
    check_packet,
    ordered_ids,
)


@functools.lru_cache(maxsize=4096)  # every state of every packet asks for the same few
def evenly_spaced(n: int, m: int) -> tuple[int, ...]:
    """``m`` of the frame indices ``0 .. n-1``, evenly spaced, both ends included."""
    if n <= 2 or m >= n:
        return tuple(range(n))
    if m < 2:
        raise ValueError("a channel keeps at least its two edge frames")
    # floor(j (n-1) / (m-1) + 1/2) in integers: distinct because the step is at least 1
    return tuple((2 * j * (n - 1) + (m - 1)) // (2 * (m - 1)) for j in range(m))


def staircase_counts(counts: Sequence[int], round_: int) -> list[int]:
    """Frame counts after round ``round_`` for channels listed lowest priority first."""
    return [n if n <= 2 else max(2, n - max(0, round_ - p)) for p, n in enumerate(counts)]


def last_round(counts: Sequence[int]) -> int:
    """The first round after which every channel is down to its edge frames."""
    return max([p + n - 2 for p, n in enumerate(counts) if n > 2], default=0)


def paper_plan(
    channels: Sequence[ChannelFrames], priorities: Mapping[int, float], size_bits: SizeBits
) -> Plan:
    """The staircase of one packet as a :class:`Plan` (one plan serves every level).

    ``priorities`` maps channel id to Final Priority.
    """
    check_packet(channels)
    order = ordered_ids(priorities, channels)
    by_id = {c.id: c for c in channels}
    counts = [by_id[i].n for i in order]
    rounds = last_round(counts)

    def state(k: int) -> CullResult:
        reduced = staircase_counts(counts, min(k, rounds))
        result: CullResult = {
            i: evenly_spaced(n, m) for i, n, m in zip(order, counts, reduced, strict=True)
        }
        for i in order[: max(0, k - rounds)]:
            result[i] = DROPPED
        return {c.id: result[c.id] for c in channels}

    sizes = None
    if isinstance(size_bits, CountedSize):
        sizes = _state_sizes([by_id[i] for i in order], rounds, size_bits)
    return Plan(channels, rounds + len(order), state, size_bits, sizes)


def _state_sizes(
    ordered: Sequence[ChannelFrames], rounds: int, size_bits: CountedSize
) -> np.ndarray:
    """The size of every state at once (``ordered``: lowest priority first).  Up to the
    last round each channel's bits come from its count table at its staircase count;
    each later state drops one more channel, lowest first, from the last round's packet."""
    counts = np.array([c.n for c in ordered], dtype=np.int64)
    tables = np.zeros((len(ordered), int(counts.max(initial=0)) + 1), dtype=np.int64)
    for row, channel in zip(tables, ordered, strict=True):
        row[: channel.n + 1] = size_bits.count_bits(channel, np.arange(channel.n + 1))
    taken = np.maximum(0, np.arange(rounds + 1)[:, None] - np.arange(len(ordered)))
    kept = np.where(counts <= 2, counts, np.maximum(2, counts - taken))
    bits = tables[np.arange(len(ordered)), kept]  # (state, channel)
    sizes = size_bits.empty_bits() + bits.sum(axis=1)
    return np.concatenate([sizes, sizes[-1] - np.cumsum(bits[-1])])


def paper_cull(
    channels: Sequence[ChannelFrames],
    priorities: Mapping[int, float],
    size_bits: SizeBits,
    budget_bits: int,
) -> CullResult:
    """Cull one packet to ``budget_bits`` by the §3.2 staircase (see the module notes).

    Raises :class:`BudgetError` when even the empty packet is over the budget.
    """
    return paper_plan(channels, priorities, size_bits).fit(budget_bits)
