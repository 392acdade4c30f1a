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


def _slerp_dots(ab: np.ndarray, at: np.ndarray, bt: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``<slerp(q_a, q_b, u), q_t>`` from Gram entries only (shortest arc, normalised)."""
    sign = np.where(ab < 0, -1.0, 1.0)
    cos = np.minimum(np.abs(ab), 1.0)
    omega = np.arccos(cos)
    sin = np.sin(omega)
    slerp = sin > _TINY_ANGLE
    safe = np.where(slerp, sin, 1.0)
    wa = np.where(slerp, np.sin((1 - u) * omega) / safe, 1 - u)
    wb = np.where(slerp, np.sin(u * omega) / safe, u)
    norm = np.sqrt(np.maximum(wa * wa + wb * wb + 2 * wa * wb * cos, _TINY_ANGLE))
    return (wa * at + wb * sign * bt) / norm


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
    channel: ChannelFrames, a: np.ndarray, b: np.ndarray, t: np.ndarray
) -> np.ndarray:
    """The error at frame ``t`` when it is interpolated between frames ``a`` and ``b``."""
    times = channel.times
    span = times[b] - times[a]
    u = np.where(span > 0, (times[t] - times[a]) / np.where(span > 0, span, 1.0), 0.0)
    if channel.kind == "rotation":
        q = quaternions(channel.values)
        gram = q @ q.T
        return rotation_error(_slerp_dots(gram[a, b], gram[a, t], gram[b, t], u))
    v = channel.values
    return vector_distance(v[a] * (1 - u)[:, None] + v[b] * u[:, None] - v[t])


def span_error_sums(channel: ChannelFrames) -> np.ndarray:
    """``S[a, b]``: summed error at frames ``a < t < b`` with only ``a`` and ``b`` kept."""
    n = channel.n
    a, b, t = _triples(n)
    out = np.zeros(n * n)
    step = max(1, _CELLS // (4 if channel.kind == "rotation" else channel.width))
    for s in range(0, len(a), step):
        cut = slice(s, s + step)
        errors = _triple_errors(channel, a[cut], b[cut], t[cut])
        out += np.bincount(a[cut] * n + b[cut], weights=errors, minlength=n * n)
    return out.reshape(n, n)


def frame_errors(channel: ChannelFrames, kept: Sequence[int]) -> np.ndarray:
    """The error at every original frame when only ``kept`` (sorted, with both edges) is
    sent and the player interpolates between kept frames."""
    kept_a = np.asarray(kept, dtype=np.intp)
    idx = np.arange(channel.n)
    seg = np.clip(np.searchsorted(kept_a, idx, side="right") - 1, 0, max(0, len(kept_a) - 2))
    a, b = kept_a[seg], kept_a[np.minimum(seg + 1, len(kept_a) - 1)]
    t = channel.times
    span = t[b] - t[a]
    u = np.where(span > 0, (t - t[a]) / np.where(span > 0, span, 1.0), 0.0)
    if channel.kind == "rotation":
        q = quaternions(channel.values)
        dot = lambda x, y: np.einsum("ij,ij->i", q[x], q[y])  # noqa: E731
        return rotation_error(_slerp_dots(dot(a, b), dot(a, idx), dot(b, idx), u))
    v = channel.values
    return vector_distance(v[a] * (1 - u)[:, None] + v[b] * u[:, None] - v)
