"""Interpolation errors per kind: the span table agrees with direct reinterpolation, and
slerp agrees with an independent quaternion-power slerp."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shcm_strategies import channel_frames, packets

from vrmltools.mocap.kinematics import quaternion_conjugate, quaternion_multiply
from vrmltools.shcm.adapters import (
    LazyBands,
    _Triples,
    frame_errors,
    quaternions,
    reconstruct,
    span_error_bands,
    span_error_sums,
    vector_distance,
)
from vrmltools.shcm.types import ChannelFrames


@settings(max_examples=60, deadline=None)
@given(channel_frames(max_frames=10), st.data())
def test_span_sums_equal_summed_frame_errors(channel, data):
    sums = span_error_sums(channel)
    if channel.n < 3:
        return
    a = data.draw(st.integers(0, channel.n - 3))
    b = data.draw(st.integers(a + 2, channel.n - 1))
    kept = sorted({0, a, b, channel.n - 1})
    # 2 sin(θ/2) from a dot product has a floor of about 2 sqrt(2 eps) = 3e-8 per frame
    assert np.isclose(sums[a, b], frame_errors(channel, kept)[a + 1 : b].sum(), atol=1e-7 * b)


def _slerp_by_power(qa, qb, u):
    if np.dot(qa, qb) < 0:
        qb = -qb
    rel = quaternion_multiply(quaternion_conjugate(qa), qb)
    half = np.arccos(np.clip(rel[0], -1, 1))
    axis = rel[1:] / np.sin(half) if np.sin(half) > 1e-12 else np.array([1.0, 0, 0])
    power = np.concatenate([[np.cos(u * half)], np.sin(u * half) * axis])
    return quaternion_multiply(qa, power)


def test_rotation_error_is_the_slerp_chord():
    rng = np.random.default_rng(7)
    axes = rng.normal(size=(3, 3))
    values = np.column_stack([axes, [0.3, 2.5, -2.9]])  # includes a long way round
    times = np.array([0.0, 0.25, 1.0])
    channel = ChannelFrames(0, "rotation", times, values)
    q = quaternions(values)
    mid = _slerp_by_power(q[0], q[2], 0.25)
    dot = abs(np.dot(mid, q[1]))
    assert np.isclose(frame_errors(channel, [0, 2])[1], 2 * np.sqrt(1 - dot * dot))


def test_a_quarter_turn_error_at_unit_distance():
    # frame 1 is 90 degrees off the (identity) interpolation: a point at 1 m moves sqrt(2) m
    values = np.array([[0, 0, 1, 0.0], [0, 0, 1, np.pi / 2], [0, 0, 1, 0.0]])
    channel = ChannelFrames(0, "rotation", [0.0, 0.5, 1.0], values)
    assert np.isclose(frame_errors(channel, [0, 2])[1], np.sqrt(2))


def test_vector_distance_per_point():
    diff = np.array([[3.0, 4.0, 0.0, 0.0, 0.0, 1.0]])  # two points: errors 5 and 1
    assert vector_distance(diff)[0] == 5.0
    assert vector_distance(np.array([[3.0, 4.0]]))[0] == 5.0
    assert vector_distance(np.array([[-2.0]]))[0] == 2.0


def test_zero_axis_is_identity():
    assert np.allclose(quaternions(np.array([[0.0, 0, 0, 1.0]])), [[1, 0, 0, 0]])


@settings(max_examples=40, deadline=None)
@given(channel_frames(max_frames=10), st.data())
def test_reconstruct_matches_the_error_measure_and_keeps_kept_frames(channel, data):
    inner = data.draw(st.sets(st.integers(1, max(1, channel.n - 2)))) if channel.n > 2 else set()
    kept = sorted({0, channel.n - 1} | inner)
    shown = reconstruct(channel, kept)
    if channel.kind == "rotation":
        q = quaternions(channel.values)
        dot = np.abs(np.einsum("ij,ij->i", shown, q))
        assert np.allclose(
            2 * np.sqrt(np.maximum(0, 1 - dot**2)), frame_errors(channel, kept), atol=1e-6
        )
        assert np.allclose(dot[kept], 1.0)
    else:
        assert np.allclose(vector_distance(shown - channel.values), frame_errors(channel, kept))
        assert np.allclose(shown[kept], channel.values[kept])


@pytest.mark.parametrize("depth", [1, 4, 900, 10**7])
def test_passes_over_wide_values_split_only_between_pairs(depth):
    triples = _Triples.of(31, 64)
    chunks = triples.chunks(depth)
    assert chunks[0][0] == 0 and chunks[-1][1] == len(triples.a)
    assert all(hi == lo2 for (_, hi), (lo2, _) in pairwise(chunks))
    for _, hi in chunks[:-1]:  # a cut never falls inside one pair's run of triples
        assert (triples.a[hi - 1], triples.b[hi - 1]) != (triples.a[hi], triples.b[hi])


def test_a_coordinate_of_many_points_is_tabulated_in_bounded_passes():
    rng = np.random.default_rng(8)
    wide = ChannelFrames(0, "vector", np.arange(12) / 30, rng.normal(size=(12, 3 * 400)))
    kept = [0, 5, 11]
    assert np.isclose(span_error_sums(wide)[0, 5], frame_errors(wide, kept)[1:5].sum())


@settings(max_examples=60, deadline=None)
@given(channels=packets(max_channels=6, max_frames=14), window=st.integers(2, 14), data=st.data())
def test_span_entries_on_demand_are_exactly_the_span_bands(channels, window, data):
    eager = span_error_bands(channels, window)
    lazy = LazyBands([channels, channels[::-1]], window)  # two packets, stacked together
    for n in sorted({c.n for c in channels}):
        group = [c for c in channels if c.n == n]
        stack = lazy.stack([(0, c) for c in group] + [(1, c) for c in group])
        group = group + group
        count, _, w1 = stack.shape
        # asked in a random order, a few entries at a time, as a greedy asks
        cells = [(r, a, d) for r in range(count) for a in range(n - 2) for d in range(2, w1)]
        cells = [(r, a, d) for r, a, d in cells if a + d < n]
        order = data.draw(st.permutations(cells))
        for chunk in (order[i : i + 7] for i in range(0, len(order), 7)):
            r, a, d = (np.array(x, dtype=np.intp) for x in zip(*chunk, strict=True))
            got = stack.sums(r, a, d)
            want = [eager[group[row].id][s, gap] for row, s, gap in chunk]
            assert np.array_equal(got, want)  # bit for bit
