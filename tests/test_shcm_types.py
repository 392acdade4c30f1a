"""ChannelFrames made many at once (shcm.types.channels_of): the same channels as one by
one, and the same error naming the same channel when a block is bad."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shcm_strategies import packets

from vrmltools.shcm.types import ChannelFrames, channels_of


def made_together(channels: list[ChannelFrames]) -> list[ChannelFrames]:
    return channels_of(
        [c.id for c in channels],
        [c.kind for c in channels],
        np.concatenate([c.times for c in channels]),
        [c.n for c in channels],
        [c.values for c in channels],
    )


@settings(max_examples=50, deadline=None)
@given(packets())
def test_channels_made_together_are_the_channels_made_one_by_one(channels):
    together = made_together(channels)
    assert [(c.id, c.kind) for c in together] == [(c.id, c.kind) for c in channels]
    for mine, alone in zip(together, channels, strict=True):
        assert np.array_equal(mine.times, alone.times)
        assert mine.values is alone.values


def bad_channel(how: str) -> tuple[list, list, list]:
    """Three blocks' times and values, the middle one broken ``how``."""
    times = [np.arange(3.0), np.arange(3.0), np.arange(2.0)]
    values = [np.zeros((3, 4)), np.zeros((3, 3)), np.zeros((2, 1))]
    if how == "falling":
        times[1] = np.array([0.0, 2.0, 1.0])
    elif how == "nan":
        values[1][2, 1] = np.nan
    elif how == "width":
        values[1] = np.zeros((3, 4))
    return ["rotation", "scalar" if how == "width" else "vector", "scalar"], times, values


@pytest.mark.parametrize("how", ["falling", "nan", "width"])
def test_a_bad_block_raises_the_error_of_its_own_channel(how):
    kinds, times, values = bad_channel(how)
    with pytest.raises(ValueError) as alone:
        ChannelFrames(8, kinds[1], times[1], values[1])
    with pytest.raises(ValueError) as together:
        channels_of([7, 8, 9], kinds, np.concatenate(times), [3, 3, 2], values)
    assert str(together.value) == str(alone.value)
    assert "channel 8" in str(together.value)


@given(st.integers(2, 5))
def test_a_time_falling_between_blocks_is_no_error(n):
    times = np.concatenate([np.arange(float(n)), np.arange(float(n))])  # block 2 starts at 0
    made = channels_of([1, 2], ["scalar", "scalar"], times, [n, n], [np.zeros((n, 1))] * 2)
    assert [c.n for c in made] == [n, n]
    assert all(np.shares_memory(c.times, times) for c in made)  # checked together
