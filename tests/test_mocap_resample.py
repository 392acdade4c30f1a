"""Resampling: exact decimation where the rates divide, slerp otherwise."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vrmltools.mocap import kinematics as kin
from vrmltools.mocap.resample import decimation_step, slerp


@pytest.mark.parametrize(
    ("frame_time", "fps", "step"),
    [
        (1 / 120, 30, 4),
        (0.0083333, 30, 4),  # the CMU Frame Time, 1/120.0005 s
        (0.00833333, 40, 3),
        (1 / 30, 30, 1),
        (1 / 120, 25, None),  # 4.8 frames a sample
        (1 / 25, 30, None),  # faster than the source
        (1 / 60, 7, None),
    ],
)
def test_decimation_step(frame_time: float, fps: float, step: int | None) -> None:
    assert decimation_step(frame_time, fps) == step


quaternions = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(
    lambda q: np.linalg.norm(q) > 0.1
)


@given(quaternions, quaternions, st.floats(0, 1))
def test_slerp_runs_the_short_arc_at_constant_speed(a: tuple, b: tuple, w: float) -> None:
    qa, qb = kin.quaternion_normalize(np.array(a)), kin.quaternion_normalize(np.array(b))
    q = slerp(qa, qb, np.array([w]))
    assert np.linalg.norm(q) == pytest.approx(1.0)
    total = 2 * np.arccos(min(1.0, abs(float(qa @ qb))))  # rotation angle from a to b
    to_q = 2 * np.arccos(min(1.0, abs(float(qa @ q))))
    to_b = 2 * np.arccos(min(1.0, abs(float(q @ qb))))
    assert to_q == pytest.approx(w * total, abs=1e-6)
    assert to_b == pytest.approx((1 - w) * total, abs=1e-6)
