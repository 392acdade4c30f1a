"""Dynamic priority: how much each channel moves in each packet (the paper's future work).

Switchable and separate: :func:`motion_amounts` measures, :func:`dynamic_priorities` folds
the amount into Final Priorities for paper mode, :func:`dynamic_weights` into rate-
distortion weights.  The motion amount of a channel in a packet is the largest distance
(:mod:`vrmltools.shcm.adapters` units) of any of its frames from its first frame: what a
player holding the first value would get wrong, hence what dropping the channel costs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from vrmltools.shcm.adapters import stacked_hold_errors
from vrmltools.shcm.types import ChannelFrames

MOTION_FLOOR = 1e-6  # a still channel; its log term is ln(1e-6) = -13.8, below any motion


def motion_amounts(channels: Sequence[ChannelFrames]) -> dict[int, float]:
    """Each channel's largest distance of a frame from its first frame (the maximum of
    :func:`~vrmltools.shcm.adapters.hold_errors`); channels of one kind, frame count and
    width are measured together (a packet has about a hundred channels)."""
    groups: dict[tuple[str, int, int], list[ChannelFrames]] = {}
    for c in channels:
        groups.setdefault((c.kind, c.n, c.width), []).append(c)
    found: dict[int, float] = {}
    for (kind, _, _), group in groups.items():
        errors = stacked_hold_errors(np.stack([c.values for c in group]), kind == "rotation")
        found.update(zip([c.id for c in group], errors.max(axis=1).tolist(), strict=True))
    return {c.id: found[c.id] for c in channels}


def dynamic_priorities(
    priorities: Mapping[int, float], motions: Mapping[int, float]
) -> dict[int, float]:
    """``FP + ln(max(motion, MOTION_FLOOR))``: the same log scale as LP and GP."""
    return {i: p + math.log(max(motions[i], MOTION_FLOOR)) for i, p in priorities.items()}


def dynamic_weights(weights: Mapping[int, float], motions: Mapping[int, float]) -> dict[int, float]:
    """``weight x motion``: the visible cost of dropping the channel in this packet."""
    return {i: w * motions[i] for i, w in weights.items()}
