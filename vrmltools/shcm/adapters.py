"""Per-kind interpolation and distance: the adapters the culling methods share.

Interpolation is what a VRML player does between two kept frames: linear for vectors and
scalars (PositionInterpolator, ColorInterpolator, ...), shortest-arc slerp for rotations
(OrientationInterpolator).  Distances are in units a person sees:

* rotation: ``2 sin(θ/2)`` for a rotation error ``θ`` — how far a point at unit distance
  from the joint moves, so multiplying by the length of the chain below the joint gives
  the world-space displacement of its far end;
* vector: the largest Euclidean error of any 3-vector in it (a position, a colour, each
  point of a Coordinate) when the width is a multiple of 3, else the Euclidean norm;
* scalar: the absolute error.

The span table ``S[a, b]`` is the summed error at the frames strictly between ``a`` and
``b`` when only ``a`` and ``b`` are kept; the cost of a removal follows from three of its
entries, so greedy culling never re-interpolates.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vrmltools.shcm.types import ChannelFrames

_CELLS = 1 << 21  # largest (a, b, t, width) block computed at once
_TINY_ANGLE = 1e-12


def quaternions(rotations: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(w, x, y, z)`` of SFRotations; a zero axis is the identity."""
    r = np.asarray(rotations, dtype=np.float64)
    x, y, z = r[:, 0], r[:, 1], r[:, 2]
    norm = np.sqrt(x * x + y * y + z * z)  # np.linalg.norm's sum, in its order
    turned = norm > 0
    half = np.where(turned, r[:, 3], 0.0) / 2
    sin, divisor = np.sin(half), np.where(turned, norm, 1.0)
    out = np.empty((r.shape[0], 4))
    out[:, 0] = np.cos(half)
    for k in range(3):  # a column at a time: (n,) passes, not (n, 3) ones and a concatenate
        out[:, k + 1] = sin * np.where(turned, r[:, k] / divisor, 0.0)
    return out


