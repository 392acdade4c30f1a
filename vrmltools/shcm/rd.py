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

import math
from collections.abc import Collection, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from itertools import compress

import numpy as np

from vrmltools.shcm.adapters import (
    WINDOW,
    LazyBands,
    SpanStack,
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


def _unset() -> np.ndarray:
    """A :class:`_Group` array not computed yet."""
    return np.zeros((0, 0))


@dataclass(eq=False)
class _Ranked:
    """One channel's outcome of the merge: the step at which each frame goes (``rank``)
    and the step at which the channel is dropped (``dropped``); ``_NEVER`` when it does
    not happen."""

    rank: np.ndarray
    dropped: int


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


def _lockstep(spans: SpanStack) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each channel's own greedy, all channels of one frame count at once: at every step
    each channel removes the frame of least error increment (lowest index on ties) and its
    neighbours' increments are recomputed.  ``spans`` gives the rows' span entries
    (C, n, w + 1); returns, in removal order, the frames (C, n-2), their error increments
    (a removal's cost is its increment times the row's scale, :meth:`_Group.scale`), and
    flags for removals whose new gap is longer than the band (taken last, in index order,
    counted as no error).  The order is the increments', not the costs': a positive scale
    cannot change it, but rounding ``inc x scale`` can tie two increments, and the guard
    replans these greedies under other weights.  A row of scale 0 (weight 0, or frames
    that save no bits), whose costs are all 0, goes by its increments too.

    A frame's cost needs the entries of its two kept gaps and of the gap its removal
    opens; the first two are the segments so far (``seg[x]`` is ``S[x, next kept]``), so
    each neighbour of a removal asks for one new entry, and no entry is asked twice.
    Every row runs to its edge frames, early drops or not: where a row's drop goes before
    its next removal, the merge stops it (:func:`_group_keys`), but the guard keeps some
    channels to the last and needs the rest (on the paper scene the rows that stop early
    save about 1% of the lockstep's work)."""
    count, n, w1 = spans.shape
    rows = np.arange(count)

    # (C, n) state, flat: row r's frame x is at r * n + x
    base = rows * n
    prev = np.tile(np.arange(-1, n - 1), count)
    succ = np.tile(np.arange(1, n + 1), count)
    alive = np.zeros((count, n), dtype=bool)
    alive[:, 1:-1] = True
    seg = np.zeros(count * n)  # S[x, succ[x]] of kept x (no frame inside a gap of 1)
    whole = np.full((count, n), np.inf)  # S[prev[x], succ[x]] of interior x
    inner = np.arange(n - 2)
    whole[:, 1:-1] = spans.sums(
        np.repeat(rows, n - 2), np.tile(inner, count), np.full(count * (n - 2), 2)
    ).reshape(count, n - 2)
    inc = whole.copy()  # gaps of 2 and 1: nothing inside the kept ones
    frames = np.zeros((count, n - 2), dtype=np.intp)
    incs = np.zeros((count, n - 2))
    flags = np.zeros((count, n - 2), dtype=bool)
    # Each step changes the keys of two frames per row, so they are kept up to date rather
    # than recomputed from ``inc`` (inf for removed frames and unknown increments).
    key = np.where(alive & np.isfinite(inc), inc, np.inf)
    flat_key, flat_inc, flat_whole = key.reshape(-1), inc.reshape(-1), whole.reshape(-1)
    two_rows = np.concatenate([rows, rows])
    for k in range(n - 2):
        j = np.argmin(key, axis=1)
        at = base + j
        known = np.isfinite(flat_key[at])
        if not known.all():
            j = np.where(known, j, np.argmax(alive, axis=1))
            at = base + j
        frames[:, k], flags[:, k] = j, ~known
        incs[:, k] = np.where(known, flat_inc[at], 0.0)
        alive[rows, j] = False
        flat_key[at] = np.inf
        p, q = prev[at], succ[at]
        seg[base + p] = flat_whole[at]
        succ[base + p], prev[base + q] = q, p
        # the neighbours whose costs change: the interior ones
        ask = np.flatnonzero(np.concatenate([p > 0, q < n - 1]))
        row = two_rows[ask]
        x = np.concatenate([p, q])[ask]
        fx = base[row] + x
        before, after = prev[fx], succ[fx]
        gap = after - before
        span = np.full(len(ask), np.inf)  # out of band
        inside = gap < w1
        span[inside] = spans.sums(row[inside], before[inside], gap[inside])
        left, right = seg[base[row] + before], seg[fx]
        fine = np.isfinite(span) & np.isfinite(left) & np.isfinite(right)
        new = np.where(fine, np.where(fine, span, 0) - np.where(fine, left + right, 0), np.inf)
        flat_inc[fx], flat_whole[fx] = new, span
        flat_key[fx] = new  # inf where not fine
    return frames, incs, flags


@dataclass(eq=False)
class _Group:
    """A packet's channels of one frame count ``n`` as rows (C,): what their greedies
    need, their greedies (C, n - 2) in removal order (:func:`_lockstep`), and the
    outcome of the merge (:func:`_ranks`): ``rank`` (C, n) and ``dropped`` (C,)."""

    channels: list[ChannelFrames]
    n: int
    ids: np.ndarray  # (C,) channel ids
    weights: np.ndarray  # (C,)
    bits: np.ndarray  # (C,) one interior frame's bits under the caller's size model
    tables: np.ndarray | None  # (C, n + 1) bits by kept count, for a CountedSize
    drops: _DropTerms | None = None  # with early drops
    frames: np.ndarray = field(default_factory=_unset)
    incs: np.ndarray = field(default_factory=_unset)  # (C, n - 2) each removal's error
    errors: np.ndarray = field(
        default_factory=_unset
    )  # (C, n - 1) summed error after 0, 1, ... removals
    last: np.ndarray = field(default_factory=_unset)  # 1 for removals ordered after every other
    rank: np.ndarray = field(default_factory=_unset)
    dropped: np.ndarray = field(default_factory=_unset)

    def scale(self) -> np.ndarray:
        """Weight per bit of each row (0 when a frame saves no bits)."""
        saves = self.bits > 0
        return np.where(saves, self.weights / np.where(saves, self.bits, 1), 0.0)

    @property
    def costs(self) -> np.ndarray:
        """Each removal's key cost (C, n - 2): its increment times the row's scale."""
        return self.incs * self.scale()[:, None]

    def reweighted(self, weights: Mapping[int, float]) -> _Group:
        """The group with the rows' weights from ``weights``, each row's greedy as it was
        (a greedy does not depend on its row's weight; its costs follow the weight)."""
        new = np.array([weights[int(cid)] for cid in self.ids], dtype=np.float64)
        drops = None if self.drops is None else replace(self.drops, weight=new)
        return replace(self, weights=new, drops=drops, rank=_unset(), dropped=_unset())

    def take(self, steps: tuple[np.ndarray, ...]) -> None:
        """Keep the rows' greedies (:func:`_lockstep`'s frames, increments and flags)."""
        frames, incs, flags = steps
        count = len(self.channels)
        self.frames, self.incs = frames.astype(np.int64), incs
        self.errors = np.concatenate([np.zeros((count, 1)), np.cumsum(incs, axis=1)], axis=1)
        self.last = (flags | (self.bits <= 0)[:, None]).astype(np.int64)


@dataclass(frozen=True, eq=False)
class _Packet:
    """One packet's input to the greedies: its channels, size model, weights and, for a
    :class:`CountedSize` model, its count tables."""

    channels: Sequence[ChannelFrames]
    size_bits: SizeBits
    weights: Mapping[int, float]
    tables: Tables | None


_BATCH = 64  # most packets whose greedies run together (fewer, longer numpy passes)


def _greedies(packets: Sequence[_Packet], window: int, early_drops: bool) -> list[list[_Group]]:
    """Every channel's own greedy, for several packets at once: channels of one frame count
    go through one :func:`_lockstep` whatever their packet (its cost is per step, and
    rows never interact), then each packet gets its own rows back."""
    bands = LazyBands([p.channels for p in packets], window)
    groups = [_groups(p, early_drops, bands, i) for i, p in enumerate(packets)]
    for n in sorted({g.n for mine in groups for g in mine if g.n > 2}):
        parts = [(i, g) for i, mine in enumerate(groups) for g in mine if g.n == n]
        out = _lockstep(bands.stack([(i, c) for i, g in parts for c in g.channels]))
        start = 0
        for _, g in parts:
            g.take(tuple(x[start : start + len(g.channels)] for x in out))
            start += len(g.channels)
    for mine in groups:
        for g in mine:
            if g.n <= 2:
                count = len(g.channels)
                nothing = np.zeros((count, 0))
                g.take((nothing.astype(np.int64), nothing, nothing.astype(bool)))
    return groups


def _groups(packet: _Packet, early_drops: bool, bands: LazyBands, number: int) -> list[_Group]:
    """The packet's channels by frame count (in order of first appearance), with their
    weights, bits per frame and count tables (and drop terms with ``early_drops``;
    ``bands`` has their hold errors, the packet as its ``number``)."""
    by_n: dict[int, list[ChannelFrames]] = {}
    for c in packet.channels:
        by_n.setdefault(c.n, []).append(c)
    out = []
    for n, channels in by_n.items():
        ids = np.array([c.id for c in channels], dtype=np.int64)
        weights = np.array([packet.weights[c.id] for c in channels], dtype=np.float64)
        tables = None
        if packet.tables is None:
            bits = [bits_per_frame(c, packet.size_bits) for c in channels]
            edge = [channel_edge_bits(c, packet.size_bits) for c in channels]
            frame_bits, edge_bits = np.array(bits, dtype=np.int64), np.array(edge, dtype=np.int64)
        else:  # bits_per_frame and channel_edge_bits, from the tables
            tables = np.stack([packet.tables[c.id] for c in channels]).astype(np.int64)
            frame_bits = tables[:, n] - tables[:, n - 1] if n > 2 else np.zeros(len(ids), np.int64)
            edge_bits = tables[:, len(edges(n))]
        group = _Group(channels, n, ids, weights, frame_bits, tables)
        if early_drops:
            group.drops = _DropTerms(
                n, bands.hold_sums(number, channels), edge_bits, weights, frame_bits
            )
        out.append(group)
    return out


def removal_ranks(
    channels: Sequence[ChannelFrames],
    size_bits: SizeBits,
    weights: Mapping[int, float],
    early_drops: bool = False,
    window: int = WINDOW,
) -> dict[int, _Ranked]:
    """The greedy over the whole packet: every channel's frame removal steps (``rank``)
    and, with ``early_drops``, the step at which it is dropped (``dropped``).

    The cheapest candidate of the packet always goes next; as a channel's candidates change
    only through its own removals, that is each channel's own greedy order
    (:func:`_lockstep`) merged by the key of each channel's next candidate
    (:func:`_merge`)."""
    packet = _Packet(channels, size_bits, weights, _count_tables(channels, size_bits))
    (groups,) = _greedies([packet], window, early_drops)
    _ranks(groups, early_drops)
    return {
        int(cid): _Ranked(g.rank[row], int(g.dropped[row]))
        for g in groups
        for row, cid in enumerate(g.ids)
    }


def _ranks(groups: list[_Group], early_drops: bool, kept: frozenset[int] = frozenset()) -> None:
    """The merge of one packet's greedies (:func:`_merge`), written into its groups; the
    drops of the channels ``kept`` come after every other key."""
    if not groups:
        return
    keys = [_group_keys(g, _drop_costs(g, kept) if early_drops else None) for g in groups]
    flag, cost, cid, index, step, lengths = (
        np.concatenate(parts) for parts in zip(*keys, strict=True)
    )
    taken = _merge(flag, cost, cid, index, step, lengths)
    # Each channel's keys are one run, a drop (frame n) only its last.
    start = 0
    for g, (*_, mine) in zip(groups, keys, strict=True):
        end = start + int(mine.sum())
        ranks = np.full((len(g.channels), g.n + 1), _NEVER, dtype=np.int64)
        rows = np.repeat(np.arange(len(g.channels)), mine)
        ranks[rows, index[start:end]] = taken[start:end]
        g.rank, g.dropped = ranks[:, : g.n], ranks[:, g.n]
        start = end


Keys = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _group_keys(group: _Group, drops: tuple[np.ndarray, np.ndarray] | None) -> Keys:
    """The keys ``(saves nothing, cost, channel id, frame, step)`` each channel of
    ``group`` offers the merge, in its order, channel after channel, and how many each
    offers: the next frame removal, or (with ``drops``) dropping the channel when that
    key is lower (frame ``n`` then; the channel's keys end there)."""
    count, removals = group.frames.shape
    ids = group.ids
    step = np.broadcast_to(np.arange(removals + 1, dtype=np.int64), (count, removals + 1))
    costs = group.costs
    if drops is None:
        flag, cost, index = group.last, costs, group.frames
        valid = np.ones((count, removals), dtype=bool)
        step = step[:, :removals]
    else:
        drop_flag, drop_cost = drops
        head_flag, head_cost = drop_flag[:, :removals], drop_cost[:, :removals]
        frame_first = (group.last < head_flag) | ((group.last == head_flag) & (costs <= head_cost))
        stop = np.full(count, removals, dtype=np.int64)
        if removals:
            stop = np.where(frame_first.all(axis=1), removals, np.argmin(frame_first, axis=1))
        is_frame = step < stop[:, None]
        pad = lambda x: np.concatenate([x, np.zeros((count, 1), dtype=x.dtype)], axis=1)  # noqa: E731
        flag = np.where(is_frame, pad(group.last), drop_flag)
        cost = np.where(is_frame, pad(costs), drop_cost)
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
    total = len(cost)
    if not total:
        return np.zeros(0, dtype=np.int64)
    # (channel id, frame) is unique, so it ends the order: one integer key for both
    ident = (cid - cid.min()) * (int(index.max()) + 1) + index
    order = np.lexsort((ident, cost, flag))
    rank = np.empty(total, dtype=np.int64)
    rank[order] = np.arange(total)
    run = np.repeat(np.arange(len(lengths), dtype=np.int64), lengths) * total
    highest = np.maximum.accumulate(rank + run) - run
    taken = np.empty(total, dtype=np.int64)
    taken[np.argsort(highest * (int(step.max()) + 1) + step, kind="stable")] = np.arange(total)
    return taken


def _drop_costs(group: _Group, kept: frozenset[int] = frozenset()) -> tuple[np.ndarray, np.ndarray]:
    """Each channel's drop candidate (saves nothing, cost) after 0, 1, ... removals
    (C, n - 1) (:meth:`_DropTerms.keys`); a channel of ``kept`` is flagged after every
    other key, those that save nothing included."""
    assert group.drops is not None
    flag, cost = group.drops.keys(group.errors, np.arange(group.errors.shape[1])[None, :])
    if kept:
        rows = np.isin(group.ids, np.fromiter(kept, dtype=np.int64))
        flag = np.where(rows[:, None], _KEPT_LAST, flag)
    return flag, cost


_KEPT_LAST = 2  # a kept channel's drop flag: after the keys that save nothing (flag 1)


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
    for greedies in rd_greedies(packets, early_drops, window):
        yield greedies.plan(greedies.packet.weights, dynamic)


@dataclass(frozen=True, eq=False)
class Greedies:
    """One packet's channels' own greedies, kept to plan the packet under other weights
    (the guard's rounds): a channel's own greedy goes by its error increments, whatever
    its weight, and its weight scales every cost it offers, a frame's or its drop's, so
    only the merge across channels is done again."""

    packet: _Packet
    groups: list[_Group]
    early_drops: bool

    def plan(
        self, weights: Mapping[int, float], dynamic: bool = False, kept: Collection[int] = ()
    ) -> Plan:
        """The packet's :class:`Plan` under ``weights`` (channel id -> weight >= 0);
        the channels ``kept`` are dropped only when every other removal is not enough
        (with early drops), and remove frames as their own greedies go until then."""
        weights = _weights(self.packet.channels, weights)
        groups = [g.reweighted(weights) for g in self.groups]
        _ranks(groups, self.early_drops, frozenset(kept))
        packet = replace(self.packet, weights=weights)
        return _plan(packet, groups, dynamic, self.early_drops)


def rd_greedies(
    packets: Sequence[RdInput], early_drops: bool = False, window: int = WINDOW
) -> Iterator[Greedies]:
    """Each packet's :class:`Greedies` under its own weights, in order, the greedies of a
    few packets run together (:func:`_greedies`)."""
    for batch in _batches(packets):
        for packet, groups in zip(batch, _greedies(batch, window, early_drops), strict=True):
            yield Greedies(packet, groups, early_drops)


def _batches(packets: Sequence[RdInput]) -> Iterator[list[_Packet]]:
    """The packets in runs of at most ``_BATCH``."""
    for start in range(0, len(packets), _BATCH):
        yield [_packet(*p) for p in packets[start : start + _BATCH]]


def _packet(
    channels: Sequence[ChannelFrames], size_bits: SizeBits, weights: Mapping[int, float] | None
) -> _Packet:
    check_packet(channels)
    w = _weights(channels, {c.id: 1.0 for c in channels} if weights is None else weights)
    return _Packet(channels, size_bits, w, _count_tables(channels, size_bits))


def _weights(channels: Sequence[ChannelFrames], weights: Mapping[int, float]) -> dict[int, float]:
    """``weights`` as a dict, refused unless every channel has a finite weight >= 0."""
    w = dict(weights)  # math.isfinite: a plan checks its weights, and np's is 7x slower
    bad = [c.id for c in channels if not (math.isfinite(w.get(c.id, math.nan)) and w[c.id] >= 0)]
    if bad:
        raise ValueError(f"channels {bad} need a finite weight >= 0")
    return w


def _plan(packet: _Packet, groups: list[_Group], dynamic: bool, early_drops: bool) -> Plan:
    channels, size_bits, w = packet.channels, packet.size_bits, packet.weights
    if early_drops:
        steps = sum(int(np.count_nonzero(g.rank != _NEVER)) for g in groups)
        drop_at = [g.dropped for g in groups]
    else:
        steps = sum(len(g.channels) * max(0, g.n - 2) for g in groups)
        drop_keys = dynamic_weights(w, motion_amounts(channels)) if dynamic else w
        position = {cid: i for i, cid in enumerate(ordered_ids(drop_keys, channels))}
        drop_at = [steps + np.array([position[c.id] for c in g.channels]) for g in groups]
    ids = [c.id for c in channels]
    group_ids = [g.ids.tolist() for g in groups]
    in_order = [cid for mine in group_ids for cid in mine] == ids

    def state(k: int) -> CullResult:
        out: CullResult = {}
        for g, mine, at in zip(groups, group_ids, drop_at, strict=True):
            frames, edge = range(g.n), edges(g.n)
            rows = zip(mine, (g.rank >= k).tolist(), (at < k).tolist(), strict=True)
            for cid, kept, gone in rows:
                out[cid] = DROPPED if gone else (tuple(compress(frames, kept)) or edge)
        return out if in_order else {cid: out[cid] for cid in ids}

    last = steps + len(channels)

    sizes = None
    if packet.tables is not None:
        assert isinstance(size_bits, CountedSize)
        sizes = _state_sizes(groups, drop_at, last, size_bits.empty_bits())
    return Plan(channels, last, state, size_bits, sizes)


def _state_sizes(
    groups: Sequence[_Group], drop_at: Sequence[np.ndarray], last: int, empty: int
) -> np.ndarray:
    """The size of every state ``0 .. last`` at once: state ``k`` holds the steps ranked
    below ``k``, and each step changes one channel's bits by a known amount (a removal
    from ``m`` to ``m - 1`` kept frames, or a drop of its remaining ones)."""
    change = np.zeros(last + 1, dtype=np.int64)
    total = empty
    for g, at in zip(groups, drop_at, strict=True):
        bits, n = g.tables, g.n
        assert bits is not None
        total += int(bits[:, n].sum())
        ranks = np.sort(g.rank, axis=1)  # each row's removals in order, then _NEVER
        rows, m = np.nonzero(ranks != _NEVER)  # the m-th removal: n - m to n - m - 1 kept
        change[ranks[rows, m]] = bits[rows, n - m - 1] - bits[rows, n - m]
        kept = n - np.count_nonzero(ranks != _NEVER, axis=1)
        dropped = np.flatnonzero(at < last)
        change[at[dropped]] = -bits[dropped, kept[dropped]]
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
