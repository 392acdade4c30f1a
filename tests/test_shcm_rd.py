"""Our method: greedy rate-distortion removal, weights, dynamic priority, determinism."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shcm_reference import reference_ranks
from shcm_strategies import packets

from vrmltools.shcm import DROPPED, ChannelFrames, SimpleSizeModel, apply_cull, rd_cull
from vrmltools.shcm.adapters import frame_errors, span_error_bands, span_error_sums
from vrmltools.shcm.levels import budget_bits, cull_levels
from vrmltools.shcm.quantize import CodedSizeModel, Coding
from vrmltools.shcm.rd import (
    _NEVER,
    bits_per_frame,
    rd_greedies,
    rd_plan,
    removal_ranks,
)
from vrmltools.shcm.schedule import Plan

FRAMES = SimpleSizeModel(packet_header_bits=0, channel_header_bits=0, time_bits=0, value_bits=1)
T = np.linspace(0.0, 1.0, 9)


def scalar(cid, values):
    return ChannelFrames(cid, "scalar", T, np.asarray(values, dtype=float)[:, None])


def wiggle(cid, scale=1.0):
    return scalar(cid, scale * np.sin(np.arange(9) * 1.3))


def test_straight_motion_loses_its_frames_first():
    line, wiggly = scalar(1, np.arange(9.0)), wiggle(2)
    result = rd_cull([wiggly, line], FRAMES, 18 - 7)
    assert result == {2: tuple(range(9)), 1: (0, 8)}  # 7 free removals, no error


def test_weights_protect_a_channel():
    a, b = wiggle(1), wiggle(2)
    result = rd_cull([a, b], FRAMES, 14, weights={1: 10.0, 2: 1.0})
    assert len(result[1]) == 9 and len(result[2]) == 5


def test_first_removal_is_the_cheapest_frame():
    rng = np.random.default_rng(3)
    channels = [scalar(i, np.cumsum(rng.normal(size=9))) for i in range(4)]
    states = removal_ranks(channels, FRAMES, {c.id: 1.0 for c in channels})
    ranks = {cid: state.rank for cid, state in states.items()}
    first = min((int(r[r >= 0].min()), cid) for cid, r in ranks.items())
    cid = first[1]
    frame = int(np.argmin(ranks[cid]))
    costs = {
        (c.id, i): frame_errors(c, [j for j in range(9) if j != i]).sum()
        for c in channels
        for i in range(1, 8)
    }
    assert costs[(cid, frame)] == pytest.approx(min(costs.values()))


def test_channels_go_lowest_weight_first_and_dynamic_drops_the_still_one():
    still, moving = scalar(1, np.zeros(9)), wiggle(2, 0.01)
    weights = {1: 5.0, 2: 1.0}
    assert rd_cull([still, moving], FRAMES, 2, weights)[2] == DROPPED
    assert rd_cull([still, moving], FRAMES, 2, weights, dynamic=True)[1] == DROPPED


def test_input_order_does_not_change_the_result():
    rng = np.random.default_rng(5)
    channels = [scalar(i, rng.normal(size=9)) for i in (7, 3, 5)]
    forward = rd_cull(channels, FRAMES, 13)
    assert rd_cull(channels[::-1], FRAMES, 13) == forward
    assert sum(len(k) for k in forward.values()) <= 13


def test_one_plan_serves_every_level():
    rng = np.random.default_rng(9)
    channels = [scalar(i, rng.normal(size=9)) for i in range(3)]
    plan = rd_plan(channels, FRAMES)
    for budget in (27, 20, 12, 6, 3, 0):
        assert plan.fit(budget) == rd_cull(channels, FRAMES, budget)


def test_bits_per_frame_by_the_callers_model():
    rotation = ChannelFrames(0, "rotation", T, np.tile([0, 1, 0, 0.5], (9, 1)))
    assert bits_per_frame(rotation, SimpleSizeModel()) == 32 + 4 * 32
    assert bits_per_frame(scalar(1, np.zeros(9)).subset([0, 8]), SimpleSizeModel()) == 0


def test_weights_must_be_finite_and_non_negative():
    with pytest.raises(ValueError, match="weight"):
        rd_cull([wiggle(1)], FRAMES, 5, weights={1: -1.0})


def test_cull_levels_fits_each_rate_in_the_order_given():
    rng = np.random.default_rng(11)
    channels = [scalar(i, rng.normal(size=9)) for i in range(3)]
    budgets = [budget_bits(r, 1.0) for r in (20, 9, 14)]
    for method in ("rd", "paper"):
        levels = cull_levels(channels, budgets, FRAMES, method, priorities={0: 0, 1: 1, 2: 2})
        sizes = [sum(len(k) for k in level.values() if k != DROPPED) for level in levels]
        assert all(s <= b for s, b in zip(sizes, budgets, strict=True))
        assert sizes[1] <= sizes[2] <= sizes[0]
    with pytest.raises(ValueError, match="unknown method"):
        cull_levels(channels, budgets, FRAMES, "fast")
    assert budget_bits(10_000, 0.5) == 5000


def test_early_drops_give_a_still_channel_up_before_a_moving_one_loses_frames():
    still = scalar(1, np.full(9, 0.5) + np.arange(9) * 1e-4)  # barely moves
    moving = wiggle(2)
    # 9 + 2 frames: without early drops the moving channel must lose 7 frames first
    late = rd_cull([still, moving], FRAMES, 11)
    assert len(late[2]) == 9 and late[1] == (0, 8)
    early = rd_cull([still, moving], FRAMES, 9, early_drops=True)
    assert early == {1: DROPPED, 2: tuple(range(9))}
    assert len(rd_cull([still, moving], FRAMES, 9)[2]) == 7  # frames go first
    assert len(rd_cull([still, moving], FRAMES, 10)[2]) == 8
    assert rd_cull([still, moving], FRAMES, 10, early_drops=True)[2] == tuple(range(9))


@settings(max_examples=60, deadline=None)
@given(channels=packets(max_channels=5, max_frames=10), seed=st.integers(0, 5), early=st.booleans())
def test_merged_greedy_matches_one_heap_over_every_candidate(channels, seed, early):
    model = (
        CodedSizeModel(Coding(), packet_header_bits=32, channel_header_bits=8)
        if seed % 2
        else FRAMES
    )
    weights = {c.id: float((c.id + seed) % 3) for c in channels}
    fast = removal_ranks(channels, model, weights, early)
    slow = reference_ranks(channels, model, weights, early)
    for c in channels:
        assert np.array_equal(fast[c.id].rank, slow[c.id].rank)
        assert fast[c.id].dropped == slow[c.id].dropped


def test_long_packets_use_a_band_of_gaps_and_still_reach_the_edge_frames():
    rng = np.random.default_rng(21)
    t = np.arange(150) / 120
    axis = np.tile([0.0, 1.0, 0.0], (150, 1))
    rotation = ChannelFrames(
        1, "rotation", t, np.column_stack([axis, np.cumsum(rng.normal(0, 0.05, 150))])
    )
    position = ChannelFrames(2, "vector", t, np.cumsum(rng.normal(0, 0.01, (150, 3)), axis=0))
    channels = [rotation, position]
    full = FRAMES(channels)
    for budget in (full, full - 40, 60, 14):  # 14 bits: both channels at their edge frames
        result = rd_cull(channels, FRAMES, budget, window=8)
        assert FRAMES(apply_cull(channels, result)) <= budget
        for c in channels:
            assert result[c.id][0] == 0 and result[c.id][-1] == c.n - 1
    assert rd_cull(channels, FRAMES, 14, window=8) == {1: (0, 149), 2: (0, 149)}
    # within the band the gaps are the same as with the whole table
    band = span_error_bands([rotation], 8)[1]
    dense = span_error_sums(rotation)
    assert np.allclose(
        [band[a, d] for a in range(140) for d in range(9)],
        [dense[a, a + d] for a in range(140) for d in range(9)],
    )
    assert np.isinf(band[149, 1])


def test_a_window_as_long_as_the_packet_changes_nothing():
    rng = np.random.default_rng(4)
    channels = [scalar(i, rng.normal(size=9)) for i in range(3)]
    for budget in (20, 12, 7):
        assert rd_cull(channels, FRAMES, budget, window=8) == rd_cull(channels, FRAMES, budget)


@settings(max_examples=60, deadline=None)
@given(
    channels=packets(max_channels=5, max_frames=10), early=st.booleans(), head=st.integers(0, 64)
)
def test_plan_sizes_by_count_are_the_measured_sizes_of_every_state(channels, early, head):
    model = SimpleSizeModel(packet_header_bits=head, channel_header_bits=head // 2)
    plan = rd_plan(channels, model, {c.id: float(c.id % 3) for c in channels}, early_drops=early)
    assert plan.known_sizes is not None  # SimpleSizeModel is a CountedSize
    measured = Plan(channels, plan.last, plan.state, model)
    assert [plan.size(k) for k in range(plan.last + 1)] == [
        measured.size(k) for k in range(plan.last + 1)
    ]


@settings(max_examples=60, deadline=None)
@given(
    channels=packets(max_channels=5, max_frames=10),
    early=st.booleans(),
    raised=st.lists(st.integers(0, 4), min_size=5, max_size=5),
)
def test_greedies_planned_under_scaled_weights_are_the_plan_of_those_weights(
    channels, early, raised
):
    # the guard's rounds: each channel's weight times e^(0.5 k), a zero weight staying zero
    model = CodedSizeModel(Coding(), packet_header_bits=32, channel_header_bits=8)
    weights = {c.id: float(c.id % 3) for c in channels}
    scaled = {c.id: weights[c.id] * np.exp(0.5 * raised[i]) for i, c in enumerate(channels)}
    (kept,) = rd_greedies([(channels, model, weights)], early_drops=early)
    again = kept.plan(scaled)
    fresh = rd_plan(channels, model, scaled, early_drops=early)
    assert again.last == fresh.last
    assert [again.state(k) for k in range(again.last + 1)] == [
        fresh.state(k) for k in range(fresh.last + 1)
    ]


def test_a_channels_own_order_does_not_change_when_its_weight_is_scaled():
    """Frames 1 and 2 share a time; at weight e^2 the rounded costs of removing them tie
    where their increments (one ulp apart) do not, and the fresh plan must still remove
    them in the increments' order, as the guard's replan of the weight-1 greedy does
    (CI found it)."""
    times = [
        0.0,
        0.05,
        0.05,
        0.08333333333333334,
        0.13333333333333336,
        0.16666666666666669,
        0.2,
        0.25,
        0.25,
        0.3,
    ]
    values = [
        [-1.1214999524740012, -0.030486834279818128, 0.8293935325747387, -2.8355528018764797],
        [0.37341986877127575, -0.541867959280545, 1.1568107093354782, -2.446150014580279],
        [-1.4472684748061422, -0.11774663530412297, -0.19997150878940825, 1.6915443075372298],
        [-0.5223006990879309, -0.6101006024778727, 1.2448208114657295, 2.238577101493087],
        [0.25449262034165127, -0.8920753503023842, 1.791557732157953, 2.9007667952804477],
        [0.49804850049169935, 1.302512267010809, 2.350404877588464, 0.7245013504340085],
        [0.3625973173376276, -0.644683360227685, -0.6749275129390333, 1.3255799941772306],
        [-1.5057741730655794, 0.6183470176247612, 0.4943818280345422, 2.298239916821802],
        [1.450126998444967, 0.47301068317273104, -0.5783230053454601, -2.0142585052828177],
        [0.004105038542138961, -0.3145994083494129, -1.3568370985990614, -2.1826462617687583],
    ]
    channels = [
        ChannelFrames(1, "rotation", np.array(times), np.array(values)),
        ChannelFrames(
            0,
            "rotation",
            np.zeros(1),
            np.array(
                [[0.1257302210933933, -0.1321048632913019, 0.6404226504432821, 1.9683349641197863]]
            ),
        ),
    ]
    model = CodedSizeModel(Coding(), packet_header_bits=32, channel_header_bits=8)
    (kept,) = rd_greedies([(channels, model, {0: 0.0, 1: 1.0})])
    scaled = {0: 0.0, 1: float(np.exp(2.0))}
    again, fresh = kept.plan(scaled), rd_plan(channels, model, scaled)
    assert [again.state(k) for k in range(again.last + 1)] == [
        fresh.state(k) for k in range(fresh.last + 1)
    ]


@pytest.mark.parametrize("early", [False, True])
def test_greedies_made_at_weight_0_plan_as_fresh_ones_at_other_weights(early):
    # a channel's greedy goes by its error increments, whatever its weight
    channels = [wiggle(1), wiggle(2, 0.5), scalar(3, np.arange(9.0) ** 2)]
    (kept,) = rd_greedies([(channels, FRAMES, {1: 0.0, 2: 1.0, 3: 0.0})], early_drops=early)
    for weights in ({1: 1.0, 2: 1.0, 3: 2.0}, {1: 3.0, 2: 0.0, 3: 0.5}):
        again, fresh = kept.plan(weights), rd_plan(channels, FRAMES, weights, early_drops=early)
        assert [again.state(k) for k in range(again.last + 1)] == [
            fresh.state(k) for k in range(fresh.last + 1)
        ]


@pytest.mark.parametrize("weight", [-1.0, float("nan"), float("inf")])
def test_greedies_refuse_a_weight_that_is_not_finite_and_at_least_0(weight):
    (kept,) = rd_greedies([([wiggle(1), wiggle(2)], FRAMES, None)])
    with pytest.raises(ValueError, match=r"channels \[1\] need a finite weight >= 0"):
        kept.plan({1: weight, 2: 1.0})


def test_scaled_weights_that_tie_two_channels_plan_as_a_fresh_plan_does():
    """Two channels of one motion whose weights the scaling makes equal tie on every cost:
    the replanned costs must be the lockstep's own to the bit, or the tie breaks apart."""
    model = CodedSizeModel(Coding(), packet_header_bits=32, channel_header_bits=8)
    rng = np.random.default_rng(0)
    for trial in range(60):
        motion = np.cumsum(rng.normal(size=9))
        channels = [scalar(1, motion), scalar(2, motion.copy()), scalar(3, rng.normal(size=9))]
        raised = np.exp(0.5 * int(rng.integers(1, 5)))
        weights = {1: float(rng.uniform(0.1, 3)), 3: float(rng.uniform(0.1, 3))}
        weights[2] = weights[1] * raised
        scaled = {**weights, 1: weights[1] * raised}  # channel 1 raised to channel 2's
        early = bool(trial % 2)
        (kept,) = rd_greedies([(channels, model, weights)], early_drops=early)
        again, fresh = kept.plan(scaled), rd_plan(channels, model, scaled, early_drops=early)
        assert [again.state(k) for k in range(again.last + 1)] == [
            fresh.state(k) for k in range(fresh.last + 1)
        ]


