"""Sampling: linear and shortest-arc slerp, keys given back exactly, cycles unrolled."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from streamcases import SMALL

import vrmltools
from vrmltools.anim.channels import Channel, Timing, extract
from vrmltools.anim.diff import rotation_error_degrees
from vrmltools.anim.interpolate import (
    cycle_position,
    resample,
    rotations_to_quaternions,
    sample_apart,
    sample_channel,
    sample_channels,
    sample_keys,
    sampling_alike,
    sharing_keys,
    slerp,
)

unit = st.floats(min_value=-1, max_value=1, allow_nan=False)
angles = st.floats(min_value=-6.0, max_value=6.0, allow_nan=False)


def test_linear_between_keys_and_held_outside():
    times = np.array([0.0, 1.0, 3.0])
    values = np.array([[0.0, 0.0], [2.0, 4.0], [0.0, 0.0]])
    got = sample_keys(times, values, False, np.array([-1.0, 0.5, 2.0, 9.0]))
    assert got.tolist() == [[0, 0], [1, 2], [1, 2], [0, 0]]


def test_a_key_written_twice_is_a_jump_with_two_limits():
    times = np.array([0.0, 1.0, 1.0, 2.0])
    values = np.array([[0.0], [1.0], [5.0], [5.0]])
    t = np.array([1.0])
    assert sample_keys(times, values, False, t, "left").tolist() == [[1.0]]
    assert sample_keys(times, values, False, t, "right").tolist() == [[5.0]]


def test_slerp_takes_the_shortest_arc():
    # +170 and -170 degrees about z: the short way passes through 180, not through 0
    a = np.array([[0, 0, 1, math.radians(170)], [0, 0, 1, math.radians(-170)]])
    mid = sample_keys(np.array([0.0, 1.0]), a, True, np.array([0.5]))
    assert rotation_error_degrees(mid, np.array([[0, 0, 1, math.pi]]))[0] == pytest.approx(
        0, abs=1e-9
    )


@settings(max_examples=60, deadline=None)
@given(
    st.tuples(unit, unit, unit),
    angles,
    st.tuples(unit, unit, unit),
    angles,
    st.floats(min_value=0, max_value=1),
)
def test_slerp_turns_at_constant_speed(axis0, angle0, axis1, angle1, s):
    if np.linalg.norm(axis0) < 0.1 or np.linalg.norm(axis1) < 0.1:
        return
    r = np.array([[*axis0, angle0], [*axis1, angle1]])
    q = rotations_to_quaternions(r)
    out = slerp(q[:1], q[1:], np.array([s]))
    assert np.linalg.norm(out) == pytest.approx(1.0)
    total = rotation_error_degrees(r[:1], r[1:])[0]
    got = sample_keys(np.array([0.0, 1.0]), r, True, np.array([s]))
    assert rotation_error_degrees(r[:1], got)[0] == pytest.approx(s * total, abs=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(unit, unit, unit, angles), min_size=2, max_size=6))
def test_sampling_at_the_keys_gives_the_keys_back_exactly(rows):
    values = np.array(rows, dtype=np.float64)
    times = np.arange(len(rows), dtype=np.float64)
    assert sample_keys(times, values, True, times).tobytes() == values.tobytes()
    assert sample_keys(times, values, False, times).tobytes() == values.tobytes()


def test_loops_unroll_and_single_cycles_hold():
    channels = {c.interpolator: c for c in extract(vrmltools.parse(SMALL)).channels}
    dim = channels["Dim"]  # 0.75 s, loop
    assert np.allclose(cycle_position(dim, np.array([1.5, 1.6])), [[2, 0], [2, 0.1 / 0.75]])
    assert cycle_position(dim, np.array([1.5]), "left").tolist() == [[1, 1.0]]
    dim.timing = type(dim.timing)(0.75, False)
    assert cycle_position(dim, np.array([5.0])).tolist() == [[0, 1.0]]
    assert sample_channel(dim, np.array([5.0])).tolist() == [[1.0]]


def test_resample_gives_full_frames_ending_on_the_cycle_end():
    move = next(c for c in extract(vrmltools.parse(SMALL)).channels if c.interpolator == "Move")
    frames = resample(move, 10)
    assert frames.keys.size == 26 and frames.keys[0] == 0 and frames.keys[-1] == 1
    assert np.allclose(np.diff(frames.keys) * 2.5, 0.1)
    assert np.allclose(frames.values[10], [1, 2, 3])  # frame 10 (t = 1 s) is the key at 0.4


def test_before_a_jump_on_the_first_key_the_first_value_holds():
    times = np.array([1.0, 1.0])
    values = np.array([[0.0], [1.0]])
    t = np.array([0.5, 1.0, 1.5])
    assert sample_keys(times, values, False, t).tolist() == [[0.0], [1.0], [1.0]]
    assert sample_keys(times, values, False, t, "left").tolist() == [[0.0], [0.0], [1.0]]


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 4),
    st.integers(1, 8),
    st.booleans(),
    st.booleans(),
    st.sampled_from(["left", "right"]),
    st.integers(0, 2**32 - 1),
)
def test_channels_sampled_together_are_each_sampled_alone(count, keys, rotation, loop, side, seed):
    """The bits of every channel, whatever its neighbours (edge frames of packets are
    sampled for a group at once)."""
    rng = np.random.default_rng(seed)
    times = np.sort(rng.choice([0.0, 0.25, 0.25, 0.5, 0.75, 1.0], size=keys))
    width = 4 if rotation else 3
    kind = "OrientationInterpolator" if rotation else "PositionInterpolator"
    channels = [
        Channel(n, "t", kind, "", "", "f", "", "", Timing(2.0, loop), times, values)
        for n, values in enumerate(rng.normal(size=(count, keys, width)))
    ]
    t = np.linspace(-1.0, 5.0, 25)
    together = sample_channels(channels, t, side)
    for k, channel in enumerate(channels):
        assert together[:, k].tobytes() == sample_channel(channel, t, side).tobytes()
    assert sharing_keys(channels) == [list(range(count))]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.integers(1, 8), min_size=1, max_size=4),
    st.booleans(),
    st.booleans(),
    st.integers(0, 2**32 - 1),
)
def test_channels_with_their_own_keys_sampled_together_are_each_sampled_alone(
    counts, rotation, loop, seed
):
    """What the guard of ``split --max-error`` and ``diff`` rely on: a decoded level's
    channels each keep their own keys, and sampling them together gives each one's bits."""
    rng = np.random.default_rng(seed)
    width = 4 if rotation else 3
    kind = "OrientationInterpolator" if rotation else "PositionInterpolator"
    channels = []
    for n, keys in enumerate(counts):
        times = np.sort(rng.choice([0.0, 0.25, 0.25, 0.5, 0.75, 1.0], size=keys))
        values = rng.normal(size=(keys, width))
        channels.append(
            Channel(n, "t", kind, "", "", "f", "", "", Timing(2.0, loop), times, values)
        )
    t = np.linspace(-1.0, 5.0, 25 + seed % 7)
    for channel, got in zip(channels, sample_apart(channels, t), strict=True):
        assert got.tobytes() == sample_channel(channel, t).tobytes()
    assert sampling_alike(channels) == [list(range(len(counts)))]


