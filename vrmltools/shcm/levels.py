"""The one call a stream writer makes per packet: every bit-rate level at once.

``split --rate 18k,14k,10k --packet 1`` gives each level a budget of ``rate x packet
duration`` bits (:func:`budget_bits`); :func:`cull_levels` builds the packet's removal plan
once and fits it to each budget, in the order the rates were given.  A stream writer calls
:func:`cull_packets` with all its packets: the same results, much faster for rd.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass

from vrmltools.shcm.dynamic import dynamic_priorities, motion_amounts
from vrmltools.shcm.paper import paper_plan
from vrmltools.shcm.rd import rd_plans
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
    packet = PacketCull(channels, budgets, size_bits, priorities, weights)
    return next(cull_packets([packet], method, dynamic, early_drops))


@dataclass(frozen=True, eq=False)
class PacketCull:
    """One packet of :func:`cull_packets`: what :func:`cull_levels` takes per packet."""

    channels: Sequence[ChannelFrames]
    budgets: Sequence[int]
    size_bits: SizeBits
    priorities: Mapping[int, float] | None = None
    weights: Mapping[int, float] | None = None


def cull_packets(
    packets: Sequence[PacketCull],
    method: str = "rd",
    dynamic: bool = False,
    early_drops: bool = False,
) -> Iterator[list[CullResult]]:
    """:func:`cull_levels` of each packet, in order (the same results); rd plans a few
    packets together (:func:`~vrmltools.shcm.rd.rd_plans`), which is much faster."""
    plans: Iterable[Plan]
    if method == "paper":
        if any(p.priorities is None for p in packets):
            raise ValueError("paper mode needs the channels' Final Priorities")
        plans = (_paper_plan(p, dynamic) for p in packets)
    elif method == "rd":
        inputs = [(p.channels, p.size_bits, p.weights) for p in packets]
        plans = rd_plans(inputs, dynamic, early_drops)
    else:
        raise ValueError(f"unknown method {method!r}; use one of {METHODS}")
    for packet, plan in zip(packets, plans, strict=True):
        yield [plan.fit(b) for b in packet.budgets]


def _paper_plan(packet: PacketCull, dynamic: bool) -> Plan:
    priorities = packet.priorities
    assert priorities is not None
    if dynamic:
        priorities = dynamic_priorities(priorities, motion_amounts(packet.channels))
    return paper_plan(packet.channels, priorities, packet.size_bits)
