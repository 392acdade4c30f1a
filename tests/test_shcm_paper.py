"""Paper mode (§3.2 staircase) against a hand-worked example, frame by frame."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shcm_strategies import packets

from vrmltools.shcm import DROPPED, BudgetError, ChannelFrames, SimpleSizeModel, paper_cull
from vrmltools.shcm.adapters import hold_errors
from vrmltools.shcm.dynamic import motion_amounts
from vrmltools.shcm.levels import cull_levels
from vrmltools.shcm.paper import evenly_spaced, last_round, paper_plan, staircase_counts
from vrmltools.shcm.schedule import Plan

# one bit per frame, nothing else: a packet's size is its frame count
FRAMES = SimpleSizeModel(packet_header_bits=0, channel_header_bits=0, time_bits=0, value_bits=1)


def packet() -> list[ChannelFrames]:
    t = np.linspace(0.0, 1.0, 5)
    v = np.arange(5.0)[:, None] ** 2
    return [ChannelFrames(i, "scalar", t, v) for i in (30, 10, 20)]


# FP: channel 10 lowest, then 20, then 30 (listed out of order on purpose)
PRIORITIES = {30: 3.0, 10: 1.0, 20: 2.0}


def counts(result):
    return {i: (0 if k == DROPPED else len(k)) for i, k in sorted(result.items())}


@pytest.mark.parametrize(
    ("budget", "expected"),
    [
        (15, {10: 5, 20: 5, 30: 5}),  # fits as it is
        (14, {10: 4, 20: 5, 30: 5}),  # round 1: lowest minus one
        (13, {10: 3, 20: 4, 30: 5}),  # round 2: two from it, one from the next (12 <= 13)
        (12, {10: 3, 20: 4, 30: 5}),
        (10, {10: 2, 20: 3, 30: 4}),  # round 3: 9 frames
        (7, {10: 2, 20: 2, 30: 3}),  # round 4: the lowest stays at its edge frames
        (6, {10: 2, 20: 2, 30: 2}),  # round 5: every channel at its edges
        (5, {10: 0, 20: 2, 30: 2}),  # then whole channels, lowest FP first
        (2, {10: 0, 20: 0, 30: 2}),
        (0, {10: 0, 20: 0, 30: 0}),
    ],
)
def test_staircase_hand_worked(budget, expected):
    assert counts(paper_cull(packet(), PRIORITIES, FRAMES, budget)) == expected


def test_reduced_channels_keep_evenly_spaced_frames_and_edges():
    result = paper_cull(packet(), PRIORITIES, FRAMES, 12)
    assert result == {10: (0, 2, 4), 20: (0, 1, 3, 4), 30: (0, 1, 2, 3, 4)}


def test_evenly_spaced_is_distinct_and_keeps_edges():
    for n in range(1, 40):
        for m in range(2, n + 1):
            kept = evenly_spaced(n, m)
            assert len(set(kept)) == m == len(kept) and kept[0] == 0 and kept[-1] == n - 1
            assert list(kept) == sorted(kept)


def test_staircase_counts_and_last_round():
    assert staircase_counts([5, 5, 5], 2) == [3, 4, 5]
    assert staircase_counts([2, 1, 9], 50) == [2, 1, 2]
    assert last_round([5, 5, 5]) == 5  # the third channel reaches 2 frames in round 2 + 3
    assert last_round([2, 2]) == 0


def test_ties_break_by_channel_id():
    result = paper_cull(packet(), {10: 1.0, 20: 1.0, 30: 1.0}, FRAMES, 14)
    assert counts(result) == {10: 4, 20: 5, 30: 5}


def test_budget_below_the_empty_packet_is_refused():
    model = SimpleSizeModel(packet_header_bits=96)
    with pytest.raises(BudgetError, match="below the 96 bits"):
        paper_cull(packet(), PRIORITIES, model, 95)


def test_every_channel_needs_a_priority():
    with pytest.raises(ValueError, match="no priority"):
        paper_cull(packet(), {10: 1.0}, FRAMES, 10)


def test_dynamic_priority_puts_the_still_channel_first_in_the_staircase():
    t = np.linspace(0.0, 1.0, 5)
    still = ChannelFrames(1, "scalar", t, np.zeros((5, 1)))
    moving = ChannelFrames(2, "scalar", t, np.array([[0.0], [1.0], [0.0], [1.0], [0.0]]))
    fp = {1: 5.0, 2: 0.0}  # by FP alone the moving channel is reduced first
    assert counts(cull_levels([still, moving], [9], FRAMES, "paper", fp)[0]) == {1: 5, 2: 4}
    dynamic = cull_levels([still, moving], [9], FRAMES, "paper", fp, dynamic=True)[0]
    assert counts(dynamic) == {1: 4, 2: 5}


def test_motion_amounts_measured_together_are_each_channels_own():
    """Channels grouped by kind, frame count and width give each its own largest
    distance from its first frame, keyed in the order given."""
    rng = np.random.default_rng(5)

    def rotation(n):
        return np.concatenate([rng.normal(size=(n, 3)), rng.uniform(-3, 3, (n, 1))], axis=1)

    channels = [
        ChannelFrames(7, "rotation", np.arange(5.0), rotation(5)),
        ChannelFrames(2, "vector", np.arange(5.0), rng.normal(size=(5, 3))),
        ChannelFrames(9, "rotation", np.arange(7.0), rotation(7)),
        ChannelFrames(4, "rotation", np.arange(5.0), rotation(5)),
        ChannelFrames(3, "vector", np.arange(5.0), rng.normal(size=(5, 6))),
    ]
    amounts = motion_amounts(channels)
    assert list(amounts) == [7, 2, 9, 4, 3]
    for c in channels:
        assert amounts[c.id] == pytest.approx(float(hold_errors(c).max()), rel=1e-12)
        assert amounts[c.id] > 0


@settings(max_examples=60, deadline=None)
@given(channels=packets(max_channels=6, max_frames=12), head=st.integers(0, 64))
def test_plan_sizes_by_count_are_the_measured_sizes_of_every_state(channels, head):
    """The staircase's sizes, made at once from the count tables, are what measuring each
    state's channels gives, drops included."""
    model = SimpleSizeModel(packet_header_bits=head, channel_header_bits=head // 2)
    plan = paper_plan(channels, {c.id: float(c.id % 3) for c in channels}, model)
    assert plan.known_sizes is not None  # SimpleSizeModel is a CountedSize
    measured = Plan(channels, plan.last, plan.state, model)
    assert [plan.size(k) for k in range(plan.last + 1)] == [
        measured.size(k) for k in range(plan.last + 1)
    ]
