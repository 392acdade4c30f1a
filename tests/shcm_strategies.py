"""Hypothesis strategies for SHCM tests: random packets of channels of every kind."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from vrmltools.shcm.types import ChannelFrames

_WIDTHS = {"rotation": 4, "scalar": 1}


@st.composite
def channel_frames(draw, channel_id: int = 0, max_frames: int = 12) -> ChannelFrames:
    kind = draw(st.sampled_from(["rotation", "vector", "scalar"]))
    width = _WIDTHS.get(kind) or draw(st.sampled_from([2, 3, 6]))
    n = draw(st.integers(1, max_frames))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    steps = rng.choice([0.0, 1 / 30, 1 / 30, 1 / 30, 0.05], size=n - 1)
    times = np.concatenate([[0.0], np.cumsum(steps)])
    style = draw(st.sampled_from(["random", "smooth", "constant"]))
    if style == "constant":
        values = np.repeat(rng.normal(size=(1, width)), n, axis=0)
    elif style == "smooth":
        values = np.cumsum(rng.normal(scale=0.1, size=(n, width)), axis=0)
    else:
        values = rng.normal(size=(n, width))
    if kind == "rotation":
        values[:, 3] = rng.uniform(-np.pi, np.pi, n) if style == "random" else values[:, 3]
    return ChannelFrames(channel_id, kind, times, values)


@st.composite
def packets(draw, max_channels: int = 6, max_frames: int = 12) -> list[ChannelFrames]:
    count = draw(st.integers(1, max_channels))
    ids = draw(st.lists(st.integers(0, 999), min_size=count, max_size=count, unique=True))
    return [draw(channel_frames(i, max_frames)) for i in ids]
