"""Our method: greedy rate-distortion frame removal across all channels of a packet.

Every interior frame has a cost: the increase in the channel's summed interpolation error
(:func:`~vrmltools.shcm.adapters.span_error_sums`, over the frames between its kept
neighbours) if it is removed, times the channel's weight, per bit the removal saves.  The
weight carries Global Priority and the chain below a joint (``vrmltools.shcm.priority.
rd_weight``): a rotation error at the shoulder moves the hand, and a far character's
errors look smaller.  The cheapest frame of the packet goes first and its two neighbours'
costs are recomputed; ties break by channel id, then frame index.  (A channel's costs change
only through its own removals, so each channel's own greedy is run for all channels at
once in numpy and the orders are merged as a heap over each channel's next candidate
would, by one sort, :func:`_merge`; the span entries are computed only when the greedy
first reads them, :class:`~vrmltools.shcm.adapters.LazyBands`; :func:`rd_plans` runs the
greedies of several packets' channels together, as rows never interact.)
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

from bisect import bisect_left
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from vrmltools.shcm.adapters import (
    WINDOW,
    LazyBands,
    SpanStack,
    quaternions,
    rotation_error,
    span_stack,
    vector_distance,
)
from vrmltools.shcm.dynamic import dynamic_weights, motion_amounts
from vrmltools.shcm.schedule import Plan
from vrmltools.shcm.types import (
    DROPPED,
    AdditiveSize,
    ChannelFrames,
    CountedSize,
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
    if isinstance(size_bits, AdditiveSize):
        return int(size_bits.channel_bits(channel)) - int(size_bits.channel_bits(without))
    return int(size_bits([channel])) - int(size_bits([without]))


def channel_edge_bits(channel: ChannelFrames, size_bits: SizeBits) -> int:
    """The bits ``channel`` takes with its edge frames only (what dropping it saves then)."""
    edge_only = channel.subset(edges(channel.n))
    if isinstance(size_bits, AdditiveSize):
        return int(size_bits.channel_bits(edge_only))
    return int(size_bits([edge_only])) - int(size_bits([]))


Tables = dict[int, np.ndarray]  # channel id -> its bits with 0, 1, ..., n frames kept


def _count_tables(channels: Sequence[ChannelFrames], size_bits: SizeBits) -> Tables | None:
    """Each channel's bits by kept count when the model is a :class:`CountedSize`."""
    if not isinstance(size_bits, CountedSize):
        return None
    return {c.id: np.asarray(size_bits.count_bits(c, np.arange(c.n + 1))) for c in channels}


def _frame_bits(channel: ChannelFrames, size_bits: SizeBits, tables: Tables | None) -> int:
    """:func:`bits_per_frame`, from the count table when there is one."""
    if tables is None or channel.n <= 2:
        return bits_per_frame(channel, size_bits)
    bits = tables[channel.id]
    return int(bits[channel.n]) - int(bits[channel.n - 1])


def _edge_bits(channel: ChannelFrames, size_bits: SizeBits, tables: Tables | None) -> int:
    """:func:`channel_edge_bits`, from the count table when there is one."""
    if tables is None:
        return channel_edge_bits(channel, size_bits)
    return int(tables[channel.id][len(edges(channel.n))])


@dataclass(eq=False)
class _Greedy:
    """One channel's greedy on its own: its interior frames in removal order with their
    keys' costs, the error after each removal, and the outcome of the merge (``rank`` of
    each frame, ``dropped`` step; ``_NEVER`` when it does not happen)."""

    id: int
    n: int
    frames: np.ndarray
    costs: np.ndarray
    errors: np.ndarray  # summed interpolation error after 0, 1, ... removals
    last: np.ndarray  # 1 for removals ordered after every other (no bits saved, long gap)
    bits: int  # one interior frame's bits under the caller's size model
    rank: np.ndarray
    dropped: int = _NEVER


