"""The one call a stream writer makes per packet: every bit-rate level at once.

``split --rate 18k,14k,10k --packet 1`` gives each level a budget of ``rate x packet
duration`` bits (:func:`budget_bits`); :func:`cull_levels` builds the packet's removal plan
once and fits it to each budget, in the order the rates were given.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from vrmltools.shcm.dynamic import dynamic_priorities, motion_amounts
from vrmltools.shcm.paper import paper_plan
from vrmltools.shcm.rd import rd_plan
from vrmltools.shcm.schedule import Plan
from vrmltools.shcm.types import ChannelFrames, CullResult, SizeBits

METHODS = ("rd", "paper")


def budget_bits(rate_bps: float, packet_seconds: float) -> int:
    """The bits a packet of ``packet_seconds`` may take at ``rate_bps`` (rounded down)."""
    if not (rate_bps > 0 and packet_seconds > 0):
        raise ValueError("rate and packet duration must be positive")
    return math.floor(rate_bps * packet_seconds + 1e-9)


def cull_levels(
    channels: Sequence[ChannelFrames],
    budgets: Sequence[int],
    size_bits: SizeBits,
    method: str = "rd",
    priorities: Mapping[int, float] | None = None,
    weights: Mapping[int, float] | None = None,
    dynamic: bool = False,
    early_drops: bool = False,
) -> list[CullResult]:
    """One :data:`CullResult` per budget (same order).  ``method`` ``"paper"`` needs
    ``priorities`` (channel id -> FP; ``dynamic`` adds ``ln`` of each channel's motion in
    the packet, :func:`~vrmltools.shcm.dynamic.dynamic_priorities`); ``"rd"`` takes
    ``weights`` (default 1 each) and the switches ``dynamic`` and ``early_drops``
    (:mod:`vrmltools.shcm.rd`)."""
    plan: Plan
    if method == "paper":
        if priorities is None:
            raise ValueError("paper mode needs the channels' Final Priorities")
        if dynamic:
            priorities = dynamic_priorities(priorities, motion_amounts(channels))
        plan = paper_plan(channels, priorities, size_bits)
    elif method == "rd":
        plan = rd_plan(channels, size_bits, weights, dynamic, early_drops)
    else:
        raise ValueError(f"unknown method {method!r}; use one of {METHODS}")
    return [plan.fit(b) for b in budgets]