def vector_distance(diff: np.ndarray) -> np.ndarray:
    """The distance of value differences (..., width), by the rule in the module notes."""
    width = diff.shape[-1]
    if width % 3 == 0 and width > 3:
        return _norms(diff.reshape(*diff.shape[:-1], width // 3, 3)).max(-1)
    return _norms(diff)


def _norms(x: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(x, axis=-1)`` of real ``x``, the same operations without its
    argument checks (span sums ask for a few hundred small arrays per packet)."""
    return np.sqrt(np.add.reduce(x * x, axis=-1))


def _arcs(ab: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per pair of quaternions with dot product ``ab``: the shortest-arc sign, ``cos Ω``,
    ``Ω`` and ``1 / sin Ω`` (0 where the two are equal to ~1e-12, where slerp is lerp)."""
    sign = np.where(ab < 0, -1.0, 1.0)
    cos = np.minimum(np.abs(ab), 1.0)
    omega = np.arccos(cos)
    sin = np.sin(omega)
    inv_sin = np.where(sin > _TINY_ANGLE, 1.0 / np.where(sin > _TINY_ANGLE, sin, 1.0), 0.0)
    return sign, cos, omega, inv_sin


def _arc_dots(arcs: tuple[np.ndarray, ...], at: np.ndarray, bt: np.ndarray, u: np.ndarray):
    """``<slerp(q_a, q_b, u), q_t>`` from the pair's arc and two Gram entries, using
    ``sin((1-u)Ω) / sin Ω = cos uΩ - cos Ω sin uΩ / sin Ω`` (one sine, one cosine)."""
    sign, cos, omega, inv_sin = arcs
    su, cu = np.sin(u * omega), np.cos(u * omega)
    lerp = inv_sin == 0
    wa = np.where(lerp, 1 - u, cu - cos * su * inv_sin)
    wb = np.where(lerp, u, su * inv_sin)
    return wa * at + wb * sign * bt


def _slerp_dots(ab: np.ndarray, at: np.ndarray, bt: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``<slerp(q_a, q_b, u), q_t>`` from Gram entries only (shortest arc)."""
    return _arc_dots(_arcs(ab), at, bt, u)


def rotation_error(dot: np.ndarray) -> np.ndarray:
    """``2 sin(θ/2)`` of the rotation between two unit quaternions with dot product ``dot``."""
    return 2.0 * np.sqrt(np.maximum(0.0, 1.0 - dot * dot))


WINDOW = 64  # longest gap (in frames) the span tables cover; longer gaps are a fallback


@dataclass(frozen=True, eq=False)
class _Triples:
    """Every ``(a, b, t)`` with ``a < t < b < n`` and ``b - a <= window``, in (a, b, t)
    order, so each pair's triples are contiguous (summed with one ``reduceat``)."""

    a: np.ndarray
    b: np.ndarray
    t: np.ndarray

    @staticmethod
    @functools.lru_cache(maxsize=64)  # every packet of a stream asks for the same ones
    def of(n: int, window: int) -> _Triples:
        rows = []
        for a in range(n):
            b = np.arange(a + 2, min(n, a + window + 1))
            lengths = b - a - 1
            rows.append((np.full(lengths.sum(), a), np.repeat(b, lengths), _ramps(a, lengths)))
        a_, b_, t_ = (np.concatenate([r[k] for r in rows]).astype(np.intp) for k in range(3))
        for shared in (a_, b_, t_):
            shared.setflags(write=False)  # cached: one copy serves every packet
        return _Triples(a_, b_, t_)

    def chunks(self, depth: int) -> list[tuple[int, int]]:
        """Slices of whole pairs, each about ``_CELLS / depth`` triples (at least a pair),
        so a pass over wide values (a Coordinate of thousands of points) stays bounded."""
        if not len(self.a):
            return []
        a, b = self.a, self.b
        starts = np.flatnonzero(np.r_[True, (a[1:] != a[:-1]) | (b[1:] != b[:-1])])
        size = max(1, _CELLS // max(1, depth))
        ends = np.r_[starts[1:], len(a)]  # where each pair's triples end
        out, lo = [], 0
        while lo < len(a):
            within = int(np.searchsorted(ends, lo + size, side="right")) - 1
            first = int(np.searchsorted(ends, lo, side="right"))  # at least one pair
            hi = int(ends[max(within, first)])
            out.append((lo, hi))
            lo = hi
        return out


def _ramps(a: int, lengths: np.ndarray) -> np.ndarray:
    """``a+1 .. a+L`` for each length ``L``, concatenated."""
    if not len(lengths):
        return np.zeros(0, dtype=np.intp)
    starts = np.repeat(np.cumsum(lengths) - lengths, lengths)
    return a + 1 + np.arange(lengths.sum()) - starts


def _pair_sums(errors: np.ndarray, a: np.ndarray, b: np.ndarray, n: int, w: int) -> np.ndarray:
    """Errors (C, T) of contiguous (a, b) runs summed into bands (C, n * (w + 1))."""
    out = np.zeros((errors.shape[0], n * (w + 1)))
    if not len(a):
        return out
    starts = np.flatnonzero(np.r_[True, (a[1:] != a[:-1]) | (b[1:] != b[:-1])])
    out[:, a[starts] * (w + 1) + (b - a)[starts]] = np.add.reduceat(errors, starts, axis=1)
    return out


def _gram_band(q: np.ndarray, w: int) -> np.ndarray:
    """``G[c, a, d] = <q_a, q_(a+d)>`` for ``d = 0 .. w`` (0 past the end), (C, n, w + 1)."""
    count, n, _ = q.shape
    out = np.zeros((count, n, w + 1))
    for d in range(w + 1):
        out[:, : n - d, d] = np.einsum("cik,cik->ci", q[:, : n - d], q[:, d:])
    return out


def _rotation_errors(
    gram: np.ndarray, u: np.ndarray, a: np.ndarray, b: np.ndarray, t: np.ndarray
) -> np.ndarray:
    """``2 sin(θ/2)`` at frames ``t`` slerped between ``a`` and ``b``, from the Gram band
    (C, n, w + 1): ``<slerp, q_t> = cos(uΩ) G_at + sin(uΩ) (s G_bt - cos Ω G_at) / sin Ω``,
    the pair terms computed per pair and gathered per triple."""
    count, n, w1 = gram.shape
    sign, cos, omega, inv_sin = _arcs(gram)
    flat = gram.reshape(count, n * w1)
    ab, at, tb = a * w1 + (b - a), a * w1 + (t - a), t * w1 + (b - t)
    pair = lambda x: x.reshape(count, n * w1)[:, ab]  # noqa: E731
    g_at, g_bt = flat[:, at], flat[:, tb]
    x = u * pair(omega)
    dot = np.cos(x) * g_at + np.sin(x) * (pair(sign * inv_sin) * g_bt - pair(cos * inv_sin) * g_at)
    return rotation_error(dot)


def span_error_bands(
    channels: Sequence[ChannelFrames], window: int = WINDOW
) -> dict[int, np.ndarray]:
    """Span tables as bands: ``B[a, d] = S[a, a + d]`` for gaps ``d <= window`` (``inf``
    past the last frame), (n, window + 1) per channel; channels of the same kind, frame
    count and width are computed together (one numpy pass each)."""
    if window < 2:
        raise ValueError("the span window must be at least 2 frames")
    groups: dict[tuple[str, int, int], list[ChannelFrames]] = {}
    for c in channels:
        groups.setdefault((c.kind, c.n, c.width), []).append(c)
    out: dict[int, np.ndarray] = {}
    for (kind, n, width), group in groups.items():
        w = min(window, max(n - 1, 2))
        triples = _Triples.of(n, w)
        depth = 4 if kind == "rotation" else width
        per = max(1, _CELLS // max(1, len(triples.a) * depth))  # channels per pass
        past_end = np.arange(n)[:, None] + np.arange(w + 1)[None, :] >= n
        for start in range(0, len(group), per):
            part = group[start : start + per]
            bands = _group_bands(kind, part, triples, n, w, depth)
            for c, band in zip(part, bands, strict=True):
                out[c.id] = np.where(past_end, np.inf, band.reshape(n, w + 1))
    return out


def _group_bands(
    kind: str, part: Sequence[ChannelFrames], triples: _Triples, n: int, w: int, depth: int
) -> np.ndarray:
    """Span bands (C, n * (w + 1)) of channels of one kind, frame count and width."""
    times = np.stack([c.times for c in part])
    if np.all(times == times[:1]):
        times = times[:1]  # the usual case: one time line for the whole packet
    values = np.stack([c.values for c in part])
    gram = None
    if kind == "rotation":
        gram = _gram_band(quaternions(values.reshape(-1, 4)).reshape(values.shape), w)
    sums = np.zeros((len(part), n * (w + 1)))
    for lo, hi in triples.chunks(depth * len(part)):
        a, b, t = triples.a[lo:hi], triples.b[lo:hi], triples.t[lo:hi]
        ta = times[:, a]
        span = times[:, b] - ta
        u = np.where(span > 0, (times[:, t] - ta) / np.where(span > 0, span, 1.0), 0.0)
        if gram is not None:
            errors = _rotation_errors(gram, u, a, b, t)
        else:
            interp = values[:, a] * (1 - u)[..., None] + values[:, b] * u[..., None]
            errors = vector_distance(interp - values[:, t])
        sums += _pair_sums(np.broadcast_to(errors, (len(part), len(a))), a, b, n, w)
    return sums


def span_error_sums(channel: ChannelFrames) -> np.ndarray:
    """``S[a, b]``: summed error at frames ``a < t < b`` with only ``a`` and ``b`` kept
    (dense, every gap: for tests and small channels)."""
    n = channel.n
    band = span_error_bands([channel], max(2, n - 1))[channel.id]
    out = np.zeros((n, n))
    for d in range(min(n, band.shape[1])):
        idx = np.arange(n - d)
        out[idx, idx + d] = band[idx, d]
    return out


def _segments(channel: ChannelFrames, kept: np.ndarray) -> tuple[np.ndarray, ...]:
    """For every original frame: the kept frames before and after it and its fraction."""
    idx = np.arange(channel.n)
    seg = np.clip(np.searchsorted(kept, idx, side="right") - 1, 0, max(0, len(kept) - 2))
    a, b = kept[seg], kept[np.minimum(seg + 1, len(kept) - 1)]
    t = channel.times
    span = t[b] - t[a]
    u = np.where(span > 0, (t - t[a]) / np.where(span > 0, span, 1.0), 0.0)
    return a, b, np.where(idx == b, 1.0, u)  # a kept frame is exact, even after a step


def frame_errors(channel: ChannelFrames, kept: Sequence[int]) -> np.ndarray:
    """The error at every original frame when only ``kept`` (sorted, with both edges) is
    sent and the player interpolates between kept frames."""
    kept_a = np.asarray(kept, dtype=np.intp)
    idx = np.arange(channel.n)
    a, b, u = _segments(channel, kept_a)
    if channel.kind == "rotation":
        q = quaternions(channel.values)
        dot = lambda x, y: np.einsum("ij,ij->i", q[x], q[y])  # noqa: E731
        return rotation_error(_slerp_dots(dot(a, b), dot(a, idx), dot(b, idx), u))
    v = channel.values
    return vector_distance(v[a] * (1 - u)[:, None] + v[b] * u[:, None] - v)


def reconstruct(channel: ChannelFrames, kept: Sequence[int]) -> np.ndarray:
    """The values (n, width) a player shows at every original frame time when only ``kept``
    is sent: linear between kept vectors and scalars, shortest-arc slerp between kept
    rotations (returned as unit quaternions ``(w, x, y, z)``, (n, 4), for rotations)."""
    kept_a = np.asarray(kept, dtype=np.intp)
    a, b, u = _segments(channel, kept_a)
    if channel.kind == "rotation":
        q = quaternions(channel.values)
        qa, qb = q[a], q[b]
        ab = np.einsum("ij,ij->i", qa, qb)
        sign, cos, omega, inv_sin = _arcs(ab)
        su, cu = np.sin(u * omega), np.cos(u * omega)
        lerp = inv_sin == 0
        wa = np.where(lerp, 1 - u, cu - cos * su * inv_sin)[:, None]
        wb = np.where(lerp, u, su * inv_sin)[:, None]
        out = wa * qa + wb * sign[:, None] * qb
        return out / np.linalg.norm(out, axis=1, keepdims=True)
    v = channel.values
    return v[a] * (1 - u)[:, None] + v[b] * u[:, None]


def hold_errors(channel: ChannelFrames) -> np.ndarray:
    """The error at every frame if the channel is not sent and the player holds its value
    at the packet start (the previous packet's last edge frame, the same value)."""
    if channel.kind == "rotation":
        q = quaternions(channel.values)
        return rotation_error(q @ q[0])
    return vector_distance(channel.values - channel.values[:1])


def stacked_hold_errors(
    values: np.ndarray, rotation: bool, rotations: np.ndarray | None = None
) -> np.ndarray:
    """:func:`hold_errors` of channels of one kind, frame count and width stacked,
    ``values`` (C, n, width) to (C, n), the same values row by row; ``rotations`` their
    quaternions (C, n, 4) when known."""
    if rotation:
        q = (
            quaternions(values.reshape(-1, 4)).reshape(values.shape)
            if rotations is None
            else rotations
        )
        return rotation_error((q @ q[:, 0, :, None])[..., 0])
    return vector_distance(values - values[:, :1])


class _Stacked:
    """What the span entries of channels of one kind, frame count and width are computed
    from, stacked (local rows) and flat so that an entry's frames are gathered by one
    index each: times, values and, for rotations, their quaternions."""

    def __init__(self, kind: str, channels: Sequence[ChannelFrames]) -> None:
        self.rotation = kind == "rotation"
        self.n = channels[0].n
        self.times = np.concatenate([c.times for c in channels])  # (rows * n,)
        self.values = np.concatenate([c.values for c in channels])  # (rows * n, width)
        self.quaternions = np.zeros((0, 4))
        self._holds: np.ndarray | None = None
        if self.rotation:
            self.quaternions = quaternions(self.values)  # (rows * n, 4)

    def holds(self) -> np.ndarray:
        """:func:`hold_errors` summed, per row (the same values, row by row)."""
        if self._holds is None:
            rows = len(self.times) // self.n
            q = self.quaternions.reshape(rows, self.n, 4) if self.rotation else None
            values = self.values.reshape(rows, self.n, -1)
            self._holds = stacked_hold_errors(values, self.rotation, q).sum(axis=1)
        return self._holds

    def sums(self, r: np.ndarray, a: np.ndarray, d: np.ndarray) -> np.ndarray:
        """:func:`_group_bands`' sums for pairs ``(a, a + d)``, ``d >= 2``, of local rows
        ``r``: the same element-wise operations on the same values (a pair's own terms
        computed once per pair, the Gram entries it reads made by :func:`_gram_dots`),
        each pair summed alone by ``reduceat`` (its sum depends only on the pair's own
        errors).  Rows of values are gathered by ``take``, several times faster than
        indexing for rows this short."""
        lengths = d - 1
        starts = np.cumsum(lengths) - lengths
        pair = np.repeat(np.arange(len(r)), lengths)  # each frame's pair
        step = np.arange(len(pair))  # frame t = a + k of its pair: k = step - start + 1
        first = r * self.n + a  # flat frame a
        times = self.times
        ta = times[first]
        span = times[first + d] - ta
        ft = (first + 1 - starts)[pair] + step  # flat frame t
        if (span > 0).all():  # the usual case: the same values as the where below
            u = (times[ft] - ta[pair]) / span[pair]
        else:
            safe = np.where(span > 0, span, 1.0)
            u = np.where((span > 0)[pair], (times[ft] - ta[pair]) / safe[pair], 0.0)
        if self.rotation:
            q = self.quaternions
            qa, qb, qt = (q.take(f, axis=0) for f in (first, first + d, ft))
            sign, cos, omega, inv_sin = _arcs(_gram_dots(qa, qb))
            along_b, along_a = sign * inv_sin, cos * inv_sin
            x = u * omega[pair]
            g_at = _gram_dots(qa.take(pair, axis=0), qt)
            g_bt = _gram_dots(qt, qb.take(pair, axis=0))
            along = along_b[pair] * g_bt - along_a[pair] * g_at
            errors = rotation_error(np.cos(x) * g_at + np.sin(x) * along)
        else:
            v = self.values
            fa = first[pair]
            interp = (
                v.take(fa, axis=0) * (1 - u)[..., None]
                + v.take(fa + d[pair], axis=0) * u[..., None]
            )
            errors = vector_distance(interp - v.take(ft, axis=0))
        return np.add.reduceat(errors, starts)


def _gram_dots(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``<x_i, y_i>`` of quaternions (m, 4): the Gram entries of :func:`_gram_band`, by its
    einsum over the same contiguous 4 components (the same values), only where read."""
    return np.einsum("ik,ik->i", x, y)


class SpanStack:
    """The span entries ``S[a, a + gap]`` of channels of one frame count (rows), computed
    when asked (:meth:`sums`): a greedy reads each entry at most once, a few percent of
    the band, and an entry costs an interpolation per frame it spans (a sine and a cosine
    for a rotation).  Each entry has exactly the value :func:`span_error_bands` gives it."""

    def __init__(
        self,
        shape: tuple[int, int, int],
        stacks: Sequence[_Stacked],
        category: np.ndarray,
        local: np.ndarray,
    ) -> None:
        self.shape = shape  # as the bands (C, n, w + 1) it reads from
        self._stacks = stacks
        self._category = category  # each row's stack
        self._local = local  # and its row there

    def sums(self, rows: np.ndarray, a: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """Entries at (rows, a, gap), ``2 <= gap <= w`` and ``a + gap < n``."""
        if len(self._stacks) == 1:
            return self._stacks[0].sums(self._local[rows], a, gap)
        out = np.empty(len(rows))
        category = self._category[rows]
        for number, stack in enumerate(self._stacks):
            mine = category == number
            if mine.any():
                out[mine] = stack.sums(self._local[rows[mine]], a[mine], gap[mine])
        return out


class LazyBands:
    """:func:`span_error_bands` of one or more packets (each a sequence of channels), their
    entries left for :class:`SpanStack` to compute on demand; the channels of one kind,
    frame count and width of every packet stacked once (one pass for all of them)."""

    def __init__(self, packets: Sequence[Sequence[ChannelFrames]], window: int = WINDOW) -> None:
        if window < 2:
            raise ValueError("the span window must be at least 2 frames")
        self._window = window
        members: dict[tuple[int, str, int], list[ChannelFrames]] = {}
        self._row: dict[tuple[int, int], tuple[tuple[int, str, int], int]] = {}
        for packet, channels in enumerate(packets):
            for c in channels:
                mine = members.setdefault((c.n, c.kind, c.width), [])
                self._row[packet, c.id] = ((c.n, c.kind, c.width), len(mine))
                mine.append(c)
        self._stacks = {key: _Stacked(key[1], group) for key, group in members.items()}

    def hold_sums(self, packet: int, channels: Sequence[ChannelFrames]) -> np.ndarray:
        """:func:`hold_errors` summed, for ``channels`` of packet ``packet``."""
        rows = [self._row[packet, c.id] for c in channels]
        return np.array([self._stacks[key].holds()[row] for key, row in rows])

    def stack(self, members: Sequence[tuple[int, ChannelFrames]]) -> SpanStack:
        """The span entries of ``(packet, channel)`` rows, all of one frame count ``n``, as
        one stack, rows in the order given: a greedy's cost is per step, not per row, so
        the packets of a stream share one."""
        n = members[0][1].n
        w = min(self._window, max(n - 1, 2))
        keys = [self._row[p, c.id] for p, c in members]
        names = sorted({key for key, _ in keys})
        category = np.array([names.index(key) for key, _ in keys], dtype=np.intp)
        local = np.array([row for _, row in keys], dtype=np.intp)
        return SpanStack(
            (len(members), n, w + 1), [self._stacks[k] for k in names], category, local
        )