@dataclass(frozen=True, eq=False)
class _DropTerms:
    """What the drop candidates of rows of one frame count ``n`` come from: each row's
    error of holding its first value, bits with its edge frames only, weight and bits
    per interior frame (C,) each."""

    n: int
    hold: np.ndarray
    edge: np.ndarray
    weight: np.ndarray
    bits: np.ndarray

    def keys(self, errors: np.ndarray, removed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(saves nothing, cost) of dropping each row after ``removed`` removals (a row
        of counts, broadcast) with summed error ``errors`` then (C, k): the weight times
        the error of holding the first value minus the current error, per bit the
        channel takes then."""
        size = self.edge[:, None] + np.maximum(0, self.n - removed - 2) * self.bits[:, None]
        positive = size > 0
        cost = np.where(
            positive,
            self.weight[:, None] * (self.hold[:, None] - errors) / np.where(positive, size, 1),
            0.0,
        )
        return (~positive).astype(np.int64), cost

    def columns(self) -> tuple[np.ndarray, ...]:
        return self.hold, self.edge, self.weight, self.bits


def _frame_first(
    last: np.ndarray, cost: np.ndarray, drop: tuple[np.ndarray, np.ndarray]
) -> np.ndarray:
    """Whether each frame key ``(last, cost)`` goes before the drop key beside it."""
    drop_flag, drop_cost = drop
    return (last < drop_flag) | ((last == drop_flag) & (cost <= drop_cost))


def _lockstep(
    spans: SpanStack, scale: np.ndarray, drops: _DropTerms | None = None
) -> tuple[np.ndarray, ...]:
    """Each channel's own greedy, all channels of one frame count at once: at every step
    each channel removes its cheapest frame (lowest index on ties) and its neighbours'
    costs are recomputed.  ``spans`` gives the rows' span entries (C, n, w + 1); returns,
    in removal order, the frames (C, n-2), their key costs, error increments, and flags
    for removals whose new gap is longer than the band (taken last, in index order,
    counted as no error).

    A frame's cost needs the entries of its two kept gaps and of the gap its removal
    opens; the first two are the segments so far (``seg[x]`` is ``S[x, next kept]``), so
    each neighbour of a removal asks for one new entry, and no entry is asked twice.
    With ``drops`` (early drops) a row stops asking once its drop key goes before its
    next removal's: the merge never takes its later removals, so their steps are left
    meaningless (each row's steps up to and including that one are exact)."""
    count, n, w1 = spans.shape
    rows = np.arange(count)
    bits_none = None if drops is None else (drops.bits <= 0).astype(np.int64)

    def opened(a: np.ndarray, b: np.ndarray, wanted: np.ndarray) -> np.ndarray:
        """``S[a, b]`` of (k, count) pairs of kept frames ``b - a >= 2``; inf out of band
        and where not ``wanted``."""
        gap = b - a
        inside = wanted & (gap < w1)
        value = np.full(a.shape, np.inf)
        value[inside] = spans.sums(np.broadcast_to(rows, a.shape)[inside], a[inside], gap[inside])
        return value

    def keyed(usable: np.ndarray, inc: np.ndarray, scale: np.ndarray) -> np.ndarray:
        """The greedy's cost of each usable frame with a known increment; inf otherwise."""
        usable = usable & np.isfinite(inc)
        return np.where(usable, np.where(usable, inc, 0.0) * scale, np.inf)

    prev = np.tile(np.arange(-1, n - 1), (count, 1))
    succ = np.tile(np.arange(1, n + 1), (count, 1))
    alive = np.zeros((count, n), dtype=bool)
    alive[:, 1:-1] = True
    seg = np.zeros((count, n))  # S[x, succ[x]] of kept x (no frame inside a gap of 1)
    whole = np.full((count, n), np.inf)  # S[prev[x], succ[x]] of interior x
    interior = np.arange(1, n - 1)[:, None] + np.zeros(count, dtype=np.intp)[None, :]
    whole[:, 1:-1] = opened(interior - 1, interior + 1, np.ones(interior.shape, dtype=bool)).T
    inc = whole - (seg + seg)  # gaps of 2 and 1
    frames = np.zeros((count, n - 2), dtype=np.intp)
    costs, incs = np.zeros((count, n - 2)), np.zeros((count, n - 2))
    flags = np.zeros((count, n - 2), dtype=bool)
    active = np.ones(count, dtype=bool)  # rows whose next removal the merge may take
    error = np.zeros(count)  # each row's summed error so far (as a cumulative sum)
    # Each step changes the costs of two frames per row, so they are kept up to date
    # rather than recomputed from ``inc`` (inf for removed frames and unknown increments).
    cost = keyed(alive, inc, scale[:, None])
    for k in range(n - 2):
        best = np.argmin(cost, axis=1)
        known = np.isfinite(cost[rows, best])
        j = best if known.all() else np.where(known, best, np.argmax(alive, axis=1))
        frames[:, k], flags[:, k] = j, ~known
        costs[:, k] = np.where(known, cost[rows, j], 0.0)
        incs[:, k] = np.where(known, inc[rows, j], 0.0)
        if drops is not None:
            assert bits_none is not None
            drop = drops.keys(error[:, None], np.array([k]))
            last = (flags[:, k] | bits_none).astype(np.int64)[:, None]
            active &= _frame_first(last, costs[:, k, None], drop)[:, 0]
            if not active.any():
                break
            error = error + incs[:, k]
        alive[rows, j] = False
        cost[rows, j] = np.inf
        p, q = prev[rows, j], succ[rows, j]
        seg[rows, p] = whole[rows, j]
        succ[rows, p], prev[rows, q] = q, p
        xs = np.stack([np.clip(p, 1, n - 2), np.clip(q, 1, n - 2)])
        ok = np.stack([(p > 0) & active, (q < n - 1) & active])
        before, after = np.take_along_axis(prev.T, xs, 0), np.take_along_axis(succ.T, xs, 0)
        span = opened(before, after, ok)
        left, right = np.take_along_axis(seg.T, before, 0), np.take_along_axis(seg.T, xs, 0)
        fine = np.isfinite(span) & np.isfinite(left) & np.isfinite(right)
        fresh = np.where(fine, np.where(fine, span, 0) - np.where(fine, left + right, 0), np.inf)
        for x, new, entry, usable in zip(xs, fresh, span, ok, strict=True):
            inc[rows, x] = np.where(usable, new, inc[rows, x])
            whole[rows, x] = np.where(usable, entry, whole[rows, x])
            cost[rows, x] = np.where(usable, keyed(usable, new, scale), cost[rows, x])
    return frames, costs, incs, flags


@dataclass(eq=False)
class _Group:
    """The greedies of a packet's channels of one frame count ``n``, as (C, n - 2) rows."""

    channels: list[ChannelFrames]
    n: int
    frames: np.ndarray
    costs: np.ndarray
    errors: np.ndarray  # (C, n - 1)
    last: np.ndarray
    bits: np.ndarray  # (C,)
    drops: _DropTerms | None  # with early drops


@dataclass(frozen=True, eq=False)
class _Packet:
    """One packet's input to the greedies: its channels, size model, weights and, for a
    :class:`CountedSize` model, its count tables."""

    channels: Sequence[ChannelFrames]
    size_bits: SizeBits
    weights: Mapping[int, float]
    tables: Tables | None


_BATCH = 16  # packets whose greedies run together (bounds the stacked band memory)


def _greedies(
    packets: Sequence[_Packet], window: int, early_drops: bool = False
) -> list[tuple[dict[int, _Greedy], list[_Group]]]:
    """Every channel's own greedy, for several packets at once: channels of one frame count
    go through one :func:`_lockstep` whatever their packet (its cost is per step, and
    rows never interact), then each packet gets its own rows back."""
    bands = [LazyBands(p.channels, window) for p in packets]
    bits = [{c.id: _frame_bits(c, p.size_bits, p.tables) for c in p.channels} for p in packets]
    by_n: list[dict[int, list[ChannelFrames]]] = []
    for p in packets:
        mine: dict[int, list[ChannelFrames]] = {}
        for c in p.channels:
            mine.setdefault(c.n, []).append(c)
        by_n.append(mine)
    drops: dict[tuple[int, int], _DropTerms] = {}  # (packet, n) -> its rows' drop terms
    if early_drops:
        for i, mine in enumerate(by_n):
            for n, group in mine.items():
                drops[i, n] = _drop_terms(group, packets[i], bits[i])
    steps: dict[tuple[int, int], tuple[np.ndarray, ...]] = {}  # (packet, n) -> its rows
    for n in sorted({n for mine in by_n for n in mine if n > 2}):
        parts = [(i, mine[n]) for i, mine in enumerate(by_n) if n in mine]
        scale = np.array(
            [
                packets[i].weights[c.id] / bits[i][c.id] if bits[i][c.id] > 0 else 0.0
                for i, group in parts
                for c in group
            ]
        )
        stacked = None
        if early_drops:
            stacked = _DropTerms(
                n,
                *(
                    np.concatenate(x)
                    for x in zip(*(drops[i, n].columns() for i, _ in parts), strict=True)
                ),
            )
        out = _lockstep(span_stack([(bands[i], group) for i, group in parts]), scale, stacked)
        start = 0
        for i, group in parts:
            steps[i, n] = tuple(x[start : start + len(group)] for x in out)
            start += len(group)
    return [
        _packet_greedies(mine, bits[i], steps, i, {n: drops[i, n] for n in mine} if drops else {})
        for i, mine in enumerate(by_n)
    ]


def _drop_terms(
    group: Sequence[ChannelFrames], packet: _Packet, bits: Mapping[int, int]
) -> _DropTerms:
    """The :class:`_DropTerms` of a packet's channels of one frame count."""
    edge = [_edge_bits(c, packet.size_bits, packet.tables) for c in group]
    return _DropTerms(
        group[0].n,
        _hold_sums(group),
        np.array(edge, dtype=np.int64),
        np.array([packet.weights[c.id] for c in group], dtype=np.float64),
        np.array([bits[c.id] for c in group], dtype=np.int64),
    )


def _packet_greedies(
    by_n: dict[int, list[ChannelFrames]],
    bits: dict[int, int],
    steps: dict[tuple[int, int], tuple[np.ndarray, ...]],
    packet: int,
    drops: Mapping[int, _DropTerms],
) -> tuple[dict[int, _Greedy], list[_Group]]:
    out = {}
    groups = []
    for n, group in by_n.items():
        if n > 2:
            frames, costs, incs, flags = steps[packet, n]
        else:
            frames = np.zeros((len(group), 0), dtype=np.intp)
            costs = incs = np.zeros((len(group), 0))
            flags = np.zeros((len(group), 0), dtype=bool)
        errors = np.concatenate([np.zeros((len(group), 1)), np.cumsum(incs, axis=1)], axis=1)
        group_bits = np.array([bits[c.id] for c in group], dtype=np.int64)
        last = (flags | (group_bits <= 0)[:, None]).astype(np.int64)
        frames = frames.astype(np.int64)
        groups.append(_Group(group, n, frames, costs, errors, last, group_bits, drops.get(n)))
        for row, c in enumerate(group):
            out[c.id] = _Greedy(
                c.id,
                n,
                frames[row],
                costs[row],
                errors[row],
                last[row],
                bits[c.id],
                np.full(n, _NEVER, dtype=np.int64),
            )
    return out, groups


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
    (:func:`_lockstep`) merged by the key of each channel's next candidate
    (:func:`_merge`)."""
    packet = _Packet(channels, size_bits, weights, _count_tables(channels, size_bits))
    ((greedies, groups),) = _greedies([packet], window, early_drops)
    return _ranks(packet, greedies, groups, early_drops)


def _ranks(
    packet: _Packet, greedies: dict[int, _Greedy], groups: list[_Group], early_drops: bool
) -> dict[int, _Greedy]:
    """The merge of one packet's greedies (:func:`_merge`), written into them."""
    if not packet.channels:
        return greedies
    keys = [_group_keys(g, _drop_costs(g) if early_drops else None) for g in groups]
    flag, cost, cid, index, step, lengths = (
        np.concatenate(parts) for parts in zip(*keys, strict=True)
    )
    ranks = _merge(flag, cost, cid, index, step, lengths)
    # Each channel's keys are one run, a drop (frame n) only its last: a slice per channel.
    ids = [c.id for g in groups for c in g.channels]
    start = 0
    for c, end in zip(ids, np.cumsum(lengths).tolist(), strict=True):
        if end > start:
            g = greedies[c]
            frames, steps = index[start:end], ranks[start:end]
            if frames[-1] == g.n:
                g.dropped = int(steps[-1])
                frames, steps = frames[:-1], steps[:-1]
            g.rank[frames] = steps
        start = end
    return greedies


Keys = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _group_keys(group: _Group, drops: tuple[np.ndarray, np.ndarray] | None) -> Keys:
    """The keys ``(saves nothing, cost, channel id, frame, step)`` each channel of
    ``group`` offers the merge, in its order, channel after channel, and how many each
    offers: the next frame removal, or (with ``drops``) dropping the channel when that
    key is lower (frame ``n`` then; the channel's keys end there)."""
    count, removals = group.frames.shape
    ids = np.array([c.id for c in group.channels], dtype=np.int64)
    step = np.broadcast_to(np.arange(removals + 1, dtype=np.int64), (count, removals + 1))
    if drops is None:
        flag, cost, index = group.last, group.costs, group.frames
        valid = np.ones((count, removals), dtype=bool)
        step = step[:, :removals]
    else:
        drop_flag, drop_cost = drops
        head_flag, head_cost = drop_flag[:, :removals], drop_cost[:, :removals]
        frame_first = (group.last < head_flag) | (
            (group.last == head_flag) & (group.costs <= head_cost)
        )
        stop = np.full(count, removals, dtype=np.int64)
        if removals:
            stop = np.where(frame_first.all(axis=1), removals, np.argmin(frame_first, axis=1))
        is_frame = step < stop[:, None]
        pad = lambda x: np.concatenate([x, np.zeros((count, 1), dtype=x.dtype)], axis=1)  # noqa: E731
        flag = np.where(is_frame, pad(group.last), drop_flag)
        cost = np.where(is_frame, pad(group.costs), drop_cost)
        index = np.where(is_frame, pad(group.frames), group.n)
        valid = step <= stop[:, None]
    ids_2d = np.broadcast_to(ids[:, None], valid.shape)
    return (
        flag[valid],
        cost[valid],
        ids_2d[valid],
        index[valid],
        step[valid],
        valid.sum(axis=1),
    )


def _merge(
    flag: np.ndarray,
    cost: np.ndarray,
    cid: np.ndarray,
    index: np.ndarray,
    step: np.ndarray,
    lengths: np.ndarray,
) -> np.ndarray:
    """The step of the packet's greedy at which each key is taken, when every channel
    offers its keys in its own order (consecutive runs of ``lengths``) and the lowest
    offered key always goes next (a heap over each channel's next key).

    A key waits for every earlier key of its channel, so it is taken right after the
    highest of them and itself: the merge is a sort by that running maximum (unique
    across channels, as keys carry the channel id), then by step."""
    order = np.lexsort((step, index, cid, cost, flag))
    total = len(order)
    rank = np.empty(total, dtype=np.int64)
    rank[order] = np.arange(total)
    run = np.repeat(np.arange(len(lengths), dtype=np.int64), lengths) * total
    highest = np.maximum.accumulate(rank + run) - run
    taken = np.empty(total, dtype=np.int64)
    taken[np.lexsort((step, highest))] = np.arange(total)
    return taken


def _drop_costs(group: _Group) -> tuple[np.ndarray, np.ndarray]:
    """Each channel's drop candidate (saves nothing, cost) after 0, 1, ... removals
    (C, n - 1) (:meth:`_DropTerms.keys`)."""
    assert group.drops is not None
    return group.drops.keys(group.errors, np.arange(group.errors.shape[1])[None, :])


def _hold_sums(channels: Sequence[ChannelFrames]) -> np.ndarray:
    """:func:`~vrmltools.shcm.adapters.hold_errors` summed, per channel of one frame
    count; the channels of one kind and width stacked (row by row, so the same values)."""
    out = np.zeros(len(channels))
    kinds: dict[tuple[str, int], list[int]] = {}
    for i, c in enumerate(channels):
        kinds.setdefault((c.kind, c.width), []).append(i)
    for (kind, _), rows in kinds.items():
        values = np.stack([channels[i].values for i in rows])  # (rows, n, width)
        if kind == "rotation":
            q = quaternions(values.reshape(-1, 4)).reshape(values.shape)
            errors = rotation_error((q @ q[:, 0, :, None])[..., 0])
        else:
            errors = vector_distance(values - values[:, :1])
        out[rows] = errors.sum(axis=1)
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
    return next(rd_plans([(channels, size_bits, weights)], dynamic, early_drops, window))


RdInput = tuple[Sequence[ChannelFrames], SizeBits, Mapping[int, float] | None]


def rd_plans(
    packets: Sequence[RdInput],
    dynamic: bool = False,
    early_drops: bool = False,
    window: int = WINDOW,
) -> Iterator[Plan]:
    """:func:`rd_plan` of each ``(channels, size_bits, weights)`` packet, in order; the
    same plans, the channels' greedies of a few packets run together (:func:`_greedies`)."""
    for start in range(0, len(packets), _BATCH):
        batch = [_packet(*p) for p in packets[start : start + _BATCH]]
        planned = _greedies(batch, window, early_drops)
        for packet, (greedies, groups) in zip(batch, planned, strict=True):
            yield _plan(packet, _ranks(packet, greedies, groups, early_drops), dynamic, early_drops)


def _packet(
    channels: Sequence[ChannelFrames], size_bits: SizeBits, weights: Mapping[int, float] | None
) -> _Packet:
    check_packet(channels)
    w = {c.id: 1.0 for c in channels} if weights is None else dict(weights)
    bad = [c.id for c in channels if not (np.isfinite(w.get(c.id, np.nan)) and w[c.id] >= 0)]
    if bad:
        raise ValueError(f"channels {bad} need a finite weight >= 0")
    return _Packet(channels, size_bits, w, _count_tables(channels, size_bits))


def _plan(packet: _Packet, states: dict[int, _Greedy], dynamic: bool, early_drops: bool) -> Plan:
    channels, size_bits, w, tables = (
        packet.channels,
        packet.size_bits,
        packet.weights,
        packet.tables,
    )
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
    sizes = None
    if tables is not None:
        assert isinstance(size_bits, CountedSize)
        sizes = _state_sizes(channels, states, drop_at, last, tables, size_bits.empty_bits())
    return Plan(channels, last, state, size_bits, sizes)


def _state_sizes(
    channels: Sequence[ChannelFrames],
    states: Mapping[int, _Greedy],
    drop_at: Mapping[int, int],
    last: int,
    tables: Tables,
    empty: int,
) -> np.ndarray:
    """The size of every state ``0 .. last`` at once: state ``k`` holds the steps ranked
    below ``k``, and each step changes one channel's bits by a known amount (a removal
    from ``m`` to ``m - 1`` kept frames, or a drop of its remaining ones)."""
    change = np.zeros(last + 1, dtype=np.int64)
    total = empty
    for c in channels:
        g, bits = states[c.id], tables[c.id]
        ranks = np.sort(g.rank[g.rank != _NEVER])
        kept = c.n - np.arange(len(ranks) + 1)  # after 0, 1, ... removals
        total += int(bits[c.n])
        change[ranks] = bits[kept[1:]] - bits[kept[:-1]]
        if drop_at[c.id] < last:
            change[drop_at[c.id]] = -bits[kept[-1]]
    return total + np.concatenate([[0], np.cumsum(change[:last])])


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
