"""Sampling channels at any time: linear for vectors, scalars and colours, shortest-arc slerp
for SFRotation (ISO/IEC 14772-1, 6.32 OrientationInterpolator), TimeSensor cycles unrolled.

``side`` picks the limit at a key time written twice (a jump): ``"right"`` the value after
it, ``"left"`` the value before it (what an edge frame at a packet's end must hold).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Literal

import numpy as np

from vrmltools.anim.channels import Channel
from vrmltools.mocap.kinematics import axis_angle_parts

Side = Literal["left", "right"]
_SMALL_ANGLE = 1e-9


def rotations_to_quaternions(rotations: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) of SFRotations; a zero axis is the identity (as browsers read it)."""
    rotations = np.asarray(rotations, dtype=np.float64)
    axis = rotations[..., :3]
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    unit = np.where(norm > 0, axis / np.where(norm > 0, norm, 1.0), 0.0)
    half = np.where(norm > 0, rotations[..., 3:] / 2, 0.0)
    return np.concatenate([np.cos(half), np.sin(half) * unit], axis=-1)


def slerp(q0: np.ndarray, q1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Shortest-arc spherical interpolation of unit quaternions (n, 4) by fractions (n,)."""
    w0, w1 = _slerp_weights(np.einsum("ni,ni->n", q0, q1), s)
    out = w0[:, None] * q0 + w1[:, None] * q1
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def _slerp_weights(dot: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The weights of the two quaternions in :func:`slerp` by fractions ``s``, given their
    dot products (the second's sign in its weight: the shorter arc)."""
    angle = np.arccos(np.minimum(np.abs(dot), 1.0))
    small = angle < _SMALL_ANGLE
    safe = np.where(small, 1.0, np.sin(angle))
    w0 = np.where(small, 1.0 - s, np.sin((1.0 - s) * angle) / safe)
    w1 = np.where(small, s, np.sin(s * angle) / safe)
    return w0, np.where(dot < 0, -w1, w1)


def segments(times: np.ndarray, t: np.ndarray, side: Side) -> tuple[np.ndarray, np.ndarray]:
    """For each sample time: the key interval index ``i`` and the fraction ``s`` in it."""
    last = max(times.size - 2, 0)
    i = np.clip(np.searchsorted(times, t, side=side) - 1, 0, last)
    if times.size < 2:
        return i, np.zeros(t.shape)
    return i, _fraction(t, times[i], times[i + 1] - times[i], side)


def _fraction(t: np.ndarray, start: np.ndarray, span: np.ndarray, side: Side) -> np.ndarray:
    """How far each time ``t`` is into its key interval (``start``, ``span``), in [0, 1]."""
    # a key written twice is a jump: past it (or, from the right, at it) take the later value
    past = (t > start) | ((t == start) & (side == "right"))
    with np.errstate(over="ignore"):  # a span of a few ulps: s is clipped to 1 anyway
        s = np.where(span > 0, (t - start) / np.where(span > 0, span, 1.0), past * 1.0)
    return np.clip(s, 0.0, 1.0)


def sample_keys(
    times: np.ndarray, values: np.ndarray, rotation: bool, t: np.ndarray, side: Side = "right"
) -> np.ndarray:
    """Values (n, width) at times ``t`` (n,) of keys ``times`` (K,) with ``values`` (K, width);
    held constant before the first key and after the last."""
    return sample_keys_many(times, values[:, None, :], rotation, t, side)[:, 0, :]


def sample_keys_many(
    times: np.ndarray, values: np.ndarray, rotation: bool, t: np.ndarray, side: Side = "right"
) -> np.ndarray:
    """:func:`sample_keys` for C channels sharing their key times at once: ``values``
    (K, C, width) give (n, C, width)."""
    t = np.asarray(t, dtype=np.float64)
    if times.size == 1:
        return np.repeat(values, t.size, axis=0)
    i, s = segments(times, t, side)
    count, width = values.shape[1:]
    rows = (i[:, None] * count + np.arange(count)).ravel()  # key i, channel c: i * C + c
    flat = values.reshape(-1, width)
    out = _between(flat, rows, rows + count, np.repeat(s, count), rotation)
    return out.reshape(len(i), count, width)


def sample_runs(
    keys: np.ndarray,
    values: np.ndarray,
    counts: np.ndarray,
    rotation: bool,
    t: np.ndarray,
    side: Side = "right",
) -> np.ndarray:
    """:func:`sample_keys` of C channels with keys of their own, at once: their keys end to
    end, ``counts[c]`` of channel ``c`` (ascending, at least one each), with those rows of
    ``values`` (rows, width); gives (n, C, width), each channel's values bit for bit what
    :func:`sample_keys` gives it (its fractions are :func:`segments`' :func:`_fraction`)."""
    t = np.asarray(t, dtype=np.float64)
    starts = np.cumsum(counts) - counts
    ends = starts + counts
    # searchsorted per channel: how many of its keys are at or before (right) / before t
    below = keys[None, :] <= t[:, None] if side == "right" else keys[None, :] < t[:, None]
    found = np.add.reduceat(below, starts, axis=1)
    i = starts + np.clip(found - 1, 0, np.maximum(counts - 2, 0))  # (n, C) interval starts
    j = np.minimum(i + 1, ends - 1)  # a single key: itself twice, at s 0
    s = _fraction(t[:, None], keys[i], keys[j] - keys[i], side)
    s = np.where(counts < 2, 0.0, s)
    out = _between(values, i.ravel(), j.ravel(), s.ravel(), rotation)
    return out.reshape(*i.shape, values.shape[1])


def _between(
    values: np.ndarray, lo: np.ndarray, hi: np.ndarray, s: np.ndarray, rotation: bool
) -> np.ndarray:
    """Rows ``lo`` and ``hi`` of key values (rows, width) interpolated at fractions ``s``
    (one per row taken): slerp or linear; at a key (``s`` 0 or 1) its own value, bit for
    bit.  A rotation's keys are converted to quaternions once when there are fewer keys
    than samples."""
    a, b = values.take(lo, axis=0), values.take(hi, axis=0)  # take: several times indexing's speed
    if rotation:
        if len(values) < 2 * len(lo):
            keys = np.ascontiguousarray(rotations_to_quaternions(values).T)
            qa, qb = keys.take(lo, axis=1), keys.take(hi, axis=1)
        else:
            qa, qb = rotations_to_quaternions(a).T, rotations_to_quaternions(b).T
        out = _slerped(qa, qb, s)
    else:
        out = a * (1.0 - s[:, None]) + b * s[:, None]
    np.copyto(out, a, where=(s == 0)[:, None])  # (a mask's rows cost a gather each)
    np.copyto(out, b, where=(s == 1)[:, None])
    return out


def _slerped(qa: np.ndarray, qb: np.ndarray, s: np.ndarray) -> np.ndarray:
    """SFRotations (n, 4) of :func:`slerp` between unit quaternions given as components
    (4, n) each, by fractions ``s`` (n,), a component at a time (rows of (n, 4) cost a
    slow reduction and strided passes); not normalized, which the axis and angle of
    :func:`axis_angle_parts` do not need."""
    w0, w1 = _slerp_weights(qa[0] * qb[0] + qa[1] * qb[1] + qa[2] * qb[2] + qa[3] * qb[3], s)
    return np.stack(axis_angle_parts(*(w0 * qa + w1 * qb)), axis=1)


def unrolled_position(interval: float, t: np.ndarray, side: Side = "right") -> np.ndarray:
    """(cycle, fraction) pairs (n, 2) of stream times ``t`` with cycles of ``interval``
    seconds one after another; with ``side="left"`` a cycle's end is fraction 1 of it."""
    t = np.asarray(t, dtype=np.float64)
    cycle = np.floor(t / interval)
    fraction = t / interval - cycle
    if side == "left":
        wrap = (fraction == 0) & (cycle > 0)
        cycle = np.where(wrap, cycle - 1, cycle)
        fraction = np.where(wrap, 1.0, fraction)
    return np.stack([cycle, fraction], axis=-1)


def cycle_position(channel: Channel, t: np.ndarray, side: Side = "right") -> np.ndarray:
    """Where the channel's TimeSensor is at stream times ``t``: (cycle, fraction) pairs
    (n, 2), loops unrolled, a single cycle held at its end."""
    interval = channel.timing.cycle_interval
    t = np.asarray(t, dtype=np.float64)
    if not channel.timing.loop:
        return np.stack([np.zeros(t.shape), np.clip(t / interval, 0.0, 1.0)], axis=-1)
    return unrolled_position(interval, t, side)


def sample_channel(channel: Channel, t: np.ndarray, side: Side = "right") -> np.ndarray:
    """The channel's values (n, width) at stream times ``t`` (seconds from its cycle start).
    After a single cycle has ended the TimeSensor stands still at fraction 1, so there the
    value from the left is the value from the right."""
    return sample_channels([channel], t, side)[:, 0, :]


def sample_channels(channels: Sequence[Channel], t: np.ndarray, side: Side = "right") -> np.ndarray:
    """:func:`sample_channel` of C channels sharing their keys, timing, kind and width
    (:func:`sharing_keys`) at once: (n, C, width)."""
    channel = channels[0]
    t = np.asarray(t, dtype=np.float64)
    fraction = cycle_position(channel, t, side)[:, 1]
    values = np.stack([c.values for c in channels], axis=1)
    out = sample_keys_many(channel.keys, values, channel.is_rotation, fraction, side)
    if side == "left" and not channel.timing.loop:
        ended = t > channel.timing.cycle_interval
        if ended.any():
            out[ended] = sample_keys_many(
                channel.keys, values, channel.is_rotation, fraction[ended], "right"
            )
    return out


def sample_apart(channels: Sequence[Channel], t: np.ndarray) -> list[np.ndarray]:
    """:func:`sample_channel` (from the right) of channels sharing their timing, kind and
    width (:func:`sampling_alike`) but not their keys, each (n, width): the key intervals
    found per channel, the interpolation done for all of them at once (the same values:
    every step is element-wise)."""
    channel = channels[0]
    fraction = cycle_position(channel, np.asarray(t, dtype=np.float64))[:, 1]
    index, share = [], []
    for c in channels:
        i, s = segments(c.keys, fraction, "right")
        index.append(i)
        share.append(s)
    i, s = np.concatenate(index), np.concatenate(share)
    # rows of every channel's values end to end: channel k's key j is row start[k] + j
    counts = np.array([len(c.keys) for c in channels])
    start = np.repeat(np.cumsum(counts) - counts, fraction.size)
    last = np.repeat(counts - 1, fraction.size)  # a single key (s 0): itself twice
    values = np.concatenate([c.values for c in channels])
    out = _between(values, start + i, start + np.minimum(i + 1, last), s, channel.is_rotation)
    return np.split(out, len(channels))


def sampling_alike(channels: Sequence[Channel]) -> list[list[int]]:
    """Indices of ``channels`` in groups that :func:`sample_apart` takes together: the
    same TimeSensor timing, kind and value width; groups in order of their first."""
    groups: dict[tuple[object, ...], list[int]] = {}
    for i, c in enumerate(channels):
        key = (c.timing, c.is_rotation, c.values.shape[1:], c.values.dtype.str, c.keys.dtype.str)
        groups.setdefault(key, []).append(i)
    return list(groups.values())


def sharing_keys(channels: Sequence[Channel]) -> list[list[int]]:
    """Indices of ``channels`` in groups that sample alike (:func:`sample_channels`): the
    same key times, TimeSensor timing, kind and value width; groups in order of their
    first."""
    groups: dict[tuple[object, ...], list[int]] = {}
    for i, c in enumerate(channels):
        key = (c.timing, c.is_rotation, c.values.shape[1:], c.values.dtype.str, c.keys.dtype.str)
        groups.setdefault((*key, c.keys.tobytes()), []).append(i)
    return list(groups.values())


def resample(channel: Channel, fps: float) -> Channel:
    """The channel as full frames: ``fps`` frames a second over one cycle, plus its end,
    and a jump (a key written twice) kept as one: both its values at its time."""
    interval = channel.timing.cycle_interval
    count = max(int(np.ceil(interval * fps - 1e-9)), 1)
    grid = np.append(np.arange(count) / (interval * fps), 1.0)
    old, rotation = channel.keys, channel.is_rotation
    twice = (old[1:] == old[:-1]) & np.any(channel.values[1:] != channel.values[:-1], axis=1)
    jumps = np.unique(old[1:][twice])
    keys = np.union1d(grid, jumps)
    values = sample_keys(old, channel.values, rotation, keys)  # from the right
    at = np.searchsorted(keys, jumps)
    before = sample_keys(old, channel.values, rotation, jumps, "left")
    return replace(
        channel, keys=np.insert(keys, at, jumps), values=np.insert(values, at, before, axis=0)
    )
