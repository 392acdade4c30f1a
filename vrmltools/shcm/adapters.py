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

from collections.abc import Sequence

import numpy as np

from vrmltools.shcm.types import ChannelFrames

_CELLS = 1 << 21  # largest (a, b, t, width) block computed at once
_TINY_ANGLE = 1e-12


def quaternions(rotations: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(w, x, y, z)`` of SFRotations; a zero axis is the identity."""
    r = np.asarray(rotations, dtype=np.float64)
    norm = np.linalg.norm(r[:, :3], axis=1, keepdims=True)
    axis = np.where(norm > 0, r[:, :3] / np.where(norm > 0, norm, 1.0), 0.0)
    angle = np.where(norm[:, 0] > 0, r[:, 3], 0.0)[:, None]
    return np.concatenate([np.cos(angle / 2), np.sin(angle / 2) * axis], axis=1)


def vector_distance(diff: np.ndarray) -> np.ndarray:
    """The distance of value differences (..., width), by the rule in the module notes."""
    width = diff.shape[-1]
    if width % 3 == 0 and width > 3:
        return np.linalg.norm(diff.reshape(*diff.shape[:-1], width // 3, 3), axis=-1).max(-1)
    return np.linalg.norm(diff, axis=-1)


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


def _triples(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every ``(a, b, t)`` with ``a < t < b < n``, as three index arrays."""
    i = np.arange(n)
    a, b, t = np.nonzero(
        (i[:, None, None] < i[None, None, :]) & (i[None, None, :] < i[None, :, None])
    )
    return a, b, t


def _triple_errors(
    kind: str, times: np.ndarray, values: np.ndarray, a: np.ndarray, b: np.ndarray, t: np.ndarray
) -> np.ndarray:
    """Errors (C, T) at frames ``t`` interpolated between ``a`` and ``b``, for C channels of
    one kind and frame count: ``times`` (C, n), ``values`` (C, n, width)."""
    ta = times[:, a]
    span = times[:, b] - ta
    u = np.where(span > 0, (times[:, t] - ta) / np.where(span > 0, span, 1.0), 0.0)
    if kind == "rotation":
        q = quaternions(values.reshape(-1, 4)).reshape(values.shape)
        gram = np.einsum("cik,cjk->cij", q, q)
        arcs = tuple(x[:, a, b] for x in _arcs(gram))  # per pair, then gathered per triple
        return rotation_error(_arc_dots(arcs, gram[:, a, t], gram[:, b, t], u))
    interp = values[:, a] * (1 - u)[..., None] + values[:, b] * u[..., None]
    return vector_distance(interp - values[:, t])


def span_error_tables(channels: Sequence[ChannelFrames]) -> dict[int, np.ndarray]:
    """:func:`span_error_sums` of many channels, computed together for channels of the
    same kind, frame count and width (one numpy pass each instead of one per channel)."""
    groups: dict[tuple[str, int, int], list[ChannelFrames]] = {}
    for c in channels:
        groups.setdefault((c.kind, c.n, c.width), []).append(c)
    out: dict[int, np.ndarray] = {}
    for (kind, n, width), group in groups.items():
        a, b, t = _triples(n)
        depth = 4 if kind == "rotation" else width
        cells = max(1, len(a) * depth)
        per = max(1, _CELLS // cells)  # channels per pass
        step = max(1, len(a)) if cells <= _CELLS else max(1, _CELLS // depth)  # triples per pass
        for start in range(0, len(group), per):
            part = group[start : start + per]
            times = np.stack([c.times for c in part])
            values = np.stack([c.values for c in part])
            sums = np.zeros((len(part), n * n))
            for s0 in range(0, len(a), step):
                cut = slice(s0, s0 + step)
                errors = _triple_errors(kind, times, values, a[cut], b[cut], t[cut])
                flat = np.arange(len(part))[:, None] * (n * n) + (a[cut] * n + b[cut])[None, :]
                sums += np.bincount(
                    flat.ravel(), weights=errors.ravel(), minlength=len(part) * n * n
                ).reshape(len(part), n * n)
            for c, table in zip(part, sums, strict=True):
                out[c.id] = table.reshape(n, n)
    return out


def span_error_sums(channel: ChannelFrames) -> np.ndarray:
    """``S[a, b]``: summed error at frames ``a < t < b`` with only ``a`` and ``b`` kept."""
    return span_error_tables([channel])[channel.id]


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
