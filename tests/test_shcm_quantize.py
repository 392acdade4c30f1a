"""Quantized frame coding: mirrored encode/decode, exact sizes, and the stated error bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from shcm_strategies import channel_frames

from vrmltools.shcm.adapters import quaternions
from vrmltools.shcm.bits import BitReader, BitWriter
from vrmltools.shcm.quantize import (
    PLAIN,
    Coding,
    coded_bits,
    decode_channel,
    encode_channel,
    frame_numbers,
    smallest_three_bound,
    smallest_three_codes,
    smallest_three_values,
    uniform_bound,
    uniform_codes,
    uniform_values,
)
from vrmltools.shcm.types import ChannelFrames

finite = st.floats(-1e3, 1e3, allow_nan=False)


def rotation_angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    dot = np.abs(np.einsum("ij,ij->i", a, b))
    return 2 * np.arccos(np.minimum(1.0, dot))


@settings(max_examples=80, deadline=None)
@given(
    hnp.arrays(np.float64, st.tuples(st.integers(1, 20), st.integers(1, 4)), elements=finite),
    st.integers(1, 32),
)
def test_uniform_error_within_half_a_step(values, bits):
    lo, hi = values.min(axis=0), values.max(axis=0)
    decoded = uniform_values(uniform_codes(values, lo, hi, bits), lo, hi, bits)
    # the bound is exact in real arithmetic; floats add a few ulps (and subnormals an ulp of 0)
    slack = 4 * np.finfo(float).eps * np.maximum(np.abs(lo), np.abs(hi)) + 1e-300
    assert np.all(np.abs(decoded - values) <= uniform_bound(lo, hi, bits) + slack)


@settings(max_examples=80, deadline=None)
@given(
    hnp.arrays(np.float64, st.tuples(st.integers(1, 30), st.just(4)), elements=st.floats(-1, 1)),
    st.integers(4, 24),
)
def test_smallest_three_error_within_the_bound(raw, bits):
    norms = np.linalg.norm(raw, axis=1)
    q = raw[norms > 1e-3] / norms[norms > 1e-3, None]
    if not len(q):
        return
    index, codes = smallest_three_codes(q, bits)
    assert codes.max() < 1 << bits and index.max() < 4
    decoded = smallest_three_values(index, codes, bits)
    assert np.all(rotation_angles(q, decoded) <= smallest_three_bound(bits) + 1e-7)


def test_smallest_three_bound_values():
    assert math.degrees(smallest_three_bound(12)) < 0.07
    assert smallest_three_bound(16) < smallest_three_bound(12) < smallest_three_bound(8)


CODINGS = [
    PLAIN,
    Coding(),
    Coding(rotation_bits=8, vector_bits=6, frame_rate=None),
    Coding(frame_rate=24.0, constants=False),
]


@pytest.mark.parametrize("coding", CODINGS)
@settings(max_examples=60, deadline=None)
@given(channel=channel_frames(max_frames=14), t0=st.sampled_from([0.0, 3.0]))
def test_channel_round_trip_is_bounded_and_sized_exactly(coding, channel, t0):
    channel = ChannelFrames(channel.id, channel.kind, channel.times + t0, channel.values)
    data = encode_channel(channel, coding, t0)
    assert len(data) == math.ceil(coded_bits(channel, coding, t0) / 8)
    back = decode_channel(data, channel.id, channel.kind, channel.width, coding, t0)
    constant = coding.constants and np.all(channel.values == channel.values[0])
    frames = [0, channel.n - 1] if constant and channel.n > 1 else list(range(channel.n))
    assert np.all(np.abs(back.times - channel.times[frames]) <= 1e-9)
    original = channel.values[frames]
    if coding == PLAIN or constant:
        assert np.array_equal(back.values, original)
    elif channel.kind == "rotation":
        angles = rotation_angles(quaternions(original), quaternions(back.values))
        assert np.all(angles <= smallest_three_bound(coding.rotation_bits) + 1e-7)
    else:
        lo, hi = original.min(axis=0), original.max(axis=0)
        bound = uniform_bound(lo, hi, coding.vector_bits) + 1e-9
        assert np.all(np.abs(back.values - original) <= bound)


def test_each_switch_saves_bits():
    t = np.arange(31) / 30
    rng = np.random.default_rng(2)
    rotation = ChannelFrames(
        0, "rotation", t, np.column_stack([rng.normal(size=(31, 3)), rng.uniform(-3, 3, 31)])
    )
    still = ChannelFrames(1, "vector", t, np.tile([1.0, 2.0, 3.0], (31, 1)))
    assert coded_bits(rotation, PLAIN, 0.0) == 4 + 5 + 31 * 64 + 31 * 4 * 64
    assert (
        coded_bits(rotation, Coding(frame_rate=None, constants=False), 0.0) == 9 + 31 * 64 + 31 * 38
    )
    assert coded_bits(rotation, Coding(constants=False), 0.0) == 9 + 1 + 4 + 31 * 5 + 31 * 38
    assert coded_bits(still, Coding(), 0.0) == 4 + 2 + 2 + 4 + 2 * 5 + 3 * 64  # sent once


def test_times_off_the_frame_grid_stay_exact():
    assert frame_numbers(np.array([0.0, 1 / 30, 2 / 30]), 0.0, 30.0).tolist() == [0, 1, 2]
    assert frame_numbers(np.array([0.0, 0.011]), 0.0, 30.0) is None
    channel = ChannelFrames(0, "scalar", [0.0, 0.011, 0.5], [[1.0], [2.0], [0.0]])
    back = decode_channel(encode_channel(channel, Coding(), 0.0), 0, "scalar", 1, Coding(), 0.0)
    assert np.array_equal(back.times, channel.times)


def test_bit_fields_round_trip_and_truncation_is_refused():
    out = BitWriter()
    out.write(np.array([1, 0, 3]), 2)
    out.write_float64(-0.0)
    out.write(2**64 - 1, 64)
    src = BitReader(out.to_bytes())
    assert src.read(3, 2).tolist() == [1, 0, 3]
    assert math.copysign(1, src.read_float64(1)[0]) == -1
    assert src.read_int(64) == 2**64 - 1
    with pytest.raises(ValueError, match="truncated"):
        src.read(1, 8)
    with pytest.raises(ValueError, match="does not fit"):
        BitWriter().write(4, 2)