def _losses(plan: Plan, cid: int) -> tuple[list[int], int]:
    """The frames channel ``cid`` loses, in the plan's order, and the step it is dropped."""
    order: list[int] = []
    held = plan.state(0)[cid]
    for k in range(1, plan.last + 1):
        now = plan.state(k)[cid]
        if now == DROPPED:
            return order, k
        order += [f for f in held if f not in now]
        held = now
    return order, plan.last + 1


@settings(max_examples=80, deadline=None)
@given(
    channels=packets(max_channels=5, max_frames=12),
    kept_mask=st.lists(st.booleans(), min_size=5, max_size=5),
    raised=st.lists(st.integers(0, 4), min_size=5, max_size=5),
    window=st.sampled_from([2, 3, 5, 64]),  # narrow bands: removals past them go last
)
def test_a_kept_channel_removes_frames_by_its_own_greedy_until_nothing_else_is_left(
    channels, kept_mask, raised, window
):
    """The guard keeps the channels a packet's first cull sends: dropped after every other
    key, they must still give up frames in their own greedy's order, all of them, also
    where the channel's drop goes before its greedy's next removal."""
    model = CodedSizeModel(Coding(), packet_header_bits=32, channel_header_bits=8)
    weights = {c.id: 0.2 + c.id % 3 for c in channels}
    scaled = {c.id: weights[c.id] * np.exp(0.5 * raised[i]) for i, c in enumerate(channels)}
    kept = {c.id for c, keep in zip(channels, kept_mask, strict=False) if keep}
    (greedies,) = rd_greedies([(channels, model, weights)], early_drops=True, window=window)
    plan = greedies.plan(scaled, kept=kept)
    own = removal_ranks(channels, model, weights, early_drops=False, window=window)
    first_kept_drop = plan.last + 1
    for c in channels:
        if c.id not in kept:
            continue
        order, dropped = _losses(plan, c.id)
        rank = own[c.id].rank
        assert order == [int(f) for f in np.argsort(rank, kind="stable") if rank[f] != _NEVER]
        first_kept_drop = min(first_kept_drop, dropped)
    if first_kept_drop <= plan.last:  # then every other channel has gone already
        state = plan.state(first_kept_drop)
        assert all(state[c.id] == DROPPED for c in channels if c.id not in kept)
