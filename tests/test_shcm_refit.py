"""Least-squares key values (shcm.refit): the edges stay, vectors stay in their range, and
the curve through the refitted knots is never further from the frames than the subset's."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vrmltools.mocap.kinematics import quaternion_to_axis_angle
from vrmltools.shcm.adapters import quaternions
from vrmltools.shcm.refit import Block, refit, refit_blocks


@st.composite
def packets(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = draw(st.integers(3, 31))
    width = draw(st.sampled_from([1, 3]))
    values = np.array(
        draw(st.lists(st.floats(-10, 10), min_size=n * width, max_size=n * width))
    ).reshape(n, width)
    inner = draw(st.lists(st.integers(1, n - 2), unique=True))
    kept = np.array(sorted({0, n - 1, *inner}))
    return np.arange(n) / 30.0, values, kept


def curve(times: np.ndarray, knots: np.ndarray, values: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(times, knots, values[:, j]) for j in range(values.shape[1])], 1)


@settings(max_examples=200, deadline=None)
@given(packets())
def test_refitted_vectors_fit_at_least_as_well_keep_edges_and_range(case):
    times, values, kept = case
    fitted = refit(times, values, kept, rotation=False)
    assert np.array_equal(fitted[[0, -1]], values[kept[[0, -1]]])
    assert np.all(fitted >= values.min(axis=0) - 1e-12)
    assert np.all(fitted <= values.max(axis=0) + 1e-12)
    before = np.sum((curve(times, times[kept], values[kept]) - values) ** 2)
    after = np.sum((curve(times, times[kept], fitted) - values) ** 2)
    unclipped = np.all((fitted > values.min(axis=0)) & (fitted < values.max(axis=0)))
    if unclipped:  # the least-squares optimum itself: never worse than the subset
        assert after <= before * (1 + 1e-9) + 1e-12


def test_refitted_rotations_are_unit_keep_edges_and_follow_a_turn():
    angles = np.linspace(0.0, 1.5, 31) ** 2  # an accelerating turn about y
    values = np.stack([np.zeros(31), np.ones(31), np.zeros(31), angles], axis=1)
    kept = np.array([0, 10, 20, 30])
    fitted = refit(np.arange(31) / 30.0, values, kept, rotation=True)
    assert np.array_equal(fitted[[0, -1]], values[[0, -1]])
    q = quaternions(fitted)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)
    mid = quaternion_to_axis_angle(q)[1:-1]
    error = lambda v: np.abs(np.interp(np.arange(31), kept, v) - angles).sum()  # noqa: E731
    assert error(np.r_[angles[0], mid[:, 3], angles[-1]]) < error(angles[kept])


def test_a_jump_or_no_interior_frame_keeps_the_values():
    values = np.arange(12.0).reshape(4, 3)
    assert np.array_equal(refit(np.array([0, 0.1, 0.1, 0.2]), values, np.arange(4), False), values)
    assert np.array_equal(refit(np.arange(4.0), values, np.array([0, 3]), False), values[[0, 3]])


def reference(times: np.ndarray, goal: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """The interior knots by a dense least-squares solve, one block at a time."""
    knots = times[kept]
    segment = np.clip(np.searchsorted(knots, times, side="right") - 1, 0, len(knots) - 2)
    u = (times - knots[segment]) / (knots[segment + 1] - knots[segment])
    basis = np.zeros((len(times), len(knots)))
    basis[np.arange(len(times)), segment] = 1 - u
    basis[np.arange(len(times)), segment + 1] += u
    rhs = goal - basis[:, [0, -1]] @ goal[kept[[0, -1]]]
    inner, *_ = np.linalg.lstsq(basis[:, 1:-1], rhs, rcond=None)
    return inner


@settings(max_examples=50, deadline=None)
@given(st.lists(packets(), min_size=1, max_size=6))
def test_blocks_solved_together_match_a_dense_solve_of_each(cases):
    blocks = [Block(t, v, k, False) for t, v, k in cases]
    together = refit_blocks(blocks)
    for (times, values, kept), fitted in zip(cases, together, strict=True):
        if len(kept) > 2:
            want = np.clip(reference(times, values, kept), values.min(axis=0), values.max(axis=0))
            assert np.allclose(fitted[1:-1], want, atol=1e-8 * (1 + np.abs(values).max()))


def test_blocks_of_many_levels_sharing_their_frames_are_each_fitted_as_alone():
    """The levels of a packet share each block's frames (one array): refitted together,
    each block's knots are its own, bit for bit, whatever its neighbours."""
    rng = np.random.default_rng(7)
    times = np.arange(31) / 30.0
    values = np.cumsum(rng.normal(size=(31, 4)), axis=0)
    kept = [np.array([0, 30]), np.array([0, 10, 20, 30]), np.array([0, 3, 4, 17, 30])]
    for rotation in (False, True):
        together = refit_blocks([Block(times, values, k, rotation) for k in kept])
        for k, mine in zip(kept, together, strict=True):
            assert mine.tobytes() == refit(times, values, k, rotation).tobytes()


def test_kept_frames_that_do_not_rise_are_sent_as_they_are():
    values = np.cumsum(np.ones((10, 3)), axis=0) ** 2
    for kept in ([0, 3, 3, 9], [0, 6, 3, 9]):
        (fitted,) = refit_blocks([Block(np.arange(10.0), values, np.array(kept), False)])
        assert np.array_equal(fitted, values[kept])
    with pytest.raises(IndexError):  # a frame the block does not have
        refit_blocks([Block(np.arange(10.0), values, np.array([0, 4, 12]), False)])