@pytest.mark.parametrize("jump", [0.0, 0.45, 0.5, 1.0])
def test_resample_keeps_a_jump_a_jump(jump):
    """``split --fps``: a key written twice is a step, not a one-frame ramp."""
    keys = np.unique([0.0, jump, 1.0])
    keys = np.sort(np.append(keys, jump))
    values = np.cumsum(np.ones((len(keys), 3)), axis=0) * [1.0, 0.0, 0.0]
    step = Channel(
        0, "t", "PositionInterpolator", "", "", "f", "", "", Timing(2.0, True), keys, values
    )
    frames = resample(step, 3)
    t = jump * 2.0 + np.array([-1e-3, 0.0, 1e-3])
    for side in ("left", "right"):
        np.testing.assert_allclose(
            sample_channel(frames, t, side), sample_channel(step, t, side), atol=0.01
        )
    assert np.count_nonzero(frames.keys == jump) == 2


def test_channels_sample_alike_only_with_the_same_keys_timing_and_kind():
    channels = {c.interpolator: c for c in extract(vrmltools.parse(SMALL)).channels}
    mine = list(channels.values())
    groups = sharing_keys(mine)
    assert sorted(i for g in groups for i in g) == list(range(len(mine)))
    for group in groups:
        first = mine[group[0]]
        for i in group:
            assert mine[i].timing == first.timing and mine[i].is_rotation == first.is_rotation
            assert np.array_equal(mine[i].keys, first.keys)
